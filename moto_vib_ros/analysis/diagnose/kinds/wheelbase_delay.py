"""A wheelbase delay as the diagnosis sees it: one delay of the rear road behind the front, searched over
the band-passed rear-only response (the model is linear in the rear input, so no integration per delay);
the wheelbase follows from the delay and the ride's speed."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import interpolate

from moto_vib_ros.analysis.diagnose.comparisons import Path
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.kinds.searches import SUB, grid_then_refine
from moto_vib_ros.analysis.diagnose.residuals import output_names, road_inputs
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import mode_state_space
from moto_vib_ros.model.effects import Effect, WheelbaseDelay
from moto_vib_ros.model.realisation import InputTransform, linear_part

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal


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

    def cost(tau: float, sel: slice = slice(None)) -> float:
        c = 0.0
        for i, k in enumerate(keys):
            p = base_bp[k][sel] + splines[i](np.clip(d.rear_times(tau, span)[sel], t[0], None))
            c += float(np.mean((meas_bp[k][sel] - p) ** 2) / np.mean(meas_bp[k][sel] ** 2))
        return c

    # the 371 delays of the grid ranked on the screening grid, the best refined on every sample
    tau, _ = grid_then_refine(cost, 0.02, 1.5, 0.004, screen=lambda x: cost(x, SUB))
    wb = round(tau * d.speed, 4) if d.speed else None
    eff = WheelbaseDelay(delay_s=round(tau, 5), wheelbase_m=wb)
    return Fit(eff, ctx.cost_of(ctx.model.with_effects(replace(eff, wheelbase_m=None))))


def _propose(p: Proposal) -> list[Fit]:
    p.progress("wheelbase delay")
    f = fit_wheelbase_delay(p.ctx)
    return [f] if f else []


def _fitted_form(effect: Effect) -> Effect:
    return replace(effect, wheelbase_m=None)  # the wheelbase follows from the fitted delay and the speed


def _with_fitted(effect: Effect, fitted: Effect, speed_m_s: float | None) -> Effect:
    assert isinstance(effect, WheelbaseDelay) and isinstance(fitted, WheelbaseDelay)
    wb = round(fitted.delay_s * speed_m_s, 4) if effect.wheelbase_m is not None and speed_m_s else None
    return replace(fitted, wheelbase_m=wb)


def _derived_intervals(effect: Effect, intervals: Mapping[str, Sequence[float]], speed_m_s: float | None
                       ) -> dict[str, list[float]]:
    assert isinstance(effect, WheelbaseDelay)
    if effect.wheelbase_m is None or not speed_m_s or "delay_s" not in intervals:
        return {}
    return {"wheelbase_m": [float(f"{x * speed_m_s:.6g}") for x in intervals["delay_s"]]}


KIND = Kind(WheelbaseDelay, "input stage", hints={"delay_s": Hint(scale=0.1)}, propose=_propose,
            fitted_form=_fitted_form, with_fitted=_with_fitted, derived_intervals=_derived_intervals)
