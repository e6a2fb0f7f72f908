"""The rear tyre meets the road profile the front tyre met a wheelbase earlier (``input`` stage)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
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
        "delay_s": Parameter("s", 0.0, 10.0, "a delay >= 0 s", null=0.0, fit_scale=0.1),
        "wheelbase_m": Parameter("m", 0.05, 10.0, "a wheelbase > 0 m", fitted=False),
    }
    delay_s: float
    wheelbase_m: float | None = None

    def fitted_form(self) -> Effect:
        return replace(self, wheelbase_m=None)  # the wheelbase follows from the fitted delay and the speed

    def with_fitted(self, fitted: Effect, speed_m_s: float | None) -> Effect:
        assert isinstance(fitted, WheelbaseDelay)
        wb = round(fitted.delay_s * speed_m_s, 4) if self.wheelbase_m is not None and speed_m_s else None
        return replace(fitted, wheelbase_m=wb)

    def derived_intervals(self, intervals: Mapping[str, Sequence[float]], speed_m_s: float | None
                          ) -> dict[str, list[float]]:
        if self.wheelbase_m is None or not speed_m_s or "delay_s" not in intervals:
            return {}
        return {"wheelbase_m": [float(f"{x * speed_m_s:.6g}") for x in intervals["delay_s"]]}

    def rear_delay_s(self, speed_m_s: float | None) -> float:
        if self.wheelbase_m is not None and speed_m_s is not None and speed_m_s > MIN_SPEED_M_S:
            return self.wheelbase_m / speed_m_s
        return self.delay_s
