"""A body the model lacks, hung from one node on a spring-damper: a top box, a tank bag, panniers, a pillion's
mass on its own compliance (``linear`` stage: a node and an element added to the netlist)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class AttachedMass(Effect):
    """``mass_kg`` on a mount of natural frequency ``frequency_hz`` and damping ratio ``damping_ratio`` (with
    the host held still) on ``node``: mount stiffness ``k = m (2 pi f)^2`` [N/m], damping ``c = 2 zeta m 2 pi
    f`` [N s/m]. The host feels the dynamic mass ``m (c s + k) / (m s^2 + c s + k)`` (den Hartog's absorber):
    ``m`` below ``f``, amplified near it, vanishing above; a rigid mount (f far above the band) is a
    :mod:`.mass_change` of the host, the simpler explanation."""

    name: ClassVar[str] = "attached_mass"
    stage: ClassVar[Stage] = Stage.LINEAR
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "mass_kg": Parameter("kg", 0.0, 1000.0, "a mass >= 0 kg", null=0.0),
        "frequency_hz": Parameter("Hz", 0.1, 200.0, "a mount frequency > 0 Hz"),
        "damping_ratio": Parameter("-", 1e-3, 5.0, "a damping ratio > 0"),
    }
    node: str
    mass_kg: float
    frequency_hz: float
    damping_ratio: float

    @property
    def target(self) -> str:
        return self.node

    @property
    def body_name(self) -> str:
        """The node this effect adds to the netlist."""
        return f"body_on_{self.node}"

    @property
    def stiffness(self) -> float:
        return self.mass_kg * (2 * math.pi * self.frequency_hz) ** 2

    @property
    def damping(self) -> float:
        return 2 * self.damping_ratio * self.mass_kg * 2 * math.pi * self.frequency_hz

    def apply_linear(self, model: Model) -> Model:
        from moto_vib_ros.model.netlist import Element, Node

        if self.mass_kg <= 0.0:  # no body: a zero-mass node would make M singular
            return model
        name, i = self.body_name, 2
        while name in model.node_names:  # a second body on the same node
            name, i = f"{self.body_name}_{i}", i + 1
        body = Node(name, self.mass_kg)
        mount = Element(f"mount_{name}", self.node, name, self.stiffness, self.damping)
        # a body carried by the rider (a backpack) is the rider's: its inertia reaches the seat pad (eq. 14)
        rider = (*model.rider, name) if self.node in model.rider else model.rider
        return replace(model, nodes=(*model.nodes, body), elements=(*model.elements, mount), rider=rider)
