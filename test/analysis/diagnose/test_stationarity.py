"""The stationarity test of `diagnose` (moto_vib_ros/analysis/diagnose/stationarity.py): its false-alarm rate
against its nominal level on series with no change, its location of a change it is given, and on SYNTHETIC
rides (test/support/effect_plants.py): none on clean rides, the moment a rider's seat contact changes found
with an interval that holds it, each part diagnosed on its own with `--start`/`--duration`, and the whole
ride as one model of two regimes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.stationarity import ALPHA, change_point, stationarity
from moto_vib_ros.cli import main
from moto_vib_ros.model import load_model
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant

RATES = {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 250}
CHANGE_S = 55.0


def test_no_more_false_alarms_than_the_level_on_series_without_a_change():
    rng = np.random.default_rng(1)
    p = [change_point(rng.normal(0.0, 0.3, 60), 1, rng)[1] for _ in range(300)]
    rate = float(np.mean(np.array(p) < ALPHA))
    assert rate <= 2.5 * ALPHA, rate  # binomial: 300 draws at 1 % give at most 2.3 % 99 times in 100


def test_a_shift_is_found_where_it_is():
    rng = np.random.default_rng(2)
    hits, shifts = 0, []
    for _ in range(40):
        y = np.concatenate([rng.normal(0.0, 0.3, 25), rng.normal(0.6, 0.3, 35)])
        _, p, shift, (lo, hi) = change_point(y, 1, rng)
        assert p < ALPHA
        shifts.append(shift)
        hits += lo <= 25 <= hi
    assert hits >= 36, hits  # a 95 % interval: 38 of 40 expected
    # the shift's standard error is 0.3 sqrt(1/25 + 1/35) = 0.078 at the true split
    assert np.mean(shifts) == pytest.approx(0.6, abs=0.05) and np.all(np.abs(np.array(shifts) - 0.6) < 0.3)


def _ride(tmp_path, seed: int, change: bool, seconds: float = 100.0):
    """SYNTHETIC: the paper plant in steady state; with ``change`` the seat cushion k x 0.6, c x 0.7 from 55 s
    (the rider sits differently), the two steady states joined over 0.5 s."""
    plant = Plant.paper()
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, seconds, 1.0 / PLANT_RATE_HZ)
    out = steady_state_plant(plant, front, rear, t)
    if change:
        other = steady_state_plant(plant.element_changed("seat_cushion", 0.6, 0.7), front, rear, t)
        w = np.clip((t - CHANGE_S) / 0.5, 0.0, 1.0)
        out = {k: (1 - w) * out[k] + w * other[k] for k in out}
    return write_ride(tmp_path / f"ride{seed}", plant, out, t, front, rear, RATES, seed, label="a mid-ride change")


@pytest.mark.parametrize("seed", [311, 312, 313, 314])
def test_a_clean_ride_is_stationary(tmp_path, seed):
    d = Problem(load_bag(_ride(tmp_path, seed, False)), load_model(), 400.0)
    ctx = d.context(d.base_model)
    st = stationarity(ctx.meas, ctx.pred, ctx.scorer, d.split.warm, d.data.fs, d.split.warm / d.data.fs,
                      d.noise_power(ctx))
    assert st.stationary and len(st.tested) == 5 and st.blocks >= 30, st  # 3 s blocks of the 95 s after warm-up


def test_a_change_of_the_seat_contact_is_located_and_each_part_diagnosed(tmp_path):
    bag = _ride(tmp_path, 315, True)
    res = diagnose(bag, load_model()).to_dict()
    changes = res["stationarity"]["before"]["changes"]
    print(f"\nSTATIONARITY before: {changes}; after: {res['stationarity']['after']['changes']}; {res['verdict']}")
    road = [c for c in changes if c["comparison"].startswith("road.")]
    assert road, changes
    for c in road:
        assert c["interval_s"][0] <= CHANGE_S <= c["interval_s"][1] and c["interval_s"][1] - c["interval_s"][0] <= 12
        assert c["cost_ratio"] > 1.25
    # untuned (this ride was written before the parts of a ride were diagnosed apart): the whole ride is one
    # model of two regimes, the new contact from the moment found
    found = [(e["name"], e.get("from_s"), e["parameters"], e["intervals"]) for e in res["effects"]]
    print(f"REGIMES {res['regimes']['whole_ride']}: {res['verdict']}, {found}")
    assert res["verdict"] == "explained" and res["regimes"]["whole_ride"]["verdict"] == "unexplained"
    (name, from_s, params, intervals), = found
    assert name == "element_change" and params["element"] == "seat_cushion" and abs(from_s - CHANGE_S) <= 3.0
    for key, true in (("stiffness_factor", 0.6), ("damping_factor", 0.7)):
        assert intervals[key][0] <= true <= intervals[key][1], (key, intervals)
    # the part after the change, on its own: the new seat contact, found as what it is
    out = tmp_path / "after"
    assert main(["diagnose", str(bag), "--out", str(out), "--start", f"{CHANGE_S + 1}", "--quiet"]) == 0
    part = json.loads((out / "diagnosis.json").read_text())
    print(f"PART after {CHANGE_S + 1} s: {[(e['name'], e['parameters']) for e in part['effects']]}")
    assert part["window"] == {"start_s": CHANGE_S + 1, "duration_s": None}
    assert part["stationarity"]["after"]["stationary"]
    seat = [e for e in part["effects"] if e["name"] == "element_change"]
    assert len(seat) == 1 and seat[0]["parameters"]["element"] == "seat_cushion", part["effects"]
    assert seat[0]["parameters"]["stiffness_factor"] == pytest.approx(0.6, rel=0.1)
    # and the part before it: the model given fits
    out = tmp_path / "before"
    assert main(["diagnose", str(bag), "--out", str(out), "--duration", f"{CHANGE_S - 1}", "--quiet"]) == 0
    part = json.loads((out / "diagnosis.json").read_text())
    assert part["effects"] == [] and part["stationarity"]["before"]["stationary"], part["effects"]


def test_a_window_outside_the_ride_is_one_line(tmp_path, capsys):
    bag = _ride(tmp_path, 316, False, 40.0)
    assert main(["diagnose", str(bag), "--out", str(tmp_path / "x"), "--start", "500", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no sample from 500 s on" in err[0] and "expected a start inside the ride" in err[0]
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal, in one line too
        main(["diagnose", str(bag), "--out", str(tmp_path / "x"), "--duration", "-3", "--quiet"])
    assert exc.value.code == 2 and "--duration: got '-3', expected a positive number" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
