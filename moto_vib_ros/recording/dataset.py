"""Load a bag into time-aligned arrays (by ``header.stamp``) for offline analysis scripts.

>>> from moto_vib_ros.recording.dataset import load_bag
>>> ride = load_bag("bags/iso8608_class_c")            # doctest: +SKIP
>>> ride.streams["/imu/seat"].t, ride.streams["/imu/seat"].v  # stamps [s], values (SI)
>>> ride.report()                                          # rates, gaps, counts per topic

Values are the scalars of the topic contract (``point.z``, ``linear_acceleration.z``,
``wrench.force.z``, ``twist.linear.x``, ``accel.linear.z``); spectra topics are kept as the list of
their last published rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.conditioning import reject_values, topic_limits
from moto_vib_ros.recording.bagio import BagError, read_custom_data, read_raw
from moto_vib_ros.recording.cdr import SCALAR_INDEX, CdrError, decode_scalars, decode_vector3


@dataclass
class Stream:
    """One topic's samples: stamps ``t`` [s] (sorted, unique) and values ``v``."""

    topic: str
    msgtype: str
    t: np.ndarray
    v: np.ndarray
    dropped_duplicates: int = 0
    rejected: dict[str, int] = field(default_factory=dict)  # samples left out by reason (the node's gate's)

    @property
    def rate_hz(self) -> float:
        d = np.diff(self.t)
        return float(1.0 / np.median(d)) if d.size else 0.0

    def gaps(self, factor: float = 5.0) -> list[tuple[float, float]]:
        """(start, length [s]) of intervals longer than ``factor`` median steps."""
        d = np.diff(self.t)
        if not d.size:
            return []
        idx = np.flatnonzero(d > factor * np.median(d))
        return [(float(self.t[i]), float(d[i])) for i in idx]

    def at(self, t: np.ndarray) -> np.ndarray:
        """Linear interpolation onto times ``t`` (NaN outside the recorded span)."""
        return np.interp(t, self.t, self.v, left=np.nan, right=np.nan)


@dataclass
class Ride:
    path: str
    streams: dict[str, Stream] = field(default_factory=dict)
    spectra: dict[str, list[tuple[float, np.ndarray]]] = field(default_factory=dict)
    vector3: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)  # metadata.yaml custom_data (synthetic: 'true')

    @property
    def synthetic(self) -> bool:
        return self.custom_data.get("synthetic") == "true"

    def to_dataframe(self, topic: str | None = None) -> Any:
        """The scalar streams as a pandas DataFrame (pandas is an optional extra: ``[data]``).

        Without ``topic``: long form, one row per sample, columns ``stamp_s``, ``topic``, ``value`` in
        stamp order (``df.pivot_table(index="stamp_s", columns="topic", values="value")`` widens it).
        With ``topic``: that stream, columns ``stamp_s`` and ``value``.
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Ride.to_dataframe needs pandas: pip install 'moto_vib_ros[data]' (or pandas)") from None
        if topic is not None:
            if topic not in self.streams:
                raise KeyError(f"no stream {topic!r}; streams are {', '.join(sorted(self.streams))}")
            s = self.streams[topic]
            return pd.DataFrame({"stamp_s": s.t, "value": s.v})
        parts = [pd.DataFrame({"stamp_s": s.t, "topic": name, "value": s.v}) for name, s in self.streams.items()]
        df = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["stamp_s", "topic", "value"])
        return df.sort_values(["stamp_s", "topic"], kind="stable", ignore_index=True)

    def report(self) -> dict[str, dict[str, float | int]]:
        return {
            topic: {"samples": int(s.t.size), "rate_hz": round(s.rate_hz, 3), "gaps": len(s.gaps()),
                    "start": float(s.t[0]) if s.t.size else 0.0, "end": float(s.t[-1]) if s.t.size else 0.0,
                    "duplicates_dropped": s.dropped_duplicates, "rejected": dict(s.rejected)}
            for topic, s in self.streams.items()
        }


def load_bag(path: str | Path, topics: list[str] | None = None) -> Ride:
    """Read a rosbag2 bag; scalar topics become :class:`Stream` (sorted by stamp, duplicates dropped)."""
    from moto_vib_ros.recording.bagio import deserialize

    raw: dict[str, tuple[str, list[bytes]]] = {}
    ride = Ride(str(path), custom_data=read_custom_data(path))
    spectrum_topics = set(T.SPECTRUM_TOPICS.values())
    vectors: dict[str, tuple[list[float], list[tuple[float, float, float]]]] = {}
    for topic, msgtype, t_log, data in read_raw(path, topics):
        expected = T.INPUT_TYPES.get(topic)
        if expected is not None and msgtype != expected:  # e.g. a PointStamped /imu/seat: no gravity, wrong field
            raise BagError(f"{path}: topic {topic} is {msgtype}; expected {expected} (the topic contract, README)")
        try:
            if topic in spectrum_topics:
                msg = deserialize(data, msgtype)
                n = msg.layout.dim[1].size if len(msg.layout.dim) > 1 else 0
                ride.spectra.setdefault(topic, []).append((t_log * 1e-9, np.asarray(msg.data).reshape(4, n)))
                continue
            if topic not in T.INPUT_TYPES and msgtype in ("geometry_msgs/msg/Vector3Stamped",
                                                          "geometry_msgs/msg/PointStamped"):
                stamp, vec = decode_vector3(msgtype, data)
                entry_v = vectors.setdefault(topic, ([], []))
                entry_v[0].append(stamp)
                entry_v[1].append(vec)
                continue
            if msgtype not in SCALAR_INDEX:
                continue
        except (CdrError, ValueError):
            continue  # a damaged message is skipped, not fatal
        raw.setdefault(topic, (msgtype, []))[1].append(data)
    for topic, (msgtype, datas) in raw.items():
        t, v, ok = decode_scalars(msgtype, datas)  # a damaged message is skipped, not fatal
        t, v = t[ok], v[ok]
        rejected: dict[str, int] = {}
        if topic in T.INPUT_TYPES:  # the node's value check: NaN, Inf and absurd samples left out, counted
            keep_v, rejected = reject_values(v, *topic_limits(topic))
            stamp_ok = np.isfinite(t) & (t > 0)
            if np.count_nonzero(~stamp_ok & keep_v):
                rejected["bad_stamp"] = int(np.count_nonzero(~stamp_ok & keep_v))
            t, v = t[keep_v & stamp_ok], v[keep_v & stamp_ok]
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        ride.streams[topic] = Stream(topic, msgtype, t[keep], v[keep], int(np.count_nonzero(~keep)), rejected)
    for topic, (ts, vs) in vectors.items():
        ride.vector3[topic] = (np.asarray(ts), np.asarray(vs).reshape(-1, 3))
    return ride
