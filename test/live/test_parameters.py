"""Node parameters are declared once: the config file and the pipeline's configuration agree with the table."""

from __future__ import annotations

import dataclasses

import pytest
import yaml

from moto_vib_ros.live.parameters import NODE_PARAMETERS
from moto_vib_ros.live.pipeline import PipelineConfig
from moto_vib_ros.model import package_share


def test_config_file_holds_every_parameter_at_its_default():
    data = yaml.safe_load((package_share() / "config" / "moto_vib_node.yaml").read_text())
    assert list(data) == ["/**"]  # any namespace and node name (two bikes, one file)
    values = data["/**"]["ros__parameters"]
    assert set(values) == {p.name for p in NODE_PARAMETERS}
    for p in NODE_PARAMETERS:
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name


def test_pipeline_config_defaults_are_the_config_files_and_take_node_values():
    values = yaml.safe_load((package_share() / "config" / "moto_vib_node.yaml").read_text())["/**"]["ros__parameters"]
    cfg = PipelineConfig()
    fields = {f.name for f in dataclasses.fields(PipelineConfig)}
    assert {"mode", "model_path", "gap_s", "spectrum_bins", "daily_exposure_h"} <= fields
    assert not fields & {"record", "record_dir", "foxglove_port", "diagnostics_period_s"}  # the node's own
    for name in fields - {"model_path"}:
        assert getattr(cfg, name) == values[name] and type(getattr(cfg, name)) is type(values[name]), name
    assert cfg.model_path is None and values["model"] == ""  # '' in ROS: the paper's model
    cfg = PipelineConfig.from_parameters({"model": "", "spectrum_bins": 30, "gap_s": 2})
    assert cfg.model_path is None and cfg.spectrum_bins == 30 and cfg.gap_s == 2.0 and type(cfg.gap_s) is float


@pytest.mark.parametrize(("values", "message"), [
    ({"spectrum_bins": 3}, "spectrum_bins: got 3, expected 4 to 200"),
    ({"mode": "imu"}, "mode: got 'imu', expected one of road, imu_seat, imu_axles"),
    ({"gap_s": "0.5"}, "gap_s: got '0.5', expected a value of type float"),
    ({"publish_decimation": True}, "publish_decimation: got True, expected a value of type int"),
])
def test_values_outside_the_declaration_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        PipelineConfig.from_parameters(values)
