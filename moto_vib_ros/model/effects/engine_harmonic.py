"""An exogenous sinusoidal force at a node, e.g. the engine's imbalance at its firing order (``source``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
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
        "freq_hz": Parameter("Hz", 0.0, 1e4, "a frequency > 0 Hz", open_low=True, fit_scale=1.0),
        "force_n": Parameter("N", 0.0, 1e5, "a force amplitude >= 0 N", null=0.0, fit_scale=1.0),
        "phase_rad": Parameter("rad", -1e3, 1e3, "a phase in rad", fit_scale=1.0, circular=True),
    }
    node: str
    freq_hz: float
    force_n: float
    phase_rad: float = 0.0

    @property
    def target(self) -> str:
        return self.node

    FREQ_STEP_HZ: ClassVar[float] = 1e-2  # the fit-space unit of frequency

    def to_fit_space(self, t_ref: float = 0.0) -> tuple[np.ndarray, Callable[[np.ndarray], Effect]]:
        # (frequency change, force, phase at t_ref): the phase at stamp 0 moves by 2 pi df t_ref ~ 1e10 df
        f0, scale = self.freq_hz, max(self.force_n, 1.0)
        z0 = np.array([0.0, self.force_n / scale, self.phase_rad + 2 * math.pi * f0 * t_ref])

        def build(z: np.ndarray) -> Effect:
            f = f0 + float(z[0]) * self.FREQ_STEP_HZ
            phase = float(np.mod(float(z[2]) - 2 * math.pi * f * t_ref, 2 * math.pi))
            return replace(self, freq_hz=f, force_n=max(float(z[1]) * scale, 0.0), phase_rad=phase)

        return z0, build

    def phase_per_freq(self, t_ref: float) -> float:
        """d(phase_rad)/d(freq_hz) [rad/Hz] at fixed phase at ``t_ref`` (for the phase's interval)."""
        return -2 * math.pi * t_ref

    def node_force(self, t: np.ndarray | float) -> np.ndarray | float:
        return self.force_n * np.sin(2 * math.pi * self.freq_hz * np.asarray(t) + self.phase_rad)

    def force(self, t: np.ndarray | float) -> np.ndarray | float:
        return self.node_force(t)

    def linearise(self, model: Model) -> tuple[Model, str]:
        # exogenous: it adds a response at its frequency but changes no transfer function
        return model, (f"engine_harmonic at {self.node} ({self.freq_hz:g} Hz, {self.force_n:g} N): an exogenous "
                       "force, not part of a transfer function; left out of the curves")
