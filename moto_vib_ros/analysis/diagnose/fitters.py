"""Candidate fits of the input, linear and source effects: the fit context (current model, its
predictions and cost), and one fitter per effect that the residual may call for."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy import interpolate, optimize, signal

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.residuals import (
    Predictions,
    RideData,
    Scorer,
    Split,
    measured,
    output_names,
    predict,
    road_inputs,
)
from moto_vib_ros.analysis.diagnose.result import Round, effect_parameters
from moto_vib_ros.analysis.diagnose.settings import BAND_HZ
from moto_vib_ros.dsp.sensor_filter import SensorFilter
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import mode_state_space, rider_chain
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import (
    Effect,
    EngineHarmonic,
    RiderMassScale,
    SensorClockRate,
    SensorGain,
    SensorLowpass,
    SensorTimeOffset,
    WheelbaseDelay,
)
from moto_vib_ros.model.realisation import InputTransform, equivalent_linear_model, linear_part


@dataclass
class Fit:
    effect: Effect
    cost_fit: float  # on the fit span of the training part
    equivalent: tuple[Effect, ...] = ()  # other forms of the same effect that fit as well (the same in the band)

    def same_in_band(self) -> list[dict[str, Any]]:
        """:attr:`equivalent` as a round's ``alternatives`` entries."""
        return [{"name": e.name, "parameters": effect_parameters(e), "same_in_band": True} for e in self.equivalent]


@dataclass
class Context:
    model: Model
    data: RideData
    split: Split
    scorer: Scorer
    meas: dict[str, np.ndarray]
    pred: Predictions  # of the current model on the whole grid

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


# Searches over band-passed signals run on every 4th sample (100 Hz): they hold nothing above 25 Hz to alias
# (a filter's analog response is exact on any grid); the candidate found is then costed on the full grid.
SCREEN_STEP = 4
SUB = slice(None, None, SCREEN_STEP)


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


def fit_wheelbase_delay(ctx: Context) -> Fit | None:
    d = ctx.data
    if not d.has_road or d.has_rear or InputTransform(ctx.model).delays_rear:
        return None
    stop, span = ctx.fit_stop, ctx.split.fit
    t = d.t[:stop]
    keys = [k for k in ctx.pred if k.path is Path.ROAD]
    lin = linear_part(ctx.model)
    names = output_names(lin)
    u = road_inputs(ctx.model, d, stop)
    rear_only = simulate(mode_state_space(lin, "road"), t, np.column_stack([np.zeros(stop), u[:, 0]]),
                         outputs=[names[k.output] for k in keys])
    base = {k: ctx.pred[k][:stop] - rear_only.y[:, i] for i, k in enumerate(keys)}
    meas_bp = {k: ctx.scorer.bp(ctx.meas[k.output][:stop])[span] for k in keys}
    rear_bp = [ctx.scorer.bp(rear_only.y[:, i]) for i in range(len(keys))]
    base_bp = {k: ctx.scorer.bp(base[k])[span] for k in keys}
    splines = [interpolate.CubicSpline(t, r) for r in rear_bp]

    def cost(tau: float) -> float:
        c = 0.0
        for i, k in enumerate(keys):
            p = base_bp[k] + splines[i](np.clip(d.rear_times(tau, span), t[0], None))
            c += float(np.mean((meas_bp[k] - p) ** 2) / np.mean(meas_bp[k] ** 2))
        return c

    tau, _ = _grid_then_refine(cost, 0.02, 1.5, 0.004)
    wb = round(tau * d.speed, 4) if d.speed else None
    eff = WheelbaseDelay(delay_s=round(tau, 5), wheelbase_m=wb)
    return Fit(eff, ctx.cost_of(ctx.model.with_effects(replace(eff, wheelbase_m=None))))


def fit_sensor_time_offsets(ctx: Context) -> list[Fit]:
    """One offset per stream, and one clock of offset and rate. A shifted stamp shifts a
    measured output, or (time invariance) the predictions of the paths the stream drives: both are time
    shifts of band-passed signals; a clock that drifts shifts them by ``offset + rate (t - t_mid)``, the
    middle of the fit span its reference (where offset and rate do not trade)."""
    d = ctx.data
    inputs = InputTransform(ctx.model)
    done, drifting = set(inputs.offsets(d.topics)), set(inputs.drifts(d.topics))
    span = ctx.split.fit
    t = d.t
    tt = t[span]
    bp_m = {k: ctx.scorer.bp(ctx.meas[k.output]) for k in ctx.pred}
    bp_p = {k: ctx.scorer.bp(v) for k, v in ctx.pred.items()}
    norm = {k: float(np.mean(bp_m[k][span] ** 2)) for k in ctx.pred}
    # Splines over the fit span and the search range around it only (a spline's end conditions reach a
    # few knots in; 0.35 s is 140 knots at 400 Hz): an hour's ride would otherwise hold 46 MB per spline.
    near = slice(max(span.start - int(0.35 * d.fs), 0), min(span.stop + int(0.35 * d.fs), t.size))
    spl_m = {k: interpolate.CubicSpline(t[near], v[near]) for k, v in bp_m.items()}
    spl_p = {k: interpolate.CubicSpline(t[near], v[near]) for k, v in bp_p.items()}
    fits = []
    t_mid = float(np.round(0.5 * (tt[0] + tt[-1]), 3))
    half = 0.5 * float(tt[-1] - tt[0])  # a rate fitted as the shift it gives at the span's ends [s]
    for topic in d.topics:
        if (topic in done and topic in drifting) or (topic == T.ROAD_FRONT and d.has_rear):
            continue  # with a measured rear the front's share would need its own run: skipped
        moves_meas = {k for k in ctx.pred if k.topic == topic}
        moves_pred = {k for k in ctx.pred if topic in k.path.drivers}
        if not moves_meas and not moves_pred:
            continue
        fixed = sum(float(np.mean((bp_m[k][span] - bp_p[k][span]) ** 2)) / norm[k]
                    for k in ctx.pred if k not in moves_meas | moves_pred)

        def cost(delta: float | np.ndarray, mm: set[Comparison] = moves_meas, mp: set[Comparison] = moves_pred,
                 fixed: float = fixed, sel: slice = slice(None)) -> float:
            c = fixed
            for k in mm | mp:
                m = spl_m[k](tt[sel] + delta) if k in mm else bp_m[k][span][sel]
                p = spl_p[k](tt[sel] + delta) if k in mp else bp_p[k][span][sel]
                c += float(np.mean((m - p) ** 2)) / norm[k]
            return c

        coarse, _ = _grid_then_refine(cost, -0.25, 0.25, 0.01)
        delta, _ = _grid_then_refine(cost, coarse - 0.01, coarse + 0.01, 0.001)
        if topic not in done:
            eff: Effect = SensorTimeOffset(topic, round(delta, 5))
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
        if topic not in drifting:
            simplex = [[delta, 0.0], [delta + 1e-3, 0.0], [delta, 1e-3]]
            res = optimize.minimize(lambda x, c=cost: c(x[0] + x[1] * (tt[SUB] - t_mid) / half, sel=SUB),
                                    np.array([delta, 0.0]),
                                    method="Nelder-Mead",
                                    options={"xatol": 1e-6, "fatol": 1e-12, "initial_simplex": simplex})
            eff = SensorClockRate(topic, round(float(res.x[0]), 6), round(float(res.x[1]) / half * 1e6, 3), t_mid)
            fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    return fits


GAIN_RANGE = (0.5, 2.0)  # sensor gains searched (SensorGain's bounds)
SENSORS = (T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)  # the measured outputs' sensors


def sensor_comparisons(ctx: Context, topics: tuple[str, ...], done: set[str]
                       ) -> list[tuple[str, set[Comparison], set[Comparison]]]:
    """``(topic, compared, driven)`` of each sensor in ``topics`` the ride has and ``done`` leaves: the
    comparisons measured by it, and those whose prediction it drives (the seat IMU of the rider path)."""
    out = []
    for topic in topics:
        if topic in done or not ctx.data.has(topic):
            continue
        mm = {k for k in ctx.pred if k.topic == topic}
        mp = {k for k in ctx.pred if k.path is Path.RIDER and topic == T.IMU_SEAT}
        if mm or mp:
            out.append((topic, mm, mp))
    return out


def fit_sensor_gains(ctx: Context) -> list[Fit]:
    """One gain per measured sensor (the IMUs and the force pad). A gain ``g`` divides the stream: the
    comparisons it is measured in are scaled by ``1 / g``, and the predictions of the paths it drives
    (the seat IMU of the rider path) too; the model is linear in its inputs and the band-pass commutes
    with a scale, so each candidate is one scalar search over the band-passed arrays, no integration."""
    d = ctx.data
    done = set(InputTransform(ctx.model).gains(d.topics))
    span = ctx.split.fit
    bp_m = {k: ctx.scorer.bp(ctx.meas[k.output])[span] for k in ctx.pred}
    bp_p = {k: ctx.scorer.bp(v)[span] for k, v in ctx.pred.items()}
    fits = []
    for topic, mm, mp in sensor_comparisons(ctx, SENSORS, done):

        def cost(log_g: float, mm: set[Comparison] = mm, mp: set[Comparison] = mp) -> float:
            g = math.exp(log_g)  # NRMSE^2 of each comparison, as Scorer.cost: normalised by its measurement
            c = 0.0
            for k in ctx.pred:
                m = bp_m[k] / g if k in mm else bp_m[k]
                p = bp_p[k] / g if k in mp else bp_p[k]
                c += float(np.mean((m - p) ** 2) / max(float(np.mean(m**2)), 1e-30))
            return c

        res = optimize.minimize_scalar(cost, bounds=tuple(math.log(x) for x in GAIN_RANGE), method="bounded",
                                       options={"xatol": 1e-5})
        eff = SensorGain(topic, round(math.exp(float(res.x)), 5))
        fits.append(Fit(eff, ctx.cost_of(ctx.model.with_effects(eff))))
    return fits


# the forms tried, simplest first: the DLPFs of MEMS IMUs and loggers' anti-alias filters (Bessel 1 = Butterworth 1)
LOWPASS_FORMS = (("butterworth", 1), ("butterworth", 2), ("bessel", 2), ("butterworth", 4), ("bessel", 4),
                 ("moving_average", 1))
LOWPASS_GRID_HZ = (2.0, 1000.0, 20)  # cutoffs searched first (log grid: from, to, points), then refined
LOWPASS_FORM_GAIN = 0.005  # a form later in LOWPASS_FORMS must lower the fit cost by 0.5 % to be taken


def fit_sensor_lowpasses(ctx: Context, topics: tuple[str, ...] = SENSORS) -> list[Fit]:
    """One low-pass per measured sensor. A filter on a compared stream passes the predictions compared with
    it through the filter; on the seat IMU it also divides the rider path's predictions (which it drives) by
    its response. Filtering commutes with the band-pass, so each candidate is a search over the band-passed
    predictions, no integration; the form (kind and order, :data:`LOWPASS_FORMS`) is the one that fits best."""
    d = ctx.data
    done = set(InputTransform(ctx.model).filtered(d.topics))
    stop, q = ctx.fit_stop, SCREEN_STEP
    span = slice(-(-ctx.split.fit.start // q), None)  # the fit span on the screening grid
    bp_m = {k: ctx.scorer.bp(ctx.meas[k.output][:stop])[::q][span] for k in ctx.pred}
    bp_p = {k: ctx.scorer.bp(v[:stop])[::q] for k, v in ctx.pred.items()}
    norm = {k: max(float(np.mean(m**2)), 1e-30) for k, m in bp_m.items()}
    fs = d.fs / q
    fits = []
    for topic, mm, mp in sensor_comparisons(ctx, topics, done):
        fixed = sum(float(np.mean((bp_m[k] - bp_p[k][span]) ** 2)) / norm[k] for k in ctx.pred
                    if k not in mm | mp)

        def cost(log_fc: float, form: tuple[str, int], mm: set[Comparison] = mm, mp: set[Comparison] = mp,
                 fixed: float = fixed) -> float:
            filt = SensorFilter(form[0], form[1], math.exp(log_fc))
            c = fixed
            for k in mm | mp:
                p = bp_p[k]
                p = filt.apply(p, fs) if k in mm else p
                p = filt.undo(p, fs) if k in mp else p
                c += float(np.mean((bp_m[k] - p[span]) ** 2)) / norm[k]
            return c

        forms: list[tuple[float, SensorLowpass]] = []
        grid = np.linspace(math.log(LOWPASS_GRID_HZ[0]), math.log(LOWPASS_GRID_HZ[1]), LOWPASS_GRID_HZ[2])
        for kind, order in LOWPASS_FORMS:
            vals = [cost(z, (kind, order)) for z in grid]
            i = int(np.argmin(vals))
            res = optimize.minimize_scalar(lambda z, f=(kind, order): cost(z, f), method="bounded",
                                           bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]),
                                           options={"xatol": 1e-3})  # 0.1 % of the cutoff: the fit refines it
            c, z = (float(res.fun), float(res.x)) if res.fun <= vals[i] else (vals[i], float(grid[i]))
            forms.append((c, SensorLowpass(topic, round(math.exp(z), 4), order, kind)))
        best = forms[0]
        for f in forms[1:]:
            if f[0] < best[0] * (1 - LOWPASS_FORM_GAIN):  # a later form must fit better, not as well
                best = f
        same = tuple(e for c, e in forms if e is not best[1] and c <= best[0] * (1 + LOWPASS_FORM_GAIN))
        fits.append(Fit(best[1], ctx.cost_of(ctx.model.with_effects(best[1])), same))
    return fits


def reform_lowpasses(context: Callable[[Model], Context], n0: int, model: Model, rounds: list[Round]) -> Model:
    """Each sensor low-pass added beside other effects in the form that fits best with them in the model: it
    was chosen before they explained their share, which its form may have taken up. Its cutoff is refitted
    with the rest after this (the joint refit); the forms the same in the band are said again."""
    added = list(model.effects[n0:])
    for i, e in enumerate(added):
        if not isinstance(e, SensorLowpass) or len(added) < 2:
            continue
        others = replace(model, effects=model.effects[:n0] + tuple(added[:i] + added[i + 1:]))
        fit = fit_sensor_lowpasses(context(others), (e.topic,))[0]
        added[i] = fit.effect
        for r in rounds:
            if r.effect.label == e.label:
                r.effect = fit.effect
                r.alternatives = [a for a in r.alternatives if not a.get("same_in_band")] + fit.same_in_band()
    return replace(model, effects=model.effects[:n0] + tuple(added))


def fit_rider_mass_scale(ctx: Context) -> Fit | None:
    if any(e.name == RiderMassScale.name for e in ctx.model.effects):
        return None

    def cost(s: float) -> float:
        return ctx.cost_of(ctx.model.with_effects(RiderMassScale(s)))

    res = optimize.minimize_scalar(cost, bounds=(0.5, 2.0), method="bounded", options={"xatol": 1e-3})
    return Fit(RiderMassScale(round(float(res.x), 4)), float(res.fun))


MAX_HARMONIC_PEAKS = 3  # the strongest narrowband peaks tried as engine harmonics


def fit_engine_harmonics(ctx: Context, peaks_hz: list[float]) -> list[Fit]:
    """Sinusoidal forces at motorcycle nodes, at the residual's narrowband peaks (road path)."""
    d = ctx.data
    if not d.has_road or not peaks_hz:
        return []
    lin = equivalent_linear_model(ctx.model)
    rider = set(rider_chain(lin)) | {lin.seat}
    keys = [k for k in ctx.pred if k.path is Path.ROAD]
    names = output_names(lin)
    span = ctx.split.fit  # 60 s at most: a frequency to 1e-3 Hz needs no more, and the grid search scans it
    tt = d.t[span]
    resid = {k: ctx.scorer.bp(ctx.meas[k.output] - ctx.pred[k])[span] for k in keys}
    w = {k: 1.0 / math.sqrt(np.mean(ctx.scorer.bp(ctx.meas[k.output])[span] ** 2)) for k in keys}
    fits: list[tuple[EngineHarmonic, Fit]] = []
    for node in (n for n in lin.node_names if n not in rider):
        vec = np.zeros(len(lin.nodes))
        vec[lin.node_index(node)] = 1.0
        ss = mode_state_space(lin, "road", [("h", vec)]).select_outputs([names[k.output] for k in keys])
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

        for f0 in peaks_hz[:MAX_HARMONIC_PEAKS]:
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
            fits.append((eff, Fit(eff, ctx.cost_of(ctx.model.with_effects(eff)))))
    # The engine hangs in the frame: prefer the chassis when another node fits no better than 2 %.
    best: dict[float, tuple[EngineHarmonic, Fit]] = {}
    for eff, fit in fits:
        key = round(eff.freq_hz, 1)
        cur = best.get(key)
        if cur is None or fit.cost_fit < cur[1].cost_fit * (0.98 if cur[0].node == "chassis" else 1.0) or (
                eff.node == "chassis" and fit.cost_fit < cur[1].cost_fit * 1.02):
            best[key] = (eff, fit)
    return [fit for _, fit in best.values()]


