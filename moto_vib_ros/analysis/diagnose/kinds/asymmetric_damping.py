"""Asymmetric damping as the diagnosis sees it: screened to first order on an element's velocity and its
positive part (compression and rebound damping), and not resolved while the two are equal within their
intervals."""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind, NullContrast
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import AsymmetricDamping, Effect


def _screen(ctx: Context, lin: Model, regress: FirstOrder, er: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(er, ElementResponses)
    coef, c = regress.of(er.basis)(["v", "vpos"])
    el = lin.element(er.element)
    cc, cr = el.damping + coef[0], el.damping + coef[0] + coef[1]
    return [(c, AsymmetricDamping(er.element, float(cc), float(cr)))] if cc >= 0 and cr >= 0 else []


KIND = Kind(AsymmetricDamping, "element laws",
            hints={"c_compression": Hint(scale=50.0), "c_rebound": Hint(scale=50.0)},
            null_contrasts=(NullContrast({"c_rebound": 1.0, "c_compression": -1.0}, 0.0,
                                         "rebound equals compression: a linear damping change"),),
            screens="element", screen=_screen)
