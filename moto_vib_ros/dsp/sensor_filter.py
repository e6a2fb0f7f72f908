"""A sensor's own low-pass filter: an IMU's digital low-pass (a MEMS DLPF) or a logger's anti-alias filter.

The filter is described as its datasheet or configuration states it: kind (Butterworth, Bessel, or a
moving average: an IMU's sample averaging, a logger's mean of N samples), order (for a moving average, how
many averages are cascaded) and -3 dB cutoff (an average over ``T`` seconds has it at 0.4429 / T).
:class:`SensorFilter` gives its analog response, and realises it on sampled signals two ways, each exact for
what it is used for:

* :meth:`SensorFilter.apply` (offline): the analog response multiplied in the frequency domain on a
  zero-padded record that starts from rest, i.e. the causal filter's linear convolution, at any grid rate
  and any cutoff (no bilinear warping);
* :meth:`SensorFilter.undo` (offline): the same division, limited in gain, for a filtered *driving*
  stream: in the analysis band the division is exact, out of it the comparisons are band-passed away;
* :class:`StreamingFilter` (live): second-order sections designed at the stream's own rate
  (:func:`scipy.signal.butter` / :func:`scipy.signal.bessel` with ``fs``, prewarped at the cutoff as a
  digital DLPF is), stepped one sample at a time; a moving average as the FIR that averages the stream's
  samples, linear between them, over its window (:meth:`SensorFilter.fir`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

# scipy.signal, .optimize and .fft are imported where used: 0.5-1 s of start-up the model need not pay

__all__ = ["FILTER_KINDS", "MAX_ORDER", "MAX_UNDO_GAIN", "SensorFilter", "StreamingFilter"]

FILTER_KINDS = ("butterworth", "bessel", "moving_average")
MAX_ORDER = 8
MAX_UNDO_GAIN = 100.0  # |1 / H| is limited to this (40 dB) where a filter is undone: far outside the band
PAD_TIME_CONSTANTS = 40.0  # zero padding of the FFT realisation, in 1 / (2 pi fc): the impulse response is gone


@functools.lru_cache(maxsize=2 * MAX_ORDER)
def _prototype(kind: str, order: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The analog low-pass prototype (-3 dB at 1 rad/s) :func:`scipy.signal.butter` / ``bessel`` start from."""
    from scipy import signal
    z, p, k = signal.buttap(order) if kind == "butterworth" else signal.besselap(order, norm="mag")
    for a in (z, p):
        a.setflags(write=False)
    return z, p, k


@dataclass(frozen=True)
class SensorFilter:
    """A low-pass of ``kind`` and ``order`` with its -3 dB point at ``cutoff_hz`` [Hz].

    Examples
    --------
    >>> f = SensorFilter("butterworth", 2, 20.0)
    >>> round(float(abs(f.response(np.array([20.0]))[0])), 4)  # -3 dB at the cutoff
    0.7071
    >>> round(f.group_delay_s(0.0) * 1e3, 2)  # sqrt(2) / (2 pi 20 Hz), in ms
    11.25
    """

    kind: str
    order: int
    cutoff_hz: float

    def __post_init__(self) -> None:
        if self.kind not in FILTER_KINDS:
            raise ValueError(f"filter kind {self.kind!r}; expected one of {', '.join(FILTER_KINDS)}")
        if not (1 <= int(self.order) <= MAX_ORDER) or not (math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0):
            raise ValueError(f"filter order {self.order} and cutoff {self.cutoff_hz} Hz; expected 1-{MAX_ORDER} "
                             "and > 0")

    @property
    def window_s(self) -> float:
        """A moving average's window [s]: its cascade of ``order`` averages is -3 dB at the cutoff."""
        from scipy import optimize
        x = optimize.brentq(lambda x: np.sinc(x) ** self.order - math.sqrt(0.5), 1e-6, 1.0)
        return float(x / self.cutoff_hz)

    def _analog_zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        from scipy import signal
        # scipy's own design, prototype then lp2lp, with the prototype (a Bessel's roots: slow) found once
        return signal.lp2lp_zpk(*_prototype(self.kind, int(self.order)), wo=2 * math.pi * self.cutoff_hz)

    def response(self, freq_hz: np.ndarray) -> np.ndarray:
        """Complex analog response at ``freq_hz`` [Hz]."""
        from scipy import signal
        if self.kind == "moving_average":  # (1/T) int_{t-T}^t: e^{-j pi f T} sinc(f T), ``order`` times
            f, w = np.asarray(freq_hz, float), self.window_s
            return (np.exp(-1j * np.pi * f * w) * np.sinc(f * w)) ** self.order
        z, p, k = self._analog_zpk()
        _, h = signal.freqs_zpk(z, p, k, worN=2 * math.pi * np.asarray(freq_hz, float))
        return h

    def group_delay_s(self, freq_hz: float) -> float:
        """Group delay [s] at ``freq_hz`` (at 0: the delay the filter adds to slow motion)."""
        if self.kind == "moving_average":  # linear phase: half the window, per average
            return 0.5 * self.order * self.window_s
        _, p, _ = self._analog_zpk()
        w = 2 * math.pi * freq_hz
        return float(np.sum(-p.real / (p.real**2 + (w - p.imag) ** 2)))

    def _on_grid(self, n: int, fs: float) -> tuple[int, np.ndarray]:
        from scipy import fft

        pad = math.ceil(PAD_TIME_CONSTANTS * fs / (2 * math.pi * self.cutoff_hz))
        m = fft.next_fast_len(n + pad, real=True)
        return m, self.response(np.fft.rfftfreq(m, 1.0 / fs))

    def apply(self, x: np.ndarray, fs: float) -> np.ndarray:
        """``x`` [any unit] sampled at ``fs`` [Hz] and at rest before its first sample, as the sensor reads it."""
        from scipy import fft

        x = np.asarray(x, float)
        m, h = self._on_grid(x.shape[0], fs)
        return fft.irfft(fft.rfft(x, m, axis=0) * (h if x.ndim == 1 else h[:, None]), m, axis=0)[: x.shape[0]]

    def undo(self, x: np.ndarray, fs: float) -> np.ndarray:
        """What the sensor read ``x`` came from, in the analysis band (its gain limited to MAX_UNDO_GAIN)."""
        from scipy import fft

        x = np.asarray(x, float)
        n = x.shape[0]
        m, h = self._on_grid(n, fs)
        inv = 1.0 / np.where(np.abs(h) * MAX_UNDO_GAIN < 1.0, h / (np.abs(h) * MAX_UNDO_GAIN), h)
        # the record goes on past its end: continue it (odd reflection, value and slope kept) and taper that
        # to zero, since dividing by a low-pass differentiates and a cut end would ring through the record
        k = min(m - n, n - 1)
        tail = 2 * x[-1] - x[-2 : -k - 2 : -1]
        taper = 0.5 * (1 + np.cos(np.pi * np.arange(1, k + 1) / (k + 1)))
        ext = np.concatenate([x, tail * (taper if x.ndim == 1 else taper[:, None])])
        return fft.irfft(fft.rfft(ext, m, axis=0) * (inv if x.ndim == 1 else inv[:, None]), m, axis=0)[:n]

    def fir(self, fs: float) -> np.ndarray:
        """A moving average's taps at ``fs`` [Hz]: the mean over its window of the samples joined by straight
        lines (exact for a signal linear between samples; ``1/N`` each for a window of ``N`` samples), cascaded
        ``order`` times."""
        if self.kind != "moving_average":
            raise ValueError(f"a {self.kind} filter has no FIR form; expected a moving_average")
        n = self.window_s * fs  # the window in samples (not always whole)
        k = np.arange(math.ceil(n) + 2)

        def ramp_integral(x: np.ndarray) -> np.ndarray:  # int_0^x of the hat function at 0 (unit width)
            x = np.clip(x, -1.0, 1.0)
            return np.where(x < 0, 0.5 * (x + 1) ** 2, 0.5 + x - 0.5 * x**2)

        one = (ramp_integral(k) - ramp_integral(k - n)) / n  # sample k's share of the mean over [t - n, t]
        taps = one[: np.flatnonzero(one > 1e-15).max() + 1]
        out = taps
        for _ in range(self.order - 1):
            out = np.convolve(out, taps)
        return out

    def sos(self, fs: float) -> np.ndarray:
        """Second-order sections of the filter as a digital filter at ``fs`` [Hz] designs it (prewarped at
        the cutoff); above 0.45 fs the analog filter by the bilinear transform without prewarping; a moving
        average's FIR (:meth:`fir`)."""
        from scipy import signal
        if self.kind == "moving_average":
            return signal.tf2sos(self.fir(fs), [1.0])
        if self.cutoff_hz < 0.45 * fs:
            if self.kind == "butterworth":
                return signal.butter(self.order, self.cutoff_hz, fs=fs, output="sos")
            return signal.bessel(self.order, self.cutoff_hz, norm="mag", fs=fs, output="sos")
        z, p, k = self._analog_zpk()
        return signal.zpk2sos(*signal.bilinear_zpk(z, p, k, fs))


class StreamingFilter:
    """:class:`SensorFilter` stepped sample by sample at a stream's rate ``fs`` [Hz], from rest."""

    def __init__(self, filt: SensorFilter, fs: float) -> None:
        self.filter, self.fs = filt, fs
        self._sos = filt.sos(fs)
        self._z = np.zeros((self._sos.shape[0], 2))

    def reset(self) -> None:
        self._z[:] = 0.0

    def __call__(self, x: float) -> float:
        from scipy import signal
        y, self._z = signal.sosfilt(self._sos, [x], zi=self._z)
        return float(y[0])

    def block(self, x: np.ndarray) -> np.ndarray:
        """Consecutive samples ``x`` at once (the same as one call each)."""
        from scipy import signal
        y, self._z = signal.sosfilt(self._sos, np.asarray(x, float), zi=self._z)
        return y
