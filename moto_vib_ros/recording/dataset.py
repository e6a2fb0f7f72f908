"""Load a bag into time-aligned arrays (by ``header.stamp``) for offline analysis scripts.

>>> from moto_vib_ros.recording.dataset import load_bag
>>> ride = load_bag("bags/iso8608_class_c")            # doctest: +SKIP
>>> ride.streams["/imu/seat"].t, ride.streams["/imu/seat"].v  # doctest: +SKIP
>>> ride.report()                                          # doctest: +SKIP

(``t`` the stamps [s], ``v`` the values in SI units; ``report()`` the rates, gaps and counts per topic.)

A stamp jump (a clock step of the logger or a sensor: back by more than 1 s or on by more than 10 s,
confirmed by the next samples, the live gate's rule) splits the ride into segments, each on its own
time line, never sorted into one: ``ride.segments`` lists them all and ``ride`` itself holds the
longest; a single stamp off its stream's line is left out as ``outlier_stamp``.

Values are the scalars of the topic contract (``point.z``, ``linear_acceleration.z``,
``wrench.force.z``, ``twist.linear.x``, ``accel.linear.z``); spectra topics are kept as the list of
their last published rows.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.conditioning import reject_values, time_lines, topic_limits
from moto_vib_ros.dsp.plausibility import SensorContractError, check_streams
from moto_vib_ros.errors import MotoVibError, UnknownNameError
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
    segments: list[Ride] = field(default_factory=list, repr=False)  # every time-line segment, in log order
    stamp_jumps: list[dict[str, float | str]] = field(default_factory=list)  # topic, log time, stamps
    log_span_s: tuple[float, float] = (0.0, 0.0)  # log (recording) times of this segment's first and last sample
    emptied: dict[str, dict[str, int]] = field(default_factory=dict)  # topics with messages, every sample left out
    origin_s: float | None = None  # the whole ride's first stamp, kept by a part of it (window): from_s's zero

    @property
    def start_s(self) -> float:
        """The stamp [s] the ride's times count from: its first sample's, or the whole ride's for a part of it."""
        if self.origin_s is not None:
            return self.origin_s
        return min((float(s.t[0]) for s in self.streams.values() if s.t.size), default=0.0)

    @property
    def span_s(self) -> tuple[float, float]:
        """The first and the last sample's times [s after :attr:`start_s`]: ``(0, duration)`` for a whole ride,
        later for a part of it."""
        t0 = min((float(s.t[0]) for s in self.streams.values() if s.t.size), default=self.start_s)
        t1 = max((float(s.t[-1]) for s in self.streams.values() if s.t.size), default=t0)
        return t0 - self.start_s, t1 - self.start_s

    def check_contract(self, topics: Iterable[str], band_top_hz: float | None = None, purpose: str = "") -> None:
        """Raise :class:`~moto_vib_ros.dsp.plausibility.SensorContractError` for the first of ``topics`` whose
        every sample was left out, or whose samples depart from the topic contract (unit, rate, level)."""
        topics = list(topics)
        for topic in topics:
            if topic in self.emptied:
                raise SensorContractError(self.missing(topic))
        check_streams({k: (s.t, s.v) for k, s in self.streams.items()}, topics, band_top_hz, purpose,
                      source=self.path)

    def missing(self, topic: str) -> str:
        """One line on why ``topic`` has no stream: every sample left out (by reason), or no such topic."""
        if topic in self.emptied:
            why = ", ".join(f"{k} {n}" for k, n in self.emptied[topic].items()) or "none kept"
            return (f"{self.path}: {topic} has messages, but every sample was left out ({why}); expected finite "
                    "values within the topic contract's range")
        there = ", ".join(sorted(self.streams)) or "none with samples"
        return f"{self.path}: no topic {topic}; the bag's scalar topics are {there}"

    def window(self, start_s: float, duration_s: float | None = None) -> Ride:
        """The part of the ride from ``start_s`` [s after its first sample] for ``duration_s`` (to the end when
        None): every stream cut there, the rest of the ride as it was (one time line only), its times still
        counted from the whole ride's start (:attr:`start_s`); the ride itself for all of it."""
        if start_s == 0.0 and duration_s is None:
            return self
        if len(self.segments) > 1:
            raise MotoVibError(f"{self.path}: the ride has {len(self.segments)} time lines (stamp jumps); expected "
                               "one to take a part of it by time")
        t0 = self.start_s
        lo, hi = t0 + start_s, math.inf if duration_s is None else t0 + start_s + duration_s
        cut = {}
        for k, st in self.streams.items():
            keep = slice(*np.searchsorted(st.t, (lo, hi)))  # stamps sorted: views, not copies of an hour
            if keep.stop > keep.start:
                cut[k] = replace(st, t=st.t[keep], v=st.v[keep])
        if not cut:
            raise MotoVibError(f"{self.path}: no sample from {start_s:g} s on (the ride lasts {self.span_s[1]:.1f} s); "
                               "expected a start inside the ride")
        return replace(self, streams=cut, segments=[], origin_s=t0)

    @property
    def synthetic(self) -> bool:
        return self.custom_data.get("synthetic") == "true"

    def segments_summary(self) -> list[dict[str, Any]]:
        """One entry per time-line segment: log span [s], samples, and whether it is this ride's."""
        return [{"index": i, "log_start_s": seg.log_span_s[0], "log_end_s": seg.log_span_s[1],
                 "samples": sum(st.t.size for st in seg.streams.values()),
                 "analysed": seg.log_span_s == self.log_span_s} for i, seg in enumerate(self.segments)]

    def segments_note(self) -> str:
        """One sentence for reports when stamp jumps split the ride ('' when they did not)."""
        if len(self.segments) < 2:
            return ""
        i = next(e["index"] for e in self.segments_summary() if e["analysed"])
        steps: dict[float, list[tuple[str, float]]] = {}  # per clock step (log time): topics, stamp steps
        for j in self.stamp_jumps:
            steps.setdefault(round(float(j["log_time_s"]), 1), []).append(
                (str(j["topic"]), float(j["to_stamp_s"]) - float(j["from_stamp_s"])))
        jumps = "; ".join(f"at log time {lt:.1f} s, {float(np.median([d for _, d in tops])):+.1f} s on "
                          f"{', '.join(t for t, _ in tops)}" for lt, tops in list(steps.items())[:4])
        return (f"Stamp jumps ({jumps}) split the ride into {len(self.segments)} time-line segments; segment "
                f"{i} (the longest) is analysed, the others are left out, never stitched.")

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
                raise UnknownNameError(f"no stream {topic!r}; streams are {', '.join(sorted(self.streams))}")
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
    """Read a rosbag2 bag; scalar topics become :class:`Stream` (sorted by stamp, duplicates dropped).

    MCAP chunks are decoded straight into arrays (:mod:`~moto_vib_ros.recording.fast_reader`, several
    times rosbags' per-message reading); a file that reader does not take is read by rosbags, whose
    errors name a damaged bag and the remedy."""
    ride = Ride(str(path), custom_data=read_custom_data(path))
    decoded = _read_fast(path, topics, ride)
    if decoded is None:
        decoded = _read_per_message(path, topics, ride)
    samples: dict[str, tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, int]]] = {}
    for topic in list(decoded):  # each topic's raw arrays freed once its samples are taken (an hour's are 100s of MB)
        msgtype, t_all, v_all, ok, log_ns = decoded.pop(topic)
        # a damaged message is skipped, not fatal (no copy when none is)
        t, v, t_log = (t_all, v_all, log_ns * 1e-9) if ok.all() else (t_all[ok], v_all[ok], log_ns[ok] * 1e-9)
        del t_all, v_all, ok, log_ns
        rejected: dict[str, int] = {}
        if topic in T.INPUT_TYPES:  # the node's value check: NaN, Inf and absurd samples left out, counted
            keep_v, rejected = reject_values(v, *topic_limits(topic))
            stamp_ok = np.isfinite(t) & (t > 0)
            if np.count_nonzero(~stamp_ok & keep_v):
                rejected["bad_stamp"] = int(np.count_nonzero(~stamp_ok & keep_v))
            keep = keep_v & stamp_ok
            if not keep.all():
                t, v, t_log = t[keep], v[keep], t_log[keep]
        steps = np.diff(t)
        if steps.size >= 10 and np.count_nonzero(steps < 0) > 0.5 * steps.size:  # jitter reorders a few, not most
            raise BagError(f"{path}: {topic}'s stamps fall in {np.count_nonzero(steps < 0) / steps.size:.0%} of "
                           "steps in the order the messages were logged; expected stamps that increase (a file "
                           "written time-reversed, or a sensor clock counting down?)")
        line = time_lines(t)  # in arrival order, the live gate's rule
        if np.any(line < 0):
            rejected["outlier_stamp"] = int(np.count_nonzero(line < 0))
        samples[topic] = (msgtype, t, v, t_log, line, rejected)
        for k in range(1, int(line.max(initial=0)) + 1):
            first = int(np.flatnonzero(line == k)[0])
            before = t[:first][line[:first] >= 0][-1]  # the last sample on the old line
            ride.stamp_jumps.append({"topic": topic, "log_time_s": float(t_log[first]),
                                     "from_stamp_s": float(before), "to_stamp_s": float(t[first])})
    return _segmented(ride, samples)


Decoded = dict[str, tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]  # msgtype, t, v, ok, log ns


def _kind(topic: str, msgtype: str) -> str:
    """How load_bag keeps a topic: 'spectrum' rows, a 'vector' of 3, a 'scalar' stream, or 'skip'."""
    if topic in T.SPECTRUM_TOPICS.values():
        return "spectrum"
    if topic not in T.INPUT_TYPES and msgtype in ("geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/PointStamped"):
        return "vector"
    return "scalar" if msgtype in SCALAR_INDEX else "skip"


def _check_contract(path: str | Path, topic: str, msgtype: str) -> None:
    expected = T.INPUT_TYPES.get(topic)
    if expected is not None and msgtype != expected:  # e.g. a PointStamped /imu/seat: no gravity, wrong field
        raise BagError(f"{path}: topic {topic} is {msgtype}; expected {expected} (the topic contract, README)")


def _keep_other(ride: Ride, topic: str, msgtype: str, kind: str, t_log: int, data: bytes,
                vectors: dict[str, tuple[list[float], list[tuple[float, float, float]]]]) -> None:
    """A spectrum row or a 3-vector message into ``ride`` / ``vectors`` (a damaged message is skipped)."""
    from moto_vib_ros.recording.bagio import deserialize

    try:
        if kind == "spectrum":
            msg = deserialize(data, msgtype)
            n = msg.layout.dim[1].size if len(msg.layout.dim) > 1 else 0
            ride.spectra.setdefault(topic, []).append((t_log * 1e-9, np.asarray(msg.data).reshape(4, n)))
        elif kind == "vector":
            stamp, vec = decode_vector3(msgtype, data)
            entry = vectors.setdefault(topic, ([], []))
            entry[0].append(stamp)
            entry[1].append(vec)
    except (CdrError, ValueError):
        pass


def _set_vectors(ride: Ride, vectors: dict[str, tuple[list[float], list[tuple[float, float, float]]]]) -> None:
    for topic, (ts, vs) in vectors.items():
        ride.vector3[topic] = (np.asarray(ts), np.asarray(vs).reshape(-1, 3))


def _read_fast(path: str | Path, topics: list[str] | None, ride: Ride) -> Decoded | None:
    """The bag's MCAP chunks decoded straight into arrays (:mod:`.fast_reader`); None when that reader does
    not take the files (cut short, damaged, no index), which the per-message path then reads or refuses."""
    from moto_vib_ros.progress import reading_bar
    from moto_vib_ros.recording.bagio import bag_files
    from moto_vib_ros.recording.fast_reader import FastReadUnsupportedError, read_arrays

    try:
        files, total = bag_files(path)
        with reading_bar(total, f"reading {Path(path).name}") as bar:
            arrays = read_arrays(files, topics, scalar=lambda topic, msgtype: _kind(topic, msgtype) == "scalar",
                                 progress=bar.update)
    except (FastReadUnsupportedError, OSError, KeyError, TypeError, yaml.YAMLError, BagError):
        return None
    decoded: Decoded = {}
    vectors: dict[str, tuple[list[float], list[tuple[float, float, float]]]] = {}
    for topic, entry in arrays.items():
        _check_contract(path, topic, entry.msgtype)
        kind = _kind(topic, entry.msgtype)
        if kind == "scalar" and entry.count:
            decoded[topic] = (entry.msgtype, *entry.arrays())
        elif kind in ("spectrum", "vector"):
            for t_log, data in sorted(entry.raw, key=lambda m: m[0]):
                _keep_other(ride, topic, entry.msgtype, kind, t_log, data, vectors)
    _set_vectors(ride, vectors)
    return decoded


def _read_per_message(path: str | Path, topics: list[str] | None, ride: Ride) -> Decoded:
    """The library reader (rosbags), message by message: every bag it reads, and its errors for the others."""
    raw: dict[str, tuple[str, list[bytes], list[int]]] = {}
    vectors: dict[str, tuple[list[float], list[tuple[float, float, float]]]] = {}
    for topic, msgtype, t_log, data in read_raw(path):  # every topic: one asked for may be absent
        if topics is not None and topic not in topics:
            continue
        _check_contract(path, topic, msgtype)
        kind = _kind(topic, msgtype)
        if kind == "scalar":
            entry = raw.setdefault(topic, (msgtype, [], []))
            entry[1].append(data)
            entry[2].append(t_log)
        elif kind != "skip":
            _keep_other(ride, topic, msgtype, kind, t_log, data, vectors)
    _set_vectors(ride, vectors)
    return {topic: (msgtype, *decode_scalars(msgtype, datas), np.asarray(logs, np.int64))
            for topic, (msgtype, datas, logs) in raw.items()}


JUMPS_APART_S = 1.0  # jumps of several streams closer than this in log time are one clock step


def _segmented(ride: Ride, samples: dict) -> Ride:
    """Split the streams at the ride's stamp jumps (in log time) into one :class:`Ride` per segment; in
    each segment a stream keeps the time line most of its samples there are on (a stream that jumped a
    moment after another leaves its few samples of the other line out, counted as ``other_time_line``)."""
    ride.stamp_jumps.sort(key=lambda j: j["log_time_s"])
    bounds: list[float] = []
    for j in ride.stamp_jumps:
        if not bounds or float(j["log_time_s"]) - bounds[-1] > JUMPS_APART_S:
            bounds.append(float(j["log_time_s"]))
    edges = np.asarray(bounds)
    parts: list[Ride] = []
    for s in range(len(bounds) + 1):
        seg = Ride(ride.path, custom_data=ride.custom_data, stamp_jumps=ride.stamp_jumps)
        logs: list[np.ndarray] = []
        for topic, (msgtype, t, v, t_log, line, rejected) in samples.items():
            here = (np.searchsorted(edges, t_log, side="right") == s) & (line >= 0)
            if not np.any(here):
                continue
            main_line = np.bincount(line[here]).argmax()
            keep = here & (line == main_line)
            counts = dict(rejected) if s == 0 else {}  # whole-stream reasons are counted once, in segment 0
            if np.count_nonzero(here & ~keep):
                counts["other_time_line"] = int(np.count_nonzero(here & ~keep))
            whole = bool(keep.all())
            tk, vk = (t, v) if whole else (t[keep], v[keep])
            duplicates = 0
            if not np.all(np.diff(tk) > 0):  # a logger writes in order, no stamp twice: then no copy is made
                order = np.argsort(tk, kind="stable")
                tk, vk = tk[order], vk[order]
                uniq = np.concatenate([[True], np.diff(tk) > 0])
                tk, vk, duplicates = tk[uniq], vk[uniq], int(np.count_nonzero(~uniq))
            seg.streams[topic] = Stream(topic, msgtype, tk, vk, duplicates, counts)
            logs.append(t_log if whole else t_log[keep])
        if logs:
            all_logs = np.concatenate(logs)
            seg.log_span_s = (float(all_logs.min()), float(all_logs.max()))
        parts.append(seg)
    parts = [p for p in parts if p.streams] or parts[:1]
    if len(parts) == 1:
        out = parts[0]
    else:
        longest = max(parts, key=lambda p: sum(st.t.size for st in p.streams.values()))
        out = Ride(ride.path, dict(longest.streams), custom_data=ride.custom_data, stamp_jumps=ride.stamp_jumps,
                   log_span_s=longest.log_span_s)
        for topic, st in out.streams.items():  # the analysed part counts what every segment left out
            total: dict[str, int] = {}
            for p in parts:
                if topic in p.streams:
                    for k, n in p.streams[topic].rejected.items():
                        total[k] = total.get(k, 0) + n
            st.rejected = total
    out.spectra, out.vector3 = ride.spectra, ride.vector3
    out.emptied = {topic: dict(e[5]) for topic, e in samples.items() if topic not in out.streams}
    out.segments = parts if len(parts) > 1 else []
    return out
