"""The effect library as model data: YAML round trip, validation naming the field."""

from __future__ import annotations

import pytest

from moto_vib_ros.model import ModelConfigError, load_model, model_from_dict, model_to_dict, save_model
from moto_vib_ros.model.effects import AsymmetricDamping, WheelbaseDelay


def test_effects_round_trip_through_yaml(tmp_path):
    m = load_model().with_effects(WheelbaseDelay(0.19, 1.23), AsymmetricDamping("rear_suspension", 3000.0, 6000.0))
    back = load_model(save_model(m, tmp_path / "m.yaml"))
    assert back.effects == m.effects


@pytest.mark.parametrize("effect,message", [
    ({"effect": "tyre_wear"}, "expected one of wheelbase_delay"),
    ({"effect": "coulomb_friction", "element": "swingarm", "force_n": 10}, "effects[0].element"),
    ({"effect": "progressive_stiffness", "element": "neck", "d0_m": -0.01}, "a reference deflection > 0 m"),
    ({"effect": "engine_harmonic", "node": "chassis", "freq_hz": 12.0}, "effects[0].force_n' is missing"),
    ({"effect": "sensor_time_offset", "topic": "imu/seat", "offset_s": 0.01}, "starting with '/'"),
])
def test_bad_effects_name_the_field(effect, message):
    data = model_to_dict(load_model())
    data["effects"] = [effect]
    with pytest.raises(ModelConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        model_from_dict(data, "bad.yaml")
