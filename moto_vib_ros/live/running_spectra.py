"""Running spectra of the live pipeline: signals resampled onto one grid, paired, fed to H1 estimators."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.spectra import RunningTransferEstimator


def band_means(freq_hz: np.ndarray, magnitude: np.ndarray) -> tuple[float, float, float] | None:
    """Mean gain over the bins in each of :data:`~moto_vib_ros.topics.BANDS_HZ` (x, y, z); None if one is empty."""
    out = []
    for _, lo, hi in T.BANDS_HZ.values():
        inside = (freq_hz >= lo) & (freq_hz < hi)
        if not inside.any():
            return None
        out.append(float(np.mean(magnitude[inside])))
    return out[0], out[1], out[2]



class GridResampler:
    """Interval averages of a piecewise-linear signal on the grid ``k / rate``.

    ``g_k = (1/h) int_{(k-1)h}^{kh} v(t) dt`` - a boxcar anti-alias filter that works on irregular
    samples; the same filter on both signals of a ratio cancels out of STH and AM.
    """

    def __init__(self, rate_hz: float, max_step_s: float = 1.0) -> None:
        self.h = 1.0 / rate_hz
        self.max_step_s = max_step_s  # a longer step starts over: work per sample never grows with a stamp gap
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self._v = 0.0
        self._acc = 0.0  # integral since the last grid point
        self._k: int | None = None  # index of the next grid point

    def push(self, t: float, v: float) -> list[tuple[int, float]]:
        out: list[tuple[int, float]] = []
        if self._t is None:
            self._t, self._v = t, v
            self._k = math.floor(t / self.h) + 1
            return out
        t0, v0, h = self._t, self._v, self.h
        if not 0 < t - t0 <= self.max_step_s:
            self.reset()
            return self.push(t, v)
        slope = (v - v0) / (t - t0)
        k = self._k
        assert k is not None
        a = t0
        while k * h <= t:
            b = k * h
            va, vb = v0 + slope * (a - t0), v0 + slope * (b - t0)
            self._acc += 0.5 * (va + vb) * (b - a)
            out.append((k, self._acc / h))
            self._acc = 0.0
            a = b
            k += 1
        va = v0 + slope * (a - t0)
        self._acc += 0.5 * (va + v) * (t - a)
        self._t, self._v, self._k = t, v, k
        return out


class PairedEstimator:
    """Matches two resampled signals by grid index and feeds a running H1 estimator."""

    def __init__(self, quantity: str, side: str, x: str, y: str, est: RunningTransferEstimator) -> None:
        self.quantity, self.side, self.x_name, self.y_name = quantity, side, x, y
        self.est = est
        self._x: dict[int, float] = {}
        self._y: dict[int, float] = {}
        self._px: list[float] = []
        self._py: list[float] = []

    def add(self, name: str, samples: Iterable[tuple[int, float]]) -> None:
        into, other = (self._x, self._y) if name == self.x_name else (self._y, self._x)
        x_first = into is self._x
        for k, v in samples:
            ov = other.pop(k, None)
            if ov is None:
                into[k] = v
                continue
            self._px.append(v if x_first else ov)
            self._py.append(ov if x_first else v)
        if len(self._px) >= 64:  # batch the FFT bookkeeping
            self.flush()

    def flush(self) -> None:
        if self._px:
            self.est.push(np.array(self._px), np.array(self._py))
            self._px.clear()
            self._py.clear()
        for d in (self._x, self._y):  # points far behind the other signal can no longer pair
            if len(d) > 256:
                kmin = max(d) - 256
                for key in [key for key in d if key < kmin]:
                    del d[key]

    def restart(self) -> None:
        self._x.clear()
        self._y.clear()
        self._px.clear()
        self._py.clear()
        self.est.restart_signal()
