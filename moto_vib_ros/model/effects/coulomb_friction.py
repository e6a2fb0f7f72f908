"""Dry friction in parallel with an element: fork bushings, seals (``element`` stage)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import REFERENCE_VELOCITY_M_S, ElementEffect, Parameter

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model

COULOMB_V_MIN = 1e-3  # m/s, smallest regularisation velocity of the smooth sign


@dataclass(frozen=True)
class CoulombFriction(ElementEffect):
    """Friction ``force_n sign(de/dt)``, integrated as ``F tanh((de/dt) / v_s)``: a smooth sign with
    ``v_s`` the larger of 1 mm/s and ``F h / m`` (``m`` the lighter end), so it cannot overshoot in a step."""

    name: ClassVar[str] = "coulomb_friction"
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "force_n": Parameter("N", 0.0, 1e5, "a force amplitude >= 0 N", null=0.0, fit_scale=5.0),
    }
    force_n: float

    def element_law(self, stiffness: float, damping: float, min_mass: float, h: float
                    ) -> Callable[[float, float], float]:
        terms = self.law_terms(stiffness, damping, min_mass, h)
        f, vs = terms["f"], terms["vs"]
        return lambda e, v: f * math.tanh(v / vs)

    def law_terms(self, stiffness: float, damping: float, min_mass: float, h: float) -> dict[str, float]:
        return {"f": self.force_n, "vs": max(COULOMB_V_MIN, self.force_n * h / min_mass)}

    def linearise(self, model: Model) -> tuple[Model, str]:
        # describing function of F sign(v) at velocity amplitude V: viscous 4 F / (pi V)
        extra = 4.0 * self.force_n / (math.pi * REFERENCE_VELOCITY_M_S)
        c = model.element(self.element).damping + extra
        return model.with_element(self.element, damping=c), (
            f"coulomb_friction on {self.element}: +{extra:g} N s/m equivalent viscous damping (describing "
            f"function at {REFERENCE_VELOCITY_M_S:g} m/s velocity amplitude)")
