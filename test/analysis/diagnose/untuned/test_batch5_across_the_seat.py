"""Fifth batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): written
before the method could join the motorcycle to the rider across the seat, committed
before that method was written and run once after it; never used to adjust it. Elements across the seat
(the rider's arms on the handlebar, a backrest), one beside an in-library effect, and the cushion changed
alone (which no element across the seat may take). The stated precision: structural k within
30 %, c within 50 %, named effects within 5 %."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T

from support.effect_plants import rear_track, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import T_S, by_name, diagnosed, rates


def _road(seed: int, road_class: str, speed: float) -> tuple[MultiSine, MultiSine]:
    front = MultiSine.iso8608(np.random.default_rng(seed), road_class, speed)
    return front, rear_track(front, 1.25 / speed, np.random.default_rng(seed + 1), 0.05)


def test_untuned5_arms_on_the_handlebar(tmp_path):
    """The rider's arms: a spring-damper between handlebar and upper torso (6 kN/m, 250 N s/m); class C at
    12 m/s, 500/400/400/250 Hz, exact steady state."""
    plant = Plant.paper().element_added("upper_torso", "handlebar", 6000.0, 250.0)
    front, rear = _road(701, "C", 12.0)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(500, 400, 400, 250), 701, speed=12.0,
                     label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED5 701"))
    assert set(found) == {"missing_element"}
    p = found["missing_element"]["parameters"]
    assert sorted(p["between"]) == ["handlebar", "upper_torso"]
    assert p["stiffness"] == pytest.approx(6000.0, rel=0.3)
    assert p["damping"] == pytest.approx(250.0, rel=0.5)


def test_untuned5_a_backrest_and_a_late_seat_clock(tmp_path):
    """A backrest (chassis - upper torso, 12 kN/m, 400 N s/m) and /imu/seat stamps 6 ms late; class B at 15 m/s,
    1000/500/250/500 Hz."""
    plant = Plant.paper().element_added("upper_torso", "chassis", 12000.0, 400.0)
    front, rear = _road(711, "B", 15.0)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(1000, 500, 250, 500), 711, speed=15.0,
                     stamp_offsets={T.IMU_SEAT: 0.006}, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED5 711"))
    assert set(found) == {"missing_element", "sensor_time_offset"}
    p = found["missing_element"]["parameters"]
    assert sorted(p["between"]) == ["chassis", "upper_torso"]
    assert p["stiffness"] == pytest.approx(12000.0, rel=0.3)
    assert p["damping"] == pytest.approx(400.0, rel=0.5)
    c = found["sensor_time_offset"]["parameters"]
    assert c["topic"] == T.IMU_SEAT
    assert c["offset_s"] == pytest.approx(0.006, rel=0.05)


def test_untuned5_a_stiffer_cushion_is_not_an_element_across_the_seat(tmp_path):
    """seat_cushion k x 1.5, c x 0.7 and nothing else; class C at 10 m/s, 400/400/400/400 Hz."""
    plant = Plant.paper().element_changed("seat_cushion", 1.5, 0.7)
    front, rear = _road(721, "C", 10.0)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 400, 400, 400), 721, speed=10.0,
                     label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED5 721"))
    assert set(found) == {"element_change"}
    p = found["element_change"]["parameters"]
    assert p["element"] == "seat_cushion"
    assert p["stiffness_factor"] == pytest.approx(1.5, rel=0.3)
    assert p["damping_factor"] == pytest.approx(0.7, rel=0.5)
