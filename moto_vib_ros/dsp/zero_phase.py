"""Zero-phase filtering by second-order sections, forward and back, with the filter's steady state
computed once.

:class:`ZeroPhaseFilter` is :func:`scipy.signal.sosfiltfilt` (odd extension, its default pad length)
with ``sosfilt_zi`` solved when the filter is made rather than on every call: a diagnosis band-passes
thousands of residuals with one filter, and that solve was half of each call. The arithmetic is
scipy's own, step for step, so the output is the same to the last bit (tested).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["ZeroPhaseFilter"]


class ZeroPhaseFilter:
    """A forward-backward filter of second-order sections ``sos`` along axis 0.

    Parameters
    ----------
    sos : array_like, shape (n_sections, 6)
        Second-order sections, as :func:`scipy.signal.butter` (``output="sos"``) returns them.

    Examples
    --------
    >>> from scipy import signal
    >>> band = ZeroPhaseFilter(signal.butter(4, (0.5, 20.0), btype="bandpass", fs=400.0, output="sos"))
    >>> x = np.sin(2 * np.pi * 5.0 * np.arange(4000) / 400.0)
    >>> bool(np.array_equal(band(x), signal.sosfiltfilt(band.sos, x)))
    True
    """

    def __init__(self, sos: np.ndarray) -> None:
        self.sos = np.asarray(sos, dtype=float)
        if self.sos.ndim != 2 or self.sos.shape[1] != 6:
            raise ValueError(f"sos must have shape (n_sections, 6), got {self.sos.shape}")
        n_sections = self.sos.shape[0]
        ntaps = 2 * n_sections + 1 - min(int((self.sos[:, 2] == 0).sum()), int((self.sos[:, 5] == 0).sum()))
        self.padlen = 3 * ntaps  # scipy's default for sosfiltfilt
        self._zi = signal.sosfilt_zi(self.sos)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``x`` filtered forward and back along axis 0 (same shape, float)."""
        x = np.asarray(x, dtype=float)
        n = self.padlen
        if x.shape[0] <= n:
            raise ValueError(f"The length of the input vector x must be greater than padlen, which is {n}.")
        ext = np.concatenate((2 * x[0:1] - x[n:0:-1], x, 2 * x[-1:] - x[-2:-(n + 2):-1]), axis=0)
        zi = self._zi.reshape((self._zi.shape[0], 2) + (1,) * (x.ndim - 1))
        y, _ = signal.sosfilt(self.sos, ext, axis=0, zi=zi * ext[0:1])
        y, _ = signal.sosfilt(self.sos, y[::-1], axis=0, zi=zi * y[-1:])
        return y[::-1][n:-n]
