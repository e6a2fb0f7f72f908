"""A ride of two regimes diagnosed as such (moto_vib_ros/analysis/diagnose/by_regime.py): the SYNTHETIC rider's
seat contact changes at 55 s (test/support/effect_plants.py: the plant solved exactly through the change, its
state continuous; the package is told nothing). `diagnose` finds the moment, diagnoses each part, and writes
one model of the whole ride whose effect starts there (``from_s``); that model, given back, leaves nothing to
explain in either part, and `validate` and the node read it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import make_diagnosis_report
from moto_vib_ros.analysis.diagnose.by_regime import diagnose
from moto_vib_ros.model import load_model

from support.effect_plants import ride_changed_mid_ride

RATES = {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 250}
CHANGE_S, K, C = 55.0, 0.6, 0.7


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    return ride_changed_mid_ride(tmp_path_factory.mktemp("regimes") / "ride", np.random.default_rng(316),
                                 "seat_cushion", (K, C), CHANGE_S, 120.0, RATES, 316,
                                 "the seat contact changes mid-ride")


@pytest.fixture(scope="module")
def diagnosed(ride, tmp_path_factory):
    out = tmp_path_factory.mktemp("diagnosed")
    doc = make_diagnosis_report(ride, out, load_model(), show_progress=False)
    return doc, out


def test_the_moment_and_the_change_after_it_are_found(diagnosed):
    doc, out = diagnosed
    reg = doc["regimes"]
    parts = [(p["from_s"], p["until_s"], p["verdict"], [e["parameters"] for e in p["effects"]]) for p in reg["parts"]]
    found = [(e["name"], e.get("from_s"), e["parameters"], e["intervals"]) for e in doc["effects"]]
    print(f"\nBY REGIME whole ride {reg['whole_ride']}; parts {parts}; effects {found}; "
          f"errors {doc['error_before']['head_nrmse']} -> {doc['error_after']['head_nrmse']}")
    first, second = reg["parts"]
    assert first["verdict"] == "no_significant_residual" and not first["effects"]
    assert doc["verdict"] == "explained" and [e["name"] for e in doc["effects"]] == ["element_change"]
    e = doc["effects"][0]
    assert e["target"] == "seat_cushion" and "until_s" not in e
    assert e["from_s"] == second["from_s"] and abs(e["from_s"] - CHANGE_S) <= 3.0  # one 3 s block
    lo, hi = doc["stationarity"]["before"]["changes"][0]["interval_s"]
    assert lo <= CHANGE_S <= hi
    for name, true in (("stiffness_factor", K), ("damping_factor", C)):
        a, b = e["intervals"][name]
        assert a <= true <= b and abs(e["parameters"][name] - true) < 0.05, (name, e)
    for key in ("seat_nrmse", "head_nrmse", "force_nrmse"):
        # the part after the change: from well above to the level of the part the model fits (sensor noise)
        floor, b, a = first["error_before"][key], second["error_before"][key], second["error_after"][key]
        print(f"{key}: first part {floor}, second part {b} -> {a}; pooled {doc['error_before'][key]} -> "
              f"{doc['error_after'][key]}")
        assert b > 1.3 * floor and a < 1.1 * floor and doc["error_after"][key] < doc["error_before"][key], key
    assert doc["stationarity"]["after"]["stationary"], doc["stationarity"]["after"]
    assert "## The parts of the ride" in (out / "report.md").read_text()


def test_the_model_written_is_the_ride_s_and_leaves_nothing_to_explain(diagnosed, ride, tmp_path):
    doc, out = diagnosed
    model = load_model(out / "augmented_model.yaml")
    assert not model.effects and len(model.timed) == 1 and model.timed[0].from_s == doc["effects"][0]["from_s"]
    again = diagnose(ride, model).to_dict()
    print(f"\nBY REGIME again: {again['verdict']}, parts {[p['verdict'] for p in again['regimes']['parts']]}")
    assert again["verdict"] == "no_significant_residual" and not again["effects"]
    # validate scores each part against its regime's curves
    from moto_vib_ros.cli import main

    augmented = str(out / "augmented_model.yaml")
    assert main(["validate", str(ride), "--model", augmented, "--out", str(tmp_path / "v")]) == 0
    val = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert [r["effects"] for r in val["regimes"]] == [[], ["element_change:seat_cushion"]]
