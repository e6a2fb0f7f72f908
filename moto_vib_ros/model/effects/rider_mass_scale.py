"""A heavier or lighter rider of the same build: every rider segment's mass scaled (``linear`` stage)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class RiderMassScale(Effect):
    """Every rider segment's mass times ``scale``."""

    name: ClassVar[str] = "rider_mass_scale"
    stage: ClassVar[Stage] = Stage.LINEAR
    ONCE: ClassVar[bool] = True
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "scale": Parameter("-", 0.1, 10.0, "a mass scale > 0", null=1.0),
    }
    scale: float

    def apply_linear(self, model: Model) -> Model:
        nodes = tuple(replace(n, mass=n.mass * self.scale) if n.name in model.rider else n for n in model.nodes)
        return replace(model, nodes=nodes)
