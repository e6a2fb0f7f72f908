"""The diagnosis's predictions against an exact SYNTHETIC plant (test/support/effect_plants.py: the steady state from
its own impedance matrix), and the finer grid they are integrated on.

First-order hold of the inputs on the 400 Hz analysis grid delayed the road -> seat prediction by up to 140 us
(the seat node's 2022 /s mode) and lost 0.8 % at 20 Hz: a noise-free ride left 0.9 % NRMSE on road -> seat and
fitted a seat clock 8 ms late as 7.944 ms, and the intervals of a seat clock held the truth in 0 of 6 noise
seeds. Integrated at INTEGRATION_SUBSTEPS x the rate on the inputs' splines, both are gone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import residuals
from moto_vib_ros.analysis.diagnose.comparisons import Comparison, Path
from moto_vib_ros.analysis.diagnose.refinement import refine_effect
from moto_vib_ros.analysis.diagnose.residuals import RideData, Scorer, measured, predict
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.dynamics.simulate import uniform_step
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import AsymmetricDamping, EngineHarmonic, ProgressiveStiffness, SensorTimeOffset
from moto_vib_ros.model.netlist import TimedEffect
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant
from support.untuned_cases import rates


@pytest.fixture(scope="module")
def quiet_ride(tmp_path_factory):
    """A clean ride with sensors 1000 x quieter than the realistic ones, /imu/seat stamps 8 ms late."""
    from support import effect_plants

    saved = effect_plants.ACCEL_NOISE, effect_plants.FORCE_NOISE, effect_plants.ROAD_NOISE
    effect_plants.ACCEL_NOISE, effect_plants.FORCE_NOISE, effect_plants.ROAD_NOISE = 3e-5, 2e-3, 2e-7
    try:
        t = np.arange(0.0, 40.0, 1.0 / PLANT_RATE_HZ)
        front = MultiSine.iso8608(np.random.default_rng(700), "C", 8.0)
        rear = shifted(front, 1.25 / 8.0)
        out = steady_state_plant(Plant.paper(), front, rear, t)
        return write_ride(tmp_path_factory.mktemp("quiet") / "ride", Plant.paper(), out, t, front, rear,
                          rates(400, 400, 400, 400), 700, speed=8.0, stamp_offsets={T.IMU_SEAT: 0.008},
                          label="clean, quiet sensors")
    finally:
        effect_plants.ACCEL_NOISE, effect_plants.FORCE_NOISE, effect_plants.ROAD_NOISE = saved


def test_predictions_of_a_noise_free_ride_equal_the_exact_plant(quiet_ride, monkeypatch):
    """Band-passed NRMSE of every comparison <= 0.2 % (the sensors' floor here is ~0.1 %); with the inputs held
    linear on the 400 Hz grid it is 0.9 % on road -> seat."""
    data = RideData(load_bag(quiet_ride))
    model = load_model().with_effects(SensorTimeOffset(T.IMU_SEAT, 0.008))
    span = slice(int(4 * data.fs), data.t.size)
    nrmse = Scorer(data).nrmse(measured(model, data), predict(model, data), span)
    print(f"\nNOISE-FREE NRMSE {nrmse}")
    assert max(nrmse.values()) < 0.002, nrmse
    monkeypatch.setattr(residuals, "INTEGRATION_SUBSTEPS", 1)
    coarse = Scorer(data).nrmse(measured(model, data), predict(model, data), span)
    assert coarse[Comparison(Path.ROAD, "seat")] > 0.005, coarse  # the error this grid removes (not vacuous)


def test_a_seat_clock_on_a_noise_free_ride_is_fitted_within_two_microseconds(quiet_ride):
    run = Diagnosis(load_bag(quiet_ride), load_model())
    ctx = run.problem.context(run.problem.base_model)
    fitted = refine_effect(ctx, SensorTimeOffset(T.IMU_SEAT, 0.007), 60.0, max_nfev=30)
    assert fitted.offset_s == pytest.approx(0.008, abs=2e-6)  # 400 Hz first-order hold: 7.944 ms


@pytest.mark.parametrize("effects", [
    (EngineHarmonic("chassis", 11.3, 40.0, 0.4),),
    # element laws: the tyre's rate holds the road's, so a chunk's laws must see the road's slope into it
    (AsymmetricDamping("tyre_rear", 3000.0, 5200.0), ProgressiveStiffness("rear_suspension", 0.004)),
    (TimedEffect(AsymmetricDamping("tyre_rear", 3000.0, 5200.0), from_s=13.0),),
], ids=["node force", "element laws", "a law from a moment"])
def test_predictions_in_chunks_equal_one_integration(quiet_ride, monkeypatch, effects):
    """An hour's fine grid is integrated in chunks, each from the last one's final state: equal to one run
    within 1e-9 of range, with a node force (a source effect, evaluated at the stamps), or element laws,
    in the model. With a change at a moment, within 1e-6: each regime steps by its own span's mean step,
    and on stamps since the epoch (2.4e-7 s apart) spans of other lengths differ in it by ~1e-7."""
    data = RideData(load_bag(quiet_ride))
    timed = tuple(e for e in effects if isinstance(e, TimedEffect))
    model = replace(load_model().with_effects(*(e for e in effects if e not in timed)), timed=timed)
    whole = predict(model, data)
    monkeypatch.setattr(residuals, "PREDICT_CHUNK", 1777)
    chunked = predict(model, data)
    tol = 1e-6 if timed else 1e-9
    for key, y in whole.items():
        assert np.max(np.abs(chunked[key] - y)) <= tol * np.ptp(y), key


def test_a_grid_at_epoch_stamps_is_uniform_and_its_finer_grid_meets_it(quiet_ride):
    data = RideData(load_bag(quiet_ride))
    assert data.t[0] > 1e9  # stamps since the epoch: a float grid there steps by 2.4e-7 s multiples
    fine = data.grid(slice(0, 4001), 4)
    assert np.max(np.abs(fine[::4] - data.t[:4001])) <= 2 * np.spacing(data.t[4000])  # it meets the grid
    assert uniform_step(fine) is None  # recorded stamps that wiggle by a float step are taken as they are
    assert uniform_step(fine, float_resolution=True) == pytest.approx((data.t[4000] - data.t[0]) / 16000, rel=1e-12)
    jittered = data.t[:4001] + np.random.default_rng(1).normal(0, 1e-5, 4001)
    assert uniform_step(jittered, float_resolution=True) is None


def test_a_scorer_remembers_band_passes_within_its_budget_and_frees_its_ride_at_once(quiet_ride, monkeypatch):
    """The scorer's band-passes are scipy's ``sosfiltfilt`` bit for bit, remembered while their array lives and
    among the last SCORER_CACHE_BYTES used; with the cycle collector off, the ride it scores is freed as soon
    as nothing else holds it (a window of an hour's ride is ~80 MB)."""
    import gc
    import weakref

    from scipy import signal

    from moto_vib_ros.analysis.diagnose.settings import BAND_HZ

    data = RideData(load_bag(quiet_ride))
    x = [np.sin(0.01 * (k + 1) * np.arange(data.t.size)) for k in range(3)]
    monkeypatch.setattr(residuals, "SCORER_CACHE_BYTES", 2 * x[0].nbytes)
    scorer = Scorer(data)
    sos = signal.butter(4, BAND_HZ, btype="bandpass", fs=data.fs, output="sos")
    first = scorer.bp(x[0])
    assert np.array_equal(first, signal.sosfiltfilt(sos, x[0]))
    assert scorer.bp(x[0]) is first  # remembered
    scorer.bp(x[1])
    scorer.bp(x[2])  # over the budget: the least recently used, x[0]'s, is dropped ...
    again = scorer.bp(x[0])
    assert again is not first and np.array_equal(again, first)  # ... and made again, the same
    del x[2]
    assert len(scorer._bp) == 1 and scorer._bp_bytes == first.nbytes  # x[2] died: its entry went with it
    gone = weakref.ref(data)
    gc.disable()
    try:
        del scorer, data
        assert gone() is None
    finally:
        gc.enable()
