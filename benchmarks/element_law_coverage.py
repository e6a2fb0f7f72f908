"""Measurement (not a speed benchmark): how often an element law's 95 % interval holds the plant's value over
noise seeds, with the fit and interval exactly as diagnose reports an accepted law: corrected for input noise
by SIMEX (``SIMEX_ACCEPTED_LAWS``). ``--uncorrected`` gives them as a candidate is judged (no correction), to
show what the correction buys and costs; the half-width of the interval without the correction's own
spread (the block sandwich alone) is printed beside. SYNTHETIC: a rear damper 2000 N s/m in compression,
7000 in rebound, RK4 at 2 kHz in the test plant's coordinates (test/support/effect_plants.py), 40 s multisine rides,
400 Hz streams with realistic sensor noise.

    python benchmarks/element_law_coverage.py --seeds 4
    python benchmarks/element_law_coverage.py --seeds 4 --uncorrected
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import fit_space
from moto_vib_ros.analysis.diagnose.refinement import parameter_intervals, refine_effect
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.analysis.diagnose.settings import NONLINEAR_FIT_SPAN_S
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import AsymmetricDamping
from moto_vib_ros.recording.dataset import load_bag

RATES = {T.ROAD_FRONT: 400.0, T.ROAD_REAR: 400.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 400.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--uncorrected", action="store_true")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import rk4_plant, shifted, write_ride
    from support.plants import MultiSine, Plant

    cc, cr, c_lin = 2000.0, 7000.0, 4000.0
    t = np.arange(0.0, 40.0, 1.0 / 2000.0)
    hits = {"c_compression": 0, "c_rebound": 0}
    rows, sandwich = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(200, 200 + args.seeds):
            rng = np.random.default_rng(seed)
            front = MultiSine.random(rng, f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
            rear = shifted(front, 0.15)
            out = rk4_plant(Plant.paper(), front, rear, t, "rear_suspension",
                            lambda e, v: ((cc if v < 0 else cr) - c_lin) * v)
            bag = write_ride(Path(tmp) / f"ride{seed}", Plant.paper(), out, t, front, rear, RATES, seed,
                             warmup_s=1.0)
            run = Diagnosis(load_bag(bag), load_model())
            ctx = run.problem.context(run.problem.base_model)
            t0 = time.perf_counter()
            eff = refine_effect(ctx, AsymmetricDamping("rear_suspension", 3000.0, 5000.0), NONLINEAR_FIT_SPAN_S,
                                max_nfev=8)
            eff, iv = run.judge.corrected_with_intervals(ctx, eff, NONLINEAR_FIT_SPAN_S,
                                                         element_laws=not args.uncorrected)
            took = time.perf_counter() - t0
            own = parameter_intervals(ctx, fit_space.fitted_form(eff), NONLINEAR_FIT_SPAN_S)  # the sandwich alone
            hits["c_compression"] += iv.contains("c_compression", cc)
            hits["c_rebound"] += iv.contains("c_rebound", cr)
            d = iv.as_dict()
            rows.append((iv.high - iv.low) / 2 / iv.value)
            sandwich.append((own.high - own.low) / 2 / own.value)
            print(f"seed {seed}: compression {eff.c_compression:.0f} {d['c_compression']}, rebound "
                  f"{eff.c_rebound:.0f} {d['c_rebound']} (fit and interval {took:.1f} s)", flush=True)
    print(f"{'without' if args.uncorrected else 'with'} SIMEX: inside in {hits} of {args.seeds} seeds; median "
          f"half-widths {np.round(np.median(rows, axis=0), 3)}, of the sandwich alone "
          f"{np.round(np.median(sandwich, axis=0), 3)} (true 2000 / 7000)")


if __name__ == "__main__":
    main()
