"""The one frequency-response type: analytic (a model), estimated (H1 from measurements, with
coherence) and reference (points from a paper or a standard, phase possibly unknown) curves alike."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrequencyResponse:
    """A complex response ``value`` on ``freq_hz`` [Hz].

    Parameters
    ----------
    freq_hz : array (N,)
    value : complex array (N,)
        For a curve of magnitudes only (``phase_known=False``) the magnitudes as real numbers.
    unit : str
        Of the magnitude (``-``, ``kg``, ``N s/m``).
    name : str
        The quantity (``sth``, ``am``, ``dpmi``) or a label.
    coherence : array (N,), optional
        Ordinary or multiple coherence of an estimate (None for analytic and reference curves).
    n_averages : float, optional
        Effective number of averaged blocks of an estimate.
    phase_known : bool
        False for reference points given as magnitudes only: :attr:`phase_deg` is then None.
    """

    freq_hz: np.ndarray
    value: np.ndarray
    unit: str = ""
    name: str = ""
    coherence: np.ndarray | None = None
    n_averages: float | None = None
    phase_known: bool = True

    @property
    def magnitude(self) -> np.ndarray:
        return np.abs(self.value)

    @property
    def phase_deg(self) -> np.ndarray | None:
        """Unwrapped phase in degrees (eq. 13 evaluated with atan2, then unwrapped along frequency)."""
        if not self.phase_known:
            return None
        return np.degrees(np.unwrap(np.angle(self.value)))

    def at(self, freq_hz: float) -> complex:
        """Value at one frequency (linear interpolation of real and imaginary parts)."""
        re = np.interp(freq_hz, self.freq_hz, self.value.real)
        im = np.interp(freq_hz, self.freq_hz, self.value.imag)
        return complex(re, im)

    def coherent(self, min_coherence: float) -> np.ndarray:
        """Mask of the bins whose coherence reaches ``min_coherence`` (all bins without a coherence)."""
        if self.coherence is None:
            return np.ones(self.freq_hz.size, bool)
        return self.coherence >= min_coherence

    def select(self, mask: np.ndarray) -> FrequencyResponse:
        """The bins where ``mask`` holds."""
        return FrequencyResponse(self.freq_hz[mask], self.value[mask], self.unit, self.name,
                                 None if self.coherence is None else self.coherence[mask], self.n_averages,
                                 self.phase_known)

    def times_jw(self, unit: str, name: str) -> FrequencyResponse:
        """``j w`` times this response (e.g. DPMI = j w AM, eq. 17)."""
        return FrequencyResponse(self.freq_hz, 1j * 2 * np.pi * self.freq_hz * self.value, unit, name,
                                 self.coherence, self.n_averages, self.phase_known)
