"""A spring that stiffens with deflection: bump rubbers, compressed foam (``element`` stage)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import REFERENCE_DEFLECTION_M, ElementEffect, Parameter

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class ProgressiveStiffness(ElementEffect):
    """Spring force ``k e (1 + (e / d0_m)^2)``; extra tension ``g = k e^3 / d0^2``."""

    name: ClassVar[str] = "progressive_stiffness"
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "d0_m": Parameter("m", 1e-5, 10.0, "a reference deflection > 0 m"),
    }
    d0_m: float

    def element_law(self, stiffness: float, damping: float, min_mass: float, h: float
                    ) -> Callable[[float, float], float]:
        kp = self.law_terms(stiffness, damping, min_mass, h)["k3"]
        return lambda e, v: kp * e * e * e

    def law_terms(self, stiffness: float, damping: float, min_mass: float, h: float) -> dict[str, float]:
        return {"k3": stiffness / (self.d0_m * self.d0_m)}

    def stable_step_s(self, stiffness: float, damping: float, min_mass: float) -> float:
        # tangent stiffness 3 k (e/d0)^2 is 12 k at e = 2 d0; the held force lags h/2: a quarter radian
        return 0.25 / math.sqrt(12.0 * stiffness / min_mass) if stiffness > 0 else math.inf

    def linearise(self, model: Model) -> tuple[Model, str]:
        # describing function of k e (1 + (e/d0)^2) at amplitude X: k (1 + 3/4 (X/d0)^2)
        k = model.element(self.element).stiffness * (1.0 + 0.75 * (REFERENCE_DEFLECTION_M / self.d0_m) ** 2)
        return model.with_element(self.element, stiffness=k), (
            f"progressive_stiffness on {self.element}: stiffness {k:g} N/m (describing function at "
            f"{REFERENCE_DEFLECTION_M * 1e3:g} mm deflection amplitude)")
