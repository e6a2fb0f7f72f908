"""Second batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): written
after the first batch (untuned/test_batch1_linear_and_clocks.py) had been used to change the method, before
their own first run, and never used to adjust it. The stated precision is asserted; docs/diagnosis.md
gives what they measured at their first run."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import PLANT_RATE_HZ, rear_track, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import diagnosed, rates


def _run(tmp_path, plant, seed, rates, road_class="C", speed=9.0, **kw):
    rng = np.random.default_rng(seed)
    front = MultiSine.iso8608(rng, road_class, speed)
    rear = rear_track(front, 1.25 / speed, rng, 0.05)
    t = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)
    out = steady_state_plant(plant, front, rear, t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, rates, seed, label="untuned case", **kw)
    return diagnosed(bag, f"UNTUNED2 {seed}")


def test_untuned2_a_more_damped_neck(tmp_path):
    """Neck damping x 2 (a stiffened posture), its stiffness unchanged."""
    res = _run(tmp_path, Plant.paper().element_changed("neck", 1.0, 2.0), 401, rates(400, 400, 800, 400))
    assert [e["name"] for e in res["effects"]] == ["element_change"]
    p = res["effects"][0]["parameters"]
    assert p["element"] == "neck"
    assert p["damping_factor"] == pytest.approx(2.0, rel=0.5)
    assert p.get("stiffness_factor", 1.0) == pytest.approx(1.0, rel=0.3)


def test_untuned2_a_heavier_rear_wheel(tmp_path):
    """Rear wheel 1.4 x heavier (another wheel and tyre)."""
    res = _run(tmp_path, Plant.paper().mass_changed("rear_wheel", 1.4), 402, rates(250, 500, 250, 250))
    assert [e["name"] for e in res["effects"]] == ["mass_change"]
    p = res["effects"][0]["parameters"]
    assert p["node"] == "rear_wheel"
    assert p["factor"] == pytest.approx(1.4, rel=0.05)


def test_untuned2_a_front_path_and_a_late_force_pad(tmp_path):
    """A front wheel - chassis element (25 kN/m, 600 N s/m) and /seat/force stamps 15 ms early."""
    plant = Plant.paper().element_added("front_wheel", "chassis", 25000.0, 600.0)
    res = _run(tmp_path, plant, 403, rates(500, 500, 500, 500), stamp_offsets={T.SEAT_FORCE: -0.015})
    found = {e["name"]: e["parameters"] for e in res["effects"]}
    assert set(found) == {"missing_element", "sensor_time_offset"}
    assert sorted(found["missing_element"]["between"]) == ["chassis", "front_wheel"]
    assert found["missing_element"]["stiffness"] == pytest.approx(25000.0, rel=0.3)
    assert found["missing_element"]["damping"] == pytest.approx(600.0, rel=0.5)
    assert found["sensor_time_offset"]["topic"] == T.SEAT_FORCE
    assert found["sensor_time_offset"]["offset_s"] == pytest.approx(-0.015, rel=0.05)


def test_untuned2_a_clean_ride_on_a_smooth_fast_road(tmp_path):
    """No effect: class A road at 20 m/s."""
    res = _run(tmp_path, Plant.paper(), 404, rates(800, 400, 400, 200), road_class="A", speed=20.0)
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual"
