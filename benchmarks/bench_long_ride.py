"""Benchmark: `moto-vib diagnose` of a one-hour 400 Hz SYNTHETIC ride (goal: <= 1.5x the rosbags reader's
raw iteration of the same bag, peak memory <= 1.0 GB).

The ride is the bundled sample's recipe (moto_vib_ros.synthetic.sample_bags.make_iso_road: ISO 8608 class C
road, front profile only, the plant's rear wheel meets it a wheelbase later; seat/head IMUs at 400 Hz,
force at 250 Hz), written once into ``--cache`` (default ``benchmarks/.cache``); writing it is not part
of the figures. Measured in the same run, each in its own process so that its peak resident memory is
its own (``ru_maxrss`` of the child):

* baseline: rosbags' ``Reader.messages()`` iterating every raw message of the bag (no decoding);
* ``load_bag`` of the bag (the fast reader);
* ``moto-vib diagnose BAG --out DIR`` (the whole command: reading, fitting, judging, figures).

    python benchmarks/bench_long_ride.py [--minutes 60] [--cache DIR] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RAW_ITERATION = """
import sys
from rosbags.rosbag2 import Reader
n = 0
with Reader(sys.argv[1]) as reader:
    for _ in reader.messages():
        n += 1
print(n)
"""
LOAD_BAG = "import sys; from moto_vib_ros.recording.dataset import load_bag; load_bag(sys.argv[1])"
DIAGNOSE = ("import runpy, sys; sys.argv = ['moto-vib', *sys.argv[1:]]; "
            "runpy.run_module('moto_vib_ros', run_name='__main__')")
# Each child reports its own peak resident memory (VmHWM: the high-water mark of this process image, which
# ru_maxrss is not: it carries the parent's peak over fork and exec) as its last line on stderr.
PEAK = ("\nimport sys as _s; print('PEAK_KB', [ln.split()[1] for ln in open('/proc/self/status') "
        "if ln.startswith('VmHWM')][0], file=_s.stderr)")


def _ride(cache: Path, minutes: float) -> Path:
    folder = cache / f"wheelbase_{minutes:g}min"
    bags = sorted(p.parent for p in folder.glob("*/metadata.yaml"))
    if bags:
        return bags[0]
    from moto_vib_ros.model import load_model
    from moto_vib_ros.synthetic.sample_bags import make_iso_road

    t0 = time.perf_counter()
    folder.mkdir(parents=True, exist_ok=True)
    make_iso_road(folder, load_model(), seed=7, duration=60.0 * minutes)
    print(f"SYNTHETIC ride written in {time.perf_counter() - t0:.0f} s to {folder}")
    return next(p.parent for p in folder.glob("*/metadata.yaml"))


def _child(code: str, *args: str) -> tuple[float, float, str]:
    """Wall time [s], peak resident memory [MB] and stdout of ``python -c code args``."""
    wrapped = f"try:\n    exec({code!r})\nfinally:{PEAK.replace(chr(10), chr(10) + '    ')}"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", wrapped, *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if run.returncode != 0:
        sys.exit(f"{code[:40]!r} {' '.join(args)} failed ({run.returncode}): {run.stderr.strip()[-500:]}")
    peak_kb = int(run.stderr.strip().splitlines()[-1].split()[1])
    return wall, peak_kb / 1024.0, run.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache")
    ap.add_argument("--repeats", type=int, default=1, help="alternating rounds of baseline and diagnose")
    args = ap.parse_args()
    bag = _ride(args.cache, args.minutes)
    size_mb = sum(f.stat().st_size for f in bag.glob("*.mcap")) / 1e6
    print(f"# {args.minutes:g}-minute SYNTHETIC ride {bag} ({size_mb:.0f} MB of MCAP)")
    for r in range(args.repeats):
        t_raw, m_raw, n = _child(RAW_ITERATION, str(bag))
        t_load, m_load, _ = _child(LOAD_BAG, str(bag))
        with tempfile.TemporaryDirectory() as tmp:
            t_diag, m_diag, _ = _child(DIAGNOSE, "diagnose", str(bag), "--out", f"{tmp}/d")
            doc = json.loads(Path(tmp, "d", "diagnosis.json").read_text())
        print(f"[round {r + 1}] {int(n):,} messages")
        print(f"  rosbags raw iteration (baseline) {t_raw:7.1f} s  peak {m_raw:6.0f} MB")
        print(f"  load_bag                         {t_load:7.1f} s  peak {m_load:6.0f} MB")
        goal = "met" if t_diag <= 1.5 * t_raw and m_diag <= 1000 else "NOT met"
        print(f"  moto-vib diagnose                {t_diag:7.1f} s  peak {m_diag:6.0f} MB"
              f"  = {t_diag / t_raw:.2f}x the raw iteration (goal <= 1.5x and <= 1000 MB: {goal})")
        print(f"  verdict {doc['verdict']}; effects {[(e['name'], e['parameters']) for e in doc['effects']]}")


if __name__ == "__main__":
    main()
