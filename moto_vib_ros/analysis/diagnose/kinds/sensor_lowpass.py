"""A sensor's own low-pass (a MEMS IMU's DLPF, a logger's anti-alias filter) as the diagnosis sees it: per
measured stream, the form and cutoff that fit best, searched over the band-passed predictions it filters."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import optimize

from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.kinds.searches import SCREEN_STEP, SENSORS, sensor_comparisons
from moto_vib_ros.analysis.diagnose.result import Round
from moto_vib_ros.dsp.sensor_filter import SensorFilter
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, SensorLowpass
from moto_vib_ros.model.realisation import InputTransform

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal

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


def _propose(p: Proposal) -> list[Fit]:
    p.progress("sensor low-pass filters")
    return fit_sensor_lowpasses(p.ctx)


def _below_resolution(effect: Effect, sample_period_s: Mapping[str, float]) -> bool:
    # its delay under a tenth of the stream's sample period: the stamps' own quantisation rules there
    assert isinstance(effect, SensorLowpass)
    return effect.filter.group_delay_s(0.0) < 0.1 * sample_period_s.get(effect.topic, 0.0)


KIND = Kind(SensorLowpass, "sensors", hints={"cutoff_hz": Hint(log=True)}, propose=_propose,
            below_resolution=_below_resolution)
