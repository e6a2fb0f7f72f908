"""``moto-vib diagnose``: trace the residual between model and measurement to a physical effect.

1. **Residual by path.** The model runs on the bag's measured inputs, streams aligned by
   ``header.stamp`` on one grid (:class:`AlignedRide`): road -> seat, head, force (the full model) and
   measured seat -> head, force (the rider chain, ``imu_seat`` realisation). Errors are NRMSE over the
   0.5-20 Hz band (zero-phase band-pass of both signals) on a held-out final part of the ride.
2. **Characterise** each path's residual (:func:`classify_residual`): residual autocorrelation and
   residual-input cross-correlation with 99 % bounds (as MATLAB ``resid``); multiple coherence with
   the inputs (the linear-coherent share, bias corrected); a dictionary of nonlinear functions of the
   predicted element motions (``e^3``, ``|v| v``, ``v [v > 0]``, ``sign v``) fed through the model,
   fitted on one half and scored on the other (the nonlinear share); narrowband peaks of the
   incoherent spectrum (independent excitation); and the level against the white floor above the
   band (noise). Class: ``linear_coherent``, ``nonlinear``, ``independent_excitation`` or ``noise``.
3. **Trace** it to an effect of :mod:`moto_vib_ros.effects`: every candidate is fitted
   (``scipy.optimize``) on the training part; element effects are screened first by their
   first-order (Born) regression and the best refined by nonlinear least squares on the full
   integration. Forward selection adds the candidate with the best held-out error while it lowers
   that error by ``MIN_GAIN`` and the Bayesian information criterion on the training part.
4. **Report**: ``diagnosis.json``, ``report.md``, figures, and the augmented model YAML.
"""

from __future__ import annotations

import functools
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import interpolate, optimize, signal

from . import topics as T
from .bagio import read_custom_data
from .dataset import Ride, load_bag
from .effects import (
    AsymmetricDamping,
    CoulombFriction,
    Effect,
    EngineHarmonic,
    ProgressiveStiffness,
    RiderMassScale,
    SensorTimeOffset,
    WheelbaseDelay,
)
from .frequency import goodness_of_fit, rider_responses
from .model import Model, load_model, save_model
from .nonlinear import (
    EffectRealisation,
    element_ends,
    equivalent_linear_model,
    linear_part,
    simulate_model,
    stamp_offsets,
    wheelbase_delay,
)
from .simulate import simulate
from .spectra import log_band_grid
from .statespace import free_nodes_for, prescribed_motion_state_space, road_state_space

ANALYSIS_RATE_HZ = 400.0
BAND_HZ = (0.5, 20.0)
WARMUP_S = 4.0  # the model starts from rest; the first seconds are its transient, not a residual
TRAIN_FRACTION = 0.6
FIT_SPAN_S = 60.0  # training seconds used inside the fits (each evaluation integrates this long)
NONLINEAR_FIT_SPAN_S = 30.0  # ... and inside the nonlinear least squares of element effects
QUICK_FIT_SPAN_S = 10.0  # ... and in the short integrated fits that rank element candidates
CLASSIFY_SPAN_S = 120.0  # seconds used by the residual statistics (29 half-overlapping 8 s segments)
CLASSIFY_SEGMENT_S = 8.0  # Welch segment of the residual spectra (0.125 Hz bins)
MIN_GAIN = 0.1  # an effect must lower the held-out cost by 10 %
MAX_EFFECTS = 3
REFINE_CANDIDATES = 3  # distinct screened element effects integrated and refined per round
NOISE_FLOOR_RATIO = 1.5  # in-band residual PSD / the PSD sensor noise alone leaves (mean): below it, noise
ROAD_LOWPASS_HZ = 30.0  # zero-phase low-pass of road inputs (order 8: -0.01 dB at 20 Hz)
FLOOR_BAND_LO_HZ = 25.0  # a stream's white noise floor is read above this
MIN_SHARE = 0.2  # a component must carry this share of the residual power to name the class
HELD_OUT_STRUCTURE = 0.05  # held-out share of the whole residual power the nonlinear dictionary adds
NONLINEAR_MIN_SHARE = 0.1  # held-out share beyond the linear dictionary that names a residual nonlinear
OUTPUTS = ("seat", "head", "force")
MEASURED = {"seat": T.IMU_SEAT, "head": T.IMU_HEAD, "force": T.SEAT_FORCE}
PATHS = {"road_to_seat": ("road", "seat"), "seat_to_head": ("rider", "head"), "seat_to_force": ("rider", "force"),
         "road_to_head": ("road", "head"), "road_to_force": ("road", "force")}
PRIOR = ("wheelbase_delay", "rider_mass_scale", "asymmetric_damping", "progressive_stiffness", "coulomb_friction",
         "engine_harmonic", "sensor_time_offset")  # the order equally good explanations are preferred in
MODEL_OUTPUT = {"seat": "acc.{seat}", "head": "acc.{head}", "force": "seat_force"}


class DiagnosisError(ValueError):
    """A bag that cannot be diagnosed, saying what is missing."""


# ---------------------------------------------------------------------------------------------------
# Aligned data


@functools.lru_cache(maxsize=8)
def _band_sos(fs: float) -> np.ndarray:
    return signal.butter(4, BAND_HZ, btype="bandpass", fs=fs, output="sos")


def _bandpass(x: np.ndarray, fs: float) -> np.ndarray:
    """Zero-phase 0.5-20 Hz band-pass (Butterworth order 4, forward and back)."""
    return signal.sosfiltfilt(_band_sos(fs), x, axis=0)


class AlignedRide:
    """The bag's streams on one uniform grid, as cubic splines of the (anti-aliased) samples.

    Values are dynamic: the mean is removed from IMU (gravity, bias), force (the rider's weight) and
    road (a static offset moves the whole vehicle rigidly) streams. ``at(topic, offset_s)`` evaluates a
    stream with its stamps corrected by ``offset_s`` (true time = stamp - offset).
    """

    def __init__(self, ride: Ride, fs: float = ANALYSIS_RATE_HZ) -> None:
        self.path = ride.path
        self.fs = fs
        used = [t for t in (T.ROAD_FRONT, T.ROAD_REAR, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE) if t in ride.streams
                and ride.streams[t].t.size > 100]
        self.topics = used
        self.has_road = T.ROAD_FRONT in used
        self.has_rear = T.ROAD_REAR in used
        self.measured = [k for k in OUTPUTS if MEASURED[k] in used]
        if not self.measured:
            raise DiagnosisError(f"{ride.path}: no measured output; expected /imu/seat, /imu/head or /seat/force")
        if not self.has_road and "seat" not in self.measured:
            raise DiagnosisError(f"{ride.path}: no model input; expected /road/front or /imu/seat")
        t0 = max(ride.streams[t].t[0] for t in used) + 0.3  # margin for stamp offsets
        t1 = min(ride.streams[t].t[-1] for t in used) - 0.3
        if t1 - t0 < 30.0:
            raise DiagnosisError(f"{ride.path}: the streams overlap for {max(t1 - t0, 0):.1f} s; expected >= 30 s")
        self.t = np.arange(t0, t1, 1.0 / fs)
        self.rates = {t: ride.streams[t].rate_hz for t in used}
        self._splines: dict[str, interpolate.CubicSpline] = {}
        self.means: dict[str, float] = {}
        for topic in used:
            s = ride.streams[topic]
            v = s.v.astype(float)
            if topic in (T.ROAD_FRONT, T.ROAD_REAR) and s.rate_hz > 2.2 * ROAD_LOWPASS_HZ:
                # Errors in variables: the tyre damper differentiates the profilometer's white floor, and
                # above the band that noise, not the road, would drive the model's element laws.
                v = signal.sosfiltfilt(signal.butter(8, ROAD_LOWPASS_HZ, fs=s.rate_hz, output="sos"), v)
            elif s.rate_hz > 2.5 * fs:  # anti-alias before the coarser grid
                v = signal.sosfiltfilt(signal.butter(4, 0.4 * fs, fs=s.rate_hz, output="sos"), v)
            self.means[topic] = float(np.mean(v))
            self._splines[topic] = interpolate.CubicSpline(s.t, v - self.means[topic], extrapolate=True)
        sp = ride.streams.get(T.SPEED)
        self.speed = float(np.median(sp.v)) if sp is not None and sp.v.size else None
        self._cache: dict[tuple[str, float, int, int], np.ndarray] = {}
        self._ride = ride
        self._floors: dict[str, float | None] = {}

    def at(self, topic: str, offset_s: float = 0.0, span: slice | None = None) -> np.ndarray:
        span = span or slice(0, self.t.size)
        key = (topic, float(offset_s), span.start or 0, span.stop or self.t.size)
        hit = self._cache.get(key)
        if hit is None:
            hit = self._splines[topic](self.t[span] + offset_s)
            if len(self._cache) < 64:
                self._cache[key] = hit
        return hit

    def noise_density(self, topic: str) -> float | None:
        """White noise floor of a stream [unit^2/Hz], read on its raw samples above the band.

        The median one-sided PSD over 25 Hz .. 0.8 x the stream's Nyquist: the vehicle's response
        falls off above the band, so what is left there is the sensor's own floor (an upper bound
        where real vibration reaches that high). ``None`` when the stream is too slow to show it.
        """
        if topic in self._floors:
            return self._floors[topic]
        s = self._ride.streams[topic]
        hi = 0.4 * s.rate_hz
        floor = None
        if hi > 30.0:
            v = s.v.astype(float) - float(np.mean(s.v))
            f, P = signal.welch(v, s.rate_hz, nperseg=min(v.size, int(2 * s.rate_hz)))
            # the top of the band: the vehicle's response (and its harmonics) has decayed most there
            sel = (f >= max(FLOOR_BAND_LO_HZ, 0.75 * hi)) & (f <= hi)
            floor = float(np.median(P[sel])) if sel.any() else None
        self._floors[topic] = floor
        return floor


@dataclass
class Split:
    """Index ranges of the grid: warm-up, training part, held-out part."""

    warm: int
    train: slice
    hold: slice
    fit: slice  # the training samples the nonlinear fits integrate (from index 0)

    @classmethod
    def of(cls, n: int, fs: float) -> Split:
        warm = int(WARMUP_S * fs)
        cut = warm + int(TRAIN_FRACTION * (n - warm))
        fit_stop = min(cut, warm + int(FIT_SPAN_S * fs))
        return cls(warm, slice(warm, cut), slice(cut, n), slice(warm, fit_stop))


# ---------------------------------------------------------------------------------------------------
# Predictions per path


Predictions = dict[str, np.ndarray]  # "road.seat", "rider.head", ... -> dynamic prediction on the grid


def output_names(model: Model) -> dict[str, str]:
    """``{'seat': 'acc.<seat node>', 'head': 'acc.<head node>', 'force': 'seat_force'}``."""
    return {k: v.format(seat=model.seat, head=model.head) for k, v in MODEL_OUTPUT.items()}


def road_inputs(model: Model, data: AlignedRide, stop: int) -> np.ndarray:
    """(N, 2) road displacements of the model's inputs: rear measured, delayed front, or the front."""
    off = stamp_offsets(model)
    span = slice(0, stop)
    front = data.at(T.ROAD_FRONT, off.get(T.ROAD_FRONT, 0.0), span)
    if data.has_rear:
        rear = data.at(T.ROAD_REAR, off.get(T.ROAD_REAR, 0.0), span)
    else:
        wb = wheelbase_delay(model)
        tau = wb.delay_at(data.speed) if wb is not None else 0.0
        rear = data.at(T.ROAD_FRONT, off.get(T.ROAD_FRONT, 0.0) - tau, span) if tau else front
    return np.column_stack([front, rear])


def predict(model: Model, data: AlignedRide, stop: int | None = None, paths: Sequence[str] = ("road", "rider")
            ) -> Predictions:
    """Dynamic predictions of every available comparison on ``data.t[:stop]``."""
    stop = data.t.size if stop is None else stop
    t = data.t[:stop]
    off = stamp_offsets(model)
    out: Predictions = {}
    names = output_names(model)
    if "road" in paths and data.has_road:
        res = simulate_model(model, t, road_inputs(model, data, stop), [names[k] for k in OUTPUTS])
        for k in OUTPUTS:
            if k in data.measured:
                out[f"road.{k}"] = res[names[k]]
    if "rider" in paths and "seat" in data.measured and ({"head", "force"} & set(data.measured)):
        seat = data.at(T.IMU_SEAT, off.get(T.IMU_SEAT, 0.0), slice(0, stop))
        keys = [k for k in ("head", "force") if k in data.measured]
        res = simulate_model(model, t, seat, [names[k] for k in keys], realisation="imu_seat")
        for k in keys:
            out[f"rider.{k}"] = res[names[k]]
    return out


def measured(model: Model, data: AlignedRide, stop: int | None = None) -> dict[str, np.ndarray]:
    off = stamp_offsets(model)
    span = slice(0, data.t.size if stop is None else stop)
    return {k: data.at(MEASURED[k], off.get(MEASURED[k], 0.0), span) for k in data.measured}


class Scorer:
    """Band-passed NRMSE of predictions against measurements over index ranges."""

    def __init__(self, data: AlignedRide) -> None:
        self.data = data

    def bp(self, x: np.ndarray) -> np.ndarray:
        return _bandpass(x, self.data.fs)

    def nrmse(self, meas: dict[str, np.ndarray], pred: Predictions, span: slice) -> dict[str, float]:
        out = {}
        for key, p in pred.items():
            m = self.bp(meas[key.split(".")[1]][: p.size])[span]
            r = m - self.bp(p)[span]
            out[key] = float(np.sqrt(np.mean(r**2) / max(np.mean(m**2), 1e-30)))
        return out

    def cost(self, meas: dict[str, np.ndarray], pred: Predictions, span: slice) -> float:
        return float(sum(v**2 for v in self.nrmse(meas, pred, span).values()))


# ---------------------------------------------------------------------------------------------------
# Residual characterisation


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
    peaks_hz: list[float]
    autocorr_outside: float  # fraction of lags 1..50 outside the 99 % bounds
    crosscorr_outside: float  # fraction of lags -50..50 outside the 99 % bounds (residual vs input)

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


def noise_only_residual_psd(model: Model, data: AlignedRide, side: str, out: str
                            ) -> Callable[[np.ndarray], np.ndarray] | None:
    """The residual PSD if the model were right and only the sensors were noisy [unit^2/Hz].

    Errors in variables: the output sensor's white floor plus each measured input's floor carried to
    the output by the (equivalent linear) model, ``N_y + sum_i |H_i(f)|^2 N_i`` (independent noises).
    A road-path prediction carries the profilometer's noise, a rider-path one the seat IMU's.
    ``None`` when a floor cannot be read (a stream slower than 75 Hz).
    """
    n_out = data.noise_density(MEASURED[out])
    if n_out is None:
        return None
    lin = equivalent_linear_model(model)
    name = output_names(lin)[out]
    if side == "road":
        ss = road_state_space(lin).select_outputs([name])
        topics = [T.ROAD_FRONT, T.ROAD_REAR] if data.has_rear else [T.ROAD_FRONT]
        wb = wheelbase_delay(model)
        tau = wb.delay_at(data.speed) if wb is not None and not data.has_rear else 0.0
    else:
        ss = prescribed_motion_state_space(lin, [lin.seat]).select_outputs([name])
        topics, tau = [T.IMU_SEAT], 0.0
    floors = [data.noise_density(tp) for tp in topics]
    if any(n is None for n in floors):
        return None

    def psd(f: np.ndarray) -> np.ndarray:
        H = ss.frequency_response(f)[:, 0, :]
        if side == "road" and not data.has_rear:  # one profilometer feeds both wheels, the rear later
            gains = [H[:, 0] + H[:, 1] * np.exp(-2j * np.pi * f * tau)]
        else:
            gains = [H[:, i] for i in range(len(topics))]
        return n_out + sum(np.abs(h) ** 2 * n for h, n in zip(gains, floors, strict=True))

    return psd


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
    if noise_psd is not None:
        E = noise_psd(f[band])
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
    s_inc = (1 - g2c) * Srr
    # Narrowband: bins of the incoherent spectrum 10x above their +-1 Hz median
    med = np.array([np.median(s_inc[(f >= fi - 1.0) & (f <= fi + 1.0)]) for fi in f])
    peak = band & (s_inc > 10 * med)
    peaks_hz: list[float] = []
    nb = 0.0
    if peak.any():
        idx = np.flatnonzero(peak)
        groups = np.split(idx, np.flatnonzero(np.diff(idx) > 2) + 1)
        for grp in groups:
            lo, hi = max(grp[0] - 2, 0), min(grp[-1] + 3, f.size)
            nb += float(np.sum(np.clip(s_inc[lo:hi] - med[lo:hi], 0, None)))
            peaks_hz.append(round(float(f[grp[np.argmax(s_inc[grp])]]), 3))
    narrowband_share = min(1.0, nb / excess)
    rb = _bandpass(resid, fs)
    lin_r2 = _holdout_r2(rb, lin_dict)
    full_r2 = _holdout_r2(rb, np.hstack([lin_dict, nl_dict])) if nl_dict.shape[1] else lin_r2
    # the dictionary's linear part only sets the baseline of the nonlinear share: on the rider path
    # its regressors follow the (feedback-laden) seat, so the linear share stays the exogenous coherence
    nonlinear_share = min(1.0, max(0.0, full_r2 - max(lin_r2, 0.0)) * power / excess)
    step = max(1, int(fs / (2 * BAND_HZ[1])))  # correlations at the band's Nyquist rate
    auto_out = _xcorr_outside(rb, None, 50, step)
    cross_out = max((_xcorr_outside(rb, _bandpass(x, fs), 50, step) for x in inputs), default=0.0)
    # Held-out explanation is evidence no noise floor estimate can argue with: a residual of which a
    # function of the motion predicts a share on unseen data is not noise, whatever its level.
    structured = max(0.0, full_r2 - max(lin_r2, 0.0)) >= HELD_OUT_STRUCTURE
    is_noise = nrmse < 0.01 or (floor_ratio is not None and floor_ratio < NOISE_FLOOR_RATIO and not structured)
    if is_noise:
        cls = "noise"
    elif nonlinear_share >= NONLINEAR_MIN_SHARE:
        # A nonlinear residual always has a linear-coherent part (its best linear approximation); a
        # linear error has no share beyond it. So a significant increment names the class.
        cls = "nonlinear"
    else:
        shares = {"linear_coherent": linear_share, "independent_excitation": narrowband_share}
        best = max(shares, key=lambda k: shares[k])
        if shares[best] >= MIN_SHARE:
            cls = best
        else:  # above the noise floor, but neither coherent with the inputs nor a function of the motion
            cls = "independent_excitation" if auto_out > 0.1 else "noise"
    return ResidualStats(path, cls, nrmse, floor_ratio, linear_share, nonlinear_share, narrowband_share,
                         peaks_hz, auto_out, cross_out)


# ---------------------------------------------------------------------------------------------------
# Element dictionary (first-order responses to element forces)


@dataclass
class ElementResponses:
    """Band-passed responses of a path's compared outputs to functions of one element's motion."""

    element: str
    path: str
    basis: dict[str, dict[str, np.ndarray]]  # basis name -> comparison key -> (N,) response
    v_scale: float


def _element_kinematics(model: Model, data: AlignedRide, stop: int, realisation: str, elements: list[str]
                        ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Predicted (elongation, rate) of each element along the path (linear part of the model)."""
    lin = linear_part(model)
    t = data.t[:stop]
    if realisation == "road":
        ss = road_state_space(lin)
        u = road_inputs(model, data, stop)
        pre, q = "disp", "vel"
    else:
        ss = prescribed_motion_state_space(lin, [lin.seat])
        u = data.at(T.IMU_SEAT, stamp_offsets(model).get(T.IMU_SEAT, 0.0), slice(0, stop))[:, None]
        pre, q = "rel_disp", "rel_vel"
    res = simulate(ss, t, u)
    out = {}
    for name in elements:
        lower, upper = element_ends(lin, name)
        e = np.zeros(stop)
        v = np.zeros(stop)
        for node, sign in ((upper, 1.0), (lower, -1.0)):
            if f"{pre}.{node}" in res.output_names:
                e += sign * res[f"{pre}.{node}"]
                v += sign * res[f"{q}.{node}"]
            elif node in lin.input_names:
                j = lin.input_names.index(node)
                e -= sign * u[:, j]
                v -= sign * np.gradient(u[:, j], t)
        out[name] = (e, v)
    return out


def path_elements(model: Model, realisation: str) -> list[str]:
    """Elements whose force reaches the path's compared outputs."""
    lin = linear_part(model)
    rider = set(free_nodes_for(lin, [lin.seat]))
    names = []
    for el in lin.elements:
        lower, upper = element_ends(lin, el.name)
        if realisation == "imu_seat" and upper not in rider and lower not in rider:
            continue
        if realisation == "road" and (upper in rider and (lower in rider)):
            continue  # inside the rider: screened on the rider path
        names.append(el.name)
    return names


BASES = {
    "e": lambda e, v, vs: e,
    "v": lambda e, v, vs: v,
    "e3": lambda e, v, vs: e**3,
    "vabsv": lambda e, v, vs: np.abs(v) * v,
    "vpos": lambda e, v, vs: v * (v > 0),
    "sign": lambda e, v, vs: np.tanh(v / vs),
}
LINEAR_BASES = ("e", "v")


def element_dictionary(model: Model, data: AlignedRide, stop: int, realisation: str, keys: list[str],
                       elements: list[str] | None = None) -> list[ElementResponses]:
    """First-order (Born) responses: the linear model driven by ``-phi(e, v)`` on each element."""
    lin = linear_part(model)
    elements = path_elements(model, realisation) if elements is None else elements
    kin = _element_kinematics(model, data, stop, realisation, elements)
    t = data.t[:stop]
    names = output_names(lin)
    out = []
    for name in elements:
        e, v = kin[name]
        eff = EffectRealisation(lin.with_effects(CoulombFriction(name, 1.0)), realisation,
                                [names[k.split(".")[1]] for k in keys])
        ss = eff.ss
        vs = max(1e-3, 0.02 * float(np.std(v)))
        basis: dict[str, dict[str, np.ndarray]] = {}
        for bname, fn in BASES.items():
            phi = fn(e, v, vs)
            U = np.zeros((stop, ss.n_inputs))
            U[:, -1] = phi  # the element tension input; its pair of forces is in the realisation
            res = simulate(ss, t, U, x0="zero")
            basis[bname] = {k: _bandpass(res.y[:, i], data.fs) for i, k in enumerate(keys)}
        if max(float(np.std(basis["v"][k])) for k in keys) < 1e-12:
            continue  # no path from this element to what is measured
        out.append(ElementResponses(name, realisation, basis, vs))
    return out


# ---------------------------------------------------------------------------------------------------
# Candidate fits


@dataclass
class Fit:
    effect: Effect
    cost_fit: float  # on the fit span of the training part


@dataclass
class Context:
    model: Model
    data: AlignedRide
    split: Split
    scorer: Scorer
    meas: dict[str, np.ndarray]
    pred: Predictions  # of the current model on the whole grid
    progress: Callable[[str], None] = lambda s: None

    def cost_of(self, model: Model, span: slice | None = None) -> float:
        span = span or self.split.fit
        stop = span.stop
        return self.scorer.cost(measured(model, self.data, stop), predict(model, self.data, stop), span)

    @functools.cached_property
    def fit_cost(self) -> float:
        """The current model's cost over all comparisons on the fit span (what a candidate must beat)."""
        return self.scorer.cost(self.meas, self.pred, self.split.fit)

    @property
    def fit_stop(self) -> int:
        return self.split.fit.stop


def _bandpass_gain(f: float, fs: float) -> float:
    """Gain of :func:`_bandpass` (forward-backward, so the squared magnitude) at ``f`` [Hz]."""
    sos = signal.butter(4, BAND_HZ, btype="bandpass", fs=fs, output="sos")
    _, h = signal.sosfreqz(sos, worN=[f], fs=fs)
    return float(np.abs(h[0]) ** 2)


def _grid_then_refine(cost: Callable[[float], float], lo: float, hi: float, step: float) -> tuple[float, float]:
    grid = np.arange(lo, hi + 0.5 * step, step)
    vals = np.array([cost(x) for x in grid])
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if b <= a:
        return float(grid[i]), float(vals[i])
    res = optimize.minimize_scalar(cost, bounds=(a, b), method="bounded", options={"xatol": step * 1e-2})
    return (float(res.x), float(res.fun)) if res.fun <= vals[i] else (float(grid[i]), float(vals[i]))


def _shift(y: np.ndarray, t: np.ndarray, delta: float) -> np.ndarray:
    """``y(t + delta)`` by cubic interpolation (held at the ends)."""
    return interpolate.CubicSpline(t, y)(np.clip(t + delta, t[0], t[-1]))


def fit_wheelbase_delay(ctx: Context) -> Fit | None:
    d = ctx.data
    if not d.has_road or d.has_rear or wheelbase_delay(ctx.model) is not None:
        return None
    stop, span = ctx.fit_stop, ctx.split.fit
    t = d.t[:stop]
    keys = [k for k in ctx.pred if k.startswith("road.")]
    lin = linear_part(ctx.model)
    names = output_names(lin)
    u = road_inputs(ctx.model, d, stop)
    rear_only = simulate(road_state_space(lin), t, np.column_stack([np.zeros(stop), u[:, 0]]),
                         outputs=[names[k.split(".")[1]] for k in keys])
    base = {k: ctx.pred[k][:stop] - rear_only.y[:, i] for i, k in enumerate(keys)}
    meas_bp = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]][:stop])[span] for k in keys}
    rear_bp = [ctx.scorer.bp(rear_only.y[:, i]) for i in range(len(keys))]
    base_bp = {k: ctx.scorer.bp(base[k])[span] for k in keys}
    splines = [interpolate.CubicSpline(t, r) for r in rear_bp]
    tt = t[span]

    def cost(tau: float) -> float:
        c = 0.0
        for i, k in enumerate(keys):
            p = base_bp[k] + splines[i](np.clip(tt - tau, t[0], None))
            c += float(np.mean((meas_bp[k] - p) ** 2) / np.mean(meas_bp[k] ** 2))
        return c

    tau, _ = _grid_then_refine(cost, 0.02, 1.5, 0.004)
    wb = round(tau * d.speed, 4) if d.speed else None
    eff = WheelbaseDelay(delay_s=round(tau, 5), wheelbase_m=wb)
    return Fit(eff, ctx.cost_of(ctx.model.with_effects(replace(eff, wheelbase_m=None))))


def fit_sensor_time_offsets(ctx: Context) -> list[Fit]:
    """One offset per stream. A shifted stamp shifts a measured output, or (time invariance) the
    predictions of the paths the stream drives: both are time shifts of band-passed signals."""
    d = ctx.data
    done = set(stamp_offsets(ctx.model))
    span = ctx.split.fit
    t = d.t
    tt = t[span]
    bp_m = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]]) for k in ctx.pred}
    bp_p = {k: ctx.scorer.bp(v) for k, v in ctx.pred.items()}
    norm = {k: float(np.mean(bp_m[k][span] ** 2)) for k in ctx.pred}
    spl_m = {k: interpolate.CubicSpline(t, v) for k, v in bp_m.items()}
    spl_p = {k: interpolate.CubicSpline(t, v) for k, v in bp_p.items()}
    fits = []
    for topic in d.topics:
        if topic in done or (topic == T.ROAD_FRONT and d.has_rear):
            continue  # with a measured rear the front's share would need its own run: skipped
        moves_meas = {k for k in ctx.pred if MEASURED[k.split(".")[1]] == topic}
        moves_pred = {k for k in ctx.pred if (k.startswith("road.") and topic in (T.ROAD_FRONT, T.ROAD_REAR))
                      or (k.startswith("rider.") and topic == T.IMU_SEAT)}
        if not moves_meas and not moves_pred:
            continue
        fixed = sum(float(np.mean((bp_m[k][span] - bp_p[k][span]) ** 2)) / norm[k]
                    for k in ctx.pred if k not in moves_meas | moves_pred)

        def cost(delta: float, mm: set[str] = moves_meas, mp: set[str] = moves_pred, fixed: float = fixed) -> float:
            c = fixed
            for k in mm | mp:
                m = spl_m[k](tt + delta) if k in mm else bp_m[k][span]
                p = spl_p[k](tt + delta) if k in mp else bp_p[k][span]
                c += float(np.mean((m - p) ** 2)) / norm[k]
            return c

        coarse, _ = _grid_then_refine(cost, -0.25, 0.25, 0.01)
        delta, _ = _grid_then_refine(cost, coarse - 0.01, coarse + 0.01, 0.001)
        eff = SensorTimeOffset(topic, round(delta, 5))
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    return fits


def fit_rider_mass_scale(ctx: Context) -> Fit | None:
    if any(isinstance(e, RiderMassScale) for e in ctx.model.effects):
        return None

    def cost(s: float) -> float:
        return ctx.cost_of(ctx.model.with_effects(RiderMassScale(s)))

    res = optimize.minimize_scalar(cost, bounds=(0.5, 2.0), method="bounded", options={"xatol": 1e-3})
    return Fit(RiderMassScale(round(float(res.x), 4)), float(res.fun))


def fit_engine_harmonics(ctx: Context, peaks_hz: list[float]) -> list[Fit]:
    """Sinusoidal forces at motorcycle nodes, at the residual's narrowband peaks (road path)."""
    d = ctx.data
    if not d.has_road or not peaks_hz:
        return []
    lin = equivalent_linear_model(ctx.model)
    rider = set(free_nodes_for(lin, [lin.seat])) | {lin.seat}
    keys = [k for k in ctx.pred if k.startswith("road.")]
    names = output_names(lin)
    span = ctx.split.train
    tt = d.t[span]
    resid = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]] - ctx.pred[k])[span] for k in keys}
    w = {k: 1.0 / math.sqrt(np.mean(ctx.scorer.bp(ctx.meas[k.split(".")[1]])[span] ** 2)) for k in keys}
    fits = []
    for node in (n for n in lin.node_names if n not in rider):
        vec = np.zeros(len(lin.nodes))
        vec[lin.node_index(node)] = 1.0
        ss = road_state_space(lin, [("h", vec)]).select_outputs([names[k.split(".")[1]] for k in keys])
        if np.max(np.abs(ss.frequency_response(np.array([5.0]))[0, :, -1])) < 1e-9:
            continue  # no path from this node to the outputs

        def solve(f: float, ss=ss) -> tuple[float, complex]:
            # outputs per newton, times the zero-phase band-pass gain the residual went through
            H = ss.frequency_response(np.array([f]))[0, :, -1] * _bandpass_gain(f, d.fs)
            ph = np.exp(2j * np.pi * f * (tt - tt[0]))
            A = np.concatenate([np.column_stack([np.real(H[i] * ph), -np.imag(H[i] * ph)]) * w[k]
                                for i, k in enumerate(keys)])
            b = np.concatenate([resid[k] * w[k] for k in keys])
            coef, *_ = np.linalg.lstsq(A, b, rcond=None)
            return float(np.sum((b - A @ coef) ** 2)), complex(coef[0], coef[1])

        for f0 in peaks_hz:
            fine = np.arange(f0 - 0.25, f0 + 0.25, 0.1 / (tt[-1] - tt[0]))
            costs = [solve(f)[0] for f in fine]
            i = int(np.argmin(costs))
            res = optimize.minimize_scalar(lambda f: solve(f)[0], bounds=(fine[max(i - 1, 0)],
                                           fine[min(i + 1, fine.size - 1)]), method="bounded",
                                           options={"xatol": 1e-6})
            f = float(res.x)
            _, a = solve(f)
            # F sin(w t + phi) = Re(-j F e^{j phi} e^{j w t}); the fit's phase is referred to tt[0]
            amp = complex(1j * a)
            phase = float(np.angle(amp) - 2 * np.pi * f * tt[0])
            # full precision: the phase refers to stamp time 0, so freq_hz * t is ~1e11 rad
            eff = EngineHarmonic(node, f, float(abs(amp)), float(np.mod(phase, 2 * np.pi)))
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    # The engine hangs in the frame: prefer the chassis when another node fits no better than 2 %.
    best: dict[float, Fit] = {}
    for fit in fits:
        key = round(fit.effect.freq_hz, 1)  # type: ignore[attr-defined]
        cur = best.get(key)
        if cur is None or fit.cost_fit < cur.cost_fit * (0.98 if cur.effect.node == "chassis" else 1.0) or (  # type: ignore[attr-defined]
                fit.effect.node == "chassis" and fit.cost_fit < cur.cost_fit * 1.02):  # type: ignore[attr-defined]
            best[key] = fit
    return list(best.values())


def screen_element_effects(ctx: Context, dictionaries: list[ElementResponses]) -> list[tuple[float, Effect]]:
    """First-order fits of every element effect: (predicted fit cost, effect), best first.

    The cost is the current model's cost over all comparisons on the fit span, less the reduction the
    first-order fit achieves on the comparisons of the element's path (comparable with other fits).
    """
    span = ctx.split.fit
    total = ctx.fit_cost
    out = []
    for er in dictionaries:
        keys = list(er.basis["v"])
        m_bp = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]])[span] for k in keys}
        r_bp = {k: m_bp[k] - ctx.scorer.bp(ctx.pred[k])[span] for k in keys}
        w = {k: 1.0 / math.sqrt(np.mean(m_bp[k] ** 2)) for k in keys}
        b = np.concatenate([r_bp[k] * w[k] for k in keys])
        path_cost = float(np.sum(b**2) / span_len(span))

        def lsq(bases: list[str], er: ElementResponses = er, keys: list[str] = keys, b: np.ndarray = b,
                w: dict[str, float] = w, path_cost: float = path_cost) -> tuple[np.ndarray, float]:
            # the basis is the response to +phi of the element's tension input (realisation-signed)
            A = np.column_stack([np.concatenate([er.basis[bn][k][span] * w[k] for k in keys]) for bn in bases])
            coef, *_ = np.linalg.lstsq(A, b, rcond=None)
            return coef, total - path_cost + float(np.sum((b - A @ coef) ** 2) / span_len(span))

        el = linear_part(ctx.model).element(er.element)
        coef, c = lsq(["v", "vpos"])
        cc, cr = el.damping + coef[0], el.damping + coef[0] + coef[1]
        if cc >= 0 and cr >= 0:
            out.append((c, AsymmetricDamping(er.element, float(cc), float(cr))))
        coef, c = lsq(["e3"])
        if coef[0] > 0 and el.stiffness > 0:
            out.append((c, ProgressiveStiffness(er.element, float(math.sqrt(el.stiffness / coef[0])))))
        coef, c = lsq(["sign"])
        if coef[0] > 0:
            out.append((c, CoulombFriction(er.element, float(coef[0]))))
    out.sort(key=lambda x: x[0])
    return out


def span_len(span: slice) -> int:
    return int(span.stop - span.start)


def refine_element_effect(ctx: Context, effect: Effect, span_s: float = NONLINEAR_FIT_SPAN_S, max_nfev: int = 8,
                          with_cost: bool = True) -> tuple[Effect, float]:
    """Nonlinear least squares of the effect's parameters on the full integration.

    Fitted on the first ``span_s`` seconds of the fit span; returns the effect and the cost over all
    comparisons on that span (comparable between candidates refined on the same span; NaN without
    ``with_cost``, which saves one integration of the span).
    """
    d = ctx.data
    span = slice(ctx.split.fit.start, min(ctx.split.fit.stop, ctx.split.fit.start + int(span_s * d.fs)))
    stop = span.stop
    # a motorcycle element leaves the rider-path predictions (driven by the measured seat) unchanged
    paths = ("road", "rider") if effect.element in path_elements(ctx.model, "imu_seat") else ("road",)  # type: ignore[attr-defined]
    keys = [k for k in ctx.pred if k.split(".")[0] in paths]
    m_bp = {k: ctx.scorer.bp(ctx.meas[k.split(".")[1]][:stop])[span] for k in keys}
    w = {k: 1.0 / math.sqrt(np.mean(m_bp[k] ** 2)) for k in keys}
    sub = 4  # every 4th sample: the band ends at 20 Hz, well below the 100 Hz this leaves

    if isinstance(effect, AsymmetricDamping):
        x0 = np.array([effect.c_compression, effect.c_rebound])
        scale = np.maximum(np.abs(x0), 50.0)

        def build(x: np.ndarray) -> Effect:
            return AsymmetricDamping(effect.element, float(max(x[0], 0.0)), float(max(x[1], 0.0)))
    elif isinstance(effect, ProgressiveStiffness):
        x0 = np.array([math.log(effect.d0_m)])
        scale = np.array([1.0])

        def build(x: np.ndarray) -> Effect:
            return ProgressiveStiffness(effect.element, float(math.exp(x[0])))
    elif isinstance(effect, CoulombFriction):
        x0 = np.array([effect.force_n])
        scale = np.array([max(effect.force_n, 5.0)])

        def build(x: np.ndarray) -> Effect:
            return CoulombFriction(effect.element, float(max(x[0], 0.0)))
    else:
        raise TypeError(effect)

    def residuals(z: np.ndarray) -> np.ndarray:
        model = ctx.model.with_effects(build(z * scale))
        try:
            pred = predict(model, d, stop, paths)
        except (ValueError, np.linalg.LinAlgError):
            return np.full(sum(m_bp[k][::sub].size for k in keys), 1e3)
        parts = [(m_bp[k] - ctx.scorer.bp(pred[k])[span]) * w[k] for k in keys]
        r = np.concatenate([p[::sub] for p in parts])
        return np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3) / math.sqrt(r.size)

    res = optimize.least_squares(residuals, x0 / scale, method="trf", diff_step=1e-3, max_nfev=max_nfev,
                                 x_scale=1.0, xtol=1e-4, ftol=1e-5)
    eff = build(res.x * scale)
    if not with_cost:
        return eff, math.nan
    try:
        cost = ctx.scorer.cost(ctx.meas, predict(ctx.model.with_effects(eff), d, stop), span)
    except (ValueError, np.linalg.LinAlgError):
        cost = math.inf
    return eff, cost


# ---------------------------------------------------------------------------------------------------
# The loop


@dataclass
class Round:
    effect: Effect
    error_before: dict[str, float]
    error_after: dict[str, float]
    holdout_cost_before: float
    holdout_cost_after: float
    bic_before: float
    bic_after: float
    candidates: list[dict[str, Any]] = field(default_factory=list)


def _effect_dict(e: Effect) -> dict[str, Any]:
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in e.parameters().items()}


class Diagnosis:
    """The state of one diagnosis run (see :func:`diagnose`)."""

    def __init__(self, ride: Ride, model: Model, fs: float = ANALYSIS_RATE_HZ,
                 progress: Callable[[str], None] | None = None) -> None:
        self._ride = ride
        self.data = AlignedRide(ride, fs)
        self.split = Split.of(self.data.t.size, fs)
        self.scorer = Scorer(self.data)
        self.base_model = model
        self.progress = progress or (lambda s: None)
        self._dictionaries: dict[tuple[Any, ...], list[ElementResponses]] = {}

    def context(self, model: Model) -> Context:
        return Context(model, self.data, self.split, self.scorer, measured(model, self.data),
                       predict(model, self.data), self.progress)

    def errors(self, ctx: Context) -> dict[str, Any]:
        """The issue's error figures on the held-out part, and per comparison."""
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, self.split.hold)

        def pick(k: str) -> float | None:
            v = nr.get(f"road.{k}", nr.get(f"rider.{k}"))
            return round(v, 5) if v is not None else None

        out: dict[str, Any] = {"seat_nrmse": pick("seat"), "head_nrmse": pick("head"), "force_nrmse": pick("force")}
        out.update(self.curve_errors(ctx.model))
        out["by_comparison"] = {k: round(v, 5) for k, v in nr.items()}
        return out

    def curve_errors(self, model: Model) -> dict[str, float | None]:
        """eps (eq. 18) of the (equivalent linear) model's STH and AM against the measured curves."""
        from .validate import measured_curves

        off = stamp_offsets(model)
        ride = Ride(self.data.path, {})
        for topic in (T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE):
            if topic in self._ride.streams:
                s = self._ride.streams[topic]
                ride.streams[topic] = replace(s, t=s.t - off.get(topic, 0.0))
        out: dict[str, float | None] = {"sth_eps": None, "am_eps": None}
        try:
            curves = measured_curves(ride, log_band_grid(BAND_HZ[0], BAND_HZ[1], 30))
        except ValueError:
            return out
        lin = equivalent_linear_model(model)
        for q in ("sth", "am"):
            est = curves.get(q)
            if est is None:
                continue
            ok = est.coherence >= 0.8
            if ok.sum() >= 3:
                model_at = np.abs(getattr(rider_responses(lin, est.freq_hz), q).value)
                out[f"{q}_eps"] = round(goodness_of_fit(est.magnitude[ok], model_at[ok]), 5)
        return out

    def holdout_cost(self, ctx: Context) -> float:
        return self.scorer.cost(ctx.meas, ctx.pred, self.split.hold)

    def bic(self, ctx: Context, n_params: int) -> float:
        """BIC on the training part; effective samples 2 B T of the analysis band."""
        n_eff = 2 * (BAND_HZ[1] - BAND_HZ[0]) * span_len(self.split.train) / self.data.fs
        c = self.scorer.cost(ctx.meas, ctx.pred, self.split.train)
        return float(n_eff * math.log(max(c, 1e-300)) + n_params * math.log(n_eff))

    def classify(self, ctx: Context) -> dict[str, ResidualStats]:
        d = self.data
        stop = min(d.t.size, self.split.warm + int(CLASSIFY_SPAN_S * d.fs))
        seg = slice(self.split.warm, stop)
        nr = self.scorer.nrmse(ctx.meas, ctx.pred, seg)
        off = stamp_offsets(ctx.model)
        stats = {}
        dicts: dict[str, list[ElementResponses]] = {}
        for path, (side, out) in PATHS.items():
            key = f"{side}.{out}"
            if key not in ctx.pred:
                continue
            if side == "road" and out != "seat" and "rider." + out in ctx.pred:
                continue  # the rider path covers head and force when the seat is measured
            realisation = "road" if side == "road" else "imu_seat"
            if realisation not in dicts:
                keys = [k for k in ctx.pred if k.startswith(side + ".")]
                # built on the linear part: the same for every model sharing it, offsets and delay
                cache_key = (realisation, stop, tuple(keys), repr(linear_part(ctx.model)), repr(sorted(off.items())),
                             repr(wheelbase_delay(ctx.model)))
                if cache_key not in self._dictionaries:
                    self._dictionaries[cache_key] = element_dictionary(ctx.model, d, stop, realisation, keys)
                dicts[realisation] = self._dictionaries[cache_key]
            # Coherence is taken with the exogenous inputs: on the rider path the seat motion is partly
            # the rider's own doing (feedback), so a rider-made residual is coherent with it but not
            # with the road; the road is the instrument whenever it was measured.
            exo = ([T.ROAD_FRONT] + ([T.ROAD_REAR] if d.has_rear else [])) if d.has_road else [T.IMU_SEAT]
            inputs = [d.at(tp, off.get(tp, 0.0), slice(0, stop))[seg] for tp in exo]
            floors = [d.noise_density(tp) for tp in exo]
            lin = [er.basis[b][key][seg] for er in dicts[realisation] for b in LINEAR_BASES]
            nl = [er.basis[b][key][seg] for er in dicts[realisation] for b in BASES if b not in LINEAR_BASES]
            resid = (ctx.meas[out] - ctx.pred[key])[seg]
            stats[path] = classify_residual(
                path, resid, inputs, d.fs, nr[key], noise_only_residual_psd(ctx.model, d, side, out), floors,
                np.column_stack(lin) if lin else np.zeros((resid.size, 0)),
                np.column_stack(nl) if nl else np.zeros((resid.size, 0)))
        self._dicts = dicts
        return stats

    def candidates(self, ctx: Context, stats: dict[str, ResidualStats]) -> list[Fit]:
        fits: list[Fit] = []
        self.progress("wheelbase delay")
        f = fit_wheelbase_delay(ctx)
        if f:
            fits.append(f)
        self.progress("sensor time offsets")
        fits += fit_sensor_time_offsets(ctx)
        self.progress("rider mass")
        f = fit_rider_mass_scale(ctx)
        if f:
            fits.append(f)
        road = stats.get("road_to_seat")
        if road is not None and road.peaks_hz:
            self.progress("engine harmonics")
            fits += fit_engine_harmonics(ctx, road.peaks_hz)
        self.progress("element effects")
        screened = screen_element_effects(ctx, [er for ers in self._dicts.values() for er in ers])
        best_other = min((f.cost_fit for f in fits), default=math.inf)
        total = ctx.fit_cost
        seen: set[tuple[str, str]] = set()
        promising = []
        for screened_cost, eff in screened:  # best first; an element screened on both paths counts once
            key = (eff.name, eff.element)  # type: ignore[attr-defined]
            # Integrating is what costs: only first-order fits that promise the gain selection asks
            # for and could beat what is already found. First order underrates a strong nonlinearity
            # (it ranks, it does not measure), so the best few distinct ones are integrated.
            if key in seen or screened_cost > (1 - MIN_GAIN) * total or screened_cost > 1.2 * best_other:
                continue
            seen.add(key)
            promising.append(eff)
        # A short integrated fit of each ranks them (first order cannot); the best is refined in full.
        quick = []
        for eff in promising[:REFINE_CANDIDATES]:
            self.progress(f"screen {eff.name} on {eff.element}")  # type: ignore[attr-defined]
            quick.append(refine_element_effect(ctx, eff, QUICK_FIT_SPAN_S, max_nfev=4))
        if quick:
            eff = min(quick, key=lambda q: q[1])[0]
            self.progress(f"refine {eff.name} on {eff.element}")  # type: ignore[attr-defined]
            eff, _ = refine_element_effect(ctx, eff, with_cost=False)  # scored below on the whole fit span
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        return fits

    def run(self, max_effects: int = MAX_EFFECTS) -> dict[str, Any]:
        ctx = self.context(self.base_model)
        self.base_ctx = ctx
        self.progress("residual statistics")
        stats_before = self.classify(ctx)
        before = current = self.errors(ctx)
        rounds: list[Round] = []
        model = self.base_model
        stats = stats_before
        if any(s.residual_class != "noise" for s in stats_before.values()):
            for _ in range(max_effects):
                fits = self.candidates(ctx, stats)
                if not fits:
                    break
                fits.sort(key=lambda f: f.cost_fit)
                hc = self.holdout_cost(ctx)
                bic0 = self.bic(ctx, len(model.effects))
                checked: list[tuple[float, Context, Fit]] = []
                for fit in fits[:3]:
                    if fit.cost_fit > 1.5 * fits[0].cost_fit:
                        break
                    self.progress(f"held-out check {fit.effect.name}")
                    c2 = self.context(model.with_effects(fit.effect))
                    checked.append((self.holdout_cost(c2), c2, fit))
                # Equal explanations (within 2 %) go to the more common physical cause (PRIOR order).
                top = min(c[0] for c in checked)
                h2, c2, fit = min((c for c in checked if c[0] <= 1.02 * top),
                                  key=lambda c: PRIOR.index(c[2].effect.name))
                bic1 = self.bic(c2, len(model.effects) + len(_effect_dict(fit.effect)))
                if not (h2 < (1 - MIN_GAIN) * hc and bic1 < bic0):
                    break
                errors_after = self.errors(c2)
                rounds.append(Round(fit.effect, current, errors_after, hc, h2, bic0, bic1,
                                    [{"name": f.effect.name, "parameters": _effect_dict(f.effect),
                                      "fit_cost": round(f.cost_fit, 6)} for f in fits[:8]]))
                model, ctx, current = c2.model, c2, errors_after
                self.progress("residual statistics")
                stats = self.classify(ctx)
                if all(s.residual_class == "noise" for s in stats.values()):
                    break
        after = current
        if all(s.residual_class == "noise" for s in stats_before.values()):
            verdict = "no_significant_residual"
        elif rounds and all(s.residual_class == "noise" for s in stats.values()):
            verdict = "explained"
        elif rounds:
            verdict = "partially_explained"
        else:
            verdict = "unexplained"
        self.final_model = model
        self.final_ctx = ctx
        self.rounds = rounds
        return {
            "bag": self.data.path, "synthetic": None, "model_in": self.base_model.name,
            "analysis_rate_hz": self.data.fs, "band_hz": list(BAND_HZ),
            "split": {"warmup_s": WARMUP_S, "train_s": round(span_len(self.split.train) / self.data.fs, 2),
                      "holdout_s": round(span_len(self.split.hold) / self.data.fs, 2)},
            "effects": [{"name": r.effect.name, "parameters": _effect_dict(r.effect),
                         "error_before": r.error_before, "error_after": r.error_after,
                         "holdout_cost_before": round(r.holdout_cost_before, 6),
                         "holdout_cost_after": round(r.holdout_cost_after, 6),
                         "bic_before": round(r.bic_before, 2), "bic_after": round(r.bic_after, 2),
                         "candidates": r.candidates} for r in rounds],
            "error_before": before, "error_after": after,
            "residual_class": {"before": {p: s.residual_class for p, s in stats_before.items()},
                               "after": {p: s.residual_class for p, s in stats.items()}},
            "residual_statistics": {"before": {p: s.to_dict() for p, s in stats_before.items()},
                                    "after": {p: s.to_dict() for p, s in stats.items()}},
            "verdict": verdict,
        }


def diagnose(bag: str | Path, model: Model | None = None, progress: Callable[[str], None] | None = None,
             fs: float = ANALYSIS_RATE_HZ) -> tuple[dict[str, Any], Diagnosis]:
    """Diagnose a bag; returns the diagnosis.json content and the run (with ``final_model``)."""
    model = model or load_model()
    ride = load_bag(bag)
    run = Diagnosis(ride, model, fs, progress)
    result = run.run()
    result["synthetic"] = read_custom_data(bag).get("synthetic") == "true"
    return result, run


# ---------------------------------------------------------------------------------------------------
# Report


def make_diagnosis_report(bag: str | Path, out: str | Path, model: Model | None = None,
                          model_path: str | None = None, show_progress: bool = True) -> dict[str, Any]:
    """Run :func:`diagnose` and write ``diagnosis.json``, ``augmented_model.yaml``, ``report.md``, figures."""
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=None, desc="diagnose", unit="step", file=sys.stderr, disable=not show_progress,
               bar_format="{desc}: {n} steps [{elapsed}] {postfix}")

    def progress(msg: str) -> None:
        bar.set_postfix_str(msg)
        bar.update(1)

    result, run = diagnose(bag, model, progress)
    bar.close()
    final = run.final_model
    final = replace(final, name=f"{final.name}+diagnosed" if run.rounds else final.name,
                    source=(final.source + f" | effects fitted by moto-vib diagnose on {bag}").strip(" |"))
    model_file = save_model(final, out / "augmented_model.yaml")
    result["model"] = str(model_file)
    result["model_in"] = model_path or result["model_in"]
    figures = _figures(run, out)
    result["figures"] = figures
    (out / "diagnosis.json").write_text(json.dumps(result, indent=2))
    (out / "report.md").write_text(_markdown(result))
    return result


def _figures(run: Diagnosis, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    d = run.data
    before = run.base_ctx
    after = run.final_ctx
    keys = list(before.pred)
    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 2.4 * len(keys)), squeeze=False)
    hold = run.split.hold
    for ax, k in zip(axes[:, 0], keys, strict=True):
        out_k = k.split(".")[1]
        for ctx, label in ((before, "before"), (after, "after")):
            r = (ctx.meas[out_k] - ctx.pred[k])[hold]
            f, S = signal.welch(r, d.fs, nperseg=int(8 * d.fs))
            ax.semilogy(f, S, label=f"residual {label}")
        f, S = signal.welch(before.meas[out_k][hold], d.fs, nperseg=int(8 * d.fs))
        ax.semilogy(f, S, "k:", label="measured")
        ax.set_xlim(0, 30)
        ax.set_ylabel(f"{k} PSD")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("frequency [Hz] (held-out part)")
    fig.suptitle("Residual spectra before / after the fitted effects")
    fig.tight_layout()
    fig.savefig(out / "residual_spectra.png", dpi=110)
    plt.close(fig)
    files.append("residual_spectra.png")
    # Curves before/after: STH and AM of the (equivalent linear) model vs measured
    from .validate import measured_curves

    try:
        curves = measured_curves(run._ride, log_band_grid(BAND_HZ[0], BAND_HZ[1], 30))
    except ValueError:
        curves = {}
    if curves:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        for ax, q in zip(axes, ("sth", "am"), strict=True):
            est = curves.get(q)
            if est is None:
                continue
            ff = np.geomspace(BAND_HZ[0], BAND_HZ[1], 200)
            ax.plot(est.freq_hz, est.magnitude, "ko", ms=3, label="measured (H1)")
            for m, label in ((run.base_model, "model before"), (run.final_model, "model after")):
                ax.plot(ff, np.abs(getattr(rider_responses(equivalent_linear_model(m), ff), q).value), label=label)
            ax.set_xscale("log")
            ax.set_xlabel("frequency [Hz]")
            ax.set_title(q.upper())
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "curves_before_after.png", dpi=110)
        plt.close(fig)
        files.append("curves_before_after.png")
    # Time series of the fitted effect's contribution
    k = keys[0]
    out_k = k.split(".")[1]
    n = int(5 * d.fs)
    sl = slice(hold.start, hold.start + n)
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(d.t[sl] - d.t[0], before.meas[out_k][sl], "k", lw=0.6, label="measured")
    ax.plot(d.t[sl] - d.t[0], before.pred[k][sl], lw=0.8, label="model before")
    ax.plot(d.t[sl] - d.t[0], after.pred[k][sl], lw=0.8, label="model after")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(k)
    ax.set_title("Fitted effect: " + (", ".join(r.effect.name for r in run.rounds) or "none"))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fitted_effect.png", dpi=110)
    plt.close(fig)
    files.append("fitted_effect.png")
    return files


def _markdown(res: dict[str, Any]) -> str:
    def fmt(x: Any) -> str:
        return "-" if x is None else f"{x:.4g}" if isinstance(x, float) else str(x)

    lines = [f"# Diagnosis of `{res['bag']}`", ""]
    if res.get("synthetic"):
        lines += ["**SYNTHETIC data** (the bag's metadata says so).", ""]
    lines += [f"Verdict: **{res['verdict']}**", "", "## Error before / after (held-out part, 0.5-20 Hz)", "",
              "| metric | before | after |", "|---|---|---|"]
    for k in ("seat_nrmse", "head_nrmse", "force_nrmse", "sth_eps", "am_eps"):
        lines.append(f"| {k} | {fmt(res['error_before'].get(k))} | {fmt(res['error_after'].get(k))} |")
    lines += ["", "## Effects added (forward selection)", ""]
    if not res["effects"]:
        lines.append("none")
    for e in res["effects"]:
        params = ", ".join(f"{k}={fmt(v)}" for k, v in e["parameters"].items())
        lines.append(f"- `{e['name']}` ({params}): held-out cost {e['holdout_cost_before']:.4g} -> "
                     f"{e['holdout_cost_after']:.4g}, BIC {e['bic_before']:.1f} -> {e['bic_after']:.1f}")
    lines += ["", "## Residual class by path", "", "| path | before | after |", "|---|---|---|"]
    for p, c in res["residual_class"]["before"].items():
        lines.append(f"| {p} | {c} | {res['residual_class']['after'].get(p, '-')} |")
    lines += ["", f"Augmented model: `{res['model']}` (load it with `--model`, or the node's `model` parameter).", ""]
    lines += [f"![{f}]({f})" for f in res.get("figures", [])]
    return "\n".join(lines) + "\n"
