"""One node's mass differs from the model: a rider segment, luggage on the chassis, another wheel
(``linear`` stage; beside :mod:`.rider_mass_scale`, which scales the whole rider)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class MassChange(Effect):
    """``node``'s mass times ``factor``."""

    name: ClassVar[str] = "mass_change"
    stage: ClassVar[Stage] = Stage.LINEAR
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "factor": Parameter("-", 0.1, 10.0, "a mass factor > 0", null=1.0),
    }
    node: str
    factor: float

    @property
    def target(self) -> str:
        return self.node

    def apply_linear(self, model: Model) -> Model:
        return model.with_mass(self.node, model.masses[model.node_index(self.node)] * self.factor)
