"""The live contract check (SYNTHETIC streams: gravity plus band-limited noise at a logger's rate): an IMU in g,
a switch to g mid-ride, a rate too slow for the model's band and a constant pad are each a standing WARN in
/diagnostics' stream health; a clean stream raises nothing, and a finding clears when the stream is clean."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.live.contract_watch import ContractWatch
from moto_vib_ros.live.health import OK, WARN, StreamHealth

G = 9.80665


def _ride(rate_hz=400.0, seconds=60.0, seed=0):
    rng = np.random.default_rng(seed)
    t = 1.7e9 + np.arange(0, seconds, 1 / rate_hz)
    return t, G + 1.2 * rng.standard_normal(t.size)  # ~1.2 m/s^2 rms of vibration about +1 g


def _fed(topic, t, v):
    w = ContractWatch()
    for a, b in zip(t, v, strict=True):
        w.add(topic, float(a), float(b))
    return w


def test_a_clean_imu_and_force_pad_raise_nothing():
    t, v = _ride()
    w = _fed(T.IMU_SEAT, t, v)
    w.add_block(T.SEAT_FORCE, t[::2].tolist(), (700 + 50 * np.sin(t[::2])).tolist())
    assert w.findings() == {} and w.windows_checked == 11 + 11


def test_an_imu_in_g_is_a_warn_naming_the_unit():
    t, v = _ride()
    f = _fed(T.IMU_HEAD, t, v / G).findings()[T.IMU_HEAD]
    assert f.kind == "level" and "as an IMU in g" in f.message
    health = StreamHealth().update(0.0, {T.IMU_HEAD: {"rejected": {}, "events": {}}}, {}, {}, T.ROAD_FRONT,
                                   contract={T.IMU_HEAD: f.message})
    assert health[T.IMU_HEAD].level == WARN and health[T.IMU_HEAD].message == f.message


def test_a_switch_to_g_mid_ride_is_named_with_its_time_and_stands():
    t, v = _ride(seconds=90.0)
    v = np.where(t - t[0] < 30.0, v, v / G)
    f = _fed(T.IMU_SEAT, t, v).findings()[T.IMU_SEAT]
    assert f.kind == "level_change"
    assert "its level changed after 30 s, from m/s^2 with gravity to g with gravity" in f.message


@pytest.mark.parametrize("rate", [10.0, 30.0])
def test_an_imu_too_slow_for_the_band_is_named_with_its_nyquist(rate):
    t, v = _ride(rate_hz=rate)
    f = _fed(T.IMU_SEAT, t, v).findings()[T.IMU_SEAT]
    assert f.kind == "rate" and f"resolves content only to {rate / 2:g} Hz" in f.message


def test_a_constant_pad_is_named_and_clears_when_the_pad_measures_again():
    t, _ = _ride()
    w = ContractWatch()
    w.add_block(T.SEAT_FORCE, t[:8000].tolist(), [0.0] * 8000)
    assert w.findings()[T.SEAT_FORCE].kind == "constant" and "all zero" in w.findings()[T.SEAT_FORCE].message
    w.add_block(T.SEAT_FORCE, t[8000:].tolist(), (700 + 30 * np.sin(t[8000:])).tolist())
    assert T.SEAT_FORCE not in w.findings()
    health = StreamHealth().update(0.0, {T.SEAT_FORCE: {"rejected": {}, "events": {}}}, {}, {}, T.ROAD_FRONT,
                                   contract={})
    assert health[T.SEAT_FORCE].level == OK


def test_a_road_and_a_speed_are_not_watched():
    t, _ = _ride()
    w = ContractWatch()
    w.add_block(T.ROAD_FRONT, t.tolist(), [0.0] * t.size)  # a road may be flat
    w.add_block(T.SPEED, t.tolist(), [10.0] * t.size)
    assert w.findings() == {} and w.windows_checked == 0
