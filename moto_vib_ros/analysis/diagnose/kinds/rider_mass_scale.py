"""The rider's mass as the diagnosis sees it: one scale of every rider segment, a bounded scalar search of
the integrated cost."""

from __future__ import annotations

from typing import TYPE_CHECKING

from scipy import optimize

from moto_vib_ros.analysis.diagnose.context import Context, Fit
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model.effects import RiderMassScale

if TYPE_CHECKING:
    from moto_vib_ros.analysis.diagnose.stages import Proposal


def fit_rider_mass_scale(ctx: Context) -> Fit | None:
    if any(e.name == RiderMassScale.name for e in ctx.model.effects):
        return None

    def cost(s: float) -> float:
        return ctx.cost_of(ctx.model.with_effects(RiderMassScale(s)))

    res = optimize.minimize_scalar(cost, bounds=(0.5, 2.0), method="bounded", options={"xatol": 1e-3})
    return Fit(RiderMassScale(round(float(res.x), 4)), float(res.fun))


def _propose(p: Proposal) -> list[Fit]:
    p.progress("rider mass")
    f = fit_rider_mass_scale(p.ctx)
    return [f] if f else []


KIND = Kind(RiderMassScale, "rider's body", hints={"scale": Hint(log=True)}, propose=_propose)
