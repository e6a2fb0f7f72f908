"""A stream's sensor reads the true value through its own low-pass filter (``input`` stage).

A MEMS IMU's digital low-pass (DLPF), its sample averaging, or a logger's anti-alias filter, as it is
configured: kind (Butterworth, Bessel or a moving average), order, -3 dB cutoff (a moving average over
``T`` seconds: 0.4429 / T). In the band it is a group delay (about sqrt(2) / (2 pi fc)
for a second-order Butterworth) and a loss of magnitude towards the cutoff, on that one stream: it is not
a clock offset (which keeps the magnitude) and not damping (which acts through the body).

The realisation (:class:`~moto_vib_ros.model.realisation.InputTransform`) applies it once, where it
belongs: a compared stream's prediction is passed through the filter before it is compared; a driving
stream is not inverted in time (an inverse low-pass amplifies the sensor's noise without bound): the
predictions it drives are divided by the filter's response in the frequency domain, which is exact in the
analysis band (:meth:`~moto_vib_ros.dsp.sensor_filter.SensorFilter.undo`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from moto_vib_ros.dsp.sensor_filter import FILTER_KINDS, MAX_ORDER, SensorFilter
from moto_vib_ros.model.effects.base import Effect, EffectConfigError, ModelNames, Parameter, Stage


@dataclass(frozen=True)
class SensorLowpass(Effect):
    """``topic`` reads the true value through a ``kind`` low-pass of ``order`` with -3 dB at ``cutoff_hz``."""

    name: ClassVar[str] = "sensor_lowpass"
    stage: ClassVar[Stage] = Stage.INPUT
    PARAMETERS: ClassVar[dict[str, Parameter]] = {
        "cutoff_hz": Parameter("Hz", 1.0, 2000.0, "a -3 dB cutoff > 0"),
    }
    OWN_FIELDS: ClassVar[tuple[str, ...]] = ("order", "kind")
    topic: str
    cutoff_hz: float
    order: int = 2
    kind: str = "butterworth"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str, source: str, names: ModelNames) -> Effect:
        order, kind = data.get("order", 2), data.get("kind", "butterworth")
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= MAX_ORDER:
            raise EffectConfigError(f"{source}: field '{where}.order': got {order!r}, expected an integer "
                                    f"from 1 to {MAX_ORDER}")
        if kind not in FILTER_KINDS:
            raise EffectConfigError(f"{source}: field '{where}.kind': got {kind!r}, expected one of "
                                    f"{', '.join(FILTER_KINDS)}")
        return super().from_dict(data, where, source, names)

    @property
    def target(self) -> str:
        return self.topic

    @property
    def filter(self) -> SensorFilter:
        return SensorFilter(self.kind, int(self.order), float(self.cutoff_hz))

    def stream_filter(self, topic: str) -> SensorFilter | None:
        return self.filter if topic == self.topic else None
