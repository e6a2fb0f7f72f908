"""A damper with different compression and rebound coefficients (``element`` stage)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import ElementEffect, Parameter

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model

C_MAX = 1e7  # N s/m, far above any vehicle or body damper


@dataclass(frozen=True)
class AsymmetricDamping(ElementEffect):
    """Damping ``c_compression`` when ``de/dt < 0``, ``c_rebound`` when ``de/dt > 0`` [N s/m].

    Extra tension beyond the netlist's ``c``: ``g = (c_dir - c) de/dt``.
    """

    name: ClassVar[str] = "asymmetric_damping"
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "c_compression": Parameter("N s/m", 0.0, C_MAX, "a damping >= 0 N s/m"),
        "c_rebound": Parameter("N s/m", 0.0, C_MAX, "a damping >= 0 N s/m"),
    }
    c_compression: float
    c_rebound: float

    def element_law(self, stiffness: float, damping: float, min_mass: float, h: float
                    ) -> Callable[[float, float], float]:
        terms = self.law_terms(stiffness, damping, min_mass, h)
        dc, dr = terms["c_neg"], terms["c_pos"]
        return lambda e, v: (dc if v < 0 else dr) * v

    def law_terms(self, stiffness: float, damping: float, min_mass: float, h: float) -> dict[str, float]:
        return {"c_neg": self.c_compression - damping, "c_pos": self.c_rebound - damping}

    def stable_step_s(self, stiffness: float, damping: float, min_mass: float) -> float:
        # the extra damping cannot overshoot: h dc / m = 1, half the predictor-corrector's limit of 2
        extra = max(abs(self.c_compression - damping), abs(self.c_rebound - damping))
        return min_mass / extra if extra > 0 else float("inf")

    def linearise(self, model: Model) -> tuple[Model, str]:
        # describing function of a bilinear damper: the mean coefficient, at any amplitude
        c = 0.5 * (self.c_compression + self.c_rebound)
        return model.with_element(self.element, damping=c), (
            f"asymmetric_damping on {self.element}: mean damping {c:g} N s/m (describing function, exact at "
            "any amplitude)")
