"""Dry friction in parallel with an element: fork bushings, seals, a suspension seat's guides (``element`` stage)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import REFERENCE_VELOCITY_M_S, ElementEffect, Parameter

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model

COULOMB_V_MIN = 1e-3  # m/s, the transition velocity of a model file that sets none
FRICTION_MIN_STEP_S = 1.0 / 8000.0  # the finest sub-step friction asks of the integrator


@dataclass(frozen=True)
class CoulombFriction(ElementEffect):
    """Friction ``force_n tanh((de/dt) / transition_m_s)``: a Coulomb force ``force_n`` whose sign changes
    over the transition velocity (the pre-sliding width of the smooth-sign friction models; Pennestri et
    al. 2016 review them). The integrator's sub-step is at most ``v_t m / F`` (``m`` the lighter end), so the
    law's slope ``F / v_t`` cannot make a step overshoot; where that would be finer than 1/8000 s, the sign
    is integrated over the wider ``F h / m``."""

    name: ClassVar[str] = "coulomb_friction"
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "force_n": Parameter("N", 0.0, 1e5, "a force amplitude >= 0 N", null=0.0),
        "transition_m_s": Parameter("m/s", 1e-4, 0.1, "a transition velocity > 0 m/s"),
    }
    force_n: float
    transition_m_s: float = COULOMB_V_MIN

    def element_law(self, stiffness: float, damping: float, min_mass: float, h: float
                    ) -> Callable[[float, float], float]:
        terms = self.law_terms(stiffness, damping, min_mass, h)
        f, vs = terms["f"], terms["vs"]
        return lambda e, v: f * math.tanh(v / vs)

    def law_terms(self, stiffness: float, damping: float, min_mass: float, h: float) -> dict[str, float]:
        return {"f": self.force_n, "vs": max(self.transition_m_s, self.force_n * h / min_mass)}

    def stable_step_s(self, stiffness: float, damping: float, min_mass: float) -> float:
        if self.force_n <= 0.0:
            return math.inf
        return max(FRICTION_MIN_STEP_S, self.transition_m_s * min_mass / self.force_n)

    def linearise(self, model: Model) -> tuple[Model, str]:
        # describing function of F sign(v) at velocity amplitude V: viscous 4 F / (pi V)
        extra = 4.0 * self.force_n / (math.pi * REFERENCE_VELOCITY_M_S)
        c = model.element(self.element).damping + extra
        return model.with_element(self.element, damping=c), (
            f"coulomb_friction on {self.element}: +{extra:g} N s/m equivalent viscous damping (describing "
            f"function at {REFERENCE_VELOCITY_M_S:g} m/s velocity amplitude)")
