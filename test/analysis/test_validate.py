"""``moto-vib validate``: measured H1 curves of bags against the model (SYNTHETIC plants)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros.analysis.validate import validate
from moto_vib_ros.cli import main
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.model import load_model, package_share
from moto_vib_ros.synthetic.sample_bags import make_rig_sweep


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
    from moto_vib_ros.synthetic.sample_bags import T0_S, write_input_bag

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


def test_a_model_whose_contact_changes_mid_ride_is_scored_part_by_part(tmp_path):
    """SYNTHETIC ride: the rider's buttocks contact k x 0.6, c x 0.7 from 50 s (test/support/effect_plants.py,
    the plant solved exactly through the change). The model that says so (from_s: 50) scores each part against
    its own regime's curves; the model without the change scores the second part worse."""
    from dataclasses import replace

    from moto_vib_ros import topics as T
    from moto_vib_ros.model.effects import ElementChange
    from moto_vib_ros.model.netlist import TimedEffect

    from support.effect_plants import ride_changed_mid_ride

    bag = ride_changed_mid_ride(tmp_path / "ride", np.random.default_rng(41), "buttocks", (0.6, 0.7), 50.0, 100.0,
                                {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400,
                                 T.SEAT_FORCE: 250}, 41, "a mid-ride change of the seat contact")
    timed = replace(load_model(), timed=(TimedEffect(ElementChange("buttocks", 0.6, 0.7), 50.0),))
    res = validate(bag, timed)
    assert [(r["from_s"], r["until_s"], r["effects"]) for r in res["regimes"]] == [
        (0.0, 50.0, []), (50.0, None, ["element_change:buttocks"])]
    eps = [{q: r["quantities"][q]["eps_model_vs_measured"] for q in ("sth", "am")} for r in res["regimes"]]
    untimed = validate(bag, load_model())  # the whole ride against the model without the change
    second = {q: validate_part(bag, 50.0, q) for q in ("sth", "am")}
    print(f"\nREGIMES eps per part {eps}; the untimed model on the whole ride "
          f"{ {q: untimed['quantities'][q]['eps_model_vs_measured'] for q in ('sth', 'am')} }, on the second part "
          f"{second}")
    for part in eps:
        assert part["sth"] > 0.97 and part["am"] > 0.97, eps
    for q in ("sth", "am"):
        assert second[q] < eps[1][q] - 0.02, (q, second, eps)
    # the command: one section and one set of figures per part, and the long table says which part a row is of
    import pandas as pd

    from moto_vib_ros.model import save_model

    model = save_model(timed, tmp_path / "timed.yaml")
    assert main(["validate", str(bag), "--model", str(model), "--out", str(tmp_path / "v")]) == 0
    report = (tmp_path / "v" / "report.md").read_text()
    assert "## From 0 s to 50 s" in report and "## From 50 s to the end: element_change:buttocks" in report
    assert (tmp_path / "v" / "sth_regime2.png").stat().st_size > 10_000
    df = pd.read_csv(tmp_path / "v" / "curves.csv")
    assert sorted(set(df.from_s)) == [0.0, 50.0] and set(df.quantity) == {"sth", "am", "dpmi"}


def validate_part(bag, start_s: float, quantity: str) -> float:
    """eps of the model without the change on the ride from ``start_s`` (a ride cut there, validated as it is)."""
    from moto_vib_ros.analysis.validate import _scored
    from moto_vib_ros.dsp.spectra import log_band_grid
    from moto_vib_ros.recording.dataset import load_bag

    ride = load_bag(bag).window(start_s)
    return _scored(ride, load_model(), [], log_band_grid(0.5, 20.0, 30), 0.8, str(bag))["quantities"][quantity][
        "eps_model_vs_measured"]
