"""Is a stream what the topic contract says it is? Checked from the stream's own samples.

The contract's IMUs give specific force along z in m/s^2, gravity included: a motorcycle stays on the
road, so over any few seconds of a ride the vertical specific force averages +g (ISO 8041-1's
"proper acceleration"). That level tells the unit and the compensation apart:

========================  =========================  ==============================================
level over 5 s windows     reading                     what was expected instead
========================  =========================  ==============================================
about +9.81                m/s^2, gravity included     (the contract)
about +1.0                 g, gravity included         values x 9.80665 (``unit: g`` on import)
about 0                    gravity removed             +9.80665 added (``gravity_included: false``)
about -9.81                mounted upside down         ``sign: -1``
========================  =========================  ==============================================

A level that changes between windows is a stream that switched unit or compensation mid-ride. The
rate must resolve the band the analysis uses: its Nyquist frequency (half the sample rate) above the
band's top, 20 Hz for the model's band and 80 Hz for ISO 2631-1's Wk weighting. A stream whose values
never change is no measurement.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.topics import STANDARD_GRAVITY

__all__ = [
    "IMU_TOPICS",
    "LEVEL_WINDOW_S",
    "MODEL_BAND_TOP_HZ",
    "VIBRATION_TOPICS",
    "WK_BAND_TOP_HZ",
    "Finding",
    "SensorContractError",
    "check_streams",
    "imu_level",
    "stream_findings",
]

LEVEL_WINDOW_S = 5.0  # windows over which the vertical specific force of a ride averages +g
LEVEL_TOLERANCE = 0.3  # a window's mean within 30 % of a level's size (a tilt up to 45 deg keeps +g)
MIN_DURATION_S = 2.0  # one period of the bottom of the band, 0.5 Hz (ISO 2631-1's Wk is band-limited at 0.4 Hz)
MIN_SAMPLES = 16
MODEL_BAND_TOP_HZ = T.MODEL_BAND_HZ[1]  # the top of the model's analysis band
REVERSE_SPEED_M_S = 0.5  # a standstill's noise may dip below 0; a ride's median forward speed does not
WK_BAND_TOP_HZ = 80.0  # ISO 2631-1:1997 Table 3 / Annex A: Wk is defined to 80 Hz
IMU_TOPICS = (T.IMU_SEAT, T.IMU_HEAD, T.IMU_FRONT_AXLE, T.IMU_REAR_AXLE)
VIBRATION_TOPICS = (*IMU_TOPICS, T.SEAT_FORCE)  # measured vibration: never constant, sampled for the band
LEVELS = {"m/s^2 with gravity": STANDARD_GRAVITY, "g with gravity": 1.0, "gravity removed": 0.0,
          "upside down": -STANDARD_GRAVITY}
REMEDY = {"g with gravity": "as an IMU in g: its values x 9.80665 are the contract's (import with unit: g)",
          "gravity removed": "as an IMU with gravity removed: +9.80665 m/s^2 gives the contract's specific force "
                             "(import with gravity_included: false)",
          "upside down": "as an IMU mounted upside down (import with sign: -1)"}


class SensorContractError(MotoVibError):
    """A stream that is not what the topic contract says (unit, gravity, rate, a constant value)."""


@dataclass(frozen=True)
class Finding:
    """What a stream's own samples say against the contract: ``kind`` and one line of ``message``."""

    topic: str
    kind: str  # "level", "level_change", "constant", "short", "rate", "sign"
    message: str


def imu_level(mean: float) -> str | None:
    """The reading of a window's mean vertical specific force [m/s^2] (:data:`LEVELS`), or None."""
    for name, level in LEVELS.items():
        size = abs(level) if level else 1.0
        if abs(mean - level) <= LEVEL_TOLERANCE * size:
            return name
    return None


def _window_means(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    span = t[-1] - t[0]
    n = max(1, int(span // LEVEL_WINDOW_S))
    edges = np.searchsorted(t, t[0] + np.arange(n + 1) * (span / n))
    edges[-1] = t.size
    sums = np.add.reduceat(v, edges[:-1])
    counts = np.diff(edges)
    ok = counts > 0
    return t[edges[:-1]][ok], sums[ok] / counts[ok]


def stream_findings(topic: str, t: np.ndarray, v: np.ndarray, band_top_hz: float | None = None,
                    purpose: str = "") -> list[Finding]:
    """Every way the stream ``topic`` (stamps ``t`` [s], values ``v``) departs from the contract.

    ``band_top_hz`` is the top of the band the caller analyses (its Nyquist must be above it).

    Examples
    --------
    >>> t = np.arange(0, 20, 1 / 400); v = 1.0 + 0.1 * np.sin(2 * np.pi * 3 * t)
    >>> [f.kind for f in stream_findings("/imu/seat", t, v)]  # an IMU in g
    ['level']
    """
    if topic not in (*VIBRATION_TOPICS, T.SPEED):  # a road: constant and slow are both legitimate
        return []
    t, v = np.asarray(t, float), np.asarray(v, float)
    ok = np.isfinite(v) & np.isfinite(t)
    t, v = t[ok], v[ok]
    if topic == T.SPEED:  # forward speed along the bike's x (REP 103); reversing at speed is no ride
        median = float(np.median(v)) if v.size else 0.0
        if median < -REVERSE_SPEED_M_S:
            return [Finding(topic, "sign", f"{topic}: median speed {median:.3g} m/s; expected the forward speed, "
                            "twist.linear.x >= 0 in the bike's frame (x forward: a sign flipped in the logger?)")]
        return []
    span = float(t[-1] - t[0]) if v.size else 0.0
    if v.size < MIN_SAMPLES or span < MIN_DURATION_S:
        return [Finding(topic, "short", f"{topic}: {v.size} finite samples over {span:.3g} s; expected a measured "
                        f"signal of at least {MIN_SAMPLES} samples and {MIN_DURATION_S:g} s (a period of the band's "
                        "lowest frequency, 0.5 Hz)")]
    out: list[Finding] = []
    if np.ptp(v) == 0.0:
        what = "all zero" if v[0] == 0.0 else f"the constant {v[0]:.6g}"
        return [Finding(topic, "constant", f"{topic}: every sample is {what}; expected a measured signal "
                        "(a sensor that is unplugged, or a channel never written)")]
    if band_top_hz is not None:
        rate = 1.0 / float(np.median(np.diff(t)))
        if rate / 2.0 <= band_top_hz:
            out.append(Finding(topic, "rate", f"{topic}: {rate:.4g} Hz resolves content only to {rate / 2:.4g} Hz "
                               f"(its Nyquist frequency); expected above {2 * band_top_hz:g} Hz to cover "
                               f"{purpose or 'the band'} to {band_top_hz:g} Hz"))
    if topic in IMU_TOPICS:
        starts, means = _window_means(t, v)
        levels = [imu_level(m) for m in means]
        whole = imu_level(float(np.mean(v)))
        known = [(st, m, lv) for st, m, lv in zip(starts, means, levels, strict=True) if lv is not None]
        if len({lv for _, _, lv in known}) > 1:  # two readings; a window across the switch is neither
            first = known[0][2]
            at = next(st for st, lv in zip(starts, levels, strict=True) if lv != first)
            _, m_to, to = next(k for k in known if k[2] != first)
            out.append(Finding(topic, "level_change", f"{topic}: its level changes at {at - t[0]:.1f} s of the "
                               f"ride, from {known[0][1]:.3g} m/s^2 ({first}) to {m_to:.3g} m/s^2 ({to}); expected "
                               "one unit and gravity convention over the ride (a logger reconfigured mid-ride?)"))
        elif whole != "m/s^2 with gravity":
            mean = float(np.mean(v))
            why = REMEDY.get(whole or "", "neither m/s^2 (+9.81) nor g (+1), with or without gravity")
            out.append(Finding(topic, "level", f"{topic}: mean vertical specific force {mean:.2f} over {span:.0f} s, "
                               f"{why}; expected m/s^2 with gravity included (mean +9.81 on a ride)"))
    return out


def check_streams(streams: dict[str, tuple[np.ndarray, np.ndarray]], topics: Iterable[str],
                  band_top_hz: float | None = None, purpose: str = "", source: str = "") -> None:
    """Raise :class:`SensorContractError` with the first finding of the named ``topics`` present."""
    for topic in topics:
        if topic in streams:
            t, v = streams[topic]
            found = stream_findings(topic, t, v, band_top_hz, purpose)
            if found:
                raise SensorContractError(f"{source}: {found[0].message}" if source else found[0].message)
