"""Benchmark: integrating a model with fed-back element laws (asymmetric damper, progressive spring, Coulomb
friction), the compiled sub-step loop against the Python loop (the baseline) in the same run, on a SYNTHETIC
road of ``--minutes`` at ``--fs``. Both give the same recursion (test/dynamics/test_nonlinear.py).

    python benchmarks/bench_feedback.py --minutes 2 --fs 400
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import best_of

from moto_vib_ros.dynamics import feedback_compiled
from moto_vib_ros.dynamics.nonlinear import simulate_model
from moto_vib_ros.model import load_model
from moto_vib_ros.model.effects import AsymmetricDamping, CoulombFriction, ProgressiveStiffness


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=2.0)
    ap.add_argument("--fs", type=float, default=400.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    t = np.arange(0.0, 60.0 * args.minutes, 1.0 / args.fs)
    rng = np.random.default_rng(1)
    front = np.cumsum(rng.normal(0.0, 2e-4, t.size))  # SYNTHETIC road: a random walk
    front -= np.convolve(front, np.ones(400) / 400, mode="same")
    u = np.column_stack([front, np.roll(front, int(0.15 * args.fs))])
    print(f"# fed-back element laws, {t.size:,} samples ({args.minutes:g} min at {args.fs:g} Hz), best of "
          f"{args.repeats}")
    for label, effects in (("asymmetric damper", (AsymmetricDamping("rear_suspension", 2000.0, 8000.0),)),
                           ("three laws", (AsymmetricDamping("rear_suspension", 2000.0, 8000.0),
                                           ProgressiveStiffness("buttocks", 0.0005),
                                           CoulombFriction("rear_suspension", 60.0)))):
        model = load_model().with_effects(*effects)
        simulate_model(model, t[:8000], u[:8000])  # load the kernel once (numba's cache)
        fast = best_of(lambda m=model: simulate_model(m, t, u, ["acc.head"]), args.repeats)
        available = feedback_compiled.available
        feedback_compiled.available = lambda n: False  # type: ignore[assignment]
        try:
            slow = best_of(lambda m=model: simulate_model(m, t, u, ["acc.head"]), args.repeats)
        finally:
            feedback_compiled.available = available  # type: ignore[assignment]
        print(f"{label:18s}: compiled {fast:7.3f} s, Python loop (baseline) {slow:7.3f} s, {slow / fast:6.1f} x")


if __name__ == "__main__":
    main()
