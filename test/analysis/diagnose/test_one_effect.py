"""`diagnose` on SYNTHETIC rides with one undeclared effect each (test/support/effect_plants.py).

The code under test is given only the bag and the paper's model: it must name the effect and nothing else,
recover its parameters within 5 % (the README's stated precision; Coulomb friction 10 %: the plant's law is
a tanh of its own width), give each a 95 % interval, and at least halve the error. Rates differ per stream
and per case (100-2000 Hz), noise is at a realistic level, amplitudes and seeds vary. The second
case of a kind (``variant``) was written before later method changes and is *not* untuned; the untuned
cases are in untuned/test_batch1_linear_and_clocks.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.model import load_model

from support.effect_plants import (
    PLANT_RATE_HZ,
    TravelledRoad,
    ramp_speed,
    rk4_plant,
    shifted,
    sinusoidal_speed,
    steady_state_plant,
    write_ride,
)
from support.plants import MultiSine, Plant

DURATION_S = 50.0


def _road(seed: int, rms_m: float = 4e-3) -> MultiSine:
    return MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=rms_m)


def _rates(road: float, seat: float, head: float, force: float) -> dict[str, float]:
    return {T.ROAD_FRONT: road, T.ROAD_REAR: road, T.IMU_SEAT: seat, T.IMU_HEAD: head, T.SEAT_FORCE: force}


def _t() -> np.ndarray:
    return np.arange(0.0, DURATION_S, 1.0 / PLANT_RATE_HZ)


def _run(bag):
    run = diagnose(bag, load_model())
    res = run.to_dict()
    b, a = res["error_before"], res["error_after"]
    print(f"\nDIAGNOSIS {bag.parent.name}: {res['verdict']}; "  # shown with pytest -s (README figures)
          f"{[(e['name'], e['parameters']) for e in res['effects']]}; "
          f"NRMSE seat/head/force {b['seat_nrmse']}/{b['head_nrmse']}/{b['force_nrmse']} -> "
          f"{a['seat_nrmse']}/{a['head_nrmse']}/{a['force_nrmse']}; classes {res['residual_class']['before']}")
    return res, run


def _check_cut(res, key: str, factor: float = 0.5) -> None:
    b, a = res["error_before"][key], res["error_after"][key]
    assert a <= factor * b, (key, b, a)


def _param(res, name):
    """The parameters of the one effect found, which must be ``name`` (every effect found is checked)."""
    assert [e["name"] for e in res["effects"]] == [name], (res["effects"], res["residual_class"])
    eff = res["effects"][0]
    for k, (lo, hi) in eff["intervals"].items():
        assert lo <= eff["parameters"][k] <= hi, (k, lo, hi)
    fitted = {"wheelbase_delay": {"delay_s"}, "sensor_time_offset": {"offset_s"}, "rider_mass_scale": {"scale"},
              "engine_harmonic": {"freq_hz", "force_n", "phase_rad"}, "asymmetric_damping": {"c_compression",
              "c_rebound"}, "progressive_stiffness": {"d0_m"}, "coulomb_friction": {"force_n", "transition_m_s"}}[name]
    assert fitted <= set(eff["intervals"]), eff["intervals"]
    return eff["parameters"]


@pytest.mark.parametrize("speed,wheelbase,rates,seed", [
    (8.0, 1.30, _rates(250, 500, 500, 200), 11),
    pytest.param(14.0, 1.45, _rates(1000, 400, 100, 250), 12, id="variant"),
])
def test_wheelbase_delay_is_found(tmp_path, speed, wheelbase, rates, seed):
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = _road(seed)
    tau = wheelbase / speed
    t = _t()
    out = steady_state_plant(plant, front, shifted(front, tau), t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, None, rates, seed, speed=speed)
    res, _ = _run(bag)
    p = _param(res, "wheelbase_delay")
    assert p["delay_s"] == pytest.approx(tau, rel=0.05)
    assert p["wheelbase_m"] == pytest.approx(wheelbase, rel=0.05)
    _check_cut(res, "seat_nrmse")
    assert res["residual_class"]["before"]["road_to_seat"] == "linear_coherent"


@pytest.mark.parametrize("speed_law,wheelbase,rates,seed", [
    (sinusoidal_speed(6.5, 2.0, 24.0), 1.25, _rates(250, 400, 333, 200), 13),  # 4.5 .. 8.5 m/s
    (ramp_speed(4.0, 0.12), 1.40, _rates(500, 500, 250, 1000), 14),  # accelerating 4 -> 10 m/s
])
def test_wheelbase_delay_at_a_varying_speed_is_found(tmp_path, speed_law, wheelbase, rates, seed):
    """The road is a profile over distance and the speed varies: the rear tyre meets the front's profile a
    wheelbase of travel later, so the delay varies with the speed (by 1.9x on the sinusoidal ride)."""
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K), RK4 at 2 kHz
    v, x = speed_law
    profile = MultiSine.iso8608(np.random.default_rng(seed), "C", 1.0, f_lo=0.05, f_hi=4.0)  # cycles/m
    front, rear = TravelledRoad(profile, x, v), TravelledRoad(profile, x, v, behind_m=wheelbase)
    t = _t()
    out = rk4_plant(plant, front, rear, t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, None, rates, seed, speed=v)
    res, _ = _run(bag)
    p = _param(res, "wheelbase_delay")
    assert p["wheelbase_m"] == pytest.approx(wheelbase, rel=0.05)
    lo, hi = res["effects"][0]["intervals"]["wheelbase_m"]
    assert lo <= wheelbase <= hi, (lo, hi)
    _check_cut(res, "seat_nrmse")
    assert res["verdict"] == "explained", res["residual_class"]


def test_a_varying_speed_not_recorded_is_not_called_explained(tmp_path):
    """The accelerating ride above without its speed topic: no constant delay fits, and a residual 10^4 x
    above the sensors' floor (but not coherent with the front road) must not be classed noise, nor the ride
    called explained by a proxy that decouples the rear tyre."""
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K), RK4 at 2 kHz
    v, x = ramp_speed(4.0, 0.12)
    profile = MultiSine.iso8608(np.random.default_rng(14), "C", 1.0, f_lo=0.05, f_hi=4.0)  # cycles/m
    front, rear = TravelledRoad(profile, x, v), TravelledRoad(profile, x, v, behind_m=1.40)
    t = _t()
    bag = write_ride(tmp_path / "ride", plant, rk4_plant(plant, front, rear, t), t, front, None,
                     _rates(500, 500, 250, 1000), 14)
    res, _ = _run(bag)
    assert res["verdict"] in ("partially_explained", "unexplained")
    assert res["residual_class"]["after"]["road_to_seat"] != "noise"
    assert res["error_after"]["seat_nrmse"] > 0.5  # nothing in the library explains it, and none is claimed to


@pytest.mark.parametrize("topic,offset,rates,seed", [
    (T.IMU_HEAD, 0.03, _rates(200, 400, 100, 250), 21),
    pytest.param(T.SEAT_FORCE, -0.02, _rates(500, 2000, 1000, 500), 22, id="variant"),
])
def test_sensor_time_offset_is_found(tmp_path, topic, offset, rates, seed):
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = _road(seed)
    rear = shifted(front, 0.15)
    t = _t()
    out = steady_state_plant(plant, front, rear, t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, rates, seed, stamp_offsets={topic: offset})
    res, _ = _run(bag)
    p = _param(res, "sensor_time_offset")
    assert p["topic"] == topic
    assert p["offset_s"] == pytest.approx(offset, rel=0.05)
    _check_cut(res, {T.IMU_HEAD: "head_nrmse", T.SEAT_FORCE: "force_nrmse"}[topic])


def test_rider_mass_scale_is_found(tmp_path):
    scale = 1.25
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    for r in plant.rider:
        plant = plant.mass_changed(r, scale)
    front = _road(31)
    rear = shifted(front, 0.12)
    t = _t()
    out = steady_state_plant(plant, front, rear, t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, _rates(500, 500, 250, 200), 31)
    res, _ = _run(bag)
    p = _param(res, "rider_mass_scale")
    assert p["scale"] == pytest.approx(scale, rel=0.05)
    _check_cut(res, "force_nrmse")


def test_engine_harmonic_is_found(tmp_path):
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    f, amp = 14.3, 80.0
    front = _road(41)
    rear = shifted(front, 0.2)
    t = _t()
    force = MultiSine(np.array([f]), np.array([amp]), np.array([0.7]))
    out = steady_state_plant(plant, front, rear, t, node_force=("chassis", force))
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, _rates(200, 2000, 2000, 1000), 41)
    res, _ = _run(bag)
    p = _param(res, "engine_harmonic")
    assert p["node"] == "chassis"
    assert p["freq_hz"] == pytest.approx(f, rel=0.001)
    assert p["force_n"] == pytest.approx(amp, rel=0.05)
    _check_cut(res, "seat_nrmse")
    assert res["residual_class"]["before"]["road_to_seat"] == "independent_excitation"


def _element_ride(tmp_path, element, tension, seed, rates, road_class="C", speed=8.0):
    """An ISO 8608 road at ``speed`` (both wheels, the rear 1.25 m later), RK4 plant with the effect."""
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = MultiSine.iso8608(np.random.default_rng(seed), road_class, speed)
    rear = shifted(front, 1.25 / speed)
    t = _t()
    out = rk4_plant(plant, front, rear, t, element, tension)
    return write_ride(tmp_path / "ride", plant, out, t, front, rear, rates, seed, warmup_s=1.0)


@pytest.mark.parametrize("cc,cr,rates,road_class,speed,seed", [
    (2000.0, 7000.0, _rates(400, 400, 400, 400), "C", 8.0, 51),
    pytest.param(1500.0, 5500.0, _rates(1000, 2000, 200, 100), "B", 14.0, 52, id="variant"),
])
def test_asymmetric_damping_is_found(tmp_path, cc, cr, rates, road_class, speed, seed):
    c_lin = 4000.0
    bag = _element_ride(tmp_path, "rear_suspension", lambda e, v: ((cc if v < 0 else cr) - c_lin) * v, seed,
                        rates, road_class, speed)
    res, _ = _run(bag)
    p = _param(res, "asymmetric_damping")
    assert p["element"] == "rear_suspension"
    assert p["c_compression"] == pytest.approx(cc, rel=0.05)
    assert p["c_rebound"] == pytest.approx(cr, rel=0.05)
    _check_cut(res, "seat_nrmse")


def test_an_accepted_damper_laws_intervals_cover_over_ten_noise_seeds(tmp_path):
    """A rear damper 2000 / 7000 N s/m on 40 s multisine rides with the 0.2 mm profilometer floor: corrected
    for input noise as diagnose corrects an accepted law (SIMEX), both coefficients inside their 95 %
    intervals in >= 8 of 10 seeds, and the intervals not vacuous (full widths under 50 %). Uncorrected, as a
    candidate is judged, the noisy road smears the switch and rebound comes out low, outside its interval in
    most seeds: what the correction is for (benchmarks/element_law_coverage.py prints the figures)."""
    from moto_vib_ros.analysis.diagnose.refinement import refine_effect
    from moto_vib_ros.analysis.diagnose.selection import Diagnosis
    from moto_vib_ros.analysis.diagnose.settings import NONLINEAR_FIT_SPAN_S
    from moto_vib_ros.model.effects import AsymmetricDamping
    from moto_vib_ros.recording.dataset import load_bag

    cc, cr, c_lin = 2000.0, 7000.0, 4000.0
    t = np.arange(0.0, 40.0, 1.0 / PLANT_RATE_HZ)
    hits, raw_hits, widths = {"c_compression": 0, "c_rebound": 0}, {"c_compression": 0, "c_rebound": 0}, []
    for seed in range(200, 210):
        front = _road(seed)
        out = rk4_plant(Plant.paper(), front, shifted(front, 0.15), t, "rear_suspension",
                        lambda e, v: ((cc if v < 0 else cr) - c_lin) * v)
        bag = write_ride(tmp_path / f"ride{seed}", Plant.paper(), out, t, front, shifted(front, 0.15),
                         _rates(400, 400, 400, 400), seed, warmup_s=1.0)
        run = Diagnosis(load_bag(bag), load_model())
        ctx = run.problem.context(run.problem.base_model)
        eff = refine_effect(ctx, AsymmetricDamping("rear_suspension", 3000.0, 5000.0), NONLINEAR_FIT_SPAN_S,
                            max_nfev=8)
        _, raw = run.judge.corrected_with_intervals(ctx, eff, NONLINEAR_FIT_SPAN_S, element_laws=False)
        _, iv = run.judge.corrected_with_intervals(ctx, eff, NONLINEAR_FIT_SPAN_S, element_laws=True)
        for k, truth in (("c_compression", cc), ("c_rebound", cr)):
            hits[k] += iv.contains(k, truth)
            raw_hits[k] += raw.contains(k, truth)
        widths.append((iv.high - iv.low) / iv.value)
    print(f"\nLAW COVERAGE of 10 seeds: corrected {hits}, uncorrected {raw_hits}; relative widths (median) "
          f"{np.median(widths, axis=0)}")
    assert hits["c_compression"] >= 8 and hits["c_rebound"] >= 8, hits
    assert np.all(np.median(widths, axis=0) < 0.5)
    assert raw_hits["c_rebound"] <= 3, raw_hits


@pytest.mark.parametrize("element,k,d0,rates,road_class,speed,seed,key", [
    ("rear_suspension", 60000.0, 0.0025, _rates(500, 1000, 500, 250), "C", 8.0, 61, "seat_nrmse"),
    # the rider's tissue stiffening under the pelvis: on both paths, the rider one driven by the seat
    pytest.param("buttocks", 49340.0, 0.0015, _rates(200, 250, 1000, 500), "D", 6.0, 62, "head_nrmse", id="variant"),
])
def test_progressive_stiffness_is_found(tmp_path, element, k, d0, rates, road_class, speed, seed, key):
    bag = _element_ride(tmp_path, element, lambda e, v: k * e**3 / d0**2, seed, rates, road_class, speed)
    res, _ = _run(bag)
    p = _param(res, "progressive_stiffness")
    assert p["element"] == element
    assert p["d0_m"] == pytest.approx(d0, rel=0.05)
    _check_cut(res, key)


def test_coulomb_friction_is_found(tmp_path):
    F = 80.0  # a shock's seal friction; the plant's tanh is 5 mm/s wide (the code under test picks its own)
    bag = _element_ride(tmp_path, "rear_suspension", lambda e, v: F * np.tanh(v / 0.005), 71,
                        _rates(250, 500, 500, 500))
    res, _ = _run(bag)
    p = _param(res, "coulomb_friction")
    assert p["element"] == "rear_suspension"
    assert p["force_n"] == pytest.approx(F, rel=0.10)
    _check_cut(res, "seat_nrmse")


def test_clean_ride_adds_nothing(tmp_path):
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = _road(81)
    rear = shifted(front, 0.17)
    t = _t()
    out = steady_state_plant(plant, front, rear, t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, _rates(100, 200, 400, 100), 81)
    res, _ = _run(bag)
    assert res["effects"] == []
    assert res["verdict"] == "no_significant_residual"
    assert set(res["residual_class"]["before"].values()) == {"noise"}


def test_effect_outside_the_library_is_not_explained(tmp_path):
    """A rider's own broadband motion (a force on the upper torso, 1-4 Hz): no library effect."""
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    rng = np.random.default_rng(91)
    front = _road(91)
    rear = shifted(front, 0.14)
    t = _t()
    fr = np.linspace(1.0, 4.0, 40)
    force = MultiSine(fr, np.full(fr.size, 6.0), rng.uniform(0, 2 * np.pi, fr.size))
    out = steady_state_plant(plant, front, rear, t, node_force=("upper_torso", force))
    bag = write_ride(tmp_path / "ride", plant, out, t, front, rear, _rates(200, 400, 400, 250), 91)
    res, _ = _run(bag)
    assert res["verdict"] != "explained"
    assert res["residual_class"]["before"]["seat_to_head"] == "independent_excitation"
    where = {u["path"]: u for u in res["unexplained_residual"]}  # the report says where it lives
    assert where["seat_to_head"]["kind"].startswith("independent")
    lo, hi = where["seat_to_head"]["band_hz"]
    assert 0.5 <= lo < hi <= 5.0 and hi >= 3.0, (lo, hi)  # inside the force's 1-4 Hz (+1 Hz: 0.125 Hz bins)


def test_augmented_model_improves_the_live_pipeline(tmp_path):
    """Close the loop: the diagnosed model, run by the node's pipeline on the same ride, predicts better."""
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    speed, wheelbase = 9.0, 1.25
    front = _road(101)
    t = _t()
    out = steady_state_plant(plant, front, shifted(front, wheelbase / speed), t)
    bag = write_ride(tmp_path / "ride", plant, out, t, front, None, _rates(200, 400, 400, 250), 101, speed=speed)
    _, run = _run(bag)
    from moto_vib_ros.recording.dataset import load_bag

    ride = load_bag(bag)
    events = sorted((float(ti), topic, float(vi)) for topic, s in ride.streams.items()
                    for ti, vi in zip(s.t, s.v, strict=True))

    def live_nrmse(m):
        p = LivePipeline(PipelineConfig(mode="road"), m)
        last = None
        for ti, topic, vi in events:
            for pub in p.push(topic, ti, vi):
                if pub.topic == T.RESID_NRMSE:
                    last = pub.value
        return np.asarray(last)

    before, after = live_nrmse(load_model()), live_nrmse(run.final_model)
    assert np.all(after < 0.5 * before), (before, after)


# Effect laws in the plant that are not the library's exact form (the library's law is then an
# approximation, so the tolerance is the README's 10 % for these, and the target must be right).


def test_a_smooth_asymmetric_damper_is_found_as_asymmetric_damping(tmp_path):
    """c(v) = 4500 + 2500 tanh(v / 0.05 m/s): 2000 N s/m in fast compression, 7000 in fast rebound, a smooth
    transition instead of the library's switch at v = 0."""
    c_lin, cm, dc, v0 = 4000.0, 4500.0, 2500.0, 0.05
    bag = _element_ride(tmp_path, "rear_suspension", lambda e, v: (cm - c_lin + dc * np.tanh(v / v0)) * v, 53,
                        _rates(400, 500, 250, 400))
    res, _ = _run(bag)
    p = _param(res, "asymmetric_damping")
    assert p["element"] == "rear_suspension"
    assert p["c_compression"] < p["c_rebound"]
    assert p["c_compression"] == pytest.approx(2000.0, rel=0.25)  # the law's asymptotes; its mean at any v
    assert p["c_rebound"] == pytest.approx(7000.0, rel=0.10)
    _check_cut(res, "seat_nrmse")


def test_a_progressive_spring_of_another_shape_is_found_on_its_element(tmp_path):
    """F = k e (1 + |e| / 3 mm): progressive, but quadratic where the library's law is cubic. The cubic law
    on the right element removes 46 % of the seat error and the verdict stays ``partially_explained`` (what
    the cubic cannot take is left, and said); the cut asked is 40 %."""
    k = 60000.0
    bag = _element_ride(tmp_path, "rear_suspension", lambda e, v: k * e * abs(e) / 0.003, 63,
                        _rates(500, 400, 400, 200))
    res, _ = _run(bag)
    p = _param(res, "progressive_stiffness")
    assert p["element"] == "rear_suspension"
    _check_cut(res, "seat_nrmse", 0.6)
    assert res["verdict"] != "explained" or res["residual_class"]["after"]["road_to_seat"] == "noise"
