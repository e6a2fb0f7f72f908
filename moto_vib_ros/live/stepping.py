"""The model's integration over a live ride: one stepper per regime, switched as the ride's time passes.

A model whose effects change during the ride (:mod:`moto_vib_ros.model.regimes`) counts their moments from
the ride's first sample of any input (as offline, from the ride's first sample), which a confirmed time jump
(a looped replay) starts again. A change acts
as offline (:func:`~moto_vib_ros.dynamics.nonlinear.simulate_model`): the first sample at or after its moment
is stepped and published by the regime before, whose state there starts the next regime.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from moto_vib_ros.dynamics.nonlinear import REALISATIONS, EffectRealisation, EffectStepper
from moto_vib_ros.dynamics.simulate import StreamingSimulator
from moto_vib_ros.dynamics.statespace import StateSpace, mode_state_space
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.effects import Stage
from moto_vib_ros.model.netlist import Model
from moto_vib_ros.model.realisation import linear_part
from moto_vib_ros.model.regimes import Regime, regimes

__all__ = ["RideStepping"]

Stepper = StreamingSimulator | EffectStepper


class RideStepping:
    """The stepper of the regime the ride is in; ``outputs`` of each step as the pipeline names them."""

    def __init__(self, model: Model, mode: str, outputs: Sequence[str]) -> None:
        self.parts: tuple[Regime, ...] = regimes(model)
        self.realisation = mode if mode in REALISATIONS else None
        if self.realisation is None and any(e.stage in (Stage.ELEMENT, Stage.SOURCE)
                                            for part in self.parts for e in part.model.effects):
            raise MotoVibError("imu_axles mode: element effects and engine harmonics are integrated in the road and "
                               "imu_seat modes only; expected a model without them for imu_axles")
        self.outputs = list(outputs)
        self._ss = [mode_state_space(linear_part(p.model), mode) for p in self.parts]
        self._feedback = [self.realisation is not None
                          and not EffectRealisation(p.model, self.realisation, self.outputs).is_linear
                          for p in self.parts]
        self.ride_start: float | None = None
        self.index = 0
        self.stepper: Stepper = self._new(0)

    def _new(self, index: int) -> Stepper:
        if self._feedback[index]:
            return EffectStepper(self.parts[index].model, self.realisation or "road", self.outputs)
        return StreamingSimulator(self._ss[index], outputs=self.outputs)

    @property
    def state_space(self) -> StateSpace:
        """The linear realisation of the regime the ride is in (its element laws' loop aside)."""
        return self._ss[self.index]

    @property
    def timed(self) -> bool:
        return len(self.parts) > 1

    def restart(self) -> None:
        """From rest at the next driving sample (after a gap), in the regime of that sample's time."""
        self.stepper = self._new(self.index)

    def new_ride(self) -> None:
        """A ride that starts again (a confirmed time jump): its next input sample is the new start."""
        self.ride_start = None
        self.index = 0
        self.stepper = self._new(0)

    def saw(self, stamp: float) -> None:
        """A sample of any input at ``stamp`` [s]: the ride's first sets its start."""
        if self.ride_start is None:
            self.ride_start = stamp

    def begin(self, t: float) -> None:
        """Before the stepper's reset at ``t`` [s]: the ride's start when none is set, and the regime of ``t``."""
        if self.ride_start is None:
            self.ride_start = t
        index = self.index_at(t)
        if index != self.index:
            self.index = index
            self.stepper = self._new(index)

    def index_at(self, t: float) -> int:
        elapsed = t - (t if self.ride_start is None else self.ride_start)
        return max(i for i, p in enumerate(self.parts) if p.start_s <= elapsed or i == 0)

    @property
    def next_change(self) -> float | None:
        """The stamp [s] of the next regime's start, None in the last regime."""
        if self.index + 1 >= len(self.parts) or self.ride_start is None:
            return None
        return self.ride_start + self.parts[self.index + 1].start_s

    def diagnostics(self) -> dict[str, dict[str, object]]:
        """The regime the ride is in, for the node's diagnostics (nothing when the model has one)."""
        if not self.timed:
            return {}
        part = self.parts[self.index]
        return {"regime": {"index": self.index, "from_s": part.start_s,
                           "effects": [e.label for e in part.model.effects]}}

    def switch(self, t: float, u: Sequence[float] | np.ndarray) -> None:
        """Carry the state at ``t`` (just stepped, and published by the regime before) into ``t``'s regime."""
        x = np.array(self.stepper.state, copy=True)
        self.index = self.index_at(t)
        self.stepper = self._new(self.index)
        self.stepper.reset(t, u, x0=x)
