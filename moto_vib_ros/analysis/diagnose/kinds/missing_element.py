"""An element the model lacks, as the diagnosis sees it: regressed to first order on the structural
dictionary's responses to a spring and a damper between two unjoined ends; a negative part is no element,
so the other part is fitted alone."""

from __future__ import annotations

import numpy as np

from moto_vib_ros.analysis.diagnose.context import Context
from moto_vib_ros.analysis.diagnose.dictionary import ElementResponses, StructuralResponses
from moto_vib_ros.analysis.diagnose.first_order import FirstOrder
from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model import Model
from moto_vib_ros.model.effects import Effect, MissingElement


def _screen(ctx: Context, lin: Model, regress: FirstOrder, sr: ElementResponses | StructuralResponses
            ) -> list[tuple[float, Effect]]:
    assert isinstance(sr, StructuralResponses)
    lower, upper = sr.target
    pair = (upper, lower) if lower in lin.input_names else (lower, upper)  # listed as elements are
    if any(e.name == MissingElement.name and str(e.target) == f"{pair[0]}-{pair[1]}" for e in ctx.model.effects):
        return []
    lsq = regress.of(sr.basis)
    coef, c = lsq(("e", "v"))
    if coef[0] < 0 or coef[1] < 0:  # a negative part is no element: the other part alone
        part = "e" if coef[0] >= coef[1] * 1e3 else "v"
        coef1, c = lsq((part,))
        if coef1[0] <= 0:
            return []
        coef = np.array([coef1[0], 0.0]) if part == "e" else np.array([0.0, coef1[0]])
    return [(c, MissingElement(pair, float(coef[0]) if coef[0] > 0 else None,
                               float(coef[1]) if coef[1] > 0 else None))]


KIND = Kind(MissingElement, "structure", hints={"stiffness": Hint(scale=1000.0), "damping": Hint(scale=50.0)},
            screens="pair", screen=_screen)
