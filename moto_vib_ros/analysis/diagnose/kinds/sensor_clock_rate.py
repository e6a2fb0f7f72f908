"""A logger clock of the wrong rate as the diagnosis sees it: an offset and a rate, each scaled to its own
order (a rate of tens of ppm); its candidates come from the time-offset search
(:mod:`.sensor_time_offset`), which starts it at the constant offset found."""

from __future__ import annotations

from moto_vib_ros.analysis.diagnose.kinds.base import Hint, Kind
from moto_vib_ros.model.effects import SensorClockRate

KIND = Kind(SensorClockRate, "sensors", hints={"offset_s": Hint(scale=0.01), "rate_ppm": Hint(scale=10.0)},
            proposed_by="sensor_time_offset")
