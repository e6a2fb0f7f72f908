"""Seventh batch of *untuned* cases of `diagnose` (SYNTHETIC rides, test/support/effect_plants.py): a body the model
lacks on a mount (a top box, a tank bag), a degree of freedom of its own. Written
and committed before the library's `attached_mass` effect and its screening were written, to be run once
after them and never used to adjust the method. The plants add the node in their own netlist
(test/support/plants.py `node_added`). Tolerances: those stated for structural effects (k within 30 %, c within 50 %),
and the body's mass within 30 %; k and c from the fitted mass, frequency and damping ratio. First run: 3 of 3
passed. The backpack case was added after that run and after bodies on a rider segment were made the rider's
(their inertia reaches the pad), before its own first run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from support.effect_plants import rear_track, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import T_S, by_name, diagnosed, rates


def _body(found: dict, node: str, mass: float, k: float, c: float) -> None:
    p = found["attached_mass"]["parameters"]
    assert p["node"] == node
    w = 2 * math.pi * p["frequency_hz"]
    assert p["mass_kg"] == pytest.approx(mass, rel=0.3)
    assert p["mass_kg"] * w**2 == pytest.approx(k, rel=0.3)
    assert 2 * p["damping_ratio"] * p["mass_kg"] * w == pytest.approx(c, rel=0.5)


def test_untuned7_a_top_box(tmp_path):
    """14 kg on a 30 kN/m, 150 N s/m mount on the chassis (7.4 Hz, damping ratio 0.12); class C at 10 m/s,
    both roads measured, every stream at 400 Hz; exact steady state."""
    plant = Plant.paper().node_added("top_box", 14.0, "chassis", 30000.0, 150.0)
    front = MultiSine.iso8608(np.random.default_rng(701), "C", 10.0)
    rear = rear_track(front, 1.25 / 10.0, np.random.default_rng(702), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 400, 400, 400), 701, speed=10.0,
                     label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED7 701"))
    assert set(found) == {"attached_mass"}
    _body(found, "chassis", 14.0, 30000.0, 150.0)


def test_untuned7_a_tank_bag_with_jittered_stamps(tmp_path):
    """5 kg on a 25 kN/m, 100 N s/m mount on the chassis (11.3 Hz); class B at 14 m/s, 500/250/250/500 Hz,
    0.2 ms stamp jitter."""
    plant = Plant.paper().node_added("tank_bag", 5.0, "chassis", 25000.0, 100.0)
    front = MultiSine.iso8608(np.random.default_rng(711), "B", 14.0)
    rear = rear_track(front, 1.25 / 14.0, np.random.default_rng(712), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(500, 250, 250, 500), 711, speed=14.0,
                     jitter_s=2e-4, label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED7 711"))
    assert set(found) == {"attached_mass"}
    _body(found, "chassis", 5.0, 25000.0, 100.0)


def test_untuned7_a_light_top_box_near_the_noise_floor(tmp_path):
    """6 kg on a 20 kN/m, 60 N s/m mount on the chassis (9.2 Hz): the weak box a seat-cushion proxy took to
    the noise class before (README); class C at 8 m/s, 400 Hz, a new seed."""
    plant = Plant.paper().node_added("top_box", 6.0, "chassis", 20000.0, 60.0)
    front = MultiSine.iso8608(np.random.default_rng(721), "C", 8.0)
    rear = rear_track(front, 1.25 / 8.0, np.random.default_rng(722), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 400, 400, 400), 721, speed=8.0,
                     label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED7 721"))
    assert set(found) == {"attached_mass"}
    _body(found, "chassis", 6.0, 20000.0, 60.0)


def test_untuned7_a_backpack_on_the_rider(tmp_path):
    """5 kg on the upper torso on an 8 kN/m, 150 N s/m mount (6.4 Hz, damping ratio 0.37: straps); class C at
    12 m/s, 400/500/400/250 Hz; exact steady state, the pad carrying the backpack's inertia."""
    plant = Plant.paper().node_added("backpack", 5.0, "upper_torso", 8000.0, 150.0)
    front = MultiSine.iso8608(np.random.default_rng(731), "C", 12.0)
    rear = rear_track(front, 1.25 / 12.0, np.random.default_rng(732), 0.05)
    out = steady_state_plant(plant, front, rear, T_S)
    bag = write_ride(tmp_path / "ride", plant, out, T_S, front, rear, rates(400, 500, 400, 250), 731, speed=12.0,
                     label="untuned case")
    found = by_name(diagnosed(bag, "UNTUNED7 731"))
    assert set(found) == {"attached_mass"}
    _body(found, "upper_torso", 5.0, 8000.0, 150.0)
