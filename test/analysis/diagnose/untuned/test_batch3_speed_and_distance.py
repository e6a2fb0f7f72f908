"""Third batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): written
after the speed-varying rear tyre, the joint intervals and the noise-class rule, before
their own first run, and never used to adjust the method - except the braking case, which did and is labelled
tuned. Roads are profiles over distance met at a varying
speed (RK4 at 2 kHz) unless said. The stated precision is asserted; docs/diagnosis.md gives what they
measured at their first run."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import ramp_speed, rear_track, rk4_plant, sinusoidal_speed, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import T_S, diagnosed, rates, travelled


def test_tuned_braking_with_a_late_seat_clock(tmp_path):
    """Braking 12 -> 6 m/s over the ride, wheelbase 1.35 m (rear road not measured), /imu/seat stamps 12 ms
    late. TUNED: the refit of the effects already added with each new candidate (Diagnosis.refit_with) was
    developed on it (cases.csv gives its first run)."""
    plant = Plant.paper()
    v, front, rear = travelled(501, "C", ramp_speed(12.0, -0.12), 1.35)
    out = rk4_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, None, rates(300, 600, 300, 200), 501, speed=v,
                     stamp_offsets={T.IMU_SEAT: 0.012}, label="development case")
    res = diagnosed(bag, "UNTUNED3 501")
    found = {e["name"]: e for e in res["effects"]}
    assert set(found) == {"wheelbase_delay", "sensor_time_offset"}
    assert found["wheelbase_delay"]["parameters"]["wheelbase_m"] == pytest.approx(1.35, rel=0.05)
    assert found["sensor_time_offset"]["parameters"]["topic"] == T.IMU_SEAT
    assert found["sensor_time_offset"]["parameters"]["offset_s"] == pytest.approx(0.012, rel=0.05)


def test_untuned3_a_softer_seat_cushion_at_a_varying_speed(tmp_path):
    """Seat cushion stiffness x 0.75 (damping unchanged), 5-9 m/s, both wheels' roads measured."""
    plant = Plant.paper().element_changed("seat_cushion", 0.75, 1.0)
    v, front, rear = travelled(502, "C", sinusoidal_speed(7.0, 2.0, 20.0, 1.0), 1.25)
    out = rk4_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(500, 500, 500, 500), 502, speed=v,
                     label="untuned case")
    res = diagnosed(bag, "UNTUNED3 502")
    assert [e["name"] for e in res["effects"]] == ["element_change"]
    p = res["effects"][0]["parameters"]
    assert p["element"] == "seat_cushion"
    assert p["stiffness_factor"] == pytest.approx(0.75, rel=0.3)
    assert p.get("damping_factor", 1.0) == pytest.approx(1.0, rel=0.5)


def test_untuned3_a_heavier_upper_torso(tmp_path):
    """Upper torso 1.3 x heavier (a loaded backpack), constant 10 m/s, rear road measured with a track of its
    own (exact steady state)."""
    plant = Plant.paper().mass_changed("upper_torso", 1.3)
    rng = np.random.default_rng(503)
    front = MultiSine.iso8608(rng, "C", 10.0)
    rear = rear_track(front, 1.25 / 10.0, rng, 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 400, 400, 250), 503,
                     speed=10.0, label="untuned case")
    res = diagnosed(bag, "UNTUNED3 503")
    assert [e["name"] for e in res["effects"]] == ["mass_change"]
    p = res["effects"][0]["parameters"]
    assert p["node"] == "upper_torso"
    assert p["factor"] == pytest.approx(1.3, rel=0.05)


def test_untuned3_a_clean_ride_accelerating(tmp_path):
    """No effect: class B road, 6 -> 11 m/s, both roads measured, stamps jittered 0.1 ms."""
    plant = Plant.paper()
    v, front, rear = travelled(504, "B", ramp_speed(6.0, 0.1), 1.25)
    out = rk4_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(250, 400, 400, 400), 504, speed=v,
                     jitter_s=1e-4, label="untuned case")
    res = diagnosed(bag, "UNTUNED3 504")
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual"
