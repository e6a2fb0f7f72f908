"""A stream's logger clock runs at the wrong rate: its stamps drift from the true sample time (``input`` stage).

A crystal is specified to tens of ppm, and a logger that is never synchronised drifts: 200 ppm is 12 ms a
minute. Its stamps are ``offset_s`` late at the stamp ``since_s`` and run ``rate_ppm`` fast (> 0: they gain
on the true time): ``stamp - true = offset_s + rate_ppm 1e-6 (true - since_s)``. A constant offset is the
simpler :class:`~.sensor_time_offset.SensorTimeOffset`; this one is the linear clock model of one stream.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from moto_vib_ros.model.effects.base import Effect, Parameter, Stage


@dataclass(frozen=True)
class SensorClockRate(Effect):
    """``topic``'s stamps are ``offset_s`` late at stamp ``since_s`` and gain ``rate_ppm`` on the true time."""

    name: ClassVar[str] = "sensor_clock_rate"
    stage: ClassVar[Stage] = Stage.INPUT
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "offset_s": Parameter("s", -60.0, 60.0, "an offset in s"),
        "rate_ppm": Parameter("ppm", -10_000.0, 10_000.0, "a clock rate error in ppm", null=0.0),
        "since_s": Parameter("s", -1e12, 1e12, "the stamp [s] at which the offset is offset_s", free=False),
    }
    topic: str
    offset_s: float
    rate_ppm: float
    since_s: float

    @property
    def target(self) -> str:
        return self.topic

    def stamp_offset_s(self, topic: str) -> float:
        return self.offset_s if topic == self.topic else 0.0

    def stamp_drift(self, topic: str) -> tuple[float, float] | None:
        return (self.rate_ppm * 1e-6, self.since_s) if topic == self.topic and self.rate_ppm else None
