"""The rear tyre meets the road profile the front tyre met a wheelbase earlier (``input`` stage)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage

MIN_SPEED_M_S = 0.5  # below this the wheelbase / speed delay is meaningless (standstill); delay_s holds


@dataclass(frozen=True)
class WheelbaseDelay(Effect):
    """Rear road = front road ``delay_s`` earlier; ``wheelbase_m / speed`` when a speed is known."""

    name: ClassVar[str] = "wheelbase_delay"
    stage: ClassVar[Stage] = Stage.INPUT
    ONCE: ClassVar[bool] = True
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "delay_s": Parameter("s", 0.0, 10.0, "a delay >= 0 s", null=0.0),
        "wheelbase_m": Parameter("m", 0.05, 10.0, "a wheelbase > 0 m", free=False),
    }
    delay_s: float
    wheelbase_m: float | None = None

    def rear_delay_s(self, speed_m_s: float | None) -> float:
        if self.wheelbase_m is not None and speed_m_s is not None and speed_m_s > MIN_SPEED_M_S:
            return self.wheelbase_m / speed_m_s
        return self.delay_s
