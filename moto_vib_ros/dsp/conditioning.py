"""Input checks and signal conditioning for live streams, with a counted reason for every rejection.

Nothing here raises on bad data: a sample is accepted, rejected with a reason, or marks an event
(gap, time jump backwards) that the pipeline acts on. Reasons are the keys shown in /diagnostics.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.errors import UnknownNameError

# Plausible-magnitude bounds (SI). A road height of 15 "m" is 15 mm sent as metres, 600 m/s^2 is
# a unit or scaling error, not a ride.
ROAD_LIMIT_M = 0.5
ACCEL_LIMIT_M_S2 = 30.0 * T.STANDARD_GRAVITY
FORCE_LIMIT_N = 10000.0
SPEED_LIMIT_M_S = 100.0


def topic_limits(topic: str, gravity: float = T.STANDARD_GRAVITY) -> tuple[float, float]:
    """``(limit, offset)`` of a contract input topic: largest plausible ``|value - offset|`` (one table for
    the live gates and the offline check)."""
    kind = T.INPUT_TYPES.get(topic)
    if kind == "geometry_msgs/msg/PointStamped":
        return ROAD_LIMIT_M, 0.0
    if kind == "sensor_msgs/msg/Imu":
        return ACCEL_LIMIT_M_S2, gravity
    if kind == "geometry_msgs/msg/WrenchStamped":
        return FORCE_LIMIT_N, 0.0
    if kind == "geometry_msgs/msg/TwistStamped":
        return SPEED_LIMIT_M_S, 0.0
    raise UnknownNameError(f"{topic}: not an input topic of the contract")


def reject_values(values, limit: float, offset: float = 0.0):
    """The offline twin of :meth:`InputGate.check`'s value test, vectorised: ``(keep mask, {reason: count})``
    with the same reasons (``non_finite``, ``out_of_range``)."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v)
    in_range = np.zeros_like(finite)
    in_range[finite] = np.abs(v[finite] - offset) <= limit
    counts = {"non_finite": int(np.count_nonzero(~finite)), "out_of_range": int(np.count_nonzero(finite & ~in_range))}
    return in_range, {k: n for k, n in counts.items() if n}


class Verdict(Enum):
    ACCEPT = "accept"
    REJECT = "reject"
    GAP = "gap"  # accepted, but after a gap: restart integration from rest
    TIME_JUMP = "time_jump"  # accepted on a new, confirmed time line (looped replay, clock step): reset state


JUMP_CONFIRM = 3  # consecutive samples on a new time line before a stream follows it
JUMP_FORWARD_S = 10.0  # a forward step longer than this is a time jump, confirmed like one backwards


@dataclass
class StreamStats:
    """Counters of one input stream for /diagnostics."""

    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)
    events: Counter = field(default_factory=Counter)
    last_stamp: float | None = None
    recent: deque = field(default_factory=lambda: deque(maxlen=512))

    def rate_hz(self) -> float:
        """Mean sample rate over the recent stamps [Hz] (0 when fewer than 2)."""
        if len(self.recent) < 2:
            return 0.0
        span = self.recent[-1] - self.recent[0]
        return (len(self.recent) - 1) / span if span > 0 else 0.0


class InputGate:
    """Validates (stamp, value) samples of one stream.

    A stamp off the stream's time line - backwards by more than ``jump_back_s``, or forwards by more
    than :data:`JUMP_FORWARD_S` - is rejected as ``outlier_stamp`` unless :data:`JUMP_CONFIRM`
    consecutive samples continue from it (each within ``gap_s`` of the one before): then the stream
    follows the new time line and the verdict is ``TIME_JUMP`` (a reset needs consistent evidence; a
    single stamp of 0, -1 or 1e8 s is never obeyed).

    Parameters
    ----------
    name : stream name for messages.
    limit : largest plausible ``|value|`` (after removing ``offset``).
    offset : value at rest (9.80665 for an accelerometer reporting specific force).
    gap_s : a stamp step longer than this restarts integration.
    jump_back_s : a stamp earlier than the last by more than this is a time jump candidate;
        smaller backward steps are out-of-order samples and are rejected.
    """

    def __init__(self, name: str, limit: float, offset: float = 0.0, gap_s: float = 0.5,
                 jump_back_s: float = 1.0) -> None:
        self.name = name
        self.limit = float(limit)
        self.offset = float(offset)
        self.gap_s = float(gap_s)
        self.jump_back_s = float(jump_back_s)
        self.jump_forward_s = max(JUMP_FORWARD_S, self.gap_s)
        self.stats = StreamStats()
        self._candidate: float | None = None  # last stamp of a new time line not yet confirmed
        self._candidate_n = 0

    def restart(self) -> None:
        """Forget the time line (every stream starts over after a reset)."""
        self.stats.last_stamp = None
        self._candidate, self._candidate_n = None, 0

    def check(self, stamp: float, value: float) -> Verdict:
        st = self.stats
        if not (math.isfinite(stamp) and math.isfinite(value)):
            st.rejected["non_finite"] += 1
            return Verdict.REJECT
        if abs(value - self.offset) > self.limit:
            st.rejected["out_of_range"] += 1
            return Verdict.REJECT
        verdict = Verdict.ACCEPT
        last = st.last_stamp
        if last is not None:
            step = stamp - last
            if step == 0:
                st.rejected["duplicate_stamp"] += 1
                return Verdict.REJECT
            if -self.jump_back_s <= step < 0:
                st.rejected["out_of_order"] += 1
                return Verdict.REJECT
            if step < 0 or step > self.jump_forward_s:
                if not self._confirms(stamp):
                    st.rejected["outlier_stamp"] += 1
                    return Verdict.REJECT
                st.events["time_jump_backwards" if step < 0 else "time_jump_forwards"] += 1
                st.recent.clear()
                verdict = Verdict.TIME_JUMP
            else:
                self._candidate, self._candidate_n = None, 0  # back on the time line: an isolated outlier
                if step > self.gap_s:
                    st.events["gap"] += 1
                    verdict = Verdict.GAP
        st.accepted += 1
        st.last_stamp = stamp
        st.recent.append(stamp)
        return verdict

    def _confirms(self, stamp: float) -> bool:
        """Whether ``stamp`` is the :data:`JUMP_CONFIRM`-th consecutive sample of one new time line."""
        c = self._candidate
        if c is not None and c < stamp <= c + self.gap_s:
            self._candidate_n += 1
        else:
            self._candidate_n = 1
        self._candidate = stamp
        if self._candidate_n >= JUMP_CONFIRM:
            self._candidate, self._candidate_n = None, 0
            return True
        return False


def time_lines(stamps, gap_s: float = 0.5, jump_back_s: float = 1.0) -> np.ndarray:
    """The offline twin of :class:`InputGate`'s stamp rules over a stream in arrival order: the time line
    of every sample (0, then 1, 2, ... after each confirmed jump) and -1 for an outlier stamp.

    A stamp back by more than ``jump_back_s`` or on by more than :data:`JUMP_FORWARD_S` from the last
    sample on the line starts a new line only when it and the next ones (:data:`JUMP_CONFIRM` in all)
    follow each other within ``gap_s``; otherwise it is an outlier. Unlike the live gate, the samples
    that confirm a jump are kept on the new line (offline, nothing forces a decision before they come).
    """
    t = np.asarray(stamps, dtype=float)
    n = t.size
    line = np.zeros(n, np.int64)
    fwd = max(JUMP_FORWARD_S, gap_s)
    d = np.diff(t)
    off = np.flatnonzero((d < -jump_back_s) | (d > fwd)) + 1  # samples off their predecessor's line
    k, last, i = 0, 0, 1
    while i < n:
        if last == i - 1:  # on the line: skip to the next suspicious sample at once
            j = int(np.searchsorted(off, i))
            if j == off.size:
                line[i:] = k
                break
            line[i:off[j]] = k
            last, i = off[j] - 1, int(off[j])
        step = t[i] - t[last]
        if -jump_back_s <= step <= fwd:
            line[i], last = k, i
        else:
            run = np.diff(t[i : i + JUMP_CONFIRM])
            if run.size == JUMP_CONFIRM - 1 and np.all((run > 0) & (run <= gap_s)):
                k += 1
                line[i], last = k, i
            else:
                line[i] = -1
        i += 1
    return line


class RunningMean:
    """Exponentially weighted mean with time constant ``tau_s`` on irregular stamps."""

    def __init__(self, tau_s: float) -> None:
        self.tau = float(tau_s)
        self.value: float | None = None
        self._t: float | None = None

    def update(self, t: float, x: float) -> float:
        if self.value is None or self._t is None or t <= self._t:
            self.value = x if self.value is None else self.value
            self._t = t
            return self.value
        a = 1.0 - math.exp(-(t - self._t) / self.tau)
        self.value += a * (x - self.value)
        self._t = t
        return self.value

    def reset(self) -> None:
        self.value = None
        self._t = None


class StreamBandpass:
    """Causal Butterworth band-pass of an irregularly stamped stream, several channels alike.

    Designed (second-order sections, direct form II transposed) at the stream's rate, read as the
    median of its last 32 stamp steps; re-designed, from rest, when that rate moves by > 20 %, and
    restarted when time goes backwards. Returns ``None`` until the rate is known (16 steps).
    """

    def __init__(self, band_hz: tuple[float, float] = T.MODEL_BAND_HZ, order: int = 4, channels: int = 2) -> None:
        self.band = band_hz
        self.order = order
        self.channels = channels
        self._steps: deque = deque(maxlen=32)
        self._last: float | None = None
        self._fs: float | None = None
        self._sos: list[tuple[float, ...]] = []
        self._z: list[list[float]] = []

    def reset(self) -> None:
        self._steps.clear()
        self._last = None
        self._fs = None

    def _design(self, fs: float) -> None:
        from scipy import signal

        hi = min(self.band[1], 0.45 * fs)
        self._sos = [tuple(row) for row in signal.butter(self.order, (self.band[0], hi), "bandpass", fs=fs,
                                                         output="sos")]
        self._z = [[0.0, 0.0] * len(self._sos) for _ in range(self.channels)]
        self._fs = fs

    def __call__(self, t: float, x: tuple[float, ...]) -> tuple[float, ...] | None:
        if self._last is not None and t <= self._last:
            self.reset()
        if self._last is not None:
            self._steps.append(t - self._last)
        self._last = t
        if len(self._steps) < 16:
            return None
        fs = 1.0 / sorted(self._steps)[len(self._steps) // 2]
        if self._fs is None or abs(fs / self._fs - 1.0) > 0.2:
            self._design(fs)
        out = []
        for c, xc in enumerate(x):
            z = self._z[c]
            v = xc
            for i, (b0, b1, b2, _a0, a1, a2) in enumerate(self._sos):
                y = b0 * v + z[2 * i]
                z[2 * i] = b1 * v - a1 * y + z[2 * i + 1]
                z[2 * i + 1] = b2 * v - a2 * y
                v = y
            out.append(v)
        return tuple(out)


class RunningNrmse:
    """Running normalised RMS error ``sqrt(E[r^2] / var(m))`` over a band, with exponential forgetting.

    Measured value and residual pass the same causal band-pass (default 0.5-20 Hz, the model's band,
    as the offline NRMSE): out of band, a prediction carries its input sensor's noise (a
    profilometer's white floor through the tyre), which is not a model error.
    """

    def __init__(self, tau_s: float = 10.0, band_hz: tuple[float, float] | None = T.MODEL_BAND_HZ) -> None:
        self._r2 = RunningMean(tau_s)
        self._m = RunningMean(tau_s)
        self._m2 = RunningMean(tau_s)
        self._band = StreamBandpass(band_hz) if band_hz is not None else None

    def update(self, t: float, measured: float, residual: float) -> None:
        if self._band is not None:
            y = self._band(t, (measured, residual))
            if y is None:
                return
            measured, residual = y
        self._r2.update(t, residual * residual)
        self._m.update(t, measured)
        self._m2.update(t, measured * measured)

    @property
    def value(self) -> float:
        if self._r2.value is None or self._m.value is None or self._m2.value is None:
            return 0.0
        var = self._m2.value - self._m.value**2
        return math.sqrt(self._r2.value / var) if var > 1e-18 else 0.0


class RecentValues:
    """The last ``size`` values in a ring (no ordering kept): window statistics without a copy per sample."""

    def __init__(self, size: int) -> None:
        self._buf = np.empty(int(size))
        self._next = 0
        self._full = False

    def __len__(self) -> int:
        return self._buf.size if self._full else self._next

    def append(self, x: float) -> None:
        self._buf[self._next] = x
        self._next += 1
        if self._next == self._buf.size:
            self._next, self._full = 0, True

    def extend(self, xs: np.ndarray | Sequence[float]) -> None:
        xs = np.asarray(xs, dtype=float)[-self._buf.size :]
        n, size = xs.size, self._buf.size
        end = self._next + n
        if end <= size:
            self._buf[self._next : end] = xs
        else:
            first = size - self._next
            self._buf[self._next :] = xs[:first]
            self._buf[: n - first] = xs[first:]
        self._full = self._full or end >= size
        self._next = end % size

    def values(self) -> np.ndarray:
        """The values held (a view; order not kept)."""
        return self._buf if self._full else self._buf[: self._next]


class LatencyHistogram:
    """Latencies since start in log-spaced bins (2 % wide, 1 us to 100 s): percentiles at flat memory."""

    RATIO = 1.02
    LOWEST_S = 1e-6

    def __init__(self) -> None:
        self._log_ratio = math.log(self.RATIO)
        self.counts = [0] * (int(math.log(1e8) / self._log_ratio) + 2)
        self.n = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        i = int(math.log(seconds / self.LOWEST_S) / self._log_ratio) + 1 if seconds > self.LOWEST_S else 0
        self.counts[min(i, len(self.counts) - 1)] += 1
        self.n += 1
        self.max_s = max(self.max_s, seconds)

    def add_many(self, seconds: np.ndarray) -> None:
        """:meth:`add` for each of ``seconds`` (one histogram update)."""
        s = np.asarray(seconds, dtype=float)
        if not s.size:
            return
        i = np.where(s > self.LOWEST_S, np.log(np.maximum(s, self.LOWEST_S) / self.LOWEST_S) // self._log_ratio + 1, 0)
        i = np.minimum(i.astype(np.intp), len(self.counts) - 1)
        if i.min() == i.max():  # a block's samples usually share one 2 % bin
            self.counts[int(i[0])] += int(i.size)
        else:
            for b in i.tolist():
                self.counts[b] += 1
        self.n += int(s.size)
        self.max_s = max(self.max_s, float(s.max()))

    def percentiles(self, qs: Sequence[float]) -> list[float]:
        """Upper edge [s] of the bin holding each ``qs``-th percentile (at most 2 % above it), from one
        cumulative count."""
        if not self.n:
            return [self.max_s for _ in qs]
        cum = np.cumsum(self.counts)
        ranks = np.ceil(np.asarray(qs, dtype=float) / 100.0 * self.n)
        idx = np.searchsorted(cum, ranks, side="left")  # the first bin whose count reaches the rank
        return [min(self.LOWEST_S * self.RATIO ** int(i), self.max_s) if i < len(self.counts) else self.max_s
                for i in idx]

    def percentile(self, q: float) -> float:
        """:meth:`percentiles` of one ``q``."""
        return self.percentiles([q])[0]
