"""Transfer-function estimates from measured signals: H1 = S_xy / S_xx with coherence.

The H1 estimator (Bendat & Piersol, *Random Data*, ch. 9) is unbiased by noise on the output ``y``;
``gamma^2 = |S_xy|^2 / (S_xx S_yy)`` tells where it can be trusted. Spectra are Welch averages (Hann
window, 50 % overlap), then averaged over log-spaced bands so that a grid of a few dozen bins in
0.5-20 Hz has many degrees of freedom per bin.

* :func:`h1_estimate` - offline, whole recordings (``scipy.signal.csd``/``welch``).
* :class:`RunningTransferEstimator` - live, block by block, with exponential forgetting.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.errors import MotoVibError


def log_band_grid(f_min: float = 0.5, f_max: float = 20.0, n_bins: int = 24) -> np.ndarray:
    """Band centres [Hz], log-spaced; edges are the geometric midpoints."""
    if not (0 < f_min < f_max) or n_bins < 2:
        raise MotoVibError(f"log grid: expected 0 < f_min < f_max and n_bins >= 2, got {f_min}, {f_max}, {n_bins}")
    return np.geomspace(f_min, f_max, n_bins)


def band_matrix(fft_freqs: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(n_bands, n_fft) averaging matrix: each band averages the FFT bins inside its edges (the
    nearest bin when none falls inside)."""
    ratio = np.sqrt(centres[1:] / centres[:-1])
    edges = np.concatenate([[centres[0] / ratio[0]], centres[:-1] * ratio, [centres[-1] * ratio[-1]]])
    W = np.zeros((centres.size, fft_freqs.size))
    for i in range(centres.size):
        inside = np.flatnonzero((fft_freqs >= edges[i]) & (fft_freqs < edges[i + 1]))
        if inside.size == 0:
            inside = np.array([int(np.argmin(np.abs(fft_freqs - centres[i])))])
        W[i, inside] = 1.0 / inside.size
    return W


def _h1_from_spectra(centres: np.ndarray, sxx: np.ndarray, syy: np.ndarray, sxy: np.ndarray,
                     n_avg: float) -> FrequencyResponse:
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(sxx > 0, sxy / sxx, np.nan + 0j)
        coh = np.where((sxx > 0) & (syy > 0), np.abs(sxy) ** 2 / (sxx * syy), 0.0)
    return FrequencyResponse(centres, h, coherence=np.clip(coh, 0.0, 1.0), n_averages=n_avg)


SEGMENTS_PER_PIECE = 128  # Welch segments transformed at once: an hour's spectra in pieces of ~7 MB


def welch_spectra(x: np.ndarray, y: np.ndarray, fs: float, nper: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(f, S_xx, S_yy, S_xy)``: scipy's Welch averages (Hann, 50 % overlap, mean removed per segment)
    over the same segments, taken :data:`SEGMENTS_PER_PIECE` at a time so that an hour's ride never
    holds all its transformed segments at once."""
    step = nper - nper // 2  # scipy's hop for its default overlap of nper // 2
    n_seg = (x.size - nper) // step + 1
    sums: list[np.ndarray] = []
    f = np.zeros(0)
    for first in range(0, n_seg, SEGMENTS_PER_PIECE):
        k = min(SEGMENTS_PER_PIECE, n_seg - first)
        piece = slice(first * step, first * step + (k - 1) * step + nper)  # exactly those k segments
        f, pxy = signal.csd(x[piece], y[piece], fs=fs, nperseg=nper, detrend="constant")
        _, pxx = signal.welch(x[piece], fs=fs, nperseg=nper, detrend="constant")
        _, pyy = signal.welch(y[piece], fs=fs, nperseg=nper, detrend="constant")
        parts = (pxx * k, pyy * k, pxy * k)  # each piece's mean, weighted back to its sum
        sums = list(parts) if not sums else [a + b for a, b in zip(sums, parts, strict=True)]
    sxx, syy, sxy = (v / n_seg for v in sums)
    return f, sxx, syy, sxy


def h1_estimate(x: np.ndarray, y: np.ndarray, fs: float, centres: np.ndarray | None = None,
                window_s: float = 8.0) -> FrequencyResponse:
    """Offline H1 of ``y`` over ``x`` (same sample times, rate ``fs`` [Hz]) on log bands."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise MotoVibError(f"h1_estimate: expected two 1-D signals of equal length, got {x.shape}, {y.shape}")
    centres = log_band_grid() if centres is None else np.asarray(centres, dtype=float)
    nper = int(min(x.size, round(window_s * fs)))
    if nper < 16:
        raise MotoVibError(f"h1_estimate: {x.size} samples at {fs} Hz are too few for a spectrum")
    f, sxx, syy, sxy = welch_spectra(x, y, fs, nper)
    W = band_matrix(f, centres)
    n_avg = max(1.0, (x.size - nper) / (nper // 2) + 1)
    return _h1_from_spectra(centres, W @ sxx, W @ syy, W @ sxy, n_avg)


class RunningTransferEstimator:
    """Live H1 with exponential forgetting, fed pairs of samples on a uniform grid of rate ``fs``.

    Every ``hop`` samples (half a window) the latest Hann-windowed block is transformed and added to
    the running spectra, which first decay by ``exp(-hop / (fs * forgetting_s))``.
    """

    def __init__(self, fs: float, centres: np.ndarray | None = None, window_s: float = 8.0,
                 forgetting_s: float = 60.0) -> None:
        if fs <= 0 or window_s <= 0 or forgetting_s <= 0:
            raise MotoVibError("RunningTransferEstimator: fs, window_s and forgetting_s must be > 0")
        self.fs = float(fs)
        self.centres = log_band_grid() if centres is None else np.asarray(centres, dtype=float)
        self.nper = round(window_s * fs)
        self.hop = self.nper // 2
        self.window = signal.get_window("hann", self.nper)
        freqs = np.fft.rfftfreq(self.nper, 1.0 / fs)
        self._bands = band_matrix(freqs, self.centres)
        self._decay = float(np.exp(-self.hop / (fs * forgetting_s)))
        self._xb = np.zeros(0)  # samples not yet consumed by a block (a block starts at index 0)
        self._yb = np.zeros(0)
        self.reset_spectra()

    def reset_spectra(self) -> None:
        n = self.centres.size
        self._sxx = np.zeros(n)
        self._syy = np.zeros(n)
        self._sxy = np.zeros(n, dtype=complex)
        self._weight = 0.0

    def restart_signal(self) -> None:
        """Forget the partial block (after a gap or a time jump); keep the accumulated spectra."""
        self._xb = np.zeros(0)
        self._yb = np.zeros(0)

    def push(self, x: np.ndarray, y: np.ndarray) -> int:
        """Append paired samples; returns the number of blocks processed."""
        self._xb = np.concatenate([self._xb, np.asarray(x, dtype=float).ravel()])
        self._yb = np.concatenate([self._yb, np.asarray(y, dtype=float).ravel()])
        blocks = 0
        while self._xb.size >= self.nper:
            self._block(self._xb[: self.nper], self._yb[: self.nper])
            self._xb = self._xb[self.hop :]
            self._yb = self._yb[self.hop :]
            blocks += 1
        return blocks

    def _block(self, x: np.ndarray, y: np.ndarray) -> None:
        X = np.fft.rfft((x - x.mean()) * self.window)
        Y = np.fft.rfft((y - y.mean()) * self.window)
        d = self._decay
        self._sxx = d * self._sxx + self._bands @ (np.abs(X) ** 2)
        self._syy = d * self._syy + self._bands @ (np.abs(Y) ** 2)
        self._sxy = d * self._sxy + self._bands @ (np.conj(X) * Y)
        self._weight = d * self._weight + 1.0

    @property
    def n_averages(self) -> float:
        """Effective number of blocks in the running spectra."""
        return self._weight

    def estimate(self) -> FrequencyResponse | None:
        if self._weight == 0.0:
            return None
        return _h1_from_spectra(self.centres, self._sxx, self._syy, self._sxy, self._weight)
