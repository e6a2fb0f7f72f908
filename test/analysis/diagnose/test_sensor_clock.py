"""`diagnose` and the live pipeline on SYNTHETIC rides whose logger clock runs at the wrong rate: the plant of
test/support/effect_plants.py stamps a stream with a clock of its own that gains a fixed number of ppm from the
plant's start (and may start late), a drift over the ride the package is not told of.

A clock that drifts shifts its stream by an amount that grows over the ride: one constant offset explains
part of it at best. It must be named as the stream's clock rate within 3 % and inside its 95 % interval, its
offset at its reference stamp as the plant's clock gives it there, with nothing else beside it but what the
plant has; a clock of the right rate with a constant offset stays the simpler `sensor_time_offset`.
"""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.model import load_model, save_model

from support.effect_plants import PLANT_RATE_HZ, T0_S, shifted, steady_state_plant, write_ride
from support.live_residual import live_head_nrmse
from support.plants import MultiSine, Plant

RATES = {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 250}


def _ride(tmp_path, seed: int, seconds: float, plant: Plant | None = None, **sensors):
    plant = plant or Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, seconds, 1.0 / PLANT_RATE_HZ)
    return write_ride(tmp_path / "ride", plant, steady_state_plant(plant, front, rear, t), t, front, rear, RATES,
                      seed, label="a logger clock", **sensors)


def _print(res, tag: str) -> None:
    print(f"\n{tag}: {res['verdict']}; {[(e['name'], e['parameters'], e['intervals']) for e in res['effects']]}; "
          f"not reported {[(r['name'], r['reason']) for r in res['not_reported']]}")


def _clock_found(res, topic: str, ppm: float, start_offset_s: float) -> dict:
    eff = next(e for e in res["effects"] if e["name"] == "sensor_clock_rate")
    p, iv = eff["parameters"], eff["intervals"]
    assert p["topic"] == topic
    assert p["rate_ppm"] == pytest.approx(ppm, rel=0.03) and iv["rate_ppm"][0] <= ppm <= iv["rate_ppm"][1], eff
    # the plant's clock at the reference stamp: late by the start offset plus what it gained since the start
    expected = start_offset_s + ppm * 1e-6 * (p["since_s"] - T0_S)
    assert p["offset_s"] == pytest.approx(expected, abs=2e-4), (eff, expected)
    before, after = res["error_before"]["by_comparison"], res["error_after"]["by_comparison"]
    assert all(after[k] <= before[k] * 1.02 for k in before), (before, after)
    assert res["verdict"] == "explained"
    return eff


@pytest.mark.parametrize("topic,ppm,start_offset_s,seed", [
    (T.IMU_HEAD, 300.0, 0.0, 91),  # a helmet logger gaining 30 ms over the 100 s ride
    (T.IMU_SEAT, -200.0, 0.005, 92),  # the seat IMU (the rider path's drive) started 5 ms late and losing
])
def test_a_logger_clock_that_drifts_is_found_as_its_rate(tmp_path, topic, ppm, start_offset_s, seed):
    bag = _ride(tmp_path, seed, 100.0, clock_rates_ppm={topic: ppm}, stamp_offsets={topic: start_offset_s})
    run = diagnose(bag, load_model())
    res = run.to_dict()
    _print(res, f"CLOCK {topic} {ppm} ppm")
    _clock_found(res, topic, ppm, start_offset_s)
    assert [e["name"] for e in res["effects"]] == ["sensor_clock_rate"], res["effects"]
    # one clock all through the ride: its offset and rate refitted on windows are the same (tracks constant)
    assert {tr["parameter"] for tr in res["tracks"]} == {"offset_s", "rate_ppm"}, res["tracks"]
    assert not any(tr["drifts"] for tr in res["tracks"]), res["tracks"]
    # the augmented model read back from its file corrects the stamps live: the residual is the offline one
    save_model(run.final_model, tmp_path / "augmented_model.yaml")
    augmented = load_model(tmp_path / "augmented_model.yaml")
    paper, fixed = (live_head_nrmse(bag, m, "imu_seat", RATES[T.IMU_HEAD]) for m in (load_model(), augmented))
    offline = res["error_after"]["by_comparison"]["rider.head"]
    print(f"live head NRMSE: paper {paper:.4f}, augmented {fixed:.4f}, offline after {offline:.4f}")
    assert fixed < 0.5 * paper and fixed == pytest.approx(offline, rel=0.15), (paper, fixed, offline)


def test_a_constant_offset_stays_an_offset(tmp_path):
    bag = _ride(tmp_path, 75, 50.0, stamp_offsets={T.IMU_HEAD: 0.009})
    res = diagnose(bag, load_model()).to_dict()
    _print(res, "CLOCK /imu/head 9 ms late, right rate")
    assert [(e["name"], e["parameters"]["topic"]) for e in res["effects"]] == [("sensor_time_offset", T.IMU_HEAD)]
    assert res["effects"][0]["parameters"]["offset_s"] == pytest.approx(0.009, abs=2e-4)


def test_a_drifting_helmet_clock_beside_luggage(tmp_path):
    bag = _ride(tmp_path, 93, 100.0, Plant.paper().mass_changed("chassis", 1.3), clock_rates_ppm={T.IMU_HEAD: 300.0})
    res = diagnose(bag, load_model()).to_dict()
    _print(res, "CLOCK /imu/head 300 ppm beside chassis x 1.3")
    _clock_found(res, T.IMU_HEAD, 300.0, 0.0)
    assert sorted(e["name"] for e in res["effects"]) == ["mass_change", "sensor_clock_rate"], res["effects"]
    mass = {e["name"]: e for e in res["effects"]}["mass_change"]
    assert mass["parameters"]["node"] == "chassis" and mass["parameters"]["factor"] == pytest.approx(1.3, rel=0.05)
