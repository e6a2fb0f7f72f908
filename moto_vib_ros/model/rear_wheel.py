"""Where the rear tyre meets the road: on the front tyre's track, a wheelbase of travelled distance behind.

The road is a profile over distance, ``z(x)``; the front tyre meets ``z(x(t))`` and the rear ``z(x(t) - L)``
with ``x(t) = int v dt`` the distance travelled [m] and ``L`` the wheelbase [m]. At a constant speed ``v`` that
is the front's signal ``L / v`` earlier (the ``wheelbase_delay`` effect; the paper drives both wheels with the
same ``z0(t)``). At a varying speed the delay varies: the rear meets at ``t`` what the front met at ``t'`` with
``x(t) - x(t') = L`` - braking from 10 to 5 m/s doubles it. :func:`rear_contact_times` solves that offline,
:class:`RearContact` sample by sample in the live node; both integrate the measured speed.
"""

from __future__ import annotations

from collections import deque

import numpy as np

MIN_SPACING_M = 1e-4  # live history kept every 0.1 mm of travel: far finer than a tyre's ~0.1 m contact patch


def travelled_distance(t_speed: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance travelled [m] at times ``t`` [s] from the first speed sample: the integral of the speed samples
    ``(t_speed, v)`` [s, m/s] taken linear between them (exact where the speed is), at the first and last
    speed beyond them; negative speeds count as 0 (a wheel-speed sensor's noise at standstill)."""
    ts = np.asarray(t_speed, float)
    vs = np.clip(np.asarray(v, float), 0.0, None)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts))])
    t = np.asarray(t, float)
    k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, max(ts.size - 2, 0))
    if ts.size < 2:
        return (t - ts[0]) * vs[0]
    step = ts[k + 1] - ts[k]
    dt = np.clip(t - ts[k], 0.0, step)
    slope = np.where(step > 0, (vs[k + 1] - vs[k]) / np.where(step > 0, step, 1.0), 0.0)  # repeated stamps: held
    out = x[k] + vs[k] * dt + 0.5 * slope * dt**2
    before, after = t < ts[0], t > ts[-1]
    out[before] = (t[before] - ts[0]) * vs[0]
    out[after] = x[-1] + (t[after] - ts[-1]) * vs[-1]
    return out


def rear_contact_times(t: np.ndarray, x: np.ndarray, wheelbase_m: float, span: slice | None = None) -> np.ndarray:
    """For each time of ``t[span]`` [s] with distance ``x`` [m] (non-decreasing, on all of ``t``), the time at
    which the front tyre was where the rear one is: ``x(t') = x(t) - wheelbase_m``, linear in ``x`` between
    samples; before the first sample at the first samples' speed. At a constant speed ``t - wheelbase_m / v``."""
    t = np.asarray(t, float)
    x = np.maximum.accumulate(np.asarray(x, float))
    xs = x + 1e-9 * (t - t[0])  # a standstill holds x: a 1 nm/s creep keeps the inverse single-valued
    target = xs[span or slice(None)] - wheelbase_m
    out = np.interp(target, xs, t)
    early = target < xs[0]
    if early.any():  # the rear is on road the front had met before the recording: the first speed holds
        n = min(xs.size - 1, max(1, int(np.searchsorted(xs, xs[0] + wheelbase_m))))
        v0 = (xs[n] - xs[0]) / max(t[n] - t[0], 1e-12)
        out[early] = t[0] + (target[early] - xs[0]) / max(v0, 1e-9)
    return out


class RearContact:
    """Live rear road from the front's samples and the latest speed: ``push(t, front, speed)`` returns the
    front's profile a wheelbase of travel behind (:func:`rear_contact_times` sample by sample, the speed
    integrated as held between messages), or ``delay_s`` earlier in time without a speed. Memory is bounded
    by the wheelbase over :data:`MIN_SPACING_M` samples, however slow or stopped the vehicle."""

    def __init__(self) -> None:
        self._hist: deque[tuple[float, float, float]] = deque()  # (t, x, front) with x increasing
        self._t: float | None = None
        self._x = 0.0

    def clear(self) -> None:
        self._hist.clear()
        self._t = None
        self._x = 0.0

    def push(self, t: float, front: float, speed_m_s: float | None, wheelbase_m: float | None,
             delay_s: float) -> float:
        """The rear road at ``t``: by distance when both ``speed_m_s`` and ``wheelbase_m`` are given, else the
        front ``delay_s`` earlier (0: the front itself)."""
        if self._t is not None:
            self._x += max(speed_m_s or 0.0, 0.0) * (t - self._t)
        self._t = t
        h = self._hist
        by_distance = wheelbase_m is not None and speed_m_s is not None
        if not by_distance and not delay_s:
            h.clear()
            return front
        if not (by_distance and h and self._x - h[-1][1] < MIN_SPACING_M):
            h.append((t, self._x, front))
        pos = 1 if by_distance else 0  # the history's coordinate: distance or time
        target = (self._x - wheelbase_m) if by_distance else (t - delay_s)  # type: ignore[operator]
        while len(h) > 2 and h[1][pos] <= target:
            h.popleft()  # the target stays between the two oldest samples
        a, b = h[0], h[1] if len(h) > 1 else h[0]
        if target <= a[pos] or b[pos] <= a[pos]:
            return a[2]
        return a[2] + (b[2] - a[2]) * (min(target, b[pos]) - a[pos]) / (b[pos] - a[pos])
