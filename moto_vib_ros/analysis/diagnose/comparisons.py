"""What a diagnosis compares: one measured output against the prediction of one path of the model.

>>> c = Comparison(Path.RIDER, "head")
>>> str(c), c.path.realisation, c.topic
('rider.head', 'imu_seat', '/imu/head')
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from moto_vib_ros import topics as T

__all__ = ["MEASURED", "Comparison", "Path"]

MEASURED = {"seat": T.IMU_SEAT, "head": T.IMU_HEAD, "force": T.SEAT_FORCE}  # output -> the stream measuring it


class Path(str, Enum):
    """Which measured input drives a prediction."""

    ROAD = "road"  # the full model, driven by the measured road
    RIDER = "rider"  # the rider chain, driven by the measured seat

    @property
    def realisation(self) -> str:
        """The model's realisation for this path (:data:`moto_vib_ros.dynamics.nonlinear.REALISATIONS`)."""
        return "road" if self is Path.ROAD else "imu_seat"

    @property
    def drivers(self) -> tuple[str, ...]:
        """The streams that may drive this path (the rear road only where it was measured)."""
        return (T.ROAD_FRONT, T.ROAD_REAR) if self is Path.ROAD else (T.IMU_SEAT,)


@dataclass(frozen=True)
class Comparison:
    """A measured output (``seat``, ``head`` or ``force``) against the prediction of a path."""

    path: Path
    output: str

    def __post_init__(self) -> None:
        if self.output not in MEASURED:
            raise ValueError(f"unknown output {self.output!r}; expected one of {', '.join(MEASURED)}")

    def __str__(self) -> str:
        return f"{self.path.value}.{self.output}"

    @property
    def topic(self) -> str:
        """The stream that measures the output."""
        return MEASURED[self.output]

    @classmethod
    def parse(cls, text: str) -> Comparison:
        """``'road.seat'`` -> ``Comparison(Path.ROAD, 'seat')`` (the names of the reports)."""
        path, _, output = text.partition(".")
        return cls(Path(path), output)
