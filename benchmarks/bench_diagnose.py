"""Benchmark: `moto-vib diagnose` on a 10-minute 400 Hz SYNTHETIC ride (goal: < 60 s on 2 cores).

The ride: an ISO 8608 class C road at 23.56 km/h, front profile only (the plant's rear wheel meets it a
wheelbase later), seat/head IMUs at 400 Hz, force at 250 Hz, realistic noise (moto_vib_ros.samples).
Baseline measured in the same run: `validate` (Welch H1 curves) of the same bag, and loading the bag.

    python benchmarks/bench_diagnose.py [--minutes 10] [--cache DIR]

The ride is written once (about 70 s for 10 minutes) and kept in ``--cache`` (default
``benchmarks/.cache``) for later runs; writing it is not part of the measured figures.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from moto_vib_ros.dataset import load_bag
from moto_vib_ros.diagnose import make_diagnosis_report
from moto_vib_ros.model import load_model
from moto_vib_ros.samples import make_iso_road
from moto_vib_ros.validate import validate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache")
    args = ap.parse_args()
    model = load_model()
    cache = args.cache / f"iso_road_{args.minutes:g}min_seed7"
    bag = cache / "iso8608_class_c"
    if not (bag / "metadata.yaml").exists():
        t0 = time.perf_counter()
        cache.mkdir(parents=True, exist_ok=True)
        make_iso_road(cache, model, seed=7, duration=60.0 * args.minutes)
        print(f"SYNTHETIC ride: {args.minutes:g} min written in {time.perf_counter() - t0:.1f} s to {bag}")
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
    print(f"load_bag            {t_load:7.1f} s")
    print(f"validate (baseline) {t_val:7.1f} s")
    print(f"diagnose            {t_diag:7.1f} s  = {t_diag / t_val:.1f}x validate, {t_diag / t_load:.1f}x load_bag"
          f"  (goal < 60 s: {'met' if t_diag < 60 else 'NOT met'})")
    print(f"  verdict {res['verdict']}; effects {[(e['name'], e['parameters']) for e in res['effects']]}")
    print(f"  seat NRMSE {res['error_before']['seat_nrmse']} -> {res['error_after']['seat_nrmse']}")


if __name__ == "__main__":
    main()
