"""Effects of a part of a ride (``from_s`` / ``until_s``, moto_vib_ros/model/regimes.py): model files that carry
them, the regimes they cut a ride into, and one clear line for those no realisation can switch mid-ride."""

from __future__ import annotations

import math

import pytest
import yaml

from moto_vib_ros.cli import main
from moto_vib_ros.model import ModelConfigError, load_model, model_to_dict, save_model
from moto_vib_ros.model.effects import CoulombFriction, ElementChange
from moto_vib_ros.model.netlist import TimedEffect
from moto_vib_ros.model.regimes import RegimeError, regimes, require_one_regime


def _with_effects(tmp_path, effects: list[dict]) -> str:
    data = model_to_dict(load_model())
    data["effects"] = effects
    path = tmp_path / "timed.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_a_timed_effect_round_trips_and_cuts_the_ride_into_regimes(tmp_path):
    path = _with_effects(tmp_path, [
        {"effect": "element_change", "element": "tyre_rear", "stiffness_factor": 1.1},
        {"effect": "element_change", "element": "seat_cushion", "stiffness_factor": 0.6, "from_s": 55.0},
        {"effect": "coulomb_friction", "element": "neck", "force_n": 4.0, "transition_m_s": 0.004, "from_s": 20.0,
         "until_s": 70.0}])
    m = load_model(path)
    assert [e.label for e in m.effects] == ["element_change:tyre_rear"]
    assert m.timed == (TimedEffect(ElementChange("seat_cushion", 0.6), 55.0, math.inf),
                       TimedEffect(CoulombFriction("neck", 4.0, 0.004), 20.0, 70.0))
    assert load_model(save_model(m, tmp_path / "back.yaml")) == m
    parts = regimes(m)
    assert [(p.start_s, p.end_s) for p in parts] == [(0.0, 20.0), (20.0, 55.0), (55.0, 70.0), (70.0, math.inf)]
    assert [[e.label for e in p.model.effects] for p in parts] == [
        ["element_change:tyre_rear"], ["element_change:tyre_rear", "coulomb_friction:neck"],
        ["element_change:tyre_rear", "element_change:seat_cushion", "coulomb_friction:neck"],
        ["element_change:tyre_rear", "element_change:seat_cushion"]]
    assert all(not p.model.timed for p in parts)


def test_until_s_alone_and_regimes_of_equal_models_merge(tmp_path):
    m = load_model(_with_effects(tmp_path, [
        {"effect": "element_change", "element": "neck", "damping_factor": 2.0, "until_s": 30.0}]))
    assert [(p.start_s, p.end_s, len(p.model.effects)) for p in regimes(m)] == [(0.0, 30.0, 1), (30.0, math.inf, 0)]
    assert regimes(load_model()) == regimes(load_model())
    assert len(regimes(load_model())) == 1


@pytest.mark.parametrize(("entry", "expected"), [
    ({"effect": "sensor_gain", "topic": "/imu/seat", "gain": 1.08, "from_s": 10.0},
     "an effect of the sensors and inputs acts on a whole ride"),
    ({"effect": "attached_mass", "node": "chassis", "mass_kg": 10.0, "frequency_hz": 8.0, "damping_ratio": 0.1,
      "from_s": 10.0}, "adds the node(s)"),
    ({"effect": "element_change", "element": "neck", "damping_factor": 2.0, "from_s": 30.0, "until_s": 20.0},
     "'effects[0].until_s': got 20.0, expected a time after from_s (30 s)"),
    ({"effect": "element_change", "element": "neck", "damping_factor": 2.0, "from_s": -1.0},
     "'effects[0].from_s': got -1.0, expected a number >= 0"),
    ({"effect": "element_change", "element": "neck", "damping_factor": 2.0, "from_s": "later"},
     "'effects[0].from_s': got 'later', expected a number (from_s [s after the ride's first sample])"),
    ({"effect": "element_change", "element": "nek", "damping_factor": 2.0, "from_s": 5.0},
     "'effects[0].element'"),
])
def test_a_timed_effect_that_cannot_be_realised_is_one_line_naming_it(tmp_path, entry, expected):
    with pytest.raises(ModelConfigError) as err:
        load_model(_with_effects(tmp_path, [entry]))
    assert expected in str(err.value) and "\n" not in str(err.value), err.value


def test_two_of_a_kind_that_allows_one_may_follow_each_other_but_not_overlap(tmp_path):
    scale = {"effect": "rider_mass_scale", "scale": 1.1}
    ok = load_model(_with_effects(tmp_path, [{**scale, "until_s": 30.0}, {**scale, "scale": 0.9, "from_s": 30.0}]))
    assert [p.model.effects[0].scale for p in regimes(ok)] == [1.1, 0.9]
    with pytest.raises(ModelConfigError, match="more than one rider_mass_scale at 20 s"):
        load_model(_with_effects(tmp_path, [{**scale, "until_s": 30.0}, {**scale, "scale": 0.9, "from_s": 20.0}]))


def test_a_command_of_one_model_refuses_a_timed_one_in_one_line(tmp_path, capsys):
    path = _with_effects(tmp_path, [{"effect": "element_change", "element": "neck", "damping_factor": 2.0,
                                     "from_s": 30.0}])
    for argv in (["frf", "--model", path, "--out", str(tmp_path / "frf")],
                 ["sensitivity", "--model", path]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "needs one regime" in err and "element_change:neck from 30 s" in err, err
        assert not (tmp_path / "frf").exists()
    with pytest.raises(RegimeError):
        require_one_regime(load_model(path), "a frequency response")
