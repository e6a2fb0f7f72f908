"""A stream's sensor reads ``gain`` times the true value: a calibration (sensitivity) error (``input`` stage).

A MEMS accelerometer's sensitivity is specified to a few percent, a load cell's to its calibration; the
error scales everything the sensor reads, gravity included. The realisation divides the stream by the
gain before anything uses it, so it acts once on every comparison that uses the stream: a seat IMU that
reads high scales road -> seat by ``gain`` and, as the drive of the rider path, seat -> head and
seat -> force by ``1 / gain``; a physical change acts through the body instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage


@dataclass(frozen=True)
class SensorGain(Effect):
    """``topic`` reads ``gain`` times the true value (true = reading / gain)."""

    name: ClassVar[str] = "sensor_gain"
    stage: ClassVar[Stage] = Stage.INPUT
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "gain": Parameter("-", 0.5, 2.0, "a sensor gain > 0 (reading / true value)", null=1.0),
    }
    topic: str
    gain: float

    @property
    def target(self) -> str:
        return self.topic

    def stream_gain(self, topic: str) -> float:
        return self.gain if topic == self.topic else 1.0
