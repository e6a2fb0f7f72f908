"""Model-core benchmarks: batch simulation (lfilter and compiled engines) vs scipy.signal.lsim, streaming
step cost, FRF cost.

Run: ``python benchmarks/bench_model.py [--hours 1.0] [--fs 1000]``. Prints figures and the ratio
against the named baseline measured in the same run (these machines are noisy: quote ratios).
The input is a synthetic random road profile (labelled synthetic), both wheels driven.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
from scipy import signal

from moto_vib_ros.dynamics import compiled
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.dynamics.simulate import StreamingSimulator, simulate
from moto_vib_ros.dynamics.statespace import road_state_space
from moto_vib_ros.model import load_model

OUTPUTS = ["acc.seat", "acc.head", "seat_force"]


def _best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# Long: each figure beside its baseline, printed in the order the docs give them.
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--hours", type=float, default=1.0, help="recording length [h] (default 1)")
    ap.add_argument("--fs", type=float, default=1000.0, help="sample rate [Hz] (default 1000)")
    ap.add_argument("--step-samples", type=int, default=200_000)
    args = ap.parse_args()

    model = load_model()
    ss = road_state_space(model)
    sel = ss.select_outputs(OUTPUTS)
    n = int(args.hours * 3600 * args.fs)
    t = np.arange(n) / args.fs
    rng = np.random.default_rng(0)
    # SYNTHETIC road: integrated white noise (random walk), smoothed, 1 mm scale.
    u1 = signal.lfilter([1.0], [1.0, -0.999], rng.standard_normal(n)) * 1e-4
    u = np.column_stack([u1, u1])
    print(f"# model-core benchmark: {n:,} samples ({args.hours} h at {args.fs:g} Hz), outputs {OUTPUTS}")

    engines = ["lfilter"] + (["compiled"] if compiled.numba_installed() else [])
    t_engine, y_engine = {}, {}
    for engine in engines:
        t0 = time.perf_counter()
        simulate(ss, t[:1000], u[:1000], outputs=OUTPUTS, x0="zero", engine=engine)  # numba import, kernel load
        t_first = time.perf_counter() - t0
        t_engine[engine] = _best_of(lambda e=engine: y_engine.__setitem__(
            e, simulate(ss, t, u, outputs=OUTPUTS, x0="zero", engine=e).y), 3)
        print(f"batch simulate ({engine:8s})     : {t_engine[engine]:8.3f} s best of 3 "
              f"({n / t_engine[engine] / 1e6:.1f} M samples/s; first call {t_first:.2f} s)")
    t0 = time.perf_counter()
    _, y_lsim, _ = signal.lsim((sel.A, sel.B, sel.C, sel.D), u, t, X0=np.zeros(ss.n_states))
    t_lsim = time.perf_counter() - t0
    y_lsim = y_lsim + np.vstack([np.zeros((1, 2)), np.diff(u, axis=0)]) * args.fs @ sel.E.T
    print(f"scipy.signal.lsim (baseline)   : {t_lsim:8.3f} s")
    for engine in engines:
        rel = np.max(np.abs(y_engine[engine] - y_lsim)) / np.max(np.abs(y_lsim))
        print(f"speed-up vs lsim ({engine:8s})   : {t_lsim / t_engine[engine]:8.1f} x   "
              f"(max rel. difference {rel:.1e})")

    tracemalloc.start()
    for engine in engines:
        tracemalloc.reset_peak()
        simulate(ss, t[: n // 10], u[: n // 10], outputs=OUTPUTS, x0="zero", engine=engine)
        peak = tracemalloc.get_traced_memory()[1]
        print(f"batch peak memory per sample ({engine}): {peak / (n // 10):8.1f} B")
    tracemalloc.stop()

    for outs, label in ((None, f"all {len(ss.output_names)} outputs"), (OUTPUTS, "node outputs")):
        st = StreamingSimulator(ss, outputs=outs)
        st.reset(0.0, u[0])
        k = args.step_samples
        uu = u[:k]
        t0 = time.perf_counter()
        for i in range(1, k):
            st.step(i / args.fs, uu[i])
        per = (time.perf_counter() - t0) / (k - 1)
        print(f"streaming step ({label:15s}): {per * 1e6:8.2f} us/sample "
              f"({1 / (per * args.fs):.0f}x real time at {args.fs:g} Hz)")
    # baseline for the step: the same FOH update written as three separate matrix products
    from moto_vib_ros.dynamics.statespace import discretize_foh

    d = discretize_foh(ss, 1 / args.fs)
    x = np.zeros(ss.n_states)

    def naive() -> None:
        nonlocal x
        for i in range(1, 20000):
            x = d.Ad @ x + d.B0 @ u[i - 1] + d.B1 @ u[i]
            ss.C @ x

    per_naive = _best_of(naive, 3) / 19999
    print(f"naive 3-product step (baseline) : {per_naive * 1e6:8.2f} us/sample")

    f = np.geomspace(0.1, 20, 2000)
    t_frf = _best_of(lambda: rider_responses(model, f), 5)
    t_loop = _best_of(lambda: [rider_responses(model, [fi]) for fi in f[:200]], 1) * 10
    print(f"FRF (STH, AM, DPMI) at 2000 f  : {t_frf * 1e3:8.2f} ms")
    print(f"per-frequency loop (baseline)   : {t_loop * 1e3:8.2f} ms  ({t_loop / t_frf:.0f}x slower)")


if __name__ == "__main__":
    main()
