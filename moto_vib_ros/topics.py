"""The topic contract: input topics the node reads, output topics it publishes (README documents it), the
message types they carry (:func:`typestore`), the model's band and gravity."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

STANDARD_GRAVITY = 9.80665  # m/s^2, ISO 80000-3: an IMU's specific force at rest, and the g of a "g" unit
# The band the model is validated and diagnosed in [Hz]: the paper's measured curves (Fig. 6-8) and ISO 5982's
# STH span it; every residual, NRMSE and running estimate of the node is taken over it.
MODEL_BAND_HZ = (0.5, 20.0)

# Inputs: SI units, z up, header.stamp is the sample time.
ROAD_FRONT = "/road/front"  # geometry_msgs/msg/PointStamped, point.z [m]
ROAD_REAR = "/road/rear"  # geometry_msgs/msg/PointStamped, point.z [m]; optional
SPEED = "/vehicle/speed"  # geometry_msgs/msg/TwistStamped, twist.linear.x [m/s]; optional
IMU_SEAT = "/imu/seat"  # sensor_msgs/msg/Imu, linear_acceleration.z: specific force (~ +9.81 at rest)
IMU_HEAD = "/imu/head"
IMU_FRONT_AXLE = "/imu/front_axle"
IMU_REAR_AXLE = "/imu/rear_axle"
SEAT_FORCE = "/seat/force"  # geometry_msgs/msg/WrenchStamped, wrench.force.z [N], static weight included

INPUT_TYPES = {
    ROAD_FRONT: "geometry_msgs/msg/PointStamped",
    ROAD_REAR: "geometry_msgs/msg/PointStamped",
    SPEED: "geometry_msgs/msg/TwistStamped",
    IMU_SEAT: "sensor_msgs/msg/Imu",
    IMU_HEAD: "sensor_msgs/msg/Imu",
    IMU_FRONT_AXLE: "sensor_msgs/msg/Imu",
    IMU_REAR_AXLE: "sensor_msgs/msg/Imu",
    SEAT_FORCE: "geometry_msgs/msg/WrenchStamped",
}

# Outputs (prefix /moto_vib).
PRED_SEAT_ACCEL = "/moto_vib/predicted/seat_accel"  # geometry_msgs/msg/AccelStamped, accel.linear.z [m/s^2]
PRED_HEAD_ACCEL = "/moto_vib/predicted/head_accel"  # AccelStamped, dynamic part (gravity removed)
PRED_SEAT_FORCE = "/moto_vib/predicted/seat_force"  # geometry_msgs/msg/WrenchStamped, wrench.force.z [N]
RESID_SEAT_ACCEL = "/moto_vib/residual/seat_accel"  # AccelStamped: measured - predicted, at the measured stamp
RESID_HEAD_ACCEL = "/moto_vib/residual/head_accel"
RESID_SEAT_FORCE = "/moto_vib/residual/seat_force"  # WrenchStamped
RESID_NRMSE = "/moto_vib/residual/nrmse"  # geometry_msgs/msg/Vector3Stamped: x seat, y head, z force [-]
SPECTRUM_TOPICS = {
    ("sth", "model"): "/moto_vib/sth/model",  # std_msgs/msg/Float64MultiArray, rows freq/mag/phase/coherence
    ("sth", "measured"): "/moto_vib/sth/measured",
    ("am", "model"): "/moto_vib/am/model",
    ("am", "measured"): "/moto_vib/am/measured",
}
SUMMARY_TOPICS = {key: topic + "/peak" for key, topic in SPECTRUM_TOPICS.items()}  # PointStamped x=f, y=gain, z=coh
# For dashboards (Foxglove, PlotJuggler), from the same estimates:
# the curve as geometry_msgs/msg/PolygonStamped, one point per bin with a finite value: x f [Hz], y gain, z coherence
CURVE_TOPICS = {key: topic + "/curve" for key, topic in SPECTRUM_TOPICS.items()}
# the mean gain in three named bands as geometry_msgs/msg/Vector3Stamped: x, y, z = the bands below
BAND_TOPICS = {key: topic + "/bands" for key, topic in SPECTRUM_TOPICS.items()}
BANDS_HZ = {"x": ("below resonance", 0.5, 2.0), "y": ("whole-body resonance", 2.0, 8.0),
            "z": ("above resonance", 8.0, 20.0)}
# The measured signals on the predictions' convention (dynamic part: running mean removed, so gravity and
# the rider's static weight too), at the measured stamps: measured = predicted + residual.
MEAS_SEAT_ACCEL = "/moto_vib/measured/seat_accel"  # AccelStamped
MEAS_HEAD_ACCEL = "/moto_vib/measured/head_accel"
MEAS_SEAT_FORCE = "/moto_vib/measured/seat_force"  # WrenchStamped
# ISO 2631-1 running exposure (Wk, seat vertical): x running 1 s r.m.s. a_w(t0) [m/s^2],
# y daily exposure A(8) so far [m/s^2], z VDV so far [m/s^1.75]; geometry_msgs/msg/Vector3Stamped.
EXPOSURE_TOPICS = {"measured": "/moto_vib/exposure/measured", "predicted": "/moto_vib/exposure/predicted"}
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/msg/DiagnosticArray
CLOCK = "/clock"  # rosgraph_msgs/msg/Clock (replay)

OUTPUT_TYPES = {
    PRED_SEAT_ACCEL: "geometry_msgs/msg/AccelStamped",
    PRED_HEAD_ACCEL: "geometry_msgs/msg/AccelStamped",
    PRED_SEAT_FORCE: "geometry_msgs/msg/WrenchStamped",
    RESID_SEAT_ACCEL: "geometry_msgs/msg/AccelStamped",
    RESID_HEAD_ACCEL: "geometry_msgs/msg/AccelStamped",
    RESID_SEAT_FORCE: "geometry_msgs/msg/WrenchStamped",
    RESID_NRMSE: "geometry_msgs/msg/Vector3Stamped",
    **{t: "std_msgs/msg/Float64MultiArray" for t in SPECTRUM_TOPICS.values()},
    **{t: "geometry_msgs/msg/PointStamped" for t in SUMMARY_TOPICS.values()},
    **{t: "geometry_msgs/msg/PolygonStamped" for t in CURVE_TOPICS.values()},
    **{t: "geometry_msgs/msg/Vector3Stamped" for t in BAND_TOPICS.values()},
    MEAS_SEAT_ACCEL: "geometry_msgs/msg/AccelStamped",
    MEAS_HEAD_ACCEL: "geometry_msgs/msg/AccelStamped",
    MEAS_SEAT_FORCE: "geometry_msgs/msg/WrenchStamped",
    **{t: "geometry_msgs/msg/Vector3Stamped" for t in EXPOSURE_TOPICS.values()},
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

# Published for dashboards but not recorded: each is a function of recorded topics (measured = predicted +
# residual; curve and bands = the spectrum), and recording them cost the recorder a third more messages.
DASHBOARD_ONLY_TOPICS = frozenset((*CURVE_TOPICS.values(), *BAND_TOPICS.values(), MEAS_SEAT_ACCEL, MEAS_HEAD_ACCEL,
                                   MEAS_SEAT_FORCE))
LATCHED_TOPICS = (*SPECTRUM_TOPICS.values(), *SUMMARY_TOPICS.values(), *CURVE_TOPICS.values(),
                  *BAND_TOPICS.values())  # transient local: a late dashboard
GLOBAL_TOPICS = (DIAGNOSTICS, CLOCK)  # ROS conventions: one /diagnostics and one /clock per system


def namespaced(namespace: str, topic: str) -> str:
    """``topic`` of the contract as a node under ``namespace`` sees it (``/diagnostics``, ``/clock`` stay)."""
    if not namespace or namespace == "/" or topic in GLOBAL_TOPICS:
        return topic
    return "/" + namespace.strip("/") + topic


def ros_name(topic: str) -> str:
    """The name the node uses on the ROS graph: relative (``road/front``), so ``__ns:=/bike1`` moves it to
    ``/bike1/road/front``; ``/diagnostics`` and ``/clock`` stay global. Bags keep the contract names."""
    return topic if topic in GLOBAL_TOPICS else topic.lstrip("/")


@functools.cache
def typestore() -> Typestore:
    """The message definitions of every topic, as ROS 2 Jazzy has them (rosbags' store: no ROS needed)."""
    from rosbags.typesys import Stores, get_typestore  # made when first asked for (~0.2 s)

    return get_typestore(Stores.ROS2_JAZZY)
