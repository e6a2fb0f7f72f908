"""The 95 % intervals of a sensor's gain, its low-pass cutoff and its clock's rate hold the plant's value over ten
noise seeds,
with the fit, input-noise correction and interval exactly as diagnose makes them for a candidate. SYNTHETIC:
the test plant's steady state (test/support/effect_plants.py) on 40 s multisine rides, every stream at 400 Hz,
the sensor modelled apart from the package (its reading scaled, gravity included; scipy's Butterworth run at
the plant's rate; a logger clock running fast from the plant's start). ``benchmarks/sensor_coverage.py``
prints the figures."""

from __future__ import annotations

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.kinds.sensor_time_offset import fit_sensor_time_offsets
from moto_vib_ros.analysis.diagnose.refinement import refine_effect
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import SensorClockRate, SensorGain, SensorLowpass
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant

RATES = {T.ROAD_FRONT: 400.0, T.ROAD_REAR: 400.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 400.0}


@pytest.mark.parametrize("sensor,start,name,truth,width", [
    ({"sensor_gains": {T.IMU_SEAT: 1.08}}, SensorGain(T.IMU_SEAT, 1.03), "gain", 1.08, 0.05),
    ({"sensor_lowpass": {T.IMU_HEAD: (2, 20.0)}}, SensorLowpass(T.IMU_HEAD, 30.0, 2), "cutoff_hz", 20.0, 0.10),
    ({"clock_rates_ppm": {T.IMU_HEAD: 300.0}}, None, "rate_ppm", 300.0, 0.40),
], ids=["a seat IMU reading 8 % high", "a head IMU behind a 20 Hz DLPF", "a head logger's clock 300 ppm fast"])
def test_a_sensor_effects_interval_covers_over_ten_noise_seeds(tmp_path, sensor, start, name, truth, width):
    t = np.arange(0.0, 40.0, 1.0 / PLANT_RATE_HZ)
    hits, widths = 0, []
    for seed in range(800, 810):
        front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
        rear = shifted(front, 0.15)
        bag = write_ride(tmp_path / f"ride{seed}", Plant.paper(), steady_state_plant(Plant.paper(), front, rear, t), t,
                         front, rear, RATES, seed, label="one sensor effect", **sensor)
        run = Diagnosis(load_bag(bag), load_model())
        ctx = run.problem.context(run.problem.base_model)
        first = start if start is not None else next(  # the clock's fit starts from its proposal, as diagnose's
            f.effect for f in fit_sensor_time_offsets(ctx)
            if isinstance(f.effect, SensorClockRate) and f.effect.topic == T.IMU_HEAD)
        _, iv = run.judge.corrected_with_intervals(ctx, refine_effect(ctx, first, 60.0, max_nfev=20), 60.0)
        hits += iv.contains(name, truth)
        j = iv.names.index(name)
        widths.append((iv.high[j] - iv.low[j]) / truth)
    print(f"\nSENSOR COVERAGE {name}: {hits} of 10; relative widths (median) {np.median(widths):.4f}")
    assert hits >= 8, hits
    assert np.median(widths) < width  # not vacuous
