"""Frequency responses of a model: STH (eq. 12), AM (eq. 16), DPMI (eq. 17) and the fit index (eq. 18).

All functions are vectorised over the frequency grid: the impedance matrix ``-w^2 M + j w C + K``
(eq. 9) is built for every frequency at once and solved as one stacked linear system
(:func:`impedance_solve`, shared with :mod:`moto_vib_ros.dynamics.sensitivity`).

A model's effects enter through its realisation (:mod:`moto_vib_ros.model.realisation`): the linear
ones exactly, the element ones by their named equivalent linearisation (listed in
:attr:`RiderResponses.linearisation`), the wheelbase delay as the rear input's phase ``exp(-j w tau)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from moto_vib_ros.dsp.response import FrequencyResponse
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import Matrices, Model, assemble
from moto_vib_ros.model.realisation import InputTransform, equivalent_linear


def _as_grid(freq_hz: Sequence[float] | np.ndarray) -> np.ndarray:
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise MotoVibError("freq_hz: expected a 1-D array of finite frequencies > 0 Hz")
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
    lin = equivalent_linear(model).model
    mats = assemble(lin)
    m = mats.Bk.shape[1]
    if input_weights is None:
        weights = InputTransform(model).input_weights(f, m)
    else:
        weights = np.asarray(input_weights, dtype=complex)
        if weights.shape[-1] != m or weights.ndim > 2:
            raise MotoVibError(f"input_weights: expected {m} weights (one per input {mats.input_names}), "
                               f"got {weights.shape}")
    return impedance_solve(mats, f, weights)[1]


def impedance_solve(mats: Matrices, freq_hz: np.ndarray, weights: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(Imp, Z)``: the impedance ``M s^2 + C s + K`` (N, n, n) (eq. 4-5, physically signed) and the node
    displacements ``Z = Imp^-1 (Bk + Bc s) w`` (N, n) for road input weights ``w`` ((m,) or (N, m))."""
    s = 1j * 2 * np.pi * np.asarray(freq_hz, float)
    imp = mats.M * s[:, None, None] ** 2 + mats.C * s[:, None, None] + mats.K
    w = np.broadcast_to(np.asarray(weights, complex), (s.size, mats.Bk.shape[1]))
    force = np.einsum("nm,fm->fn", mats.Bk, w) + s[:, None] * np.einsum("nm,fm->fn", mats.Bc, w)  # eq. 7
    return imp, np.linalg.solve(imp, force[..., None])[..., 0]


@dataclass(frozen=True)
class RiderResponses:
    """STH, AM, DPMI of one model, and how its nonlinear effects were linearised (empty: none were)."""

    sth: FrequencyResponse
    am: FrequencyResponse
    dpmi: FrequencyResponse
    linearisation: tuple[str, ...] = ()


def rider_responses(
    model: Model, freq_hz: Sequence[float] | np.ndarray, input_weights: np.ndarray | None = None
) -> RiderResponses:
    """STH, AM and DPMI from a single solve of the impedance system."""
    f = _as_grid(freq_hz)
    lin = equivalent_linear(model)
    Z = node_displacement_frf(model, f, input_weights)
    rider = lin.model  # the masses the seat force sums are the realised ones (rider_mass_scale applied)
    z_seat = Z[:, rider.node_index(rider.seat)]
    idx = [rider.node_index(r) for r in rider.rider]
    sth = Z[:, rider.node_index(rider.head)] / z_seat
    am = (Z[:, idx] @ rider.masses[idx]) / z_seat  # (jw)^2 cancels
    am_resp = FrequencyResponse(f, am, "kg", "am")
    return RiderResponses(FrequencyResponse(f, sth, "-", "sth"), am_resp, am_resp.times_jw("N s/m", "dpmi"),
                          lin.notes)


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
        raise MotoVibError(f"goodness_of_fit: expected two 1-D arrays of equal length, got {tm.shape} and {tc.shape}")
    if tm.size < 3:
        raise MotoVibError(f"goodness_of_fit: expected at least 3 points (eq. 18 divides by N-2), got {tm.size}")
    mean = tm.mean()
    if mean == 0:
        raise MotoVibError("goodness_of_fit: the measured points average to 0; eq. (18) is undefined")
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
