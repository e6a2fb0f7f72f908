"""Sixth batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): dry friction.
Written and committed before the friction law got its own transition velocity and
the integrator its sub-steps for it, to be run once after that change and never used to adjust the method.
Of its three cases the shock-and-clock one is tuned (cases.csv gives each first run).
The plants' laws are not all of the library's tanh form; friction tolerance 10 % (the README's for Coulomb
friction), a clock 5 %."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import rear_track, rk4_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import T_S, by_name, diagnosed, rates


def test_untuned6_friction_in_a_suspension_seat_of_another_shape(tmp_path):
    """45 N of friction in the seat's suspension (seat_cushion, the 2 kg seat node), the plant's law the
    algebraic smooth sign 45 v / sqrt(v^2 + (3 mm/s)^2) (not a tanh); class C at 10 m/s, 500 Hz streams.
    RK4 at 8 kHz (the law's slope on the seat node needs it)."""
    front = MultiSine.iso8608(np.random.default_rng(661), "C", 10.0)
    rear = rear_track(front, 1.25 / 10.0, np.random.default_rng(662), 0.05)
    t = np.arange(0.0, 50.0, 1.0 / 8000.0)
    out = rk4_plant(Plant.paper(), front, rear, t, "seat_cushion",
                    lambda e, v: 45.0 * v / np.sqrt(v * v + 0.003**2), rate_hz=8000.0)
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, t, front, rear, rates(500, 500, 500, 500), 661,
                     speed=10.0, warmup_s=1.0, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED6 661"))
    assert set(found) == {"coulomb_friction"}
    p = found["coulomb_friction"]["parameters"]
    assert p["element"] == "seat_cushion"
    assert p["force_n"] == pytest.approx(45.0, rel=0.10)


def test_untuned6_strong_shock_friction_and_a_late_helmet_clock(tmp_path):
    """120 N of seal friction in the rear shock, 120 tanh(v / 5 mm/s), with /imu/head stamps 8 ms late;
    class B at 14 m/s, 400/1000/250/500 Hz, RK4 at 2 kHz. TUNED: the refit of the other effects around the
    laws (Judge.refit_around_laws) was developed on it."""
    front = MultiSine.iso8608(np.random.default_rng(671), "B", 14.0)
    rear = rear_track(front, 1.25 / 14.0, np.random.default_rng(672), 0.05)
    out = rk4_plant(Plant.paper(), front, rear, T_S, "rear_suspension", lambda e, v: 120.0 * np.tanh(v / 0.005))
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, T_S, front, rear, rates(400, 1000, 250, 500), 671,
                     speed=14.0, stamp_offsets={T.IMU_HEAD: 0.008}, warmup_s=1.0, label="development case")
    found = by_name(diagnosed(bag, "UNTUNED6 671"))
    assert set(found) == {"coulomb_friction", "sensor_time_offset"}
    p = found["coulomb_friction"]["parameters"]
    assert p["element"] == "rear_suspension"
    assert p["force_n"] == pytest.approx(120.0, rel=0.10)
    c = found["sensor_time_offset"]["parameters"]
    assert c["topic"] == T.IMU_HEAD
    assert c["offset_s"] == pytest.approx(0.008, rel=0.05)


def test_untuned6_a_clean_ride_at_1_khz_gets_no_friction(tmp_path):
    """No effect, every stream at 1 kHz (class B at 15 m/s, as batch 4's friction ride), RK4 at 8 kHz: the
    friction candidates' fine sub-steps must not make one out of noise."""
    front = MultiSine.iso8608(np.random.default_rng(681), "B", 15.0)
    rear = rear_track(front, 1.25 / 15.0, np.random.default_rng(682), 0.05)
    t = np.arange(0.0, 50.0, 1.0 / 8000.0)
    out = rk4_plant(Plant.paper(), front, rear, t, rate_hz=8000.0)
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, t, front, rear, rates(1000, 1000, 1000, 1000), 681,
                     speed=15.0, warmup_s=1.0, label="untuned case")
    res = diagnosed(bag, "UNTUNED6 681")
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual", res["residual_class"]
