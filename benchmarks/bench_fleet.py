"""Benchmark: ``moto-vib fleet`` of a season of rides on 1, 2 (and ``--workers``) local Dask workers.

The season is ``--rides`` copies of the bundled SYNTHETIC bag ``bags/iso8608_class_c`` (90 s, 400 Hz), each
its own folder, gathered by symlinks as a lab gathers a season. Each figure is the whole command as a
process (start-up, cluster, every diagnosis, the summary), the best of ``--repeats``; the baseline is the
same command on one worker, measured in the same run, rounds alternating.

    python benchmarks/bench_fleet.py [--rides 4] [--workers 2] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _season(tmp: Path, rides: int) -> Path:
    store, season = tmp / "store", tmp / "season"
    season.mkdir()
    for i in range(rides):
        shutil.copytree(ROOT / "bags" / "iso8608_class_c", store / f"ride_{i:02d}" / "iso8608_class_c")
        os.symlink(store / f"ride_{i:02d}", season / f"ride_{i:02d}")
    return season


def _fleet(season: Path, out: Path, workers: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "moto_vib_ros", "fleet", str(season), "--out", str(out), "--workers",
                    str(workers), "--quiet"], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rides", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    counts = sorted({1, 2, args.workers})
    best: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        season = _season(Path(tmp), args.rides)
        for _ in range(args.repeats):
            for n in counts:
                s = _fleet(season, Path(tmp) / "out", n)
                best[n] = min(best.get(n, s), s)
    print(f"moto-vib fleet of {args.rides} rides ({os.cpu_count()} cores), best of {args.repeats}:")
    for n in counts:
        print(f"  {n} worker{'s' if n > 1 else ' '} {best[n]:6.1f} s   speed-up {best[1] / best[n]:.2f}x over one")


if __name__ == "__main__":
    main()
