"""Cold start of ``moto-vib diagnose``: a first run with no compiled kernels, the first run after the
set-up's warm-up, and a warm second run, each a process of its own timed as a whole.

The compiled model kernels are specialised per shape (modes, inputs, outputs) and cached on disk
(``MOTO_VIB_KERNEL_CACHE``). Each round gives every case a fresh cache folder, so no case profits from
another's kernels except as stated:

- *cold*: an empty cache, the bundled ride diagnosed (what a user meets with no warm-up);
- *after warm-up*: a cache filled by the set-up's warm-up alone (a diagnosis of the bundled ride that
  compiles a kernel for every shape it meets, as ``scripts/setup_env.sh`` runs it), then a diagnosis of
  each bundled ride;
- *warm* (the baseline): the same diagnosis again with the cache it left.

    python benchmarks/bench_cold_start.py --repeats 2
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RIDES = {"iso8608_class_c": ROOT / "bags" / "iso8608_class_c", "rig_sine_sweep": ROOT / "bags" / "rig_sine_sweep"}


def diagnose(bag: Path, cache: Path, out: Path, specialise: bool = False) -> float:
    """Wall time [s] of one ``moto-vib diagnose`` process with the kernel cache ``cache``; ``specialise``: as the
    set-up's warm-up runs it (``MOTO_VIB_SPECIALISE=1``: a kernel of its own for every shape it meets)."""
    env = {**os.environ, "MOTO_VIB_KERNEL_CACHE": str(cache), "MPLBACKEND": "Agg",
           "MOTO_VIB_SPECIALISE": "1" if specialise else "0"}
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "diagnose", str(bag), "--out", str(out), "--quiet"],
                         env=env, capture_output=True, text=True, check=False)
    dt = time.perf_counter() - t0
    if run.returncode != 0:
        raise SystemExit(f"diagnose {bag} failed: {run.stderr.strip()[-400:]}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=1, help="rounds (each with fresh caches)")
    args = ap.parse_args()
    for r in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            cold = diagnose(RIDES["iso8608_class_c"], work / "cold_cache", work / "cold")
            warm_cache = work / "warm_cache"
            warm_up = diagnose(RIDES["iso8608_class_c"], warm_cache, work / "warm_up", specialise=True)  # the set-up
            print(f"[round {r + 1}] cold (no kernels) iso8608_class_c {cold:6.1f} s; the set-up's warm-up "
                  f"{warm_up:.1f} s")
            for name, bag in RIDES.items():
                first = diagnose(bag, warm_cache, work / f"first_{name}")
                second = diagnose(bag, warm_cache, work / f"second_{name}")
                print(f"  {name:16s} first after warm-up {first:6.1f} s   second {second:6.1f} s   "
                      f"= {first / second:.2f}x the warm run" + (f"   (cold: {cold / second:.2f}x)"
                                                                 if name == "iso8608_class_c" else ""))


if __name__ == "__main__":
    main()
