"""Coulomb friction as the diagnosis sees it: screened to first order on the sign of an element's velocity,
its transition started at the basis's own width or where seals slide, if that is narrower."""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import CoulombFriction, Effect

TRANSITION_FIT_START_M_S = 3e-3  # where a fit starts the transition: seals and bushings slide within 1-10 mm/s


def _screen(ctx: Context, lin: Model, regress: FirstOrder, er: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(er, ElementResponses)
    coef, c = regress.of(er.basis)(["sign"])
    if coef[0] > 0:
        return [(c, CoulombFriction(er.element, float(coef[0]), max(er.v_scale, TRANSITION_FIT_START_M_S)))]
    return []


KIND = Kind(CoulombFriction, "element laws", hints={"force_n": Hint(scale=5.0), "transition_m_s": Hint(log=True)},
            screens="element", screen=_screen)
