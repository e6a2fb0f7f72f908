"""A stream's stamps run ``offset_s`` late against the true sample time (``input`` stage)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage


@dataclass(frozen=True)
class SensorTimeOffset(Effect):
    """``topic``'s stamps are ``offset_s`` later than the true sample time (true = stamp - offset)."""

    name: ClassVar[str] = "sensor_time_offset"
    stage: ClassVar[Stage] = Stage.INPUT
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "offset_s": Parameter("s", -60.0, 60.0, "an offset in s", null=0.0),
    }
    topic: str
    offset_s: float

    @property
    def target(self) -> str:
        return self.topic

    def stamp_offset_s(self, topic: str) -> float:
        return self.offset_s if topic == self.topic else 0.0
