"""One model file, one answer: every command realises a model's effects the same way.

Each effect is checked against a reference the effect does not produce: a linear effect
(``rider_mass_scale``) against the same netlist with its rider masses edited by hand and against the
quasi-static limit of the apparent mass (the total rider mass); an input effect (``wheelbase_delay``)
against the rear road delayed by hand and against the road excitation's own wheelbase; a nonlinear
effect (``asymmetric_damping``) against its describing function, a damper of the mean coefficient
edited by hand, and every command must say that it linearised it.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from moto_vib_ros.cli import main
from moto_vib_ros.model import load_model, model_to_dict, package_share

RIG_BAG = package_share() / "bags" / "rig_sine_sweep"
PAPER_RIDER_MASS_KG = 36.0 + 5.5 + 15.0 + 4.17  # Table 1: lower torso, viscera, upper torso, head


def _write(path: Path, data: dict) -> str:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def _paper() -> dict:
    return model_to_dict(load_model())


def _with_effect(tmp_path: Path, name: str, effect: dict) -> str:
    data = _paper()
    data["effects"] = [effect]
    return _write(tmp_path / f"{name}.yaml", data)


def _heavy_by_hand(tmp_path: Path) -> str:
    data = _paper()
    for node in data["nodes"]:
        if node["name"] in data["rider"]:
            node["mass"] *= 1.5
    return _write(tmp_path / "heavy_by_hand.yaml", data)


def _mean_damper_by_hand(tmp_path: Path) -> str:
    data = _paper()
    for el in data["elements"]:
        if el["name"] == "buttocks":
            el["damping"] = 0.5 * (3000.0 + 1500.0)
    return _write(tmp_path / "mean_by_hand.yaml", data)


def _frf(tmp_path: Path, model: str, tag: str, *extra: str) -> tuple[np.ndarray, dict]:
    out = tmp_path / f"frf_{tag}"
    assert main(["frf", "--model", model, "--out", str(out), *extra]) == 0
    with open(out / "frf.csv") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    return np.array([[float(x) if x else np.nan for x in r] for r in rows[1:]]), json.loads(
        (out / "summary.json").read_text())


HEAVY = {"effect": "rider_mass_scale", "scale": 1.5}
ASYM = {"effect": "asymmetric_damping", "element": "buttocks", "c_compression": 3000.0, "c_rebound": 1500.0}
DELAY = {"effect": "wheelbase_delay", "delay_s": 0.19, "wheelbase_m": 1.23}


def test_frf_realises_a_linear_effect(tmp_path, capsys):
    grid = ("--f-min", "0.1", "--f-max", "20", "--points", "200")
    heavy, summary = _frf(tmp_path, _with_effect(tmp_path, "heavy", HEAVY), "heavy", *grid)
    by_hand, _ = _frf(tmp_path, _heavy_by_hand(tmp_path), "by_hand", *grid)
    np.testing.assert_allclose(heavy, by_hand, rtol=1e-9)
    # quasi-static limit: the rider moves with the seat, AM -> the total rider mass (1.5 x 60.67 kg)
    assert heavy[0, 3] == pytest.approx(1.5 * PAPER_RIDER_MASS_KG, rel=5e-3)
    am_half_hz = np.interp(0.5, heavy[:, 0], heavy[:, 3])
    assert am_half_hz == pytest.approx(92.7, abs=0.1)  # 61.43 kg if the effect were ignored
    assert summary["linearisation"] == []


def test_frf_says_how_it_linearised_a_nonlinear_effect(tmp_path, capsys):
    asym, summary = _frf(tmp_path, _with_effect(tmp_path, "asym", ASYM), "asym")
    out = capsys.readouterr().out
    assert "frequency domain: asymmetric_damping on buttocks: mean damping 2250 N s/m" in out
    assert summary["linearisation"] and "describing function" in summary["linearisation"][0]
    mean, _ = _frf(tmp_path, _mean_damper_by_hand(tmp_path), "mean")
    np.testing.assert_allclose(asym, mean, rtol=1e-9)
    plain, _ = _frf(tmp_path, str(package_share() / "config" / "paper_model.yaml"), "plain")
    assert np.max(np.abs(asym[:, 1] / plain[:, 1] - 1)) > 0.01  # the effect changed the curve


@pytest.mark.parametrize("effect,reference", [(HEAVY, _heavy_by_hand), (ASYM, _mean_damper_by_hand)],
                         ids=["linear", "nonlinear"])
def test_validate_report_and_sensitivity_use_the_frf_curve(tmp_path, effect, reference):
    model = _with_effect(tmp_path, "m", effect)
    # validate scores on 30 log bins over 0.5-20 Hz; frf on the same grid
    curve, summary = _frf(tmp_path, model, "grid", "--f-min", "0.5", "--f-max", "20", "--points", "30")
    ref_curve, _ = _frf(tmp_path, reference(tmp_path), "ref", "--f-min", "0.5", "--f-max", "20", "--points", "30")
    np.testing.assert_allclose(curve, ref_curve, rtol=1e-9)

    assert main(["validate", str(RIG_BAG), "--model", model, "--out", str(tmp_path / "v")]) == 0
    v = json.loads((tmp_path / "v" / "validation.json").read_text())
    for q, col in (("sth", 1), ("am", 3), ("dpmi", 5)):
        np.testing.assert_allclose(v["quantities"][q]["freq_hz"], curve[:, 0], rtol=1e-9)
        np.testing.assert_allclose(v["quantities"][q]["model_magnitude"], curve[:, col], rtol=1e-9)
    assert v["linearisation"] == summary["linearisation"]

    assert main(["report", str(RIG_BAG), "--model", model, "--out", str(tmp_path / "r")]) == 0
    r = json.loads((tmp_path / "r" / "report.json").read_text())
    np.testing.assert_allclose(r["analytic"]["sth"], curve[:, 1], rtol=1e-9)
    np.testing.assert_allclose(r["analytic"]["am"], curve[:, 3], rtol=1e-9)
    assert r["linearisation"] == summary["linearisation"]

    _, fine_summary = _frf(tmp_path, model, "fine", "--f-min", "1", "--f-max", "10", "--points", "4000")
    assert main(["sensitivity", "--model", model, "--metric", "am_peak", "--out", str(tmp_path / "s")]) == 0
    s = json.loads((tmp_path / "s" / "sensitivity.json").read_text())
    assert s["value"] == pytest.approx(fine_summary["am"]["peak_magnitude"], rel=1e-5)
    assert s["linearisation"] == summary["linearisation"]


def test_input_effect_in_simulate_and_sensitivity(tmp_path):
    delay = _with_effect(tmp_path, "delay", DELAY)
    t = np.arange(0.0, 6.0, 1e-3)
    front = 0.01 * np.sin(2 * np.pi * 1.7 * t) + 0.004 * np.sin(2 * np.pi * 6.3 * t + 0.4)
    (tmp_path / "front.csv").write_text("t,road_front\n" + "\n".join(f"{a:.6f},{b:.9e}" for a, b in zip(t, front,
                                                                                                      strict=True)))
    rear = np.interp(t - 0.19, t, front)  # by hand: the rear meets the front profile 0.19 s later
    (tmp_path / "both.csv").write_text("t,road_front,road_rear\n" + "\n".join(
        f"{a:.6f},{b:.9e},{c:.9e}" for a, b, c in zip(t, front, rear, strict=True)))
    assert main(["simulate", str(tmp_path / "front.csv"), "--model", delay, "--out", str(tmp_path / "a.csv")]) == 0
    assert main(["simulate", str(tmp_path / "both.csv"), "--out", str(tmp_path / "b.csv")]) == 0
    assert main(["simulate", str(tmp_path / "front.csv"), "--out", str(tmp_path / "c.csv")]) == 0
    a, b, c = (np.loadtxt(tmp_path / f"{x}.csv", delimiter=",", skiprows=1) for x in "abc")
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    assert np.max(np.abs(a[:, 1] - c[:, 1])) > 0.05 * np.max(np.abs(c[:, 1]))  # the delay mattered

    # the model's delay at the road's speed = the road excitation's own wheelbase; as printed the front road
    # has no path to the rider (erratum 3), so the delay shows only with a fork-to-chassis element
    fork = {"name": "fork_to_chassis", "between": ["handlebar", "chassis"], "stiffness": 30000.0, "damping": 800.0}
    forked = _paper()
    forked["elements"].append(fork)
    plain = _write(tmp_path / "forked.yaml", forked)
    forked["effects"] = [DELAY]
    delay = _write(tmp_path / "forked_delay.yaml", forked)
    args = ["sensitivity", "--metric", "head_aw", "--speed-kmh", "30"]
    assert main([*args, "--model", delay, "--out", str(tmp_path / "s1")]) == 0
    assert main([*args, "--model", plain, "--wheelbase-m", "1.23", "--out", str(tmp_path / "s2")]) == 0
    assert main([*args, "--model", plain, "--out", str(tmp_path / "s3")]) == 0
    s1, s2, s3 = (json.loads((tmp_path / x / "sensitivity.json").read_text())["value"] for x in ("s1", "s2", "s3"))
    assert s1 == pytest.approx(s2, rel=1e-12)
    assert abs(s1 / s3 - 1) > 0.01


def test_sensitivity_reaches_effect_parameters(tmp_path):
    """d(am_peak)/d(scale) by the chain rule through the realisation = central differences of the metric."""
    from moto_vib_ros.dynamics.sensitivity import get_parameter, metric_and_gradient, parameter_names, set_parameter

    model = load_model(_with_effect(tmp_path, "heavy", HEAVY)).with_effects(
        load_model(_with_effect(tmp_path, "asym", ASYM)).effects[0])
    names = ["rider_mass_scale.scale", "asymmetric_damping:buttocks.c_compression", "c:buttocks", "m:head"]
    assert set(names) <= set(parameter_names(model))
    value, grad = metric_and_gradient(model, "am_peak", names)
    for name, g in zip(names, grad, strict=True):
        x = get_parameter(model, name)
        h = 1e-4 * x
        fd = (metric_and_gradient(set_parameter(model, name, x + h), "am_peak", [])[0]
              - metric_and_gradient(set_parameter(model, name, x - h), "am_peak", [])[0]) / (2 * h)
        assert g * x / value == pytest.approx(fd * x / value, rel=1e-4, abs=1e-7), name
    assert grad[2] == 0.0  # the asymmetric damper replaces the netlist's c of its element
