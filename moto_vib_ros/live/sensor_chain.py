"""The model's sensor low-pass filters in the live residual.

A compared stream's filter acts on the prediction compared with it; a driving stream's filter cannot be
undone causally (an inverse low-pass is unstable or amplifies the noise without bound), so the live
residual compares the measurement through the driving sensor's filter instead: the model is linear in its
drive, so ``F_drive(measured) - F_compared(predicted)`` is the residual of the true streams seen through
both filters (exact for a linear model, with nothing amplified). Each filter runs at its stream's own
rate, read off its first stamps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.sensor_filter import SensorFilter, StreamingFilter
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model.realisation import InputTransform

__all__ = ["FilterChain", "LiveSensorChain"]

OUTPUTS = ("seat", "head", "force")
COMPARED = {T.IMU_SEAT: "seat", T.IMU_HEAD: "head", T.SEAT_FORCE: "force"}
RATE_SAMPLES = 16  # stamps whose median interval sets a stream's rate


class FilterChain:
    """Filters in series on one stream, designed once its rate is known (before that, values pass through)."""

    def __init__(self, filters: Sequence[SensorFilter]) -> None:
        self.filters = tuple(filters)
        self._stamps: list[float] = []
        self._steps: list[StreamingFilter] | None = None

    def reset(self) -> None:
        for s in self._steps or ():
            s.reset()

    def _design(self, stamps: Sequence[float]) -> None:
        self._stamps.extend(stamps)
        if len(self._stamps) > RATE_SAMPLES:
            dt = float(np.median(np.diff(self._stamps)))
            if dt > 0:
                self._steps = [StreamingFilter(f, 1.0 / dt) for f in self.filters]
            else:
                self._stamps.clear()

    def __call__(self, stamp: float, value: float) -> float:
        if self._steps is None:
            self._design([stamp])
            return value
        for s in self._steps:
            value = s(value)
        return value

    def block(self, stamps: np.ndarray, values: np.ndarray) -> np.ndarray:
        if self._steps is None:
            self._design(stamps.tolist())
            return values
        for s in self._steps:
            values = s.block(values)
        return values


class LiveSensorChain:
    """Per output (``seat``, ``head``, ``force``): the filter of its prediction and of its measurement."""

    def __init__(self, compared: Mapping[str, Sequence[SensorFilter]], driving: Sequence[SensorFilter]) -> None:
        self.predicted = {k: FilterChain(f) for k, f in compared.items() if f}
        self.measured = {k: FilterChain(driving) for k in OUTPUTS} if driving else {}

    @classmethod
    def of(cls, inputs: InputTransform, primary: str, secondary: str | None) -> LiveSensorChain:
        """The filters of a model's input stage, for a pipeline driven by ``primary`` (and ``secondary``)."""
        driving = inputs.filters(primary)
        if secondary is not None and inputs.filters(secondary) != driving:
            raise MotoVibError(f"the model's sensor filters on {primary} and {secondary} differ; expected one "
                               "filter on both driving streams")
        return cls({k: inputs.filters(t) for t, k in COMPARED.items()}, driving)

    def predictions(self, t: float, values: tuple[float, float, float]) -> tuple[float, ...]:
        """``(seat, head, force)`` predicted at ``t`` as the compared sensors read them."""
        c = self.predicted
        if not c:
            return values
        return tuple(c[k](t, v) if k in c else v for k, v in zip(OUTPUTS, values, strict=True))

    def prediction_block(self, t: np.ndarray, values: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        c = self.predicted
        if not c:
            return values
        return tuple(c[k].block(t, v) if k in c else v for k, v in zip(OUTPUTS, values, strict=True))

    def measurement(self, key: str, t: float, value: float) -> float:
        """A measured sample of output ``key`` through the driving sensor's filter."""
        c = self.measured.get(key)
        return value if c is None else c(t, value)

    def reset_predicted(self) -> None:
        for c in self.predicted.values():
            c.reset()

    def reset(self) -> None:
        self.reset_predicted()
        for c in self.measured.values():
            c.reset()
