"""First batch of cases written before their first run (SYNTHETIC rides, test/support/effect_plants.py).
They are **tuned**: the held-out gain above the noise floor, the structural screening per path and the
joint refit with elimination were developed on them (cases.csv gives each first run); the untuned cases
are the later batches.
Each asserts the stated precision: in-library effects within 5 %, structural ones on the right
element or node pair with k within 30 % and c within 50 %, clean rides untouched."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import PLANT_RATE_HZ, rear_track, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import diagnosed, rates


def _run(tmp_path, plant, seed, rates, road_class="B", speed=12.0, rear_measured=True, **kw):
    rng = np.random.default_rng(seed)
    front = MultiSine.iso8608(rng, road_class, speed)
    rear = rear_track(front, 1.3 / speed, rng, 0.05)
    t = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)
    out = steady_state_plant(plant, front, rear if rear_measured else shifted(front, 1.3 / speed), t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear if rear_measured else None, rates, seed,
                     label="development case", **kw)
    return diagnosed(bag, f"UNTUNED {seed}")


def test_untuned_a_harder_rear_tyre(tmp_path):
    """Rear tyre stiffness x 1.5 (pressure), its damping unchanged; class B road at 12 m/s."""
    res = _run(tmp_path, Plant.paper().element_changed("tyre_rear", 1.5, 1.0), 301, rates(200, 250, 500, 125))
    assert [e["name"] for e in res["effects"]] == ["element_change"]
    p = res["effects"][0]["parameters"]
    assert p["element"] == "tyre_rear"
    assert p["stiffness_factor"] == pytest.approx(1.5, rel=0.3)
    assert p.get("damping_factor", 1.0) == pytest.approx(1.0, rel=0.5)


def test_untuned_a_heavier_lower_torso(tmp_path):
    """The rider's lower torso 1.3 x heavier (a mass change of one segment, not the whole rider)."""
    res = _run(tmp_path, Plant.paper().mass_changed("lower_torso", 1.3), 302, rates(300, 600, 300, 300))
    assert [e["name"] for e in res["effects"]] == ["mass_change"]
    p = res["effects"][0]["parameters"]
    assert p["node"] == "lower_torso"
    assert p["factor"] == pytest.approx(1.3, rel=0.05)


def test_untuned_a_steering_head_bushing(tmp_path):
    """A spring-damper between handlebar and chassis (20 kN/m, 400 N s/m); class C at 10 m/s."""
    plant = Plant.paper().element_added("handlebar", "chassis", 20000.0, 400.0)
    res = _run(tmp_path, plant, 303, rates(500, 400, 200, 400), road_class="C", speed=10.0)
    assert [e["name"] for e in res["effects"]] == ["missing_element"]
    p = res["effects"][0]["parameters"]
    assert sorted(p["between"]) == ["chassis", "handlebar"]
    assert p["stiffness"] == pytest.approx(20000.0, rel=0.3)
    assert p["damping"] == pytest.approx(400.0, rel=0.5)


def test_untuned_a_wheelbase_delay_and_a_late_seat_imu(tmp_path):
    """Rear road 1.3 m behind at 12 m/s (rear not measured), /imu/seat stamps 8 ms late."""
    res = _run(tmp_path, Plant.paper(), 304, rates(400, 800, 400, 200), rear_measured=False,
               stamp_offsets={T.IMU_SEAT: 0.008}, speed=12.0)
    found = {e["name"]: e["parameters"] for e in res["effects"]}
    assert set(found) == {"wheelbase_delay", "sensor_time_offset"}
    assert found["wheelbase_delay"]["delay_s"] == pytest.approx(1.3 / 12.0, rel=0.05)
    assert found["sensor_time_offset"]["topic"] == T.IMU_SEAT
    assert found["sensor_time_offset"]["offset_s"] == pytest.approx(0.008, rel=0.05)


def test_untuned_a_clean_ride_on_a_rough_road(tmp_path):
    """No effect: class D road at 5 m/s, stamps jittered 0.3 ms. It was `unexplained` (marked xfail) until
    the cause was traced: the floors were read on the raw samples, which do not show the jitter's x' j
    (test/analysis/diagnose/test_noise_floor.py); read as the stamps place the samples, it passes."""
    res = _run(tmp_path, Plant.paper(), 305, rates(300, 300, 300, 300), road_class="D", speed=5.0, jitter_s=3e-4)
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual"
