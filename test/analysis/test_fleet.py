"""``moto-vib fleet`` on a LocalCluster of 2 workers: SYNTHETIC rides from the test plant (its own M, C, K)
with undeclared wheelbase delays of different lengths, a clean ride and a damaged bag. Each ride's effect
is in fleet.json, the failure is reported without stopping the others, and a rerun skips rides done."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from plants import MultiSine, Plant

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.model import load_model

pytest.importorskip("distributed")
RATES = {T.ROAD_FRONT: 250.0, T.ROAD_REAR: 250.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 200.0}
SPEED = 9.0


def _ride(path, wheelbase, seed, duration=40.0):
    plant = Plant.paper()
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    t = np.arange(0.0, duration, 1.0 / PLANT_RATE_HZ)
    rear = shifted(front, wheelbase / SPEED) if wheelbase else front
    out = steady_state_plant(plant, front, rear, t)
    rear_stream = None if wheelbase else front  # a clean ride's rear road is measured; otherwise the model's
    return write_ride(path, plant, out, t, front, rear_stream, RATES, seed, speed=SPEED,
                      label="fleet test ride")


@pytest.fixture(scope="module")
def rides(tmp_path_factory):
    root = tmp_path_factory.mktemp("season")
    truth = {"monday/short_wb": 1.20, "monday/long_wb": 1.40, "tuesday": 1.30}
    for name, wb in truth.items():
        _ride(root / name, wb, seed=len(name))
    broken = _ride(root / "broken", 1.3, seed=4)
    mcap = next(broken.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 3])
    return root, truth


def test_a_fleet_of_rides_on_two_dask_workers(rides, tmp_path, capsys):
    root, truth = rides
    out = tmp_path / "fleet"
    assert main(["fleet", str(root), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    doc = json.loads((out / "fleet.json").read_text())
    by_bag = {r["bag"]: r for r in doc["rides"]}
    assert set(by_bag) == {str(root / k) for k in truth} | {str(root / "broken")}
    for name, wb in truth.items():
        r = by_bag[str(root / name)]
        assert [e["name"] for e in r["effects"]] == ["wheelbase_delay"], r
        p = r["effects"][0]["parameters"]
        assert p["delay_s"] == pytest.approx(wb / SPEED, rel=0.05)
        lo, hi = r["effects"][0]["intervals"]["delay_s"]
        assert lo <= p["delay_s"] <= hi
        assert r["error_after"]["seat_nrmse"] < 0.5 * r["error_before"]["seat_nrmse"]
    broken = by_bag[str(root / "broken")]
    assert broken["verdict"] == "failed" and "damaged bag" in broken["error"]
    s = doc["summary"]
    assert (s["rides"], s["diagnosed"], s["failed"], s["skipped_as_done"]) == (4, 3, 1, 0)
    (wheelbase,) = s["recurring_effects"]
    assert wheelbase["name"] == "wheelbase_delay" and wheelbase["rides"] == 3 and wheelbase["share"] == 1.0
    delays = sorted(wb / SPEED for wb in truth.values())
    assert wheelbase["parameters"]["delay_s"]["median"] == pytest.approx(delays[1], rel=0.05)
    assert wheelbase["parameters"]["delay_s"]["min"] == pytest.approx(delays[0], rel=0.05)
    consensus = load_model(s["consensus_model"])  # a model file like any other
    assert [e.name for e in consensus.effects] == ["wheelbase_delay"]
    rows = list(csv.DictReader((out / "fleet.csv").open()))
    assert len(rows) == 4 and {r["effect"] for r in rows} == {"wheelbase_delay", ""}
    assert (out / "fleet_parameters.png").stat().st_size > 10_000
    for name in truth:
        assert (out / "rides" / name.replace("/", "__") / "augmented_model.yaml").exists()
    # a rerun diagnoses only what is not done (the damaged ride), and says so
    capsys.readouterr()
    assert main(["fleet", str(root), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    again = json.loads((out / "fleet.json").read_text())["summary"]
    assert (again["skipped_as_done"], again["failed"]) == (3, 1)
    assert "3 already done" in capsys.readouterr().out


def test_fleet_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["fleet", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "no bags found" in capsys.readouterr().err
    assert main(["fleet", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["fleet", str(tmp_path), "--out", str(tmp_path / "o"), "--workers", "0"])
    assert exit_.value.code == 2 and "--workers: got '0'" in capsys.readouterr().err


def test_recurring_effects_spread_and_the_circular_mean_of_a_phase():
    from moto_vib_ros.analysis.fleet import recurring_effects

    def ride(bag, phase, force):
        return {"bag": bag, "verdict": "explained", "effects": [
            {"name": "engine_harmonic", "target": "chassis",
             "parameters": {"node": "chassis", "freq_hz": 14.3, "force_n": force, "phase_rad": phase}}]}

    rides = [ride("a", 3.1, 70.0), ride("b", -3.1, 80.0), ride("c", 3.0, 90.0),
             {"bag": "d", "verdict": "failed", "effects": []}]
    (e,) = recurring_effects(rides)
    assert (e["rides"], e["share"]) == (3, 1.0)  # of the diagnosed rides; the failed one does not count
    assert e["parameters"]["force_n"] == {"median": 80.0, "min": 70.0, "max": 90.0, "q25": 75.0, "q75": 85.0,
                                          "rides": 3}
    phase = e["parameters"]["phase_rad"]["median"]  # 3.1, -3.1 and 3.0 rad lie near pi, not near 0
    assert abs(abs(phase) - np.pi) < 0.1
