"""An element's stiffness and damping changed, as the diagnosis sees it: regressed to first order on the
element dictionary's elongation and rate responses (the same Born responses the element laws use), each
factor fitted in log space; a part whose interval holds 1 is left out."""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.analysis.diagnose.settings import MIN_FACTOR
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, ElementChange


def _screen(ctx: Context, lin: Model, regress: FirstOrder, er: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(er, ElementResponses)
    if er.element not in {e.name for e in ctx.model.elements} or any(  # an added element is not changed again
            e.name == ElementChange.name and e.target == er.element for e in ctx.model.effects):
        return []
    el = lin.element(er.element)
    coef, c = regress.of(er.basis)(("e", "v"))
    fk = 1 + coef[0] / el.stiffness if el.stiffness > 0 else 1.0
    fc = 1 + coef[1] / el.damping if el.damping > 0 else 1.0
    return [(c, ElementChange(er.element, float(fk), float(fc)))] if fk > MIN_FACTOR and fc > MIN_FACTOR else []


KIND = Kind(ElementChange, "structure", hints={"stiffness_factor": Hint(log=True), "damping_factor": Hint(log=True)},
            screens="element", screen=_screen)
