"""Fourth batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): written
before their own first run, after the refit of added effects with each candidate
(Diagnosis.refit_with), and never used to adjust the method. Unlike the earlier batches it has element
(nonlinear) laws, alone and beside other kinds, one of them not of the library's form; rates 100-2000 Hz.
The stated precision is asserted (named effects within 5 %, Coulomb 10 % as the README says for
a law of another width; structural k within 30 %, c within 50 %; masses within 5 % as in batch 3);
docs/diagnosis.md gives what they measured at their first run. The backrest and friction cases are tuned:
the elements across the seat and the friction law were developed on them."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import rear_track, rk4_plant, sinusoidal_speed, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import T_S, by_name, diagnosed, rates, travelled


def test_untuned4_friction_in_a_suspension_seat(tmp_path):
    """Coulomb friction of 60 N in the seat's suspension (seat_cushion), the plant's law 60 (2/pi) arctan(v /
    4 mm/s) (not the library's tanh); class B road at 15 m/s, every stream at 1 kHz. The plant is RK4 at
    8 kHz: at 2 kHz the law's slope on the 2 kg seat node makes RK4 chatter (seat acceleration 3.5 x the
    8 kHz solution's in band). TUNED: the friction's own transition velocity and the integrator's sub-steps
    were developed on it; batch 6 holds the untuned cases of that method. An arctan approaches its level
    slowly: the best tanh is 55 N (converged in the integrator's step), so the verdict stays partial."""
    front = MultiSine.iso8608(np.random.default_rng(601), "B", 15.0)
    rear = rear_track(front, 1.25 / 15.0, np.random.default_rng(602), 0.05)
    t = np.arange(0.0, 50.0, 1.0 / 8000.0)
    out = rk4_plant(Plant.paper(), front, rear, t, "seat_cushion",
                    lambda e, v: 60.0 * 2 / np.pi * np.arctan(v / 0.004), rate_hz=8000.0)
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, t, front, rear, rates(1000, 1000, 1000, 1000), 601,
                     speed=15.0, warmup_s=1.0, label="development case")
    found = by_name(diagnosed(bag, "UNTUNED4 601"))
    assert set(found) == {"coulomb_friction"}
    p = found["coulomb_friction"]["parameters"]
    assert p["element"] == "seat_cushion"
    assert p["force_n"] == pytest.approx(60.0, rel=0.10)


def test_untuned4_an_asymmetric_rear_damper_and_a_heavier_helmet(tmp_path):
    """Rear damper 2500 N s/m in compression, 6000 in rebound, and the head 1.4 x heavier (a helmet camera);
    class C at 9 m/s, both roads measured, 400/400/200/400 Hz."""
    plant = Plant.paper().mass_changed("head", 1.4)
    front = MultiSine.iso8608(np.random.default_rng(611), "C", 9.0)
    rear = rear_track(front, 1.25 / 9.0, np.random.default_rng(612), 0.05)
    c_lin = 4000.0
    out = rk4_plant(plant, front, rear, T_S, "rear_suspension",
                    lambda e, v: ((2500.0 if v < 0 else 6000.0) - c_lin) * v)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 400, 200, 400), 611, speed=9.0,
                     warmup_s=1.0, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED4 611"))
    assert set(found) == {"asymmetric_damping", "mass_change"}
    d = found["asymmetric_damping"]["parameters"]
    assert d["element"] == "rear_suspension"
    assert d["c_compression"] == pytest.approx(2500.0, rel=0.05)
    assert d["c_rebound"] == pytest.approx(6000.0, rel=0.05)
    m = found["mass_change"]["parameters"]
    assert m["node"] == "head"
    assert m["factor"] == pytest.approx(1.4, rel=0.05)


def test_untuned4_a_wheelbase_an_engine_and_an_early_helmet_clock(tmp_path):
    """Three at once: rear tyre 1.2 m behind at 7-11 m/s (rear road not measured), 50 N at 9.1 Hz on the
    chassis, /imu/head stamps 10 ms early; RK4 on a class C profile over distance, 500/250/250/200 Hz."""
    v, front, rear = travelled(621, "C", sinusoidal_speed(9.0, 2.0, 25.0, 0.4), 1.2)
    out = rk4_plant(Plant.paper(), front, rear, T_S,
                    node_forces=[("chassis", lambda x: 50.0 * np.sin(2 * np.pi * 9.1 * x + 1.1))])
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, T_S, front, None, rates(500, 250, 250, 200), 621,
                     speed=v, stamp_offsets={T.IMU_HEAD: -0.010}, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED4 621"))
    assert set(found) == {"wheelbase_delay", "engine_harmonic", "sensor_time_offset"}
    assert found["wheelbase_delay"]["parameters"]["wheelbase_m"] == pytest.approx(1.2, rel=0.05)
    e = found["engine_harmonic"]["parameters"]
    assert e["node"] == "chassis"
    assert e["freq_hz"] == pytest.approx(9.1, rel=0.05)
    assert e["force_n"] == pytest.approx(50.0, rel=0.05)
    c = found["sensor_time_offset"]["parameters"]
    assert c["topic"] == T.IMU_HEAD
    assert c["offset_s"] == pytest.approx(-0.010, rel=0.05)


def test_untuned4_a_backrest(tmp_path):
    """A spring-damper between chassis and upper torso (a backrest: 8 kN/m, 300 N s/m); class C at 10 m/s,
    400/500/500/250 Hz, exact steady state; the plant's seat force is the pad's (eq. 14 less the backrest's
    share). TUNED: the elements across the seat were developed on it; batch 5 holds the untuned cases of
    that method."""
    plant = Plant.paper().element_added("upper_torso", "chassis", 8000.0, 300.0)
    front = MultiSine.iso8608(np.random.default_rng(631), "C", 10.0)
    rear = rear_track(front, 1.25 / 10.0, np.random.default_rng(632), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 500, 500, 250), 631, speed=10.0,
                     label="development case")
    found = by_name(diagnosed(bag, "UNTUNED4 631"))
    assert set(found) == {"missing_element"}
    p = found["missing_element"]["parameters"]
    assert sorted(p["between"]) == ["chassis", "upper_torso"]
    assert p["stiffness"] == pytest.approx(8000.0, rel=0.3)
    assert p["damping"] == pytest.approx(300.0, rel=0.5)


def test_untuned4_heavier_riders_and_a_seat_clock_below_resolution(tmp_path):
    """Every rider segment 1.15 x heavier, and /imu/seat stamps 20 us late at 500 Hz (a hundredth of a
    sample: not to be reported); class B at 12 m/s, 500/500/500/500 Hz."""
    plant = Plant.paper()
    for node in plant.rider:
        plant = plant.mass_changed(node, 1.15)
    front = MultiSine.iso8608(np.random.default_rng(641), "B", 12.0)
    rear = rear_track(front, 1.25 / 12.0, np.random.default_rng(642), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(500, 500, 500, 500), 641, speed=12.0,
                     stamp_offsets={T.IMU_SEAT: 20e-6}, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED4 641"))
    assert set(found) == {"rider_mass_scale"}
    assert found["rider_mass_scale"]["parameters"]["scale"] == pytest.approx(1.15, rel=0.05)


@pytest.mark.parametrize(("rate", "road_class", "speed", "seed"), [(2000.0, "B", 16.0, 651), (100.0, "C", 6.0, 652)])
def test_untuned4_a_clean_ride(tmp_path, rate, road_class, speed, seed):
    """No effect: every stream at 2 kHz (class B, 16 m/s, 50 us jitter) or at 100 Hz (class C, 6 m/s)."""
    front = MultiSine.iso8608(np.random.default_rng(seed), road_class, speed)
    rear = rear_track(front, 1.25 / speed, np.random.default_rng(seed + 100), 0.05)
    out = steady_state_plant(Plant.paper(), front, rear, T_S)
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, T_S, front, rear, rates(rate, rate, rate, rate), seed,
                     speed=speed, jitter_s=5e-5 if rate > 1000 else 0.0, label="untuned case")
    res = diagnosed(bag, f"UNTUNED4 {seed}")
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual", res["residual_class"]
