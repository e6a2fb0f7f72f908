"""Conversions between ROS 2 messages (rclpy types) and the pipeline's plain values.

Imported only by the node and the replay tool; the science modules never import rclpy.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    AccelStamped,
    Point32,
    PointStamped,
    PolygonStamped,
    TwistStamped,
    Vector3Stamped,
    WrenchStamped,
)
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.live.publications import Publication, PublicationBlock
from moto_vib_ros.recording.cdr import encode, encode_block

INPUT_CLASSES: dict[str, type] = {
    T.ROAD_FRONT: PointStamped,
    T.ROAD_REAR: PointStamped,
    T.SPEED: TwistStamped,
    T.IMU_SEAT: Imu,
    T.IMU_HEAD: Imu,
    T.IMU_FRONT_AXLE: Imu,
    T.IMU_REAR_AXLE: Imu,
    T.SEAT_FORCE: WrenchStamped,
}
OUTPUT_CLASSES: dict[str, type] = {
    "accel": AccelStamped,
    "force": WrenchStamped,
    "vector3": Vector3Stamped,
    "point": PointStamped,
    "spectrum": Float64MultiArray,
    "curve": PolygonStamped,
}
FRAMES = {
    T.PRED_SEAT_ACCEL: "seat", T.PRED_HEAD_ACCEL: "head", T.PRED_SEAT_FORCE: "seat",
    T.RESID_SEAT_ACCEL: "seat", T.RESID_HEAD_ACCEL: "head", T.RESID_SEAT_FORCE: "seat",
    T.MEAS_SEAT_ACCEL: "seat", T.MEAS_HEAD_ACCEL: "head", T.MEAS_SEAT_FORCE: "seat",
}
SPECTRUM_ROWS = "rows:freq_hz,magnitude,phase_deg,coherence"
# live.health's levels 0-3 as the message's byte constants (an int there is taken as something else)
LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE)


def stamp_to_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def input_value(topic: str, msg: Any) -> float:
    """The scalar the topic contract names for ``topic``."""
    if isinstance(msg, PointStamped):
        return float(msg.point.z)
    if isinstance(msg, Imu):
        return float(msg.linear_acceleration.z)
    if isinstance(msg, WrenchStamped):
        return float(msg.wrench.force.z)
    if isinstance(msg, TwistStamped):
        return float(msg.twist.linear.x)
    raise TypeError(f"{topic}: unexpected message type {type(msg).__name__}")


FAST_TYPES = {
    "accel": "geometry_msgs/msg/AccelStamped",
    "force": "geometry_msgs/msg/WrenchStamped",
    "vector3": "geometry_msgs/msg/Vector3Stamped",
    "point": "geometry_msgs/msg/PointStamped",
}


def publication_bytes(pub: Publication) -> bytes:
    """Serialized CDR of a publication: struct-packed for the per-sample kinds, type support for spectra."""
    kind = pub.kind
    if kind in {"accel", "force"}:
        v = float(pub.value)
        return encode(FAST_TYPES[kind], FRAMES.get(pub.topic, ""), round(pub.stamp * 1e9), (0.0, 0.0, v, 0.0, 0.0, 0.0))
    if kind in ("vector3", "point"):
        return encode(FAST_TYPES[kind], "", round(pub.stamp * 1e9), tuple(float(x) for x in pub.value))
    if kind == "spectrum":
        return bytes(serialize_message(spectrum_message(pub.value)))
    if kind == "curve":
        return bytes(serialize_message(curve_message(pub.stamp, *pub.value)))
    raise ValueError(f"unknown publication kind {pub.kind!r}")


def publication_block_bytes(block: PublicationBlock) -> list[bytes]:
    """Serialized CDR of each stamp of a :class:`~moto_vib_ros.live.pipeline.PublicationBlock` (the
    bytes :func:`publication_bytes` gives for each of its samples)."""
    doubles = np.zeros((block.values.size, 6))
    doubles[:, 2] = block.values  # linear.z / force.z
    return encode_block(FAST_TYPES[block.kind], FRAMES.get(block.topic, ""), np.round(block.stamps * 1e9), doubles)


def curve_message(stamp: float, freq_hz: Any, gain: Any, coherence: Any) -> PolygonStamped:
    """A spectrum for plotting against frequency: one point per bin, x f [Hz], y gain, z coherence."""
    msg = PolygonStamped()
    msg.header.stamp = seconds_to_stamp(stamp)
    msg.polygon.points = [Point32(x=float(f), y=float(g), z=float(c)) for f, g, c in zip(freq_hz, gain, coherence,
                                                                                        strict=True)]
    return msg


def spectrum_message(est: FrequencyResponse) -> Float64MultiArray:
    n = est.freq_hz.size
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=SPECTRUM_ROWS, size=4, stride=4 * n),
        MultiArrayDimension(label=f"bins ({est.name}, n_averages={est.n_averages or 0.0:.1f})",
                            size=n, stride=n),
    ]
    rows = [est.freq_hz, est.magnitude, est.phase_deg, est.coherence]
    # NaN never leaves the node: a bin without input power reads 0 with coherence 0.
    msg.data = [float(v) if math.isfinite(v) else 0.0 for row in rows for v in row]
    return msg


def diagnostics_message(now: Time, pipeline_diag: dict[str, Any], node_diag: dict[str, Any],
                        node_name: str = "moto_vib") -> DiagnosticArray:
    """One status per input stream, one for the model pipeline, one for the recorder, each named
    ``node_name: ...`` (the node's namespaced name: two bikes on one /diagnostics stay apart)."""
    arr = DiagnosticArray()
    arr.header.stamp = now
    statuses = []
    # live.health's windowed levels (a warning clears after a clean period): one per stream it saw
    for topic, h in sorted(node_diag["health"].items()):
        s = pipeline_diag["streams"].get(topic, {"rate_hz": 0.0, "accepted": 0, "rejected": {}, "events": {}})
        level, text = LEVELS[h.level], h.message
        values = [KeyValue(key="rate_hz", value=f"{s['rate_hz']:.1f}"),
                  KeyValue(key="accepted", value=str(s["accepted"]))]
        values += [KeyValue(key=f"rejected.{k}", value=str(v)) for k, v in s["rejected"].items()]
        values += [KeyValue(key=f"event.{k}", value=str(v)) for k, v in s["events"].items()]
        values += [KeyValue(key=k, value=str(v)) for k, v in node_diag.get("lost", {}).get(topic, {}).items()]
        statuses.append(DiagnosticStatus(level=level, name=f"{node_name}: input {topic}", message=text,
                                         hardware_id=node_name, values=values))
    c = pipeline_diag["counters"]
    values = [KeyValue(key=k, value=str(v)) for k, v in c.items()]
    values += [KeyValue(key=f"nrmse.{k}", value=f"{v:.4f}") for k, v in pipeline_diag["nrmse"].items()]
    values += [KeyValue(key=f"latency_ms.{k}", value=f"{v:.3f}") for k, v in node_diag.get("latency_ms", {}).items()]
    values += [KeyValue(key="mode", value=pipeline_diag["mode"]), KeyValue(key="model", value=pipeline_diag["model"])]
    if "stepping" in pipeline_diag:
        values.append(KeyValue(key="stepping", value=pipeline_diag["stepping"]))
    if "scheduling" in node_diag:
        values.append(KeyValue(key="scheduling", value=node_diag["scheduling"]))
    mh = node_diag["model_health"]
    statuses.append(DiagnosticStatus(level=LEVELS[mh.level], name=f"{node_name}: model", message=mh.message,
                                     hardware_id=node_name, values=values))
    for side, ex in pipeline_diag.get("exposure", {}).items():
        level = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)[ex["level"]]
        text = ("below the action values", "at or above the EU action value (A(8) 0.5 m/s^2 or VDV 9.1)",
                "at or above the EU limit value (A(8) 1.15 m/s^2 or VDV 21)")[ex["level"]]
        statuses.append(DiagnosticStatus(level=level, name=f"{node_name}: exposure ({side} seat, ISO 2631-1 Wk)",
                                         message=text, hardware_id=node_name,
                                         values=[KeyValue(key=k, value=f"{v:.4g}") for k, v in ex.items()]))
    rec = node_diag.get("recording", {})
    level = DiagnosticStatus.OK if rec.get("state") in ("recording", "off") else DiagnosticStatus.ERROR
    statuses.append(DiagnosticStatus(level=level, name=f"{node_name}: recorder", message=str(rec.get("state", "off")),
                                     hardware_id=node_name,
                                     values=[KeyValue(key=k, value=json.dumps(v) if not isinstance(v, str) else v)
                                             for k, v in rec.items()]))
    fox = node_diag.get("foxglove", {"state": "off"})
    if fox["state"] != "off":
        level = DiagnosticStatus.WARN if fox.get("errors") else DiagnosticStatus.OK
        statuses.append(DiagnosticStatus(level=level, name=f"{node_name}: foxglove server (read-only)",
                                         message=f"{fox['state']} on ws://{fox.get('address', '')}",
                                         hardware_id=node_name,
                                         values=[KeyValue(key=k, value=str(v)) for k, v in fox.items()]))
    arr.status = statuses
    return arr
