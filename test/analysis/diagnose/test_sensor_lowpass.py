"""`diagnose`, `validate` and the live pipeline on SYNTHETIC rides whose sensor reads through its own low-pass
(a MEMS IMU's DLPF, a logger's anti-alias filter): test/support/effect_plants.py runs scipy's digital Butterworth
or Bessel at the plant's 2 kHz on the sensed signal, gravity or weight included, before resampling it to the
sensor's rate. The package realises the filter otherwise (its analog response on the 400 Hz analysis grid
offline, second-order sections at the stream's rate live), and is given only the bag and the paper's model.

A filter acts on one stream: a group delay and a loss of magnitude towards its cutoff on every comparison
that uses it, which neither a clock offset (no magnitude) nor damping (through the body) gives. It must be
named as the sensor's low-pass, its cutoff within 3 % and inside its 95 % interval (or, for a form the band
cannot tell from another, among the forms reported as the same in the band), with no physical effect beside
it but the one the plant has, and no comparison's held-out error worse than before.
"""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.analysis.validate import validate
from moto_vib_ros.model import load_model, save_model

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.live_residual import live_head_nrmse
from support.plants import MultiSine, Plant

RATES = {T.ROAD_FRONT: 500, T.ROAD_REAR: 500, T.IMU_SEAT: 400, T.IMU_HEAD: 400, T.SEAT_FORCE: 250}


def _ride(tmp_path, seed: int, lowpass: dict, plant: Plant | None = None):
    plant = plant or Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, 50.0, 1.0 / PLANT_RATE_HZ)
    return write_ride(tmp_path / "ride", plant, steady_state_plant(plant, front, rear, t), t, front, rear, RATES,
                      seed, sensor_lowpass=lowpass, label="a sensor low-pass")


def _lowpass_found(res, topic: str, kind: str, order: int, cutoff: float) -> dict:
    print(f"\nSENSOR LOW-PASS {topic} {kind} {order} at {cutoff} Hz: {res['verdict']}; "
          f"{[(e['name'], e['parameters'], e['intervals'], e['alternatives']) for e in res['effects']]}; "
          f"not reported {[(r['name'], r['reason']) for r in res['not_reported']]}")
    eff = next(e for e in res["effects"] if e["name"] == "sensor_lowpass")
    assert eff["parameters"]["topic"] == topic, eff
    forms = [eff["parameters"]] + [a["parameters"] for a in eff["alternatives"] if a.get("same_in_band")]
    form = next((f for f in forms if (f["kind"], f["order"]) == (kind, order)), None)
    assert form is not None, forms
    assert form["cutoff_hz"] == pytest.approx(cutoff, rel=0.03), forms
    if form is eff["parameters"]:
        lo, hi = eff["intervals"]["cutoff_hz"]
        assert lo <= cutoff <= hi, eff
    before, after = res["error_before"]["by_comparison"], res["error_after"]["by_comparison"]
    assert all(after[k] <= before[k] * 1.02 for k in before), (before, after)
    assert res["verdict"] == "explained"
    return eff


@pytest.mark.parametrize("topic,order,cutoff,seed,modes", [
    (T.IMU_HEAD, 2, 20.0, 81, ("road", "imu_seat")),  # a compared stream (an MPU-6050's 20 Hz DLPF)
    (T.IMU_SEAT, 2, 25.0, 82, ("imu_seat",)),  # compared on road -> seat, the drive of seat -> head and force
])
def test_a_sensor_lowpass_is_found_and_realised_offline_in_validate_and_live(tmp_path, topic, order, cutoff, seed,
                                                                             modes):
    bag = _ride(tmp_path, seed, {topic: (order, cutoff)})
    run = diagnose(bag, load_model())
    res = run.to_dict()
    _lowpass_found(res, topic, "butterworth", order, cutoff)
    assert [e["name"] for e in res["effects"]] == ["sensor_lowpass"], res["effects"]
    save_model(run.final_model, tmp_path / "augmented_model.yaml")
    augmented = load_model(tmp_path / "augmented_model.yaml")
    assert [(e.name, e.target, e.order, e.kind) for e in augmented.effects] == [
        ("sensor_lowpass", topic, order, "butterworth")]
    # validate: the measured STH with the filters divided out is the plant's (the paper's netlist) again
    eps_paper = validate(bag, load_model())["quantities"]["sth"]["eps_model_vs_measured"]
    eps_aug = validate(bag, augmented)["quantities"]["sth"]["eps_model_vs_measured"]
    print(f"validate STH eps: paper model {eps_paper:.4f}, augmented {eps_aug:.4f}")
    assert eps_aug > eps_paper and eps_aug > 0.98, (eps_paper, eps_aug)
    # live: the residual through the sensors' filters falls to what the offline diagnosis leaves
    after = res["error_after"]["by_comparison"]
    for mode in modes:
        paper, fixed = (live_head_nrmse(bag, m, mode, RATES[T.IMU_HEAD]) for m in (load_model(), augmented))
        offline = after["road.head" if mode == "road" else "rider.head"]
        print(f"live head NRMSE ({mode}): paper {paper:.4f}, augmented {fixed:.4f}, offline after {offline:.4f}")
        assert fixed < 0.5 * paper and fixed == pytest.approx(offline, rel=0.15), (mode, paper, fixed, offline)


@pytest.mark.parametrize("order,cutoff,seed", [
    (2, 20.0, 84),  # told apart from a Butterworth in the band: found as what it is
    (4, 30.0, 85),  # a logger's anti-alias filter: in the band the same as a second-order Butterworth at 22 Hz
])
def test_a_bessel_lowpass_is_found_as_a_lowpass_of_its_form(tmp_path, order, cutoff, seed):
    bag = _ride(tmp_path, seed, {T.IMU_HEAD: (order, cutoff, "bessel")})
    res = diagnose(bag, load_model()).to_dict()
    _lowpass_found(res, T.IMU_HEAD, "bessel", order, cutoff)
    assert [e["name"] for e in res["effects"]] == ["sensor_lowpass"], res["effects"]


def test_an_imu_that_averages_its_samples_is_found_as_a_moving_average(tmp_path):
    """The head IMU outputs the mean of its last 16 samples at 1 kHz (16 ms): in the band a sinc, whose -3 dB
    point is 0.4429 / 16 ms = 27.7 Hz (|sin(pi x) / (pi x)| = 1 / sqrt(2) at x = 0.44295)."""
    from scipy import optimize

    x3 = optimize.brentq(lambda x: abs(np.sin(np.pi * x) / (np.pi * x)) - 0.5**0.5, 0.1, 0.9)
    bag = _ride(tmp_path, 86, {T.IMU_HEAD: (16, 1000.0, "average")})
    res = diagnose(bag, load_model()).to_dict()
    _lowpass_found(res, T.IMU_HEAD, "moving_average", 1, x3 / 0.016)
    assert [e["name"] for e in res["effects"]] == ["sensor_lowpass"], res["effects"]


def test_a_head_dlpf_beside_luggage(tmp_path):
    """The head IMU's 20 Hz DLPF and the chassis mass x 1.3: each found as what it is."""
    bag = _ride(tmp_path, 83, {T.IMU_HEAD: (2, 20.0)}, Plant.paper().mass_changed("chassis", 1.3))
    res = diagnose(bag, load_model()).to_dict()
    _lowpass_found(res, T.IMU_HEAD, "butterworth", 2, 20.0)
    mass = {e["name"]: e for e in res["effects"]}["mass_change"]
    assert sorted(e["name"] for e in res["effects"]) == ["mass_change", "sensor_lowpass"], res["effects"]
    assert mass["parameters"]["node"] == "chassis" and mass["parameters"]["factor"] == pytest.approx(1.3, rel=0.05)
