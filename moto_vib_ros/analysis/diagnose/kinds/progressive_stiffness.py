"""Progressive stiffness as the diagnosis sees it: screened to first order on an element's cubed
elongation, the reference deflection fitted in log space."""

from __future__ import annotations

import math

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, ProgressiveStiffness


def _screen(ctx: Context, lin: Model, regress: FirstOrder, er: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(er, ElementResponses)
    coef, c = regress.of(er.basis)(["e3"])
    el = lin.element(er.element)
    if coef[0] > 0 and el.stiffness > 0:
        return [(c, ProgressiveStiffness(er.element, float(math.sqrt(el.stiffness / coef[0]))))]
    return []


KIND = Kind(ProgressiveStiffness, "element laws", hints={"d0_m": Hint(log=True)}, screens="element", screen=_screen)
