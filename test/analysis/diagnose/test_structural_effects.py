"""`diagnose` beyond the named nonlinear effects: a changed element, a missing element, a changed mass, on
SYNTHETIC rides from plants whose netlists are edited in test code (test/support/plants.py builds their M, C, K
itself); the code under test gets only the bag and the paper's model.

Tolerances are those stated for structural effects (k within 30 %, c within 50 %) and the right target;
the README states what these cases measured. Intervals are the 95 % cluster-robust ones of
moto_vib_ros.analysis.diagnose.refinement; their coverage is tested over ten noise seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.analysis.diagnose.context import Fit
from moto_vib_ros.analysis.diagnose.refinement import refine_effect
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import MissingElement, SensorTimeOffset
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, rear_track, rk4_plant, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant


def _rates(road: float, seat: float, head: float, force: float) -> dict[str, float]:
    return {T.ROAD_FRONT: road, T.ROAD_REAR: road, T.IMU_SEAT: seat, T.IMU_HEAD: head, T.SEAT_FORCE: force}


def _ride(tmp_path, plant: Plant, seed: int, rates, duration_s: float = 50.0, **kw):
    rng = np.random.default_rng(seed)
    front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = rear_track(front, 0.15, rng, 0.05) if kw.pop("own_rear_track", False) else shifted(front, 0.15)
    t = np.arange(0.0, duration_s, 1.0 / PLANT_RATE_HZ)
    out = steady_state_plant(plant, front, rear, t)
    return write_ride(tmp_path / f"ride{seed}", plant, out, t, front, rear, rates, seed, **kw)


def _diagnose(bag):
    res = diagnose(bag, load_model()).to_dict()
    print(f"\nDIAGNOSIS {bag.name}: {res['verdict']}; "  # shown with pytest -s (README figures)
          f"{[(e['name'], e['parameters'], e['intervals']) for e in res['effects']]}")
    return res


@pytest.mark.parametrize("k_factor,c_factor,rates,seed,kw", [
    (0.6, 1.8, _rates(400, 400, 400, 400), 1, {}),
    # another seed, rates at a non-integer ratio to the plant's, jittered stamps, a rear track of its own
    (0.7, 1.5, _rates(333, 500, 250, 300), 2, {"jitter_s": 2e-4, "own_rear_track": True}),
])
def test_a_softer_more_damped_seat_cushion_is_an_element_change(tmp_path, k_factor, c_factor, rates, seed, kw):
    plant = Plant.paper().element_changed("seat_cushion", k_factor, c_factor)
    res = _diagnose(_ride(tmp_path, plant, seed, rates, **kw))
    names = [e["name"] for e in res["effects"]]
    assert names == ["element_change"], names  # one effect, not an asymmetric damper elsewhere
    p = res["effects"][0]["parameters"]
    assert p["element"] == "seat_cushion"
    assert p["stiffness_factor"] == pytest.approx(k_factor, rel=0.3)
    assert p["damping_factor"] == pytest.approx(c_factor, rel=0.5)
    assert set(res["effects"][0]["intervals"]) == {"stiffness_factor", "damping_factor"}
    assert res["error_after"]["seat_nrmse"] < res["error_before"]["seat_nrmse"]


@pytest.mark.parametrize("rates,seed", [(_rates(400, 400, 400, 400), 11), (_rates(200, 400, 200, 400), 12)])
def test_a_softer_less_damped_seat_cushion_is_the_cushion_not_a_body_on_the_seat(tmp_path, rates, seed):
    """The cushion k x 0.6, c x 0.7: a body on a soft mount on the seat predicts the noisy held-out part as
    well (its three parameters shrink towards what input noise favours), so the choice compares each
    candidate's held-out cost above its own noise-only cost; the cushion is named, at 400 Hz and with the
    road and head at 200 Hz (development cases of that choice; the raw held-out cost names a body on the seat)."""
    plant = Plant.paper().element_changed("seat_cushion", 0.6, 0.7)
    res = _diagnose(_ride(tmp_path, plant, seed, rates))
    assert [e["name"] for e in res["effects"]] == ["element_change"], res["effects"]
    e = res["effects"][0]
    assert e["parameters"]["element"] == "seat_cushion"
    for k, true in (("stiffness_factor", 0.6), ("damping_factor", 0.7)):
        lo, hi = e["intervals"][k]
        assert lo <= true <= hi, (k, lo, hi)
    assert res["verdict"] == "explained"
    for out in ("seat_nrmse", "head_nrmse", "force_nrmse"):
        assert res["error_after"][out] <= res["error_before"][out]


def test_a_spring_damper_between_front_wheel_and_chassis_is_a_missing_element(tmp_path):
    plant = Plant.paper().element_added("front_wheel", "chassis", 30000.0, 800.0)
    res = _diagnose(_ride(tmp_path, plant, 3, _rates(500, 400, 400, 250)))
    assert [e["name"] for e in res["effects"]] == ["missing_element"]
    p = res["effects"][0]["parameters"]
    assert sorted(p["between"]) == ["chassis", "front_wheel"]
    assert p["stiffness"] == pytest.approx(30000.0, rel=0.3)
    assert p["damping"] == pytest.approx(800.0, rel=0.5)
    assert res["error_after"]["seat_nrmse"] < 0.5 * res["error_before"]["seat_nrmse"]
    assert res["verdict"] == "explained"


def test_a_missing_element_is_found_through_drifting_sensors(tmp_path):
    """Half of every sensor's noise variance is drift (0.2 Hz corner): the element is still found, and with
    the drift read under the band what is left is noise."""
    plant = Plant.paper().element_added("front_wheel", "chassis", 30000.0, 800.0)
    res = _diagnose(_ride(tmp_path, plant, 5, _rates(400, 500, 250, 250), coloured=True))
    assert [e["name"] for e in res["effects"]] == ["missing_element"]
    p = res["effects"][0]["parameters"]
    assert sorted(p["between"]) == ["chassis", "front_wheel"]
    assert p["stiffness"] == pytest.approx(30000.0, rel=0.3)
    assert p["damping"] == pytest.approx(800.0, rel=0.5)
    assert res["verdict"] == "explained", res["residual_class"]


def test_luggage_on_the_chassis_is_a_mass_change(tmp_path):
    plant = Plant.paper().mass_changed("chassis", 1.3)
    res = _diagnose(_ride(tmp_path, plant, 4, _rates(400, 1000, 400, 200)))
    assert [e["name"] for e in res["effects"]] == ["mass_change"]
    p = res["effects"][0]["parameters"]
    assert p["node"] == "chassis"
    assert p["factor"] == pytest.approx(1.3, rel=0.05)


@pytest.mark.parametrize("rates,seed,kw", [
    (_rates(100, 100, 100, 100), 6, {}),
    (_rates(2000, 1000, 500, 1000), 7, {"jitter_s": 1e-4, "own_rear_track": True}),
    (_rates(250, 333, 400, 150), 9, {"jitter_s": 5e-4}),
])
def test_a_clean_ride_gets_no_effect_at_any_rate(tmp_path, rates, seed, kw):
    res = _diagnose(_ride(tmp_path, Plant.paper(), seed, rates, **kw))
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual", res["residual_class"]


def test_a_clean_ride_with_drifting_sensors_gets_no_effect(tmp_path):
    """Every sensor drifts (half its noise variance, 0.2 Hz corner): the drift's in-band tail is read under the
    band and counted as noise, so nothing is reported and the ride is clean."""
    res = _diagnose(_ride(tmp_path, Plant.paper(), 10, _rates(400, 400, 400, 400), coloured=True))
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual", res["residual_statistics"]
    before = res["residual_statistics"]["before"]
    assert all(s["drift_at_band_edge"] > 10 for s in before.values()), before


def test_an_offset_below_a_tenth_of_a_sample_is_not_reported(tmp_path):
    bag = _ride(tmp_path, Plant.paper(), 8, _rates(400, 400, 400, 400))
    run = Diagnosis(load_bag(bag), load_model())
    ctx = run.problem.context(run.problem.base_model)
    assert run.judge.significant(ctx, SensorTimeOffset(T.IMU_SEAT, -40e-6)) is None  # a hundredth of 2.5 ms
    assert "resolution" in run.judge.rejected[-1]["reason"]
    # judged as a round judges it: a 2 ms seat clock the ride does not have makes the held-out part worse
    judged = run.judge(ctx, ctx, run.problem.base_model, Fit(SensorTimeOffset(T.IMU_SEAT, 2e-3), 0.0))
    assert not judged.accepted and judged.checked is None
    assert judged.reason.startswith("does not improve the held-out part"), judged
    assert run.judge.rejected[-1]["reason"] == judged.reason


def test_intervals_cover_the_true_value_over_ten_noise_seeds(tmp_path):
    """The 95 % interval of a missing element's k and c holds the plant's value in >= 8 of 10 seeds (the fit,
    input-noise correction and interval exactly as diagnose makes them for a candidate)."""
    k, c = 30000.0, 800.0
    plant = Plant.paper().element_added("front_wheel", "chassis", k, c)
    hits = {"stiffness": 0, "damping": 0}
    widths = []
    for seed in range(10):
        bag = _ride(tmp_path, plant, 100 + seed, _rates(400, 400, 400, 400), duration_s=40.0)
        run = Diagnosis(load_bag(bag), load_model())
        ctx = run.problem.context(run.problem.base_model)
        eff = refine_effect(ctx, MissingElement(("front_wheel", "chassis"), 20000.0, 500.0), 60.0, max_nfev=20)
        eff, iv = run.judge.corrected_with_intervals(ctx, eff, 60.0)
        hits["stiffness"] += iv.contains("stiffness", k)
        hits["damping"] += iv.contains("damping", c)
        widths.append((iv.high - iv.low) / iv.value)
    print(f"\nCOVERAGE of 10 seeds: {hits}; relative widths (median) {np.median(widths, axis=0)}")
    assert hits["stiffness"] >= 8 and hits["damping"] >= 8, hits
    # and they are not vacuous: narrower than the stated tolerance for structural effects (30 %, 50 %)
    assert np.all(np.median(widths, axis=0) < [0.3, 0.5])


def test_the_riders_arms_are_an_element_across_the_seat(tmp_path):
    """Arms holding the handlebar (handlebar - upper torso, 8 kN/m, 300 N s/m): outside a library without
    elements across the seat (proxies, partially_explained), a missing element across the seat with them."""
    plant = Plant.paper().element_added("handlebar", "upper_torso", 8000.0, 300.0)
    res = _diagnose(_ride(tmp_path, plant, 11, _rates(400, 400, 400, 400)))
    assert [e["name"] for e in res["effects"]] == ["missing_element"]
    p = res["effects"][0]["parameters"]
    assert sorted(p["between"]) == ["handlebar", "upper_torso"]
    assert p["stiffness"] == pytest.approx(8000.0, rel=0.3)
    assert p["damping"] == pytest.approx(300.0, rel=0.5)


def test_a_top_box_is_a_body_on_a_mount(tmp_path):
    """A top box (12 kg on a 40 kN/m, 80 N s/m mount on the chassis: 9.2 Hz) is a node the model lacks. Without
    `attached_mass` no effect adds one: proxies (the cushion k x 0.88, c x 0.74, a rear_wheel - seat damper),
    partially_explained. Now `attached_mass` (run once after it was written, not tuned on this case)."""
    import math

    plant = Plant.paper().node_added("top_box", 12.0, "chassis", 40000.0, 80.0)
    res = _diagnose(_ride(tmp_path, plant, 11, _rates(400, 400, 400, 400)))
    assert [e["name"] for e in res["effects"]] == ["attached_mass"]
    p = res["effects"][0]["parameters"]
    w = 2 * math.pi * p["frequency_hz"]
    assert p["node"] == "chassis"
    assert p["mass_kg"] == pytest.approx(12.0, rel=0.3)
    assert p["mass_kg"] * w**2 == pytest.approx(40000.0, rel=0.3)
    assert 2 * p["damping_ratio"] * p["mass_kg"] * w == pytest.approx(80.0, rel=0.5)
    assert res["verdict"] == "explained"


def test_a_rattling_top_box_outside_the_library_is_not_explained_and_located(tmp_path):
    """A top box loose on its rack (12 kg; the mount 40 kN/m, 80 N s/m, its spring acting only beyond a 1 mm
    play: a dead zone, RK4 at 2 kHz) is outside the library, whose bodies hang on linear mounts. Whatever
    stands in for it, the verdict stays short of explained, and the report says where the residual lives."""
    k, gap = 40000.0, 1e-3
    plant = Plant.paper().node_added("top_box", 12.0, "chassis", k, 80.0)
    rng = np.random.default_rng(12)
    front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)
    # extra tension beyond the linear k e: -k e inside the play, -k gap sign(e) beyond it
    out = rk4_plant(plant, front, rear, t, "plant_chassis_top_box",
                    lambda e, v: -k * e if abs(e) < gap else -k * gap * np.sign(e))
    res = _diagnose(write_ride(tmp_path / "ride", plant, out, t, front, rear, _rates(400, 400, 400, 400), 12))
    assert res["verdict"] in ("unexplained", "partially_explained"), res["residual_class"]
    where = {u["path"]: u for u in res["unexplained_residual"]}
    assert "road_to_seat" in where, where
    for u in where.values():
        lo, hi = u["band_hz"]
        assert 0.5 <= lo < hi <= 20.0 and u["kind"].startswith(("linear", "nonlinear", "independent"))
        assert len(u["resembles"]) == 3 and all(0.0 <= r["share"] <= 1.0 for r in u["resembles"])
