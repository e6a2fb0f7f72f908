"""Measurement (not a speed benchmark): how often a sensor effect's 95 % interval holds the plant's value over
noise seeds, with the fit, input-noise correction and interval exactly as diagnose makes them for a candidate
(``refine_effect`` on the fit span, then ``Judge.corrected_with_intervals``). SYNTHETIC: the test plant's
steady state (test/support/effect_plants.py, its own impedance matrix at 2 kHz), 40 s multisine rides (or
``--seconds``), every
stream at 400 Hz with realistic sensor noise, and one sensor modelled apart from the package:

* ``gain``: ``/imu/seat`` reading 1.08 x what it senses, gravity included (a calibration error);
* ``lowpass``: ``/imu/head`` behind scipy's digital Butterworth of order 2 at 20 Hz run at the plant's rate
  (a MEMS DLPF); its cutoff is the parameter;
* ``clock``: the ``/imu/head`` logger's clock running 300 ppm fast from the plant's start.

    python benchmarks/sensor_coverage.py --seeds 10 [--kinds gain lowpass clock] [--seconds 40]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.kinds.sensor_time_offset import fit_sensor_time_offsets
from moto_vib_ros.analysis.diagnose.refinement import refine_effect
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import SensorClockRate, SensorGain, SensorLowpass
from moto_vib_ros.recording.dataset import load_bag

RATES = {T.ROAD_FRONT: 400.0, T.ROAD_REAR: 400.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 400.0}
SECONDS = 40.0
# kind: (what write_ride is given, the effect the fit starts from, the parameter, the plant's value)
KINDS = {
    "gain": ({"sensor_gains": {T.IMU_SEAT: 1.08}}, SensorGain(T.IMU_SEAT, 1.03), "gain", 1.08),
    "lowpass": ({"sensor_lowpass": {T.IMU_HEAD: (2, 20.0)}}, SensorLowpass(T.IMU_HEAD, 30.0, 2), "cutoff_hz", 20.0),
    "clock": ({"clock_rates_ppm": {T.IMU_HEAD: 300.0}}, None, "rate_ppm", 300.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--kinds", nargs="+", choices=list(KINDS), default=list(KINDS))
    ap.add_argument("--seconds", type=float, default=SECONDS, help="ride length [s] (its fit span: 60 %% after"
                    " the warm-up, at most 60 s)")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
    from support.plants import MultiSine, Plant

    t = np.arange(0.0, args.seconds, 1.0 / PLANT_RATE_HZ)
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kinds:
            sensor, start, name, truth = KINDS[kind]
            hits, rows = 0, []
            t0 = time.perf_counter()
            for seed in range(700, 700 + args.seeds):
                front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
                rear = shifted(front, 0.15)
                out = steady_state_plant(Plant.paper(), front, rear, t)
                bag = write_ride(Path(tmp) / f"{kind}{seed}", Plant.paper(), out, t, front, rear, RATES, seed,
                                 label="one sensor effect", **sensor)
                run = Diagnosis(load_bag(bag), load_model())
                ctx = run.problem.context(run.problem.base_model)
                # the clock's fit starts from its proposal, as diagnose's (the search of stamp shifts)
                first = start if start is not None else next(
                    f.effect for f in fit_sensor_time_offsets(ctx)
                    if isinstance(f.effect, SensorClockRate) and f.effect.topic == T.IMU_HEAD)
                eff = refine_effect(ctx, first, 60.0, max_nfev=20)
                eff, iv = run.judge.corrected_with_intervals(ctx, eff, 60.0)
                j = list(iv.names).index(name)
                inside = bool(iv.contains(name, truth))
                hits += inside
                rows.append((seed, iv.value[j], iv.low[j], iv.high[j], inside))
            print(f"# {kind}: {name} of the plant {truth:g}, {args.seeds} seeds, "
                  f"{time.perf_counter() - t0:.0f} s")
            for seed, v, lo, hi, inside in rows:
                print(f"  seed {seed}: {v:.6g} [{lo:.6g}, {hi:.6g}]{'' if inside else '  MISSED'}")
            half = np.median([(hi - lo) / 2 / abs(v) for _, v, lo, hi, _ in rows])
            print(f"  {hits} of {args.seeds} intervals hold {truth:g}; median half-width {100 * half:.2f} %")


if __name__ == "__main__":
    main()
