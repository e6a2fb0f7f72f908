"""An existing element whose stiffness and/or damping differ from the model's: a worn or re-set shock, a
softer seat foam, a stiffer tyre at another pressure (``linear`` stage)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class ElementChange(Effect):
    """``element``'s stiffness times ``stiffness_factor`` and/or its damping times ``damping_factor``.

    A factor left out (None) is the model's value: the selection decides which of ``k``, ``c`` or both
    changed, and only those are fitted.
    """

    name: ClassVar[str] = "element_change"
    stage: ClassVar[Stage] = Stage.LINEAR
    OPTIONAL_PARTS: ClassVar[bool] = True
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "stiffness_factor": Parameter("-", 0.01, 100.0, "a stiffness factor > 0", null=1.0),
        "damping_factor": Parameter("-", 0.01, 100.0, "a damping factor > 0", null=1.0),
    }
    element: str
    stiffness_factor: float | None = None
    damping_factor: float | None = None

    @property
    def target(self) -> str:
        return self.element

    def apply_linear(self, model: Model) -> Model:
        el = model.element(self.element)
        return model.with_element(
            self.element,
            stiffness=None if self.stiffness_factor is None else el.stiffness * self.stiffness_factor,
            damping=None if self.damping_factor is None else el.damping * self.damping_factor)

