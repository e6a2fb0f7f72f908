"""Bags of contract input messages: each scalar where the topic contract puts it, CDR-encoded directly.

Shared by the SYNTHETIC sample bags (:mod:`.samples`) and the lab-data import (:mod:`.lab_import`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import BagRecorder
from moto_vib_ros.recording.cdr import DOUBLES, SCALAR_INDEX, encode


def frame_id(topic: str, prefix: str) -> str:
    return prefix + topic.strip("/").replace("/", "_")


def doubles_template(msgtype: str, accel_variance: float = 0.0) -> tuple[list[float], int]:
    """The float64 fields of a contract message, and where the contract's value goes. An IMU says it has
    no orientation estimate (covariance[0] = -1, REP 145) and ``accel_variance`` on z (0: unknown)."""
    values = [0.0] * DOUBLES[msgtype]
    if msgtype == "sensor_msgs/msg/Imu":
        values[3] = 1.0  # orientation w
        values[4] = -1.0  # orientation_covariance[0]: no orientation estimate (REP 145)
        values[-1] = accel_variance  # linear_acceleration_covariance[8]
    return values, SCALAR_INDEX[msgtype]


def encode_contract(topic: str, t: float, value: float, prefix: str, accel_variance: float = 0.0) -> bytes:
    """CDR bytes of ``topic``'s contract message carrying ``value`` at stamp ``t`` [s]."""
    msgtype = T.INPUT_TYPES[topic]
    values, idx = doubles_template(msgtype, accel_variance)
    values[idx] = value
    return encode(msgtype, frame_id(topic, prefix), round(t * 1e9), tuple(values))


def write_contract_bag(path: str | Path, streams: dict[str, tuple[np.ndarray, np.ndarray]],
                       custom_data: dict[str, str], frame_prefix: str, accel_variance: float = 0.0) -> Path:
    """Write ``{topic: (t [s], value)}`` as a rosbag2 MCAP bag of contract messages, in time order."""
    events = []
    for topic, (t, v) in streams.items():
        events += [(float(ti), topic, float(vi)) for ti, vi in zip(t, v, strict=True)]
    events.sort(key=lambda e: (e[0], e[1]))
    with BagRecorder(path, split_duration_s=0, flush_period_s=1e9, custom_data=custom_data) as rec:
        for topic in streams:
            rec.add_topic(topic, T.INPUT_TYPES[topic])
        for t, topic, v in events:
            rec.write(topic, round(t * 1e9), encode_contract(topic, t, v, frame_prefix, accel_variance))
    return Path(path)
