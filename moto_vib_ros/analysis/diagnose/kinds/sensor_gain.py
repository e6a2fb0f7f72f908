"""A sensor's calibration error as the diagnosis sees it: one gain per measured stream, a scalar search over
the band-passed measurements and predictions it scales (the model is linear in its inputs)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy import optimize

from moto_vib_ros.analysis.diagnose.comparisons import Comparison
from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.kinds.searches import SENSORS, sensor_comparisons
from moto_vib_ros.model.effects import SensorGain
from moto_vib_ros.model.realisation import InputTransform

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal

GAIN_RANGE = (0.5, 2.0)  # sensor gains searched (SensorGain's bounds)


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


def _propose(p: Proposal) -> list[Fit]:
    p.progress("sensor gains")
    return fit_sensor_gains(p.ctx)


KIND = Kind(SensorGain, "sensors", hints={"gain": Hint(log=True)}, propose=_propose)
