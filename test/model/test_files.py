"""Model YAML: loading, editing by YAML, and one clear error per kind of bad file."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from moto_vib_ros.dynamics.frequency import node_displacement_frf
from moto_vib_ros.model import ModelConfigError, default_model_path, load_model, model_to_dict, save_model


def _paper_dict() -> dict:
    return yaml.safe_load(default_model_path().read_text())


def _write(tmp_path: Path, data: dict | str, name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def test_paper_model_contents(paper_model):
    assert paper_model.node_names == (
        "front_wheel", "rear_wheel", "chassis", "handlebar", "seat", "lower_torso", "viscera", "upper_torso", "head",
    )
    np.testing.assert_allclose(paper_model.masses, [12, 12, 69, 4, 2, 36, 5.5, 15, 4.17])
    assert paper_model.element("lower_upper_torso").stiffness == 192000.0
    assert paper_model.element("lower_upper_torso").damping == 909.1
    assert len(paper_model.elements) == 10


def test_roundtrip(tmp_path, paper_model):
    p = save_model(paper_model, tmp_path / "copy.yaml")
    again = load_model(p)
    assert model_to_dict(again) == model_to_dict(paper_model)


def test_edit_parameter_and_add_fork_element(tmp_path, paper_model):
    data = _paper_dict()
    data["elements"].append(
        {"name": "fork_to_chassis", "between": ["handlebar", "chassis"], "stiffness": 30000.0, "damping": 800.0}
    )
    m = load_model(_write(tmp_path, data, "fork.yaml"))
    f = np.array([2.0, 5.0])
    # With the fork path the front road alone now moves the seat; as printed it cannot (erratum 3).
    front_only = np.array([1.0, 0.0])
    seat = m.node_index("seat")
    assert np.all(np.abs(node_displacement_frf(m, f, front_only)[:, seat]) > 1e-3)
    np.testing.assert_allclose(np.abs(node_displacement_frf(paper_model, f, front_only)[:, seat]), 0.0, atol=1e-14)


def test_add_node(tmp_path):
    data = _paper_dict()
    data["nodes"].append({"name": "luggage", "mass": 10.0})
    data["elements"].append({"name": "rack", "between": ["luggage", "chassis"], "stiffness": 5e4, "damping": 300})
    m = load_model(_write(tmp_path, data, "luggage.yaml"))
    assert m.node_names[-1] == "luggage" and m.masses.size == 10


CASES = [
    (lambda d: d["nodes"][2].__setitem__("mass", -69.0),
     r"nodes\[2\]\.mass': got -69.0, expected a positive number"),
    (lambda d: d["nodes"][2].__setitem__("mass", 0), r"nodes\[2\]\.mass': got 0, expected a positive number"),
    (lambda d: d["nodes"][1].__setitem__("mass", float("nan")), r"nodes\[1\]\.mass': got nan, expected a finite"),
    (lambda d: d["nodes"][1].__setitem__("mass", "heavy"), r"nodes\[1\]\.mass': got 'heavy', expected a number"),
    (lambda d: d["elements"][4].__setitem__("stiffness", -1.0),
     r"elements\[4\]\.stiffness': got -1.0, expected a number >= 0"),
    (lambda d: d["elements"][4].__setitem__("damping", -5),
     r"elements\[4\]\.damping': got -5, expected a number >= 0"),
    (lambda d: d["elements"][3].__setitem__("between", ["front_wheel", "handle_bar"]),
     r"elements\[3\]\.between\[1\]': got 'handle_bar', expected a node or input"),
    (lambda d: d["elements"][0].pop("damping"), r"field 'elements\[0\]\.damping' is missing"),
    (lambda d: d.pop("seat"), r"field 'seat' is missing"),
    (lambda d: d.__setitem__("head", "skull"), r"field 'head': got 'skull', expected one of the nodes"),
    (lambda d: d["rider"].append("pillion"), r"rider\[4\]': got 'pillion'"),
    (lambda d: d["nodes"].append({"name": "loose", "mass": 1.0}),
     r"node\(s\) loose are not connected to any road input"),
    (lambda d: d["nodes"].append({"name": "seat", "mass": 1.0}),
     r"field 'nodes': got \['seat'\], expected unique node names"),
]


@pytest.mark.parametrize(("mutate", "message"), CASES)
def test_bad_config_errors(tmp_path, mutate, message):
    data = _paper_dict()
    mutate(data)
    p = _write(tmp_path, data)
    with pytest.raises(ModelConfigError, match=message) as exc:
        load_model(p)
    assert str(p) in str(exc.value)


def test_not_yaml_and_missing_file(tmp_path):
    p = _write(tmp_path, "nodes: [unclosed")
    with pytest.raises(ModelConfigError, match="not valid YAML"):
        load_model(p)
    with pytest.raises(ModelConfigError, match="cannot read model file"):
        load_model(tmp_path / "nope.yaml")
    with pytest.raises(ModelConfigError, match="expected a mapping"):
        load_model(_write(tmp_path, "- 1\n- 2\n", "list.yaml"))


def test_cli_bad_config_no_traceback(tmp_path):
    data = _paper_dict()
    data["nodes"][0]["mass"] = -3
    p = _write(tmp_path, data)
    cmd = [sys.executable, "-m", "moto_vib_ros", "frf", "--model", str(p), "--out", str(tmp_path / "o")]
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert "nodes[0].mass': got -3, expected a positive number" in run.stderr


def test_load_save_load_is_the_identity_with_comments_labels_and_effects(tmp_path, paper_model):
    """The file's leading comment block and the ``paper:`` labels survive; so do effects and their order."""
    text = default_model_path().read_text()
    assert paper_model.element("tyre_front").paper == "k1, c1"
    assert paper_model.nodes[-1].paper_index == 9
    first = save_model(paper_model, tmp_path / "a.yaml")
    assert first.read_text().startswith(text.split("\nname:")[0])  # the comment block, byte for byte
    data = yaml.safe_load(first.read_text())
    assert data["elements"][0]["paper"] == "k1, c1"
    again = load_model(first)
    assert again == paper_model  # every field, the comment block included
    data["effects"] = [{"effect": "sensor_time_offset", "topic": "/imu/head", "offset_s": -0.012},
                       {"effect": "asymmetric_damping", "element": "rear_suspension", "c_compression": 3000.0,
                        "c_rebound": 6000.0},
                       {"effect": "wheelbase_delay", "delay_s": 0.19, "wheelbase_m": 1.23}]
    m = load_model(_write(tmp_path, data, "effects.yaml"))
    second = save_model(m, tmp_path / "b.yaml")
    back = load_model(second)
    assert back.effects == m.effects and back.elements == m.elements and back.nodes == m.nodes
    assert save_model(back, tmp_path / "c.yaml").read_text() == second.read_text()


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda d: d["elements"][4].__setitem__("dampin", 10.0),
     "elements[4].dampin': unknown key (did you mean 'damping'?)"),
    (lambda d: d["nodes"][0].__setitem__("mas", 3.0), "nodes[0].mas': unknown key (did you mean 'mass'?)"),
    (lambda d: d.__setitem__("efects", []), "field 'efects': unknown key (did you mean 'effects'?)"),
    (lambda d: d.__setitem__("effects", [{"effect": "asymmetric_damping", "element": "neck", "c_compression": 1.0,
                                          "c_rebond": 2.0}]),
     "effects[0].c_rebond': unknown key for asymmetric_damping (did you mean 'c_rebound'?)"),
    (lambda d: d.__setitem__("effects", [{"effect": "rider_mass_scal", "scale": 1.2}]),
     "effects[0].effect': got 'rider_mass_scal' (did you mean 'rider_mass_scale'?)"),
])
def test_unknown_keys_are_refused_naming_them(tmp_path, mutate, message):
    data = _paper_dict()
    mutate(data)
    with pytest.raises(ModelConfigError, match=re.escape(message)):
        load_model(_write(tmp_path, data))


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda d: d["elements"][0].__setitem__("stiffness", 1e300),
     "elements[0].stiffness': got 1e+300, expected a number <= 1e+09"),
    (lambda d: d["nodes"][0].__setitem__("mass", 1e-300), "nodes[0].mass': got 1e-300, expected a positive number"),
    (lambda d: d.__setitem__("effects", [{"effect": "rider_mass_scale", "scale": 1e-300}]),
     "effects[0].scale': got 1e-300, expected a mass scale > 0 (from 0.1 to 10 -)"),
    (lambda d: d.__setitem__("effects", [{"effect": "progressive_stiffness", "element": "neck", "d0_m": 1e-300}]),
     "effects[0].d0_m': got 1e-300, expected a reference deflection > 0 m"),
])
def test_values_that_would_break_the_solvers_are_refused(tmp_path, mutate, message):
    data = _paper_dict()
    mutate(data)
    with pytest.raises(ModelConfigError, match=re.escape(message)):
        load_model(_write(tmp_path, data))


@pytest.mark.parametrize(("text", "message"), [
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n" for i in range(9)),
     "expands to more than 100000 YAML nodes"),
    ("[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
    ("nodes: [" + ", ".join(["{name: n, mass: 1}"] * 3) + "]\nelements: {", "not valid YAML"),
])
def test_hostile_yaml_is_refused_at_once(tmp_path, text, message):
    import time

    p = tmp_path / "hostile.yaml"
    p.write_text(text)
    t0 = time.perf_counter()
    with pytest.raises(ModelConfigError, match=message) as info:
        load_model(p)
    # refused before the text is expanded or composed: 0.4 s alone here, 1.4 s once inside the suite; PyYAML
    # composing the 100 000 brackets unguarded fails with RecursionError after 2.7 s
    assert time.perf_counter() - t0 < 2.0
    assert len(str(info.value)) < 400


def test_non_utf8_and_huge_values_are_named_briefly(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes("name: mod\xe8le\n".encode("latin-1"))
    with pytest.raises(ModelConfigError, match="not a UTF-8 text file"):
        load_model(p)
    data = _paper_dict()
    data["nodes"][0]["mass"] = "x" * 100_000
    with pytest.raises(ModelConfigError) as info:
        load_model(_write(tmp_path, data))
    assert len(str(info.value)) < 400 and "[...]" in str(info.value)


def test_a_key_given_twice_is_refused_naming_both_lines(tmp_path):
    text = _write(tmp_path, _paper_dict()).read_text()
    first = text.index("mass:")
    line = text.count("\n", 0, first) + 1
    indent = text[text.rindex("\n", 0, first) + 1:first]
    p = tmp_path / "twice.yaml"
    p.write_text(text[:first] + "mass: 1.0\n" + indent + text[first:])
    with pytest.raises(ModelConfigError, match=rf"key 'mass' given twice \(line {line} and line {line + 1}\)"):
        load_model(p)


def test_floats_written_without_a_dot_read_as_the_number_users_mean():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from moto_vib_ros.model.keys import load_yaml_limited

    # YAML 1.1 (PyYAML) reads '6e4' and '1e-30' as strings; YAML 1.2 and every user read them as floats
    @settings(max_examples=200, deadline=None)
    @given(st.integers(-10**6, 10**6), st.integers(-300, 300), st.sampled_from(["e", "E"]),
           st.sampled_from(["", "+"]))
    def check(mantissa, exponent, e, plus):
        text = f"{mantissa}{e}{plus if exponent >= 0 else ''}{exponent}"
        value = load_yaml_limited(f"x: {text}\n", "t.yaml")["x"]
        assert isinstance(value, float) and value == float(text), text

    check()
    data = load_yaml_limited("a: 6e4\nb: 1e-30\nc: 1e9\nd: 12\ne: 0x1F\nf: .5\ng: -.inf\nh: 1.5e+3\n", "t.yaml")
    assert data == {"a": 6e4, "b": 1e-30, "c": 1e9, "d": 12, "e": 31, "f": 0.5, "g": float("-inf"), "h": 1500.0}
    assert isinstance(data["d"], int) and isinstance(data["e"], int)
