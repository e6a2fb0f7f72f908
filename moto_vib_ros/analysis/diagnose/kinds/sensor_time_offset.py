"""A stream's stamps late by a constant, or by a clock that runs at the wrong rate, as the diagnosis sees
them: both are time shifts of band-passed signals, searched over splines of the fit span; the clock's
search starts at the offset's, so this kind proposes both (:mod:`.sensor_clock_rate` holds the clock's
scaling)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from scipy import interpolate, optimize

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.kinds.searches import SUB, grid_then_refine
from moto_vib_ros.model.effects import Effect, SensorClockRate, SensorTimeOffset
from moto_vib_ros.model.realisation import InputTransform

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal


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

        # the coarse search only places the fine one: ranked and refined on the screening grid
        coarse, _ = grid_then_refine(lambda x, c=cost: c(x, sel=SUB), -0.25, 0.25, 0.01)
        delta, _ = grid_then_refine(cost, coarse - 0.01, coarse + 0.01, 0.001)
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


def _propose(p: Proposal) -> list[Fit]:
    p.progress("sensor time offsets")
    return fit_sensor_time_offsets(p.ctx)


def _below_resolution(effect: Effect, sample_period_s: Mapping[str, float]) -> bool:
    # a tenth of the stream's sample period: below it the stamps' own quantisation and jitter rule
    assert isinstance(effect, SensorTimeOffset)
    return abs(effect.offset_s) < 0.1 * sample_period_s.get(effect.topic, 0.0)


KIND = Kind(SensorTimeOffset, "sensors", hints={"offset_s": Hint(scale=0.01)}, propose=_propose,
            below_resolution=_below_resolution)
