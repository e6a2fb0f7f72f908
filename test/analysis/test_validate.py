"""``moto-vib validate``: measured H1 curves of bags against the model (SYNTHETIC plants)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros.analysis.validate import validate
from moto_vib_ros.cli import main
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.model import load_model, package_share
from moto_vib_ros.recording.samples import make_rig_sweep


def test_rig_bag_measured_curves_match_model(tmp_path):
    bag = package_share() / "bags" / "rig_sine_sweep"
    assert main(["validate", str(bag), "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "validation.json").read_text())
    model = load_model()
    for q in ("sth", "am", "dpmi"):
        e = res["quantities"][q]
        assert e["eps_model_vs_measured"] > 0.97, q
        f = np.array(e["freq_hz"])
        band = (f >= 1.0) & (f <= 15.0) & (np.array(e["coherence"]) > 0.9)
        model_q = np.abs(getattr(rider_responses(model, f[band]), q).value)
        np.testing.assert_allclose(np.array(e["measured_magnitude"])[band], model_q, rtol=0.03, err_msg=q)
        assert (tmp_path / f"{q}.png").stat().st_size > 10_000
    assert "paper_text_experimental_points" in res["quantities"]["sth"]["references"]
    # the same curves as one long table that pandas reads as it is
    import pandas as pd

    df = pd.read_csv(tmp_path / "curves.csv")
    for q in ("sth", "am", "dpmi"):
        rows, e = df[df.quantity == q], res["quantities"][q]
        np.testing.assert_allclose(rows.freq_hz, e["freq_hz"], rtol=1e-9)
        np.testing.assert_allclose(rows.measured_magnitude, e["measured_magnitude"], rtol=1e-9)
        np.testing.assert_allclose(rows.model_magnitude, np.abs(getattr(rider_responses(model, rows.freq_hz.to_numpy()),
                                                                        q).value), rtol=1e-9)
        assert int(rows.coherent.sum()) == e["coherent_bins"] and set(rows.unit) == {
            {"sth": "-", "am": "kg", "dpmi": "N s/m"}[q]}


def test_heavier_rider_is_seen_in_measured_apparent_mass(tmp_path):
    """A SYNTHETIC plant whose rider is 20 % heavier: the measured AM's low-frequency plateau is the
    plant's rider mass (72.8 kg), not the model's 60.7 kg, and eps drops."""
    model = load_model()
    heavy = model
    for r in model.rider:
        heavy = heavy.with_mass(r, 1.2 * model.masses[model.node_index(r)])
    bag = make_rig_sweep(tmp_path, heavy, seed=7, duration=60.0)
    res = validate(bag, model)
    am = res["quantities"]["am"]
    f = np.array(am["freq_hz"])
    low = (f < 0.8) & (np.array(am["coherence"]) > 0.9)
    assert np.mean(np.array(am["measured_magnitude"])[low]) == pytest.approx(1.2 * 60.67, rel=0.03)
    assert am["eps_model_vs_measured"] < 0.9
    ok = validate(package_share() / "bags" / "rig_sine_sweep", model)["quantities"]["am"]["eps_model_vs_measured"]
    assert am["eps_model_vs_measured"] < ok - 0.05


def test_validate_needs_the_measured_topics(tmp_path, capsys):
    from moto_vib_ros import topics as T
    from moto_vib_ros.recording.samples import T0_S, write_input_bag

    t = T0_S + np.arange(0, 20, 0.01)
    bag = write_input_bag(tmp_path / "road_only", {T.ROAD_FRONT: (t, np.zeros(t.size))}, "SYNTHETIC")
    assert main(["validate", str(bag), "--out", str(tmp_path / "o")]) == 2
    assert "needs /imu/seat" in capsys.readouterr().err


def test_example_script_runs_on_sample_bag():
    import re
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "analyse_ride.py"
    bag = package_share() / "bags" / "iso8608_class_c"
    run = subprocess.run([sys.executable, str(script), str(bag)], capture_output=True, text=True, check=True)
    eps = float(re.search(r"eps (\d\.\d+)", run.stdout).group(1))
    assert eps > 0.98
    nrmse = float(re.search(r"NRMSE (\d+\.\d+)", run.stdout).group(1))
    assert nrmse > 1.0  # the sample ride's undeclared wheelbase delay: the model misses the seat motion
