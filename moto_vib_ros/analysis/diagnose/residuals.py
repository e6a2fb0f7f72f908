"""Residual by path: the model run on the ride's measured inputs, streams aligned by ``header.stamp`` on
one grid, and the band-passed NRMSE of each comparison (road -> seat, head, force with the full model;
measured seat -> head, force with the rider chain, ``imu_seat``)."""

from __future__ import annotations

import functools
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.polynomial.polynomial import polyval
from scipy import interpolate, signal

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.alignment import AlignedRide, AlignmentError
from moto_vib_ros.analysis.diagnose.comparisons import MEASURED, Comparison, Path
from moto_vib_ros.analysis.diagnose.settings import (
    ANALYSIS_RATE_HZ,
    BAND_HZ,
    FIT_SPAN_S,
    INTEGRATION_SUBSTEPS,
    MODEL_OUTPUT,
    OUTPUTS,
    TRAIN_FRACTION,
    WARMUP_S,
    DiagnosisError,
)
from moto_vib_ros.dsp.zero_phase import ZeroPhaseFilter
from moto_vib_ros.dynamics.nonlinear import simulate_model
from moto_vib_ros.dynamics.statespace import across_seat_ends
from moto_vib_ros.model import Model
from moto_vib_ros.model.realisation import InputTransform, linear_part
from moto_vib_ros.model.regimes import regimes
from moto_vib_ros.recording.dataset import Ride

SCORER_CACHE_BYTES = 128 << 20  # band-passed measurements and predictions kept: a context of an hour is 8 x 11.5 MB
PREDICT_CHUNK = 1 << 15  # grid samples (82 s at 400 Hz) integrated at a time on the finer grid
INPUT_TOPICS = (T.ROAD_FRONT, T.ROAD_REAR, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)


@functools.lru_cache(maxsize=8)
def band_filter(fs: float) -> ZeroPhaseFilter:
    """The scorer's zero-phase 0.5-20 Hz band-pass at ``fs`` [Hz] (Butterworth order 4), designed once per rate."""
    return ZeroPhaseFilter(signal.butter(4, BAND_HZ, btype="bandpass", fs=fs, output="sos"))


def band_response(f: np.ndarray, fs: float) -> np.ndarray:
    """The complex response ``H`` of one pass of the scorer's band-pass at ``f`` [Hz]: the product of its
    sections' ``B(z^-1) / A(z^-1)``, as :func:`scipy.signal.sosfreqz` evaluates it (bit for bit), without its
    per-call overhead."""
    zm1 = np.exp(-1j * (2 * np.pi * np.asarray(f, float) / fs))
    h = np.ones(zm1.shape, complex)
    for row in band_filter(float(fs)).sos:
        h *= polyval(zm1, row[:3], tensor=False) / polyval(zm1, row[3:], tensor=False)
    return h


def band_power_gain(f: np.ndarray, fs: float) -> np.ndarray:
    """The power gain of the scorer's band-pass at ``f`` [Hz]: ``|H|^4``, the filter run forward and back
    (what a white PSD of one unit keeps in a band-passed residual's power, per Hz)."""
    return np.abs(band_response(f, fs)) ** 4


def bandpass(x: np.ndarray, fs: float) -> np.ndarray:
    """Zero-phase 0.5-20 Hz band-pass (Butterworth order 4, forward and back: ``sosfiltfilt``)."""
    return band_filter(fs)(x)


class RideData(AlignedRide):
    """The ride on the analysis grid (the shared aligner), and which comparisons it allows."""

    def __init__(self, ride: Ride, fs: float = ANALYSIS_RATE_HZ) -> None:
        try:
            super().__init__(ride, fs, INPUT_TOPICS, min_overlap_s=30.0, margin_s=0.3)  # margin: stamp offsets
        except AlignmentError as exc:
            raise DiagnosisError(str(exc)) from None
        self.has_road = T.ROAD_FRONT in self.topics
        self.has_rear = T.ROAD_REAR in self.topics
        self.measured = [k for k in OUTPUTS if MEASURED[k] in self.topics]
        if not self.measured:
            raise DiagnosisError(f"{ride.path}: no measured output; expected /imu/seat, /imu/head or /seat/force")
        if not self.has_road and "seat" not in self.measured:
            raise DiagnosisError(f"{ride.path}: no model input; expected /road/front or /imu/seat")


def head(x: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` samples of ``x``: ``x`` itself when that is all of it (so its band-pass is reused)."""
    return x if x.size == n else x[:n]


def span_len(span: slice) -> int:
    return int(span.stop - span.start)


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


Predictions = dict[Comparison, np.ndarray]  # the dynamic prediction of each comparison on the grid


def output_names(model: Model) -> dict[str, str]:
    """``{'seat': 'acc.<seat node>', 'head': 'acc.<head node>', 'force': 'seat_force'}``."""
    return {k: v.format(seat=model.seat, head=model.head) for k, v in MODEL_OUTPUT.items()}


def road_inputs(model: Model, data: RideData, stop: int, substeps: int = 1, begin: int = 0) -> np.ndarray:
    """(N, 2) road displacements of the model's inputs on ``t[begin:stop]`` (at ``substeps`` x the grid's
    rate, :meth:`~moto_vib_ros.analysis.alignment.AlignedRide.grid`): rear measured, or the front through
    the model's input stage (delayed by its wheelbase, or the same instant)."""
    inputs = InputTransform(model)
    span = slice(begin, stop)
    front = data.true(T.ROAD_FRONT, inputs, span, substeps)
    if data.has_rear:
        rear = data.true(T.ROAD_REAR, inputs, span, substeps)
    else:
        tau = inputs.rear_delay(data.speed) or 0.0  # the spline evaluates the delayed front exactly
        rear = (inputs.true_values(T.ROAD_FRONT, data.delayed(T.ROAD_FRONT, inputs.stamp_offset(T.ROAD_FRONT), tau,
                                                              span, substeps, inputs.drift(T.ROAD_FRONT)))
                if tau else front)
    return np.column_stack([front, rear])


def _integrated(model: Model, data: RideData, stop: int, realisation: str, outputs: list[str],
                ends: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The model's ``outputs`` on ``t[:stop]``, integrated at INTEGRATION_SUBSTEPS x the grid's rate on the
    inputs' own splines, in chunks of PREDICT_CHUNK grid samples, each started from the last one's final state
    (an element law seeing the inputs' slope there as uninterrupted): the fine grid of an hour's ride is never
    held whole. ``ends``: on the
    rider path, the motion of the nodes joined to the rider across the seat on the grid (:func:`across_seat_drive`)."""
    n = INTEGRATION_SUBSTEPS
    inputs = InputTransform(model)
    ends_spline = None if ends is None else interpolate.CubicSpline(data.t[:stop], ends[:stop], axis=0)

    def drive(span: slice) -> np.ndarray:
        if realisation == "road":
            return road_inputs(model, data, span.stop, n, span.start)
        seat = data.true(T.IMU_SEAT, inputs, span, n)
        if ends_spline is None:
            return seat
        return np.column_stack([seat, ends_spline(data.grid(span, n))])

    parts: list[np.ndarray] = []
    x0: str | np.ndarray = "rest"
    before: np.ndarray | None = None
    a = 0
    while True:
        b = min(a + PREDICT_CHUNK, stop - 1)
        span = slice(a, b + 1)  # chunks share their end samples: the next starts from this one's final state
        u = drive(span)
        res = simulate_model(model, data.grid(span, n), u, outputs, realisation=realisation, x0=x0,
                             uniform_grid=True, ride_start_s=data.ride_start, u_before=before)
        parts.append(np.array(res.y[::n] if a == 0 else res.y[n::n]))  # a copy: the view held the fine grid
        if b >= stop - 1:
            break
        x0, a, before = res.final_state, b, u[-2]
    y = np.vstack(parts)
    return {name: y[:, i] for i, name in enumerate(res.output_names)}


def across_seat_names(model: Model) -> tuple[list[str], list[tuple[str, str | None]]]:
    """Road-path outputs the rider path takes for the nodes joined to the rider across the seat, and how each
    of its inputs is made of them: ``acc.<node>``, then ``vel``, ``disp`` of the node less the seat's (the
    inputs of :func:`~moto_vib_ros.dynamics.statespace.prescribed_motion_state_space` after the seat's)."""
    lin = linear_part(regimes(model)[0].model)  # every regime has the same nodes
    ends = across_seat_ends(lin)
    if not ends:
        return [], []
    columns: list[tuple[str, str | None]] = [(f"acc.{e}", None) for e in ends]
    columns += [(f"{q}.{e}", f"{q}.{lin.seat}") for q in ("vel", "disp") for e in ends]
    names = sorted({n for pair in columns for n in pair if n is not None})
    return names, columns


def across_seat_drive(model: Model, data: RideData, stop: int, road: dict[str, np.ndarray] | None = None
                      ) -> np.ndarray | None:
    """(N, 3k) the motion of the nodes joined to the rider across the seat (:func:`across_seat_names`),
    predicted on the road path: the rider path takes it beside the measured seat (no sensor measures it).
    ``None`` when the model has none; ``road``: the road path's outputs already integrated, if they hold it."""
    names, columns = across_seat_names(model)
    if not names:
        return None
    if not data.has_road:
        ends = ", ".join(across_seat_ends(linear_part(regimes(model)[0].model)))
        raise DiagnosisError(f"the model joins the rider to {ends} across the seat: the rider path needs that "
                             "motion, predicted from the road, and this ride has no /road/front")
    if road is None or any(k not in road for k in names):
        road = _integrated(model, data, stop, "road", names)
    return np.column_stack([road[a][:stop] - (road[b][:stop] if b else 0.0) for a, b in columns])


def predict(model: Model, data: RideData, stop: int | None = None, paths: Sequence[Path] = (Path.ROAD, Path.RIDER)
            ) -> Predictions:
    """Dynamic predictions of every available comparison on ``data.t[:stop]``."""
    stop = data.t.size if stop is None else stop
    out: Predictions = {}
    names = output_names(model)
    rider = Path.RIDER in paths and "seat" in data.measured and bool({"head", "force"} & set(data.measured))
    ends = across_seat_names(model)[0] if rider else []
    road: dict[str, np.ndarray] | None = None
    if Path.ROAD in paths and data.has_road:
        road = _integrated(model, data, stop, "road", list(dict.fromkeys([names[k] for k in OUTPUTS] + ends)))
        for k in OUTPUTS:
            if k in data.measured:
                out[Comparison(Path.ROAD, k)] = road[names[k]]
    if rider:
        keys = [k for k in ("head", "force") if k in data.measured]
        res = _integrated(model, data, stop, "imu_seat", [names[k] for k in keys],
                          across_seat_drive(model, data, stop, road))
        for k in keys:
            out[Comparison(Path.RIDER, k)] = res[names[k]]
    return as_compared(model, data, out)


def driving_topics(data: RideData, path: Path) -> tuple[str, ...]:
    """The measured streams that drive a path's prediction."""
    return tuple(tp for tp in path.drivers if tp in data.topics)


def as_compared(model: Model, data: RideData, pred: Predictions) -> Predictions:
    """The predictions as the compared sensors read them, the driving sensors' filters divided out (the
    model's sensor low-pass filters; ``pred`` itself without any)."""
    inputs = InputTransform(model)
    if not inputs.filtered(data.topics):
        return pred
    out = {}
    for key, p in pred.items():
        try:
            out[key] = inputs.as_compared(p, data.fs, key.topic, driving_topics(data, key.path))
        except ValueError as exc:
            raise DiagnosisError(str(exc)) from None
    return out


def measured(model: Model, data: RideData, stop: int | None = None) -> dict[str, np.ndarray]:
    inputs = InputTransform(model)
    span = slice(0, data.t.size if stop is None else stop)
    return {k: data.true(MEASURED[k], inputs, span) for k in data.measured}


class Scorer:
    """Band-passed NRMSE of predictions against measurements over index ranges."""

    def __init__(self, data: RideData) -> None:
        self.data = data
        self._bp: OrderedDict[int, tuple[weakref.ref, np.ndarray]] = OrderedDict()
        self._bp_bytes = 0

    def bp(self, x: np.ndarray) -> np.ndarray:
        """:func:`bandpass` of ``x``, remembered while ``x`` lives and among the last SCORER_CACHE_BYTES used:
        a context's measurements and predictions are scored many times (the arrays are never changed in
        place), and an hour's band-pass costs 25 ms to make again but 11.5 MB to keep."""
        key = id(x)
        hit = self._bp.get(key)
        if hit is not None and hit[0]() is x:
            self._bp.move_to_end(key)
            return hit[1]
        y = bandpass(x, self.data.fs)
        self._forget(key)
        me = weakref.ref(self)  # not self: a callback holding the scorer would keep it, and its ride, in a cycle

        def gone(_ref: weakref.ref, key: int = key) -> None:
            if (scorer := me()) is not None:
                scorer._forget(key)

        self._bp[key] = (weakref.ref(x, gone), y)
        self._bp_bytes += y.nbytes
        while self._bp_bytes > SCORER_CACHE_BYTES and len(self._bp) > 1:
            self._forget(next(iter(self._bp)))
        return y

    def _forget(self, key: int) -> None:
        hit = self._bp.pop(key, None)
        if hit is not None:
            self._bp_bytes -= hit[1].nbytes

    def nrmse(self, meas: dict[str, np.ndarray], pred: Predictions, span: slice) -> dict[Comparison, float]:
        out = {}
        for key, p in pred.items():
            m = self.bp(head(meas[key.output], p.size))[span]
            r = m - self.bp(p)[span]
            out[key] = float(np.sqrt(np.mean(r**2) / max(np.mean(m**2), 1e-30)))
        return out

    def cost(self, meas: dict[str, np.ndarray], pred: Predictions, span: slice) -> float:
        return float(sum(v**2 for v in self.nrmse(meas, pred, span).values()))


