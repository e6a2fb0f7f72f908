"""Benchmark: a diagnosis with BLAS's own thread pool against one BLAS thread (dynamics/blas.py), alone on
the machine and with a second diagnosis beside it (as a fleet's workers or a parallel test run have).

Each figure is a whole diagnosis (``Diagnosis(...).run()`` of the bundled SYNTHETIC bag
``bags/iso8608_class_c``, 90 s) in its own process, the best of ``--repeats``; "beside" runs two such
processes at once and takes the slower. The baseline is the same diagnosis with BLAS's default threads,
measured in the same run.

    python benchmarks/bench_blas_threads.py [--repeats 2] [--bag bags/iso8608_class_c]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, sys, time
from threadpoolctl import threadpool_info, threadpool_limits
from moto_vib_ros.analysis.diagnose.selection import Diagnosis
from moto_vib_ros.model import load_model
from moto_vib_ros.recording.dataset import load_bag
one, bag = sys.argv[1] == "one", sys.argv[2]
ride, model = load_bag(bag), load_model()
t0 = time.perf_counter()
if one:
    with threadpool_limits(limits=1, user_api="blas"):
        res = Diagnosis(ride, model).run()
else:
    res = Diagnosis(ride, model).run()
threads = max((p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"), default=0)
print(json.dumps({"seconds": time.perf_counter() - t0, "verdict": res.verdict, "blas_threads": threads,
                  "effects": [r.effect.name for r in res.rounds]}))
'''


def _run(one: bool, bag: str, beside: bool) -> tuple[float, str]:
    n = 2 if beside else 1
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, "one" if one else "default", bag],
                              stdout=subprocess.PIPE, text=True, cwd=ROOT) for _ in range(n)]
    outs = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    return max(o["seconds"] for o in outs), f"{outs[0]['verdict']} {outs[0]['effects']}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--bag", default=str(ROOT / "bags" / "iso8608_class_c"))
    args = ap.parse_args()
    best: dict[tuple[bool, bool], float] = {}
    found = {}
    for _ in range(args.repeats):
        for beside in (False, True):
            for one in (False, True):  # alternating, so a drift of the machine falls on both
                s, what = _run(one, args.bag, beside)
                best[one, beside] = min(best.get((one, beside), s), s)
                found[one] = what
    for beside in (False, True):
        d, o = best[False, beside], best[True, beside]
        print(f"{'beside a second diagnosis' if beside else 'alone on the machine':28s} "
              f"BLAS's threads {d:6.1f} s   one BLAS thread {o:6.1f} s   = {o / d:.2f}x")
    print(f"found with BLAS's threads: {found[False]}; with one: {found[True]}")


if __name__ == "__main__":
    main()
