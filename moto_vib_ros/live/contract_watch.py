"""The live twin of :mod:`~moto_vib_ros.dsp.plausibility`: each measured vibration stream checked against
the topic contract over consecutive windows of its own stamps, so /diagnostics says when an IMU is in g,
has gravity removed, switches unit mid-ride, is sampled too slowly for the model's band, or is constant.

Each window of :data:`~moto_vib_ros.dsp.plausibility.LEVEL_WINDOW_S` is judged by the offline rules
(:func:`~moto_vib_ros.dsp.plausibility.stream_findings`) on the samples the node's gate would accept; a
window whose level differs from the stream's first known level is a mid-ride change. A finding stands
until a window is clean again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from moto_vib_ros.dsp.conditioning import reject_values, topic_limits
from moto_vib_ros.dsp.plausibility import (
    IMU_TOPICS,
    LEVEL_WINDOW_S,
    MODEL_BAND_TOP_HZ,
    VIBRATION_TOPICS,
    Finding,
    imu_level,
    stream_findings,
)

__all__ = ["ContractWatch"]


@dataclass
class _Window:
    t: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    first_level: str | None = None
    first_level_at: float = 0.0
    changed_at: float | None = None  # stamp of the first window of another level (while it lasts)


class ContractWatch:
    """Windowed contract findings per vibration topic: :meth:`add` samples, read :meth:`findings`.

    Examples
    --------
    >>> w = ContractWatch()
    >>> for k in range(4000):  # 10 s at 400 Hz of an IMU in g
    ...     w.add("/imu/seat", k / 400, 1.0 + 0.05 * np.sin(k / 10))
    >>> w.findings()["/imu/seat"].kind
    'level'
    """

    def __init__(self, band_top_hz: float = MODEL_BAND_TOP_HZ, window_s: float = LEVEL_WINDOW_S) -> None:
        self.band_top_hz = float(band_top_hz)
        self.window_s = float(window_s)
        self._windows = {topic: _Window() for topic in VIBRATION_TOPICS}
        self._current: dict[str, Finding] = {}
        self.windows_checked = 0

    def add(self, topic: str, stamp: float, value: float) -> None:
        """One sample (stamp [s], the contract scalar) of ``topic``; other topics are ignored."""
        w = self._windows.get(topic)
        if w is None:
            return
        if w.t and (stamp < w.t[0] or stamp - w.t[0] >= self.window_s):
            if stamp >= w.t[0]:
                self._judge(topic, w)
            w.t.clear()  # a stamp that went back starts a new window
            w.v.clear()
        w.t.append(stamp)
        w.v.append(value)

    def add_block(self, topic: str, stamps: Sequence[float], values: Sequence[float]) -> None:
        if topic in self._windows:
            for s, v in zip(stamps, values, strict=True):
                self.add(topic, s, v)

    def findings(self) -> dict[str, Finding]:
        """The standing finding of each topic whose last window departed from the contract."""
        return dict(self._current)

    def _judge(self, topic: str, w: _Window) -> None:
        t, v = np.asarray(w.t), np.asarray(w.v)
        keep, _ = reject_values(v, *topic_limits(topic))  # what the gate would take
        t, v = t[keep], v[keep]
        self.windows_checked += 1
        found = stream_findings(topic, t, v, self.band_top_hz, "the model's band")
        if topic in IMU_TOPICS and v.size:
            level = imu_level(float(np.mean(v)))
            if w.first_level is None and level is not None:
                w.first_level, w.first_level_at = level, float(t[0])
            elif level is not None and level == w.first_level:
                w.changed_at = None
            elif level is not None:
                w.changed_at = float(t[0]) if w.changed_at is None else w.changed_at
                after = w.changed_at - w.first_level_at
                found = [Finding(topic, "level_change", f"{topic}: its level changed after {after:.0f} s, from "
                                 f"{w.first_level} to {level} (mean {np.mean(v):.3g}); expected one unit "
                                 "and gravity convention over the ride (a logger reconfigured mid-ride?)")]
        if found:
            self._current[topic] = found[0]
        else:
            self._current.pop(topic, None)
