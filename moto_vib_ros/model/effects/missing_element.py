"""A spring-damper the model lacks, between two nodes or a node and a road input that no element joins:
a frame's flex path, a rider's grip, a second seat support (``linear`` stage)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

from moto_vib_ros.model.effects.base import Effect, EffectConfigError, ModelNames, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model

K_MAX, C_MAX = 1e8, 1e6  # N/m, N s/m: far above any body or vehicle element


@dataclass(frozen=True)
class MissingElement(Effect):
    """A linear spring ``stiffness`` [N/m] in parallel with a damper ``damping`` [N s/m], ``between`` a node
    and a node or road input (listed as a model element is). A part left out (None) is absent."""

    name: ClassVar[str] = "missing_element"
    stage: ClassVar[Stage] = Stage.LINEAR
    OWN_FIELDS: ClassVar[tuple[str, ...]] = ("between",)
    OPTIONAL_PARTS: ClassVar[bool] = True
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "stiffness": Parameter("N/m", 0.0, K_MAX, "a stiffness >= 0 N/m", null=0.0),
        "damping": Parameter("N s/m", 0.0, C_MAX, "a damping >= 0 N s/m", null=0.0),
    }
    between: tuple[str, str]
    stiffness: float | None = None
    damping: float | None = None

    @property
    def target(self) -> str:
        return f"{self.between[0]}-{self.between[1]}"

    @property
    def element_name(self) -> str:
        """The name of the element this effect adds to the netlist."""
        return f"added_{self.between[0]}_{self.between[1]}"

    def parameters(self) -> dict[str, Any]:
        out = super().parameters()
        out["between"] = list(self.between)  # YAML lists, as the model's own elements
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str, source: str, names: ModelNames) -> Effect:
        from moto_vib_ros.model.keys import short

        between = data.get("between")
        ends = list(names.nodes) + list(names.inputs)
        if (not isinstance(between, (list, tuple)) or len(between) != 2 or between[0] not in names.nodes
                or between[1] not in ends or between[0] == between[1]):
            raise EffectConfigError(f"{source}: field '{where}.between': got {short(between)}, expected "
                                    f"[node, node or road input] of two different ends ({', '.join(ends)})")
        if frozenset(between) in {frozenset(p) for p in names.joined}:
            raise EffectConfigError(f"{source}: field '{where}.between': {between[0]} and {between[1]} are already "
                                    "joined by an element; expected two ends no element joins (element_change "
                                    "changes an existing one)")
        return super().from_dict({**data, "between": (str(between[0]), str(between[1]))}, where, source, names)

    def apply_linear(self, model: Model) -> Model:
        from moto_vib_ros.model.netlist import Element

        el = Element(self.element_name, *self.between, self.stiffness or 0.0, self.damping or 0.0)
        return replace(model, elements=(*model.elements, el))
