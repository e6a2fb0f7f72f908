"""Benchmark: `moto-vib diagnose` on a 10-minute 400 Hz SYNTHETIC ride (goal: < 60 s on 2 cores).

Two rides, each written once and kept in ``--cache`` (default ``benchmarks/.cache``); writing them is
not part of the measured figures:

* ``wheelbase``: the bundled sample's recipe (moto_vib_ros.synthetic.sample_bags): ISO 8608 class C road at
  23.56 km/h, front profile only (the plant's rear wheel meets it a wheelbase later), seat/head IMUs
  at 400 Hz, force at 250 Hz, realistic noise. A linear effect: no nonlinear integration.
* ``cushion``: a structural change outside the paper's model (the seat cushion 0.7 x as stiff and 1.5 x as
  damped), exact steady state of the test plants' own netlist (test/support/plants.py), multisine road, both
  wheels measured, all streams at 400 Hz: the structural screening and SIMEX-corrected intervals.
* ``asymmetric``: the test plant of test/support/effect_plants.py (RK4 at 2 kHz) with asymmetric damping on the
  rear suspension (2000 / 7000 N s/m against the model's 4000), ISO 8608 class C at 8 m/s, all
  streams at 400 Hz. Every candidate check integrates the element law sample by sample.

Baselines measured in the same run on the same bag: ``load_bag`` and ``validate`` (Welch H1 curves).

    python benchmarks/bench_diagnose.py [--minutes 10] [--ride wheelbase|asymmetric|both] [--cache DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import make_diagnosis_report
from moto_vib_ros.analysis.validate import validate
from moto_vib_ros.model import load_model
from moto_vib_ros.recording.dataset import load_bag
from moto_vib_ros.synthetic.sample_bags import make_iso_road


def _wheelbase_ride(cache: Path, minutes: float) -> Path:
    make_iso_road(cache, load_model(), seed=7, duration=60.0 * minutes)
    return cache / "iso8608_class_c"


def _asymmetric_ride(cache: Path, minutes: float) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import PLANT_RATE_HZ, rk4_plant, shifted, write_ride
    from support.plants import MultiSine

    model = load_model()
    front = MultiSine.iso8608(np.random.default_rng(8), "C", 8.0)
    rear = shifted(front, 1.25 / 8.0)
    t = np.arange(0.0, 60.0 * minutes, 1.0 / PLANT_RATE_HZ)
    out = rk4_plant(model, front, rear, t, "rear_suspension", lambda e, v: ((2000.0 if v < 0 else 7000.0) - 4000.0) * v)
    rates = {tp: 400.0 for tp in (T.ROAD_FRONT, T.ROAD_REAR, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)}
    return write_ride(cache / "ride", model, out, t, front, rear, rates, seed=8, warmup_s=1.0)


def _cushion_ride(cache: Path, minutes: float) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
    from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
    from support.plants import MultiSine, Plant

    plant = Plant.paper().element_changed("seat_cushion", 0.7, 1.5)
    front = MultiSine.random(np.random.default_rng(9), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, 60.0 * minutes, 1.0 / PLANT_RATE_HZ)
    parts = [steady_state_plant(plant, front, rear, t[i:i + 200_000]) for i in range(0, t.size, 200_000)]
    out = {k: np.concatenate([p[k] for p in parts]) for k in ("seat", "head", "force")}
    rates = {tp: 400.0 for tp in (T.ROAD_FRONT, T.ROAD_REAR, T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)}
    return write_ride(cache / "ride", plant, out, t, front, rear, rates, seed=9)


RIDES = {"wheelbase": _wheelbase_ride, "cushion": _cushion_ride, "asymmetric": _asymmetric_ride}


def bench(name: str, minutes: float, cache_root: Path) -> float:
    model = load_model()
    cache = cache_root / f"{name}_{minutes:g}min"
    bags = [p.parent for p in cache.glob("*/metadata.yaml")]
    if not bags:
        t0 = time.perf_counter()
        cache.mkdir(parents=True, exist_ok=True)
        bags = [RIDES[name](cache, minutes)]
        print(f"SYNTHETIC ride {name}: {minutes:g} min written in {time.perf_counter() - t0:.1f} s to {bags[0]}")
    bag = bags[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        load_bag(bag)
        t_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        validate(bag, model)
        t_val = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = make_diagnosis_report(bag, Path(tmp) / "diag", model, show_progress=True)
        t_diag = time.perf_counter() - t0
    print(f"[{name}, {minutes:g} min]")
    print(f"  load_bag            {t_load:7.1f} s")
    print(f"  validate (baseline) {t_val:7.1f} s")
    print(f"  diagnose            {t_diag:7.1f} s  = {t_diag / t_val:.1f}x validate, {t_diag / t_load:.1f}x load_bag"
          f"  (goal < 60 s: {'met' if t_diag < 60 else 'NOT met'})")
    print(f"  verdict {res['verdict']}; effects {[(e['name'], e['parameters']) for e in res['effects']]}")
    print(f"  seat NRMSE {res['error_before']['seat_nrmse']} -> {res['error_after']['seat_nrmse']}")
    return t_diag


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--ride", choices=[*RIDES, "both"], default="both")
    ap.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache")
    args = ap.parse_args()
    for name in RIDES if args.ride == "both" else [args.ride]:
        bench(name, args.minutes, args.cache)


if __name__ == "__main__":
    main()
