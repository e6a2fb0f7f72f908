"""The live node's first-order-hold steps of irregular length, compiled (numba, the optional extra ``[fast]``).

:class:`~moto_vib_ros.dynamics.simulate.StreamingSimulator` steps wall-clock-stamped samples, whose every
``dt`` is new, mode by mode: ``xi' = e^{lam h} xi + h (phi1 - phi2) (V^-1 B u0) + h phi2 (V^-1 B u1)``
with ``phi1 = (e^z - 1)/z``, ``phi2 = (phi1 - 1)/z`` at ``z = lam h``
(:func:`~moto_vib_ros.dynamics.statespace.discretize_foh_modal`). In numpy that is some twenty array calls
a sample, ~70 us of call overhead for 18 modes; here one call steps a whole block, ~1 us a sample. Same
arithmetic: ``e^z - 1`` as numpy's complex ``expm1`` forms it, a conjugate pair carried once (its twin's
share is the conjugate). The source is written into the kernel cache directory
(:func:`~moto_vib_ros.dynamics.compiled.cache_dir`) so numba compiles it once per machine.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from moto_vib_ros.dynamics import compiled

_lock = threading.Lock()
_loaded: list[Callable[..., None]] = []
_failed: list[str] = []

SOURCE = '''import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def foh_steps(K, DE, buf, U, dts, Y):
    m = U.shape[1]
    p = Y.shape[1]
    n = buf.shape[0] - 2 * m
    q = K.shape[0]
    iv, ib, iV, iC = 1, 1 + n, 1 + n + m, 1 + 2 * n + m  # columns of K: lam, Vinv, Vinv_B, V^T, (C V)^T
    xi = np.empty(q, np.complex128)
    bu0 = np.empty(q, np.complex128)
    bu1 = np.empty(q, np.complex128)
    for i in range(q):
        s = 0j
        for j in range(n):
            s += K[i, iv + j] * buf[j]
        xi[i] = s
        s = 0j
        for c in range(m):
            s += K[i, ib + c] * buf[n + m + c]
        bu0[i] = s
    for k in range(U.shape[0]):
        h = dts[k]
        for i in range(q):
            s = 0j
            for c in range(m):
                s += K[i, ib + c] * U[k, c]
            bu1[i] = s
            z = K[i, 0] * h
            a = z.real
            b = z.imag
            sb = math.sin(0.5 * b)
            em1 = complex(math.expm1(a) * math.cos(b) - 2.0 * sb * sb, math.exp(a) * math.sin(b))
            phi1 = em1 / z
            w1 = (phi1 - 1.0) * (h / z)
            w0 = phi1 * h - w1
            xi[i] = (em1 + 1.0) * xi[i] + w0 * bu0[i] + w1 * bu1[i]
            bu0[i] = bu1[i]
        for o in range(p):
            s = 0.0
            for i in range(q):
                s += (K[i, iC + o] * xi[i]).real
            for c in range(m):
                s += DE[o, c] * U[k, c] + DE[o, m + c] * (U[k, c] - buf[n + m + c]) / h
            Y[k, o] = s
        for c in range(m):
            buf[n + c] = buf[n + m + c]
            buf[n + m + c] = U[k, c]
    for j in range(n):
        s = 0.0
        for i in range(q):
            s += (K[i, iV + j] * xi[i]).real
        buf[j] = s
'''


def _kernel() -> Callable[..., None]:
    with _lock:
        if not _loaded:
            kern = compiled.load_source("streaming_kernel", SOURCE, "foh_steps")
            _warm_up(kern)
            _loaded.append(kern)
        return _loaded[0]


def load() -> Callable[..., None] | None:
    """The compiled step loop, compiled or loaded from the cache now (not at the first sample), or None
    when numba is not installed or no kernel can be written or loaded here (the caller steps in numpy)."""
    if _failed or not compiled.numba_installed():
        return None
    try:
        return _kernel()
    except (OSError, ImportError) as exc:
        _failed.append(str(exc))
        return None


def _warm_up(kern: Callable[..., None]) -> None:
    """One call with the types the simulator passes: numba compiles (or loads) that signature now."""
    K = np.zeros((1, 5), dtype=complex)
    K[0, 0] = -1.0
    kern(K, np.zeros((1, 2)), np.zeros(3), np.zeros((1, 1)), np.full(1, 1e-3), np.empty((1, 1)))


def pack(lam: np.ndarray, Vinv: np.ndarray, Vinv_B: np.ndarray, V: np.ndarray, CV: np.ndarray, D: np.ndarray,
         E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loop's two coefficient arrays: ``K = [lam, V^-1, V^-1 B, V^T, (C V)^T]`` (one row per mode) and
    ``[D, E]`` (one argument costs numba ~0.3 us a call, so they travel as two)."""
    K = np.ascontiguousarray(np.column_stack([lam, Vinv, Vinv_B, V.T, CV.T]), dtype=complex)
    return K, np.ascontiguousarray(np.hstack([D, E]), dtype=float)
