"""SYNTHETIC: the RK4 loop of :func:`effect_plants.rk4_plant`, compiled by numba when its force laws compile.

The same classical RK4 in physical coordinates ``[z, z']`` as the Python loop, the same stage times and the
same sums, only in compiled loops (the matrix-vector products summed in order rather than by BLAS: the two
agree to round-off, ``test/dynamics/test_nonlinear.py``). Every law is called as ``law(e, v, t)`` with ``t``
the plant time of the stage; a law of ``(e, v)`` alone is wrapped. A law numba cannot type, or more than two
laws, leaves the Python loop to the caller (``None``). Nothing here is the package's: its integrator is FOH in
other coordinates.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence

import numpy as np

Terms = Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, Callable[..., float]]]

if importlib.util.find_spec("numba") is not None:
    import numba

    # Every law is a C function pointer of one type (numba.cfunc, a first-class function in the loop), so the
    # loop compiles once per process; a jitted law would be a type of its own and recompile it for each plant.
    LAW_TYPE = "float64(float64, float64, float64)"

    @numba.cfunc(LAW_TYPE, cache=True)
    def _no_law(e, v, t):  # pragma: no cover - compiled
        return 0.0

    def _of_time(law: Callable[..., float], timed: bool):  # a law of (e, v) as one of (e, v, t)
        if timed:
            return numba.cfunc(LAW_TYPE)(law)
        inner = numba.njit("float64(float64, float64)")(law)
        return numba.cfunc(LAW_TYPE)(lambda e, v, t: inner(e, v))

    @numba.njit(cache=True)
    def _rhs(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x, k, tk, out):  # pragma: no cover - compiled
        m = x.size
        for i in range(m):
            s = 0.0
            for j in range(m):
                s += A[i, j] * x[j]
            out[i] = s + b[k, i]
        for li in range(nl):
            e = 0.0
            v = 0.0
            for j in range(m):
                e += CE[li, j] * x[j]
                v += CV[li, j] * x[j]
            e += EIN[li, k]
            v += VIN[li, k]
            f = law0(e, v, tk) if li == 0 else law1(e, v, tk)
            for j in range(m):
                out[j] += W[li, j] * f

    @numba.njit(cache=True)
    def _loop(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x, h, ts, acc, disp, vel):  # pragma: no cover - compiled
        nt, n = acc.shape
        m = 2 * n
        a1, a2, a3, a4 = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
        for i in range(nt):
            k = 2 * i
            _rhs(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x, k, ts[k], a1)
            acc[i] = a1[n:]
            disp[i] = x[:n]
            vel[i] = x[n:]
            if i == nt - 1:
                break
            _rhs(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x + 0.5 * h * a1, k + 1, ts[k + 1], a2)
            _rhs(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x + 0.5 * h * a2, k + 1, ts[k + 1], a3)
            _rhs(A, b, W, CE, CV, EIN, VIN, law0, law1, nl, x + h * a3, k + 2, ts[k + 2], a4)
            x = x + (h / 6) * (a1 + 2 * a2 + 2 * a3 + a4)


def compiled_rk4(A: np.ndarray, b: np.ndarray, terms: Terms, x0: np.ndarray, h: float, nt: int,
                 stage_times: np.ndarray, of_time: Sequence[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(acc, disp, vel)`` (nt, n) of the RK4 loop, or None when it cannot be compiled here.

    ``stage_times``: the plant time of each stage (``2 nt - 1``); ``of_time[i]``: law ``i`` takes it.
    """
    if importlib.util.find_spec("numba") is None or len(terms) > 2:
        return None
    n = A.shape[0] // 2
    m = 2 * n
    nl = len(terms)
    W, CE, CV = (np.array([t[i] for t in terms]).reshape(nl, m) for i in range(3))
    EIN, VIN = (np.array([t[i] for t in terms]).reshape(nl, b.shape[0]) for i in (3, 4))
    try:
        laws = [_of_time(t[5], at) for t, at in zip(terms, of_time, strict=True)] + [_no_law] * (2 - nl)
        acc, disp, vel = np.empty((nt, n)), np.empty((nt, n)), np.empty((nt, n))
        _loop(np.ascontiguousarray(A), np.ascontiguousarray(b), W, CE, CV, EIN, VIN, laws[0], laws[1], nl,
              np.array(x0, float), float(h), np.ascontiguousarray(stage_times, float), acc, disp, vel)
    except (numba.core.errors.NumbaError, TypeError, ValueError):
        return None
    return acc, disp, vel
