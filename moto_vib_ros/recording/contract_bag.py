"""Bags of contract input messages: each scalar where the topic contract puts it, CDR-encoded directly.

Shared by the SYNTHETIC sample bags (:mod:`moto_vib_ros.synthetic.sample_bags`) and the lab-data import
(:mod:`.lab_import`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import BagRecorder
from moto_vib_ros.recording.cdr import DOUBLES, SCALAR_INDEX, encode, encode_rows

CHUNK_MESSAGES = 20_000  # messages per chunk: about 4 MB of IMU records, compressed at once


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
    """Write ``{topic: (t [s], value)}`` (each ``t`` ascending) as a rosbag2 MCAP bag of contract messages,
    in time order (equal times in topic order), a chunk of about :data:`CHUNK_MESSAGES` at a time."""
    topics = sorted(streams)
    stamps = {topic: np.rint(np.asarray(streams[topic][0], float) * 1e9).astype(np.int64) for topic in topics}
    values = {topic: np.asarray(streams[topic][1], float) for topic in topics}
    templates = {topic: doubles_template(T.INPUT_TYPES[topic], accel_variance) for topic in topics}
    pos = dict.fromkeys(topics, 0)
    quota = max(1, CHUNK_MESSAGES // max(len(topics), 1))
    with BagRecorder(path, split_duration_s=0, flush_period_s=1e9, custom_data=custom_data, blocks=True) as rec:
        for topic in streams:  # channels in the order given, as a recorder registers them
            rec.add_topic(topic, T.INPUT_TYPES[topic])
        while True:
            open_ = [k for k in topics if pos[k] < stamps[k].size]
            if not open_:
                break
            # the chunk ends where the first stream's quota ends: no stream gives more than ``quota``
            end = min(int(stamps[k][min(pos[k] + quota, stamps[k].size) - 1]) for k in open_)
            parts = []
            for k in open_:
                hi = int(np.searchsorted(stamps[k], end, side="right"))
                template, idx = templates[k]
                doubles = np.tile(np.array(template, float), (hi - pos[k], 1))
                doubles[:, idx] = values[k][pos[k]:hi]
                ns = stamps[k][pos[k]:hi]
                parts.append((k, ns, encode_rows(T.INPUT_TYPES[k], frame_id(k, frame_prefix), ns, doubles)))
                pos[k] = hi
            rec.write_block(parts)
    return Path(path)
