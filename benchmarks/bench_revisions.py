"""Benchmark: this tree against an earlier revision of it, in the same run, rounds alternating.

Two figures, each the best of ``--repeats`` rounds per revision:

* the live node's sample path without ROS: ``LivePipeline.push`` of a SYNTHETIC ride (road front at
  5 kHz stamps, seat/head IMUs and force pad at 1 kHz), CPU seconds per input sample, for the paper
  model with a wheelbase delay (linear stepper) and with asymmetric rear damping (effect stepper);
* ``diagnose`` of the bundled SYNTHETIC bag ``bags/iso8608_class_c`` (90 s, wall seconds).

The baseline revision is checked out with ``git worktree`` into a temporary folder and imported from
there (``PYTHONPATH``); its module layout may differ, so the worker tries both layouts.

    python benchmarks/bench_revisions.py --baseline aeb8f7a [--repeats 3] [--seconds 20]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, sys, time
import numpy as np
try:
    from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
    from moto_vib_ros.analysis.diagnose import diagnose
    from moto_vib_ros.model.effects import AsymmetricDamping, WheelbaseDelay
except ImportError:  # the layout before the subpackages
    from moto_vib_ros.pipeline import LivePipeline, PipelineConfig
    from moto_vib_ros.diagnose import diagnose
    from moto_vib_ros.effects import AsymmetricDamping, WheelbaseDelay
from moto_vib_ros.model import load_model

kind, seconds, bag = sys.argv[1], float(sys.argv[2]), sys.argv[3]
model = load_model()
if kind == "diagnose":
    t0 = time.perf_counter()
    diagnose(bag, model)
    print(json.dumps({"seconds": time.perf_counter() - t0}))
    raise SystemExit
effect = WheelbaseDelay(0.19, 1.23) if kind == "linear" else AsymmetricDamping("rear_suspension", 2000.0, 7000.0)
p = LivePipeline(PipelineConfig(), model.with_effects(effect))
p.secondary_absent()
rng = np.random.default_rng(1)  # SYNTHETIC inputs
t0s = 1.75e9
events = []
n_road = int(seconds * 5000)
road = np.cumsum(rng.normal(0, 1e-5, n_road))
for i in range(n_road):
    events.append((t0s + i / 5000, "/road/front", road[i]))
    if i % 5 == 0:
        for topic, v in (("/imu/seat", 9.81 + rng.normal(0, 0.3)), ("/imu/head", 9.81 + rng.normal(0, 0.3)),
                         ("/seat/force", 600 + rng.normal(0, 20))):
            events.append((t0s + i / 5000 + 1e-5, topic, v))
c0 = time.process_time()
for stamp, topic, v in events:
    p.push(topic, stamp, v)
print(json.dumps({"us_per_input": 1e6 * (time.process_time() - c0) / len(events)}))
'''


def _run(tree: Path, kind: str, seconds: float, bag: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", WORKER, kind, str(seconds), str(bag)], env=env, cwd=tree,
                         capture_output=True, text=True, check=True).stdout
    res = json.loads(out.strip().splitlines()[-1])
    return float(res.get("us_per_input", res.get("seconds")))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", required=True, help="git revision to compare with (e.g. aeb8f7a)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0, help="stamp seconds of the sample-path ride")
    args = ap.parse_args()
    bag = ROOT / "bags" / "iso8608_class_c"
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            best: dict[tuple[str, str], float] = {}
            for _ in range(args.repeats):
                for kind in ("linear", "effect", "diagnose"):
                    for label, tree in (("baseline", base), ("this tree", ROOT)):
                        v = _run(tree, kind, args.seconds, bag)
                        best[(kind, label)] = min(v, best.get((kind, label), float("inf")))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    print(f"baseline {args.baseline}, best of {args.repeats} alternating rounds")
    for kind, unit in (("linear", "us CPU per input (wheelbase delay, linear stepper)"),
                       ("effect", "us CPU per input (asymmetric damping, effect stepper)"),
                       ("diagnose", "s wall, diagnose bags/iso8608_class_c")):
        b, n = best[(kind, "baseline")], best[(kind, "this tree")]
        print(f"  {kind:9s} baseline {b:9.2f}  this tree {n:9.2f}  ratio {n / b:5.3f}  [{unit}]")


if __name__ == "__main__":
    main()
