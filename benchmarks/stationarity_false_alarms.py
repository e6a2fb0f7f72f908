"""Measurement (not a speed benchmark): how often the stationarity test of ``diagnose`` reports a change on
rides that have none, and how often it finds a change that is there. SYNTHETIC rides of the test plant
(test/support/effect_plants.py, the paper's netlist in its own coordinates): half on multisine roads at a
constant speed, half on an ISO 8608 class C road met at a speed ramping 6 -> 14 m/s (an excitation whose
level changes all through the ride, which a test of the residual's level would take for a change; RK4 at
2 kHz), the rear road measured; stream rates drawn from 200-1000 Hz. The changed rides (multisine) switch
the seat cushion to k x 0.6, c x 0.7 at 55 s.

    python benchmarks/stationarity_false_alarms.py --rides 40 --seconds 100
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose.problem import Problem
from moto_vib_ros.analysis.diagnose.stationarity import stationarity
from moto_vib_ros.model import load_model
from moto_vib_ros.recording.dataset import load_bag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rides", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=100.0)
    ap.add_argument("--changed", action="store_true", help="rides with the seat cushion changed at 55 s")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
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

    plant = Plant.paper()
    t = np.arange(0.0, args.seconds, 1.0 / PLANT_RATE_HZ)
    alarms = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.rides):
            rng = np.random.default_rng(5000 + i)
            rates = {tp: float(rng.choice([200, 250, 400, 500, 1000])) for tp in
                     (T.ROAD_FRONT, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)}
            rates[T.ROAD_REAR] = rates[T.ROAD_FRONT]
            speed = None
            if i % 2 and not args.changed:  # RK4: the steady state is of multisines in time only
                v, x = ramp_speed(6.0, (14.0 - 6.0) / args.seconds)
                profile = MultiSine.iso8608(rng, "C", 1.0, f_lo=0.05, f_hi=4.0)
                front, rear, speed = TravelledRoad(profile, x, v), TravelledRoad(profile, x, v, behind_m=1.3), v
            else:
                front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
                rear = shifted(front, 0.15)
            out = rk4_plant(plant, front, rear, t) if speed else steady_state_plant(plant, front, rear, t)
            if args.changed:
                other = steady_state_plant(plant.element_changed("seat_cushion", 0.6, 0.7), front, rear, t)
                w = np.clip((t - 55.0) / 0.5, 0.0, 1.0)
                out = {k: (1 - w) * out[k] + w * other[k] for k in out}
            bag = write_ride(Path(tmp) / f"ride{i}", plant, out, t, front, rear, rates, 5000 + i, speed=speed,
                             label="stationarity measurement")
            d = Problem(load_bag(bag), load_model(), 400.0)
            ctx = d.context(d.base_model)
            since = float(d.data.t[d.split.warm]) - d.ride.start_s  # from the ride's first sample, as diagnose
            st = stationarity(ctx.meas, ctx.pred, ctx.scorer, d.split.warm, d.data.fs, since, d.noise_power(ctx))
            alarms += not st.stationary
            print(f"ride {i}: {'ISO C, 6-14 m/s, RK4' if speed else 'multisine'} rates {sorted(set(rates.values()))}: "
                  f"{[(c.comparison, c.at_s, c.interval_s, round(c.ratio, 3)) for c in st.changes]}", flush=True)
    print(f"{'changes found' if args.changed else 'false alarms'}: {alarms} of {args.rides} rides")


if __name__ == "__main__":
    main()
