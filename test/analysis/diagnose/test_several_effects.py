"""`diagnose` on SYNTHETIC rides with two and three undeclared effects of different kinds at once (plants in
test/support/effect_plants.py; nothing declared to the code under test). Every effect found is asserted, with its
parameters within the stated 5 %, and nothing else may be reported."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose, fit_space
from moto_vib_ros.model import load_model

from support.effect_plants import (
    PLANT_RATE_HZ,
    TravelledRoad,
    ramp_speed,
    rk4_plant,
    shifted,
    steady_state_plant,
    write_ride,
)
from support.plants import MultiSine, Plant


def _rates(road: float, seat: float, head: float, force: float) -> dict[str, float]:
    return {T.ROAD_FRONT: road, T.ROAD_REAR: road, T.IMU_SEAT: seat, T.IMU_HEAD: head, T.SEAT_FORCE: force}


def _by_name(res):
    effects = {e["name"]: e for e in res["effects"]}
    assert len(effects) == len(res["effects"]), res["effects"]
    print(f"\nDIAGNOSIS: {res['verdict']}; {[(e['name'], e['parameters'], e['intervals']) for e in res['effects']]}")
    return effects


def test_luggage_and_a_wheelbase_delay(tmp_path):
    """Chassis mass x 1.3 and the rear road a 1.3 m wheelbase behind the front at 10 m/s (rear not measured)."""
    t = np.arange(0.0, 50.0, 1 / PLANT_RATE_HZ)
    front = MultiSine.random(np.random.default_rng(201), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    speed, wheelbase = 10.0, 1.3
    plant = Plant.paper().mass_changed("chassis", 1.3)
    out = steady_state_plant(plant, front, shifted(front, wheelbase / speed), t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, None, _rates(400, 400, 400, 250), 201, speed=speed,
                     label="two undeclared effects")
    res = diagnose(bag, load_model()).to_dict()
    found = _by_name(res)
    assert set(found) == {"wheelbase_delay", "mass_change"}
    assert found["wheelbase_delay"]["parameters"]["wheelbase_m"] == pytest.approx(wheelbase, rel=0.05)
    assert found["mass_change"]["parameters"]["node"] == "chassis"
    assert found["mass_change"]["parameters"]["factor"] == pytest.approx(1.3, rel=0.05)
    assert res["verdict"] == "explained"


def test_an_asymmetric_damper_an_engine_harmonic_and_a_late_helmet_clock(tmp_path):
    """Rear damper 2000 / 7000 N s/m, 80 N at 14.3 Hz on the chassis, /imu/head stamps 30 ms late; an RK4
    plant on an ISO 8608 class C road at 8 m/s."""
    t = np.arange(0.0, 50.0, 1 / PLANT_RATE_HZ)
    speed = 8.0
    front = MultiSine.iso8608(np.random.default_rng(202), "C", speed)
    rear = shifted(front, 1.25 / speed)
    cc, cr, c_lin = 2000.0, 7000.0, 4000.0
    out = rk4_plant(Plant.paper(), front, rear, t, "rear_suspension", lambda e, v: ((cc if v < 0 else cr) - c_lin) * v,
                    node_forces=[("chassis", lambda x: 80.0 * np.sin(2 * np.pi * 14.3 * x + 0.7))])
    bag = write_ride(tmp_path / "ride", Plant.paper(), out, t, front, rear, _rates(400, 400, 400, 400), 202,
                     warmup_s=1.0, stamp_offsets={T.IMU_HEAD: 0.03}, label="three undeclared effects")
    res = diagnose(bag, load_model()).to_dict()
    found = _by_name(res)
    assert set(found) == {"asymmetric_damping", "engine_harmonic", "sensor_time_offset"}
    damper = found["asymmetric_damping"]["parameters"]
    assert damper["element"] == "rear_suspension"
    assert damper["c_compression"] == pytest.approx(cc, rel=0.05)
    assert damper["c_rebound"] == pytest.approx(cr, rel=0.05)
    engine = found["engine_harmonic"]["parameters"]
    assert engine["node"] == "chassis"
    assert engine["freq_hz"] == pytest.approx(14.3, rel=0.001)
    assert engine["force_n"] == pytest.approx(80.0, rel=0.05)
    clock = found["sensor_time_offset"]["parameters"]
    assert clock["topic"] == T.IMU_HEAD
    assert clock["offset_s"] == pytest.approx(0.03, rel=0.05)
    assert res["verdict"] == "explained"


def test_joint_intervals_cover_two_effects_over_ten_noise_seeds(tmp_path):
    """Chassis mass x 1.3 with a 0.13 s wheelbase delay (10 m/s, rear not measured), 40 s rides, ten noise
    seeds: fitted together, corrected for input noise together and given intervals marginal over both
    (as diagnose's joint refit makes them), each true value is inside its 95 % interval in >= 8 of 10.
    Conditional intervals (each given the other's fitted value, the noise correction of the mass alone), on
    these ten rides, held the delay in 3 of 10 (the mass in 10): the noisy road biases the mass's gain, the
    delay trades against it, and only a correction of both together removes that."""
    from moto_vib_ros.analysis.diagnose.finalise import joint_intervals
    from moto_vib_ros.analysis.diagnose.refinement import refine_jointly
    from moto_vib_ros.analysis.diagnose.selection import Diagnosis
    from moto_vib_ros.model.effects import MassChange, WheelbaseDelay
    from moto_vib_ros.recording.dataset import load_bag

    tau, factor = 0.13, 1.3
    plant = Plant.paper().mass_changed("chassis", factor)  # SYNTHETIC plant netlist of test/support/plants.py
    t = np.arange(0.0, 40.0, 1 / PLANT_RATE_HZ)
    hits = {"delay_s": 0, "factor": 0}
    widths = []
    for seed in range(10):
        front = MultiSine.random(np.random.default_rng(300 + seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
        out = steady_state_plant(plant, front, shifted(front, tau), t)
        bag = write_ride(tmp_path / f"ride{seed}", plant, out, t, front, None, _rates(400, 400, 400, 250),
                         300 + seed, speed=10.0, label="two undeclared effects")
        run = Diagnosis(load_bag(bag), load_model())
        start = (WheelbaseDelay(0.125), MassChange("chassis", 1.2))
        effs = refine_jointly(run.problem.context(run.problem.base_model), start, 60.0, max_nfev=30)
        (_, iv_d), (_, iv_m) = joint_intervals(run.judge, run.problem.base_model.with_effects(*effs), 0, effs)
        hits["delay_s"] += iv_d.contains("delay_s", tau)
        hits["factor"] += iv_m.contains("factor", factor)
        widths.append([(iv_d.high - iv_d.low)[0] / tau, (iv_m.high - iv_m.low)[0] / factor])
    print(f"\nJOINT COVERAGE of 10 seeds: {hits}; relative widths (median) {np.median(widths, axis=0)}")
    assert hits["delay_s"] >= 8 and hits["factor"] >= 8, hits
    # not vacuous: the delay's within the stated 5 % either side, the mass's within its 30 % for structural ones
    assert np.all(np.median(widths, axis=0) < [0.1, 0.3])


def test_joint_intervals_of_a_wheelbase_and_a_seat_clock_cover_over_ten_noise_seeds(tmp_path):
    """Braking 12 -> 6 m/s on a profile over distance (RK4), wheelbase 1.35 m (rear road not measured),
    /imu/seat 12 ms late, ten noise seeds: fitted together with joint intervals (as diagnose's joint refit),
    the clock's 12 ms inside its 95 % interval in >= 8 of 10, and the wheelbase's 1.35 m. With the inputs held
    linear on the 400 Hz grid the clock came out 35-65 us early in every seed and 0 of 6 intervals held it."""
    from moto_vib_ros.analysis.diagnose.finalise import joint_intervals
    from moto_vib_ros.analysis.diagnose.refinement import refine_jointly
    from moto_vib_ros.analysis.diagnose.selection import Diagnosis
    from moto_vib_ros.model.effects import SensorTimeOffset, WheelbaseDelay
    from moto_vib_ros.recording.dataset import load_bag

    v, x = ramp_speed(12.0, -0.12)
    t = np.arange(0.0, 50.0, 1 / PLANT_RATE_HZ)
    hits = {"wheelbase_m": 0, "offset_s": 0}
    widths = []
    for seed in range(10):
        profile = MultiSine.iso8608(np.random.default_rng(511 + 10 * seed), "C", 1.0, f_lo=0.05, f_hi=4.0)
        front, rear = TravelledRoad(profile, x, v), TravelledRoad(profile, x, v, behind_m=1.35)
        out = rk4_plant(Plant.paper(), front, rear, t)
        bag = write_ride(tmp_path / f"ride{seed}", Plant.paper(), out, t, front, None, _rates(300, 600, 300, 200),
                         511 + seed, speed=v, stamp_offsets={T.IMU_SEAT: 0.012}, label="two undeclared effects")
        run = Diagnosis(load_bag(bag), load_model())
        start = (WheelbaseDelay(0.14, wheelbase_m=1.3), SensorTimeOffset(T.IMU_SEAT, 0.011))
        ctx = run.problem.context(run.problem.base_model)
        fitted = refine_jointly(ctx, tuple(fit_space.fitted_form(e) for e in start), 60.0, max_nfev=30)
        effs = tuple(fit_space.with_fitted(s, f, run.problem.data.speed) for s, f in zip(start, fitted, strict=True))
        (_, iv_d), (_, iv_o) = joint_intervals(run.judge, run.problem.base_model.with_effects(*effs), 0, effs)
        lo, hi = iv_d.derived["wheelbase_m"]
        hits["wheelbase_m"] += lo <= 1.35 <= hi
        hits["offset_s"] += iv_o.contains("offset_s", 0.012)
        widths.append([(hi - lo) / 1.35, (iv_o.high - iv_o.low)[0] / 0.012])
    print(f"\nCLOCK COVERAGE of 10 seeds: {hits}; relative widths (median) {np.median(widths, axis=0)}")
    assert hits["wheelbase_m"] >= 8 and hits["offset_s"] >= 8, hits
    assert np.all(np.median(widths, axis=0) < [0.1, 0.1])  # not vacuous: inside the stated 5 % either side
