"""What a path's residual is: noise, linear-coherent with the inputs, a nonlinear function of the motion, or
an independent excitation (:func:`classify_residual`).

Residual autocorrelation and residual-input cross-correlation with 99 % bounds (as MATLAB ``resid``);
multiple coherence with the inputs (the linear-coherent share, bias corrected); a dictionary of
nonlinear functions of the predicted element motions fed through the model, fitted on one half and
scored on the other (the nonlinear share); narrowband peaks of the incoherent spectrum (independent
excitation); and the level against what sensor noise alone would leave (noise).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import MEASURED, Path
from moto_vib_ros.analysis.diagnose.residuals import RideData, across_seat_names, bandpass, output_names
from moto_vib_ros.analysis.diagnose.settings import (
    BAND_HZ,
    CLASSIFY_SEGMENT_S,
    DRIFT_BAND_HZ,
    DRIFT_EVIDENT,
    DRIFT_SEGMENT_S,
    EVIDENT_EXCESS_RATIO,
    HELD_OUT_STRUCTURE,
    MIN_SHARE,
    NOISE_FLOOR_RATIO,
    NONLINEAR_MIN_SHARE,
)
from moto_vib_ros.dynamics.statespace import across_seat_ends, mode_state_space
from moto_vib_ros.model import Model
from moto_vib_ros.model.realisation import InputTransform, equivalent_linear_model


@dataclass
class ResidualStats:
    """What the statistics of one path's residual say (shares are of the in-band residual power)."""

    path: str
    residual_class: str
    nrmse: float
    floor_ratio: float | None  # in-band residual PSD / the PSD sensor noise alone leaves, mean over bins
    linear_share: float  # multiple coherence with the inputs, bias corrected
    nonlinear_share: float  # held-out share explained by the nonlinear dictionary beyond the linear one
    narrowband_share: float  # incoherent spectral peaks
    peaks_hz: list[float]  # narrowband peaks of the incoherent spectrum, strongest first
    autocorr_outside: float  # fraction of lags 1..50 outside the 99 % bounds
    crosscorr_outside: float  # fraction of lags -50..50 outside the 99 % bounds (residual vs input)
    excess_band_hz: list[float] | None = None  # where 10 %..90 % of the power above noise lies
    excess_peak_hz: float | None = None  # the bin with the most power above noise
    drift_at_band_edge: float | None = None  # sensor drift read below the band, at its low edge / white noise there

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


def _xcorr_outside(r: np.ndarray, x: np.ndarray | None, lags: int, step: int) -> float:
    """Share of normalised correlation lags outside +-2.58/sqrt(N) (99 %), as MATLAB ``resid``."""
    r = r[::step] - np.mean(r[::step])
    n = r.size
    bound = 2.58 / math.sqrt(n)
    if x is None:
        full = signal.correlate(r, r, mode="full", method="fft")[n - 1 : n + lags] / np.dot(r, r)
        vals = full[1:]
    else:
        x = x[::step] - np.mean(x[::step])
        full = signal.correlate(r, x, mode="full", method="fft") / math.sqrt(np.dot(r, r) * np.dot(x, x))
        vals = full[n - 1 - lags : n + lags]
    return float(np.mean(np.abs(vals) > bound))


def _multiple_coherence(r: np.ndarray, xs: list[np.ndarray], fs: float, nperseg: int
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray]:
    """(f, S_rr, gamma^2 of r on all xs jointly, number of segments, (F, k) input PSDs S_xx)."""
    f, Srr = signal.welch(r, fs, nperseg=nperseg)
    k = len(xs)
    Sxx = np.zeros((f.size, k, k), complex)
    Sxr = np.zeros((f.size, k), complex)
    for i, xi in enumerate(xs):
        _, Sxr[:, i] = signal.csd(xi, r, fs, nperseg=nperseg)
        for j, xj in enumerate(xs):
            _, Sxx[:, i, j] = signal.csd(xi, xj, fs, nperseg=nperseg)
    reg = 1e-12 * np.real(np.trace(Sxx, axis1=1, axis2=2))[:, None, None] * np.eye(k)
    sol = np.linalg.solve(Sxx + reg, Sxr[..., None])[..., 0]
    explained = np.real(np.einsum("fi,fi->f", np.conj(Sxr), sol))
    gamma2 = np.clip(explained / np.maximum(Srr, 1e-300), 0, 1)
    nseg = max(1, 2 * r.size // nperseg - 1)
    return f, Srr, gamma2, nseg, np.real(np.diagonal(Sxx, axis1=1, axis2=2))


def _holdout_r2(target: np.ndarray, regressors: np.ndarray) -> float:
    """Fit on the first half, score on the second: share of the second half's power explained."""
    if regressors.shape[1] == 0:
        return 0.0
    n = target.size // 2
    A, b = regressors[:n], target[:n]
    scale = np.maximum(np.sqrt(np.mean(A**2, axis=0)), 1e-300)
    coef, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    pred = (regressors[n:] / scale) @ coef
    return float(1.0 - np.mean((target[n:] - pred) ** 2) / max(np.mean(target[n:] ** 2), 1e-300))


def noise_only_residual_psd(model: Model, data: RideData, side: Path, out: str
                            ) -> Callable[[np.ndarray], np.ndarray] | None:
    """The residual PSD if the model were right and only the sensors were noisy [unit^2/Hz].

    Errors in variables: the output sensor's white floor plus each measured input's floor carried to
    the output by the (equivalent linear) model, ``N_y + sum_i |H_i(f)|^2 N_i`` (independent noises).
    A road-path prediction carries the profilometer's noise, a rider-path one the seat IMU's (and the
    profilometer's, through the predicted motion of nodes joined to the rider across the seat).
    ``None`` when a floor cannot be read (a stream slower than 75 Hz).
    """
    n_out = data.noise_density(MEASURED[out])
    if n_out is None:
        return None
    lin = equivalent_linear_model(model)
    name = output_names(lin)[out]
    side = Path(side)
    ss = mode_state_space(lin, side.realisation).select_outputs([name])
    ends = across_seat_ends(lin) if side != "road" else ()
    road_topics = [T.ROAD_FRONT, T.ROAD_REAR] if data.has_rear else [T.ROAD_FRONT]
    tau = 0.0 if data.has_rear else (InputTransform(model).rear_delay(data.speed) or 0.0)
    # the rider path: the seat IMU's floor, and the road's carried to the nodes across the seat (predicted)
    topics = road_topics if side == "road" else [T.IMU_SEAT] + (road_topics if ends else [])
    floors = [data.noise_density(tp) for tp in topics]
    if any(n is None for n in floors):
        return None
    names_e, columns = across_seat_names(model)
    to_ends = mode_state_space(lin, "road").select_outputs(names_e) if ends else None

    def road_gains(H: np.ndarray, f: np.ndarray) -> list[np.ndarray]:
        if not data.has_rear:  # one profilometer feeds both wheels, the rear later
            return [H[:, 0] + H[:, 1] * np.exp(-2j * np.pi * f * tau)]
        return [H[:, 0], H[:, 1]]

    def psd(f: np.ndarray) -> np.ndarray:
        H = ss.frequency_response(f)[:, 0, :]
        if side == "road":
            gains = road_gains(H, f)
        else:
            gains = [H[:, 0]]
            if to_ends is not None:  # rider output per end acceleration, times end acceleration per road input
                Hr = to_ends.frequency_response(f)  # (F, outputs, 2): then each input's combination
                He = np.stack([Hr[:, names_e.index(a)] - (Hr[:, names_e.index(b)] if b else 0.0)
                               for a, b in columns], axis=1)
                gains += road_gains(np.einsum("fk,fki->fi", H[:, 1:], He), f)
        return n_out + sum(np.abs(h) ** 2 * n for h, n in zip(gains, floors, strict=True))

    return psd


def sensor_drift_psd(resid: np.ndarray, fs: float, noise_psd: Callable[[np.ndarray], np.ndarray]
                     ) -> Callable[[np.ndarray], np.ndarray] | None:
    """The sensors' drift carried into the band, ``A / f^2`` [unit^2/Hz], read on the residual below it.

    A drifting bias (a MEMS sensor's, a load cell's thermal drift) has most of its power under the band and
    a ``1/f^2`` tail reaching into it, which white floors do not hold. Under the band a right model leaves
    only the sensors' noise (the vehicle's response, and any model error's, vanishes there: accelerations
    and the pad force go as f^2 of a road profile), so the residual's excess there over the white floors
    is drift: ``A`` is the median of ``(S - N) f^2`` over DRIFT_BAND_HZ. For a first-order drift with its
    corner inside that span the tail is biased low (0.53-0.89 of the exact PSD at 0.5-2 Hz in ten
    seeds, median 0.6; test_classify), so drift is not overcounted and a model error is not taken for it.
    ``None`` when the residual there is within DRIFT_EVIDENT x the floors.
    """
    nperseg = min(resid.size, int(DRIFT_SEGMENT_S * fs))
    f, S = signal.welch(resid, fs, nperseg=nperseg)
    sel = (f >= DRIFT_BAND_HZ[0]) & (f <= DRIFT_BAND_HZ[1])
    if sel.sum() < 3:
        return None
    N = noise_psd(f[sel])
    if float(np.median(S[sel] / np.maximum(N, 1e-300))) < DRIFT_EVIDENT:
        return None
    a = float(np.median((S[sel] - N) * f[sel] ** 2))
    if a <= 0.0:
        return None
    return lambda fr: a / np.maximum(fr, DRIFT_BAND_HZ[0]) ** 2


def _narrowband_peaks(f: np.ndarray, s_inc: np.ndarray, band: np.ndarray) -> tuple[list[float], float]:
    """Peaks of the incoherent spectrum ``s_inc`` in the band (bins 10x above their +-1 Hz median), strongest
    first [Hz], and their power above that median."""
    med = np.array([np.median(s_inc[(f >= fi - 1.0) & (f <= fi + 1.0)]) for fi in f])
    peak = band & (s_inc > 10 * med)
    if not peak.any():
        return [], 0.0
    idx = np.flatnonzero(peak)
    peaks_hz, strength, nb = [], [], 0.0
    for grp in np.split(idx, np.flatnonzero(np.diff(idx) > 2) + 1):
        lo, hi = max(grp[0] - 2, 0), min(grp[-1] + 3, f.size)
        nb += float(np.sum(np.clip(s_inc[lo:hi] - med[lo:hi], 0, None)))
        peaks_hz.append(round(float(f[grp[np.argmax(s_inc[grp])]]), 3))
        strength.append(float(np.max(s_inc[grp])))
    return [p for _, p in sorted(zip(strength, peaks_hz, strict=True), reverse=True)], nb


def _excess_band(fb: np.ndarray, ex: np.ndarray) -> tuple[list[float] | None, float | None]:
    """Where the residual's power above noise ``ex`` (per bin of ``fb``) lies: the band holding its middle
    80 % [Hz] and its strongest bin; ``None`` when there is none."""
    if ex.sum() <= 0:
        return None, None
    cum = np.cumsum(ex) / ex.sum()
    band = [round(float(fb[np.searchsorted(cum, 0.1)]), 3),
            round(float(fb[min(np.searchsorted(cum, 0.9), fb.size - 1)]), 3)]
    return band, round(float(fb[int(np.argmax(ex))]), 3)


def _residual_class(nrmse: float, floor_ratio: float | None, structured: bool, linear_share: float,
                    nonlinear_share: float, narrowband_share: float, auto_out: float) -> str:
    """The class the residual's shares name (see :func:`classify_residual`)."""
    if nrmse < 0.01 or (floor_ratio is not None and floor_ratio < NOISE_FLOOR_RATIO and not structured):
        return "noise"
    if nonlinear_share >= NONLINEAR_MIN_SHARE:
        # A nonlinear residual always has a linear-coherent part (its best linear approximation); a
        # linear error has no share beyond it. So a significant increment names the class.
        return "nonlinear"
    shares = {"linear_coherent": linear_share, "independent_excitation": narrowband_share}
    best = max(shares, key=lambda k: shares[k])
    if shares[best] >= MIN_SHARE:
        return best
    # above the noise floor, but neither coherent with the inputs nor a function of the motion:
    # structured (correlated over lags) or far above any floor, it is excitation the inputs lack
    evident = floor_ratio is not None and floor_ratio >= EVIDENT_EXCESS_RATIO
    return "independent_excitation" if auto_out > 0.1 or evident else "noise"


def classify_residual(path: str, resid: np.ndarray, inputs: list[np.ndarray], fs: float, nrmse: float,
                      noise_psd: Callable[[np.ndarray], np.ndarray] | None, input_floors: list[float | None],
                      lin_dict: np.ndarray, nl_dict: np.ndarray) -> ResidualStats:
    """Class of one path's residual (raw, on the analysis grid, warm-up removed).

    ``noise_psd(f)`` is the residual PSD sensor noise alone would leave (see
    :func:`noise_only_residual_psd`), ``input_floors`` the inputs' white floors [unit^2/Hz].
    ``lin_dict`` / ``nl_dict`` are (N, k) band-passed responses of the model to linear / nonlinear
    functions of its predicted element motions (see :func:`element_dictionary`). The shares are of
    the in-band residual power above what noise alone explains.
    """
    nperseg = int(CLASSIFY_SEGMENT_S * fs)
    f, Srr, g2, nseg, Sxx = _multiple_coherence(resid, inputs, fs, nperseg)
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    bias = min(0.9, len(inputs) / nseg)
    g2c = np.clip((g2 - bias) / (1 - bias), 0, 1)
    power = float(np.sum(Srr[band]))
    floor_ratio = None
    excess = power
    drift = None if noise_psd is None else sensor_drift_psd(resid, fs, noise_psd)
    E = noise_psd(f[band]) if noise_psd is not None else np.zeros(int(band.sum()))  # noise-only, per bin
    drift_edge = None
    if drift is not None:
        drift_edge = float(drift(f[band][:1])[0] / max(float(E[0]), 1e-300))
        E = E + drift(f[band])
    if noise_psd is not None:
        # whitened: each bin against its own noise level, so an error where noise is low counts
        floor_ratio = float(np.mean(Srr[band] / np.maximum(E, 1e-300)))
        excess = max(float(np.sum(np.clip(Srr[band] - E, 0, None))), 1e-3 * power)
    # Errors in variables: where an input is near its own white floor, the residual's coherence with
    # it is the model carrying that noise, not a model error; count only bins 10x above the floor.
    measured_input = np.ones(f.size, bool)
    for i, floor in enumerate(input_floors):
        if floor is not None:
            measured_input &= Sxx[:, i] > 10 * floor
    linear_share = min(1.0, float(np.sum((g2c * Srr)[band & measured_input]) / excess))
    peaks_hz, nb = _narrowband_peaks(f, (1 - g2c) * Srr, band)
    narrowband_share = min(1.0, nb / excess)
    excess_band, excess_peak = _excess_band(f[band], np.clip(Srr[band] - E, 0, None))
    rb = bandpass(resid, fs)
    lin_r2 = _holdout_r2(rb, lin_dict)
    full_r2 = _holdout_r2(rb, np.hstack([lin_dict, nl_dict])) if nl_dict.shape[1] else lin_r2
    # the dictionary's linear part only sets the baseline of the nonlinear share: on the rider path
    # its regressors follow the (feedback-laden) seat, so the linear share stays the exogenous coherence
    nonlinear_share = min(1.0, max(0.0, full_r2 - max(lin_r2, 0.0)) * power / excess)
    step = max(1, int(fs / (2 * BAND_HZ[1])))  # correlations at the band's Nyquist rate
    auto_out = _xcorr_outside(rb, None, 50, step)
    cross_out = max((_xcorr_outside(rb, bandpass(x, fs), 50, step) for x in inputs), default=0.0)
    # Held-out explanation is evidence no noise floor estimate can argue with: a residual of which a
    # function of the motion predicts a share on unseen data is not noise, whatever its level.
    structured = max(0.0, full_r2 - max(lin_r2, 0.0)) >= HELD_OUT_STRUCTURE
    cls = _residual_class(nrmse, floor_ratio, structured, linear_share, nonlinear_share, narrowband_share, auto_out)
    return ResidualStats(path, cls, nrmse, floor_ratio, linear_share, nonlinear_share, narrowband_share,
                         peaks_hz, auto_out, cross_out, excess_band, excess_peak, drift_edge)


