"""Frequency responses of a model: STH (eq. 12), AM (eq. 16), DPMI (eq. 17) and the fit index (eq. 18).

All functions are vectorised over the frequency grid: the impedance matrix ``-w^2 M + j w C + K``
(eq. 9) is built for every frequency at once and solved as one stacked linear system.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .model import Model, assemble


@dataclass(frozen=True)
class FrequencyResponse:
    """A complex frequency response ``value`` on ``freq_hz``, with its unit."""

    freq_hz: np.ndarray
    value: np.ndarray
    unit: str = ""
    name: str = ""

    @property
    def magnitude(self) -> np.ndarray:
        return np.abs(self.value)

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped phase in degrees (eq. 13 evaluated with atan2, then unwrapped along frequency)."""
        return np.degrees(np.unwrap(np.angle(self.value)))

    def at(self, freq_hz: float) -> complex:
        """Value at one frequency (linear interpolation of real and imaginary parts)."""
        re = np.interp(freq_hz, self.freq_hz, self.value.real)
        im = np.interp(freq_hz, self.freq_hz, self.value.imag)
        return complex(re, im)


def _as_grid(freq_hz: Sequence[float] | np.ndarray) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("freq_hz: expected a 1-D array of finite frequencies > 0 Hz")
    return f


def default_grid(f_min: float = 0.1, f_max: float = 20.0, n: int = 400) -> np.ndarray:
    """Log-spaced grid [Hz] over the paper's 0.1-20 Hz band."""
    return np.geomspace(f_min, f_max, n)


def node_displacement_frf(
    model: Model,
    freq_hz: Sequence[float] | np.ndarray,
    input_weights: Sequence[complex] | np.ndarray | None = None,
) -> np.ndarray:
    """Node displacement per unit road displacement, ``Z(jw) / Z0(jw)`` (eq. 9 with eq. 7).

    Parameters
    ----------
    model : Model
    freq_hz : array (N,)
        Frequencies [Hz].
    input_weights : array (m,) or (N, m), optional
        Complex weight of each road input relative to ``Z0``. Default: every input equals ``z0(t)``
        at the same instant, as the paper does (eq. 2). A wheelbase delay ``tau`` on the rear input is
        ``[1, exp(-j w tau)]``.

    Returns
    -------
    Z : complex array (N, n)
        Displacement of every node [m per m of road].
    """
    f = _as_grid(freq_hz)
    mats = assemble(model)
    w = 2 * np.pi * f
    s = 1j * w[:, None, None]
    impedance = mats.M * s**2 + mats.C * s + mats.K  # eq. (4)-(5), physically signed
    force_per_input = mats.Bk + mats.Bc * s  # (N, n, m): J1 = c1 s + k1, J2 = c2 s + k2 (eq. 7)
    m = mats.Bk.shape[1]
    weights = np.ones(m, dtype=complex) if input_weights is None else np.asarray(input_weights, dtype=complex)
    if weights.shape[-1] != m:
        raise ValueError(f"input_weights: expected {m} weights (one per input {mats.input_names}), got {weights.shape}")
    force = np.einsum("fnm,...m->fn", force_per_input, weights) if weights.ndim == 1 else np.einsum(
        "fnm,fm->fn", force_per_input, weights
    )
    return np.linalg.solve(impedance, force[..., None])[..., 0]


@dataclass(frozen=True)
class RiderResponses:
    sth: FrequencyResponse
    am: FrequencyResponse
    dpmi: FrequencyResponse


def rider_responses(
    model: Model, freq_hz: Sequence[float] | np.ndarray, input_weights: np.ndarray | None = None
) -> RiderResponses:
    """STH, AM and DPMI from a single solve of the impedance system."""
    f = _as_grid(freq_hz)
    Z = node_displacement_frf(model, f, input_weights)
    z_seat = Z[:, model.node_index(model.seat)]
    idx = [model.node_index(r) for r in model.rider]
    sth = Z[:, model.node_index(model.head)] / z_seat
    am = (Z[:, idx] @ model.masses[idx]) / z_seat  # (jw)^2 cancels
    return RiderResponses(
        FrequencyResponse(f, sth, "-", "STH"),
        FrequencyResponse(f, am, "kg", "AM"),
        FrequencyResponse(f, 1j * 2 * np.pi * f * am, "N s/m", "DPMI"),
    )


def seat_to_head_transmissibility(
    model: Model, freq_hz: Sequence[float] | np.ndarray, input_weights: np.ndarray | None = None
) -> FrequencyResponse:
    """STH = Z_head / Z_seat (eq. 12), complex; magnitude is dimensionless."""
    return rider_responses(model, freq_hz, input_weights).sth


def apparent_mass(
    model: Model, freq_hz: Sequence[float] | np.ndarray, input_weights: np.ndarray | None = None
) -> FrequencyResponse:
    """AM = sum_k m_k (jw)^2 Z_k / ((jw)^2 Z_seat) over the rider segments (eqs. 14-16) [kg]."""
    return rider_responses(model, freq_hz, input_weights).am


def driving_point_mechanical_impedance(
    model: Model, freq_hz: Sequence[float] | np.ndarray, input_weights: np.ndarray | None = None
) -> FrequencyResponse:
    """DPMI = F / (jw Z_seat) = jw AM (eq. 17) [N s/m]."""
    return rider_responses(model, freq_hz, input_weights).dpmi


def goodness_of_fit(measured: Sequence[float] | np.ndarray, computed: Sequence[float] | np.ndarray) -> float:
    """Goodness-of-fit index eps of eq. (18) (Liang & Chiang), 1 = perfect.

    ``eps = 1 - sqrt(sum (tau_m - tau_c)^2 / (N - 2)) / mean(tau_m)``, with ``tau_m`` the measured
    points and ``tau_c`` the model at the same frequencies. Needs N >= 3.
    """
    tm = np.asarray(measured, dtype=float)
    tc = np.asarray(computed, dtype=float)
    if tm.shape != tc.shape or tm.ndim != 1:
        raise ValueError(f"goodness_of_fit: expected two 1-D arrays of equal length, got {tm.shape} and {tc.shape}")
    if tm.size < 3:
        raise ValueError(f"goodness_of_fit: expected at least 3 points (eq. 18 divides by N-2), got {tm.size}")
    mean = tm.mean()
    if mean == 0:
        raise ValueError("goodness_of_fit: the measured points average to 0; eq. (18) is undefined")
    rms_dev = np.sqrt(np.sum((tm - tc) ** 2) / (tm.size - 2))
    return float(1.0 - rms_dev / mean)


def peak(resp: FrequencyResponse) -> tuple[float, float]:
    """(frequency [Hz], magnitude) of the largest magnitude, refined by a parabola in log-frequency."""
    mag = resp.magnitude
    i = int(np.argmax(mag))
    if 0 < i < mag.size - 1:
        x = np.log(resp.freq_hz[i - 1 : i + 2])
        y = mag[i - 1 : i + 2]
        a, b, c = np.polyfit(x, y, 2)
        if a < 0:
            xv = -b / (2 * a)
            return float(np.exp(xv)), float(c - b * b / (4 * a))
    return float(resp.freq_hz[i]), float(mag[i])
