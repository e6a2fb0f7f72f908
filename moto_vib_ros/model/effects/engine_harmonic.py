"""An exogenous sinusoidal force at a node, e.g. the engine's imbalance at its firing order (``source``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

if TYPE_CHECKING:
    from moto_vib_ros.model.netlist import Model


@dataclass(frozen=True)
class EngineHarmonic(Effect):
    """Force ``force_n sin(2 pi freq_hz t + phase_rad)`` at ``node``.

    ``t`` is the stamp time in seconds (since the epoch), so ``freq_hz`` must keep its full precision.
    """

    name: ClassVar[str] = "engine_harmonic"
    stage: ClassVar[Stage] = Stage.SOURCE
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "freq_hz": Parameter("Hz", 0.0, 1e4, "a frequency > 0 Hz", open_low=True),
        "force_n": Parameter("N", 0.0, 1e5, "a force amplitude >= 0 N", null=0.0),
        "phase_rad": Parameter("rad", -1e3, 1e3, "a phase in rad", circular=True),
    }
    node: str
    freq_hz: float
    force_n: float
    phase_rad: float = 0.0

    @property
    def target(self) -> str:
        return self.node

    def node_force(self, t: np.ndarray | float) -> np.ndarray | float:
        return self.force_n * np.sin(2 * math.pi * self.freq_hz * np.asarray(t) + self.phase_rad)

    def force(self, t: np.ndarray | float) -> np.ndarray | float:
        return self.node_force(t)

    def linearise(self, model: Model) -> tuple[Model, str]:
        # exogenous: it adds a response at its frequency but changes no transfer function
        return model, (f"engine_harmonic at {self.node} ({self.freq_hz:g} Hz, {self.force_n:g} N): an exogenous "
                       "force, not part of a transfer function; left out of the curves")
