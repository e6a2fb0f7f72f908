"""A node's mass changed, as the diagnosis sees it: regressed to first order on the structural dictionary's
response to the node's absolute acceleration (the inertia force ``-dm a``), the factor fitted in log space."""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.settings import MIN_FACTOR
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, MassChange


def _screen(ctx: Context, lin: Model, regress: FirstOrder, sr: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(sr, StructuralResponses)
    node = str(sr.target)
    if any(e.name == MassChange.name and e.target == node for e in ctx.model.effects):
        return []
    coef, c = regress.of(sr.basis)(("a",))
    factor = 1 - coef[0] / lin.masses[lin.node_index(node)]  # the inertia force is -dm a
    return [(c, MassChange(node, float(factor)))] if factor > MIN_FACTOR else []


KIND = Kind(MassChange, "structure", hints={"factor": Hint(log=True)}, screens="mass", screen=_screen)
