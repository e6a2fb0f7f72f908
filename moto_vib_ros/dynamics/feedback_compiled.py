"""The predictor-corrector sub-step loop of :func:`~moto_vib_ros.dynamics.nonlinear.simulate_model` for fed-back
element tensions, compiled (numba, the optional extra ``[fast]``).

Every element law of the library is one row of ``g(e, v) = (c_neg if v < 0 else c_pos) v + k3 e^3 +
f tanh(v / vs)`` (:meth:`~moto_vib_ros.model.realisation.ElementLaw.terms_at_step`), so the loop needs no Python
callable: per sub-step the state and the element kinematics advance together, ``w = AK x + P_k + BK g``
(the tension held), the laws are evaluated at the predicted end and ``w += BK1 (g_pred - g)`` (the tension a
ramp, first-order hold), the same arithmetic as the Python loop. The source is written into the kernel cache
directory (:func:`~moto_vib_ros.dynamics.compiled.cache_dir`) so numba compiles it once per machine.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from moto_vib_ros.dynamics import compiled

MIN_STEPS = 4000  # below this the Python loop costs less than loading the kernel
_lock = threading.Lock()
_loaded: list[Callable[..., np.ndarray]] = []

SOURCE = '''import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def law(coef, i, e, v):
    g = (coef[i, 0] if v < 0.0 else coef[i, 1]) * v + coef[i, 2] * e * e * e
    if coef[i, 3] != 0.0:
        g += coef[i, 3] * math.tanh(v / coef[i, 4])
    return g


@numba.njit(cache=True, nogil=True, error_model="numpy")
def loop(AK, BK, BK1, B0, B1, Kc, U, kin_u, coef, x0, nsub, X, G):
    n = AK.shape[1]
    L = coef.shape[0]
    nf = U.shape[0]
    m = U.shape[1]
    nk = n + 2 * L
    x = x0.copy()
    w = np.empty(nk)
    drive = np.empty(n)
    g = np.empty(L)
    dg = np.empty(L)
    for i in range(L):
        se = kin_u[0, i]
        sv = kin_u[0, L + i]
        for j in range(n):
            se += Kc[i, j] * x[j]
            sv += Kc[L + i, j] * x[j]
        g[i] = law(coef, i, se, sv)
    for k in range(nf):
        for i in range(L):
            G[k, i] = g[i]
        if k % nsub == 0:
            for j in range(n):
                X[k // nsub, j] = x[j]
        if k == nf - 1:
            break
        for j in range(n):
            s = 0.0
            for c in range(m):
                s += B0[j, c] * U[k, c] + B1[j, c] * U[k + 1, c]
            drive[j] = s
        for r in range(nk):
            s = 0.0
            for j in range(n):
                s += AK[r, j] * x[j]
            for i in range(L):
                s += BK[r, i] * g[i]
            w[r] = s
        for j in range(n):
            w[j] += drive[j]
        for i in range(2 * L):
            s = kin_u[k + 1, i]
            for j in range(n):
                s += Kc[i, j] * drive[j]
            w[n + i] += s
        for i in range(L):
            dg[i] = law(coef, i, w[n + i], w[n + L + i]) - g[i]
        for r in range(nk):
            s = 0.0
            for i in range(L):
                s += BK1[r, i] * dg[i]
            w[r] += s
        for j in range(n):
            x[j] = w[j]
        for i in range(L):
            g[i] = law(coef, i, w[n + i], w[n + L + i])
    return x
'''


def available(n_steps: int) -> bool:
    """True when numba is installed and ``n_steps`` sub-steps are enough to pay for loading the kernel."""
    return n_steps >= MIN_STEPS and compiled.numba_installed()


def _kernel() -> Callable[..., np.ndarray]:
    with _lock:
        if not _loaded:
            _loaded.append(compiled.load_source("feedback_kernel", SOURCE, "loop"))
        return _loaded[0]


def run_feedback(AK: np.ndarray, BK: np.ndarray, BK1: np.ndarray, B0: np.ndarray, B1: np.ndarray, Kc: np.ndarray,
                 U: np.ndarray, kin_u: np.ndarray, coef: np.ndarray, x0: np.ndarray, nsub: int, n_out: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(X (n_out, n) states at every nsub-th sub-step, G (Nf, L) tensions, final state)``, or None when the
    kernel cannot be written or loaded here (the caller then runs the Python loop)."""
    try:
        kern = _kernel()
    except (OSError, ImportError):
        return None
    c = np.ascontiguousarray
    X = np.empty((n_out, AK.shape[1]))
    G = np.empty((U.shape[0], coef.shape[0]))
    x = kern(c(AK), c(BK), c(BK1), c(B0), c(B1), c(Kc), c(U), c(kin_u), c(coef), c(x0, dtype=float), int(nsub), X, G)
    return X, G, x
