"""One BLAS thread for the package's linear algebra.

The model's matrices have tens of states (a matrix exponential of 36 x 36 for a step), far below the size
where a BLAS thread pool pays for its hand-over. Beside other work on the machine (a second diagnosis, a
fleet's workers, a test run), OpenBLAS's spinning threads made each small ``expm`` 6x slower and a diagnosis
2x slower (``benchmarks/bench_diagnose.py --threads`` measures it). Limited through ``threadpoolctl``,
within the call only: a caller's own settings are restored after it.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

from threadpoolctl import threadpool_limits

__all__ = ["one_blas_thread"]


def one_blas_thread() -> AbstractContextManager[object]:
    """A context in which BLAS (OpenBLAS, MKL, BLIS) runs on one thread.

    Examples
    --------
    >>> import numpy as np
    >>> with one_blas_thread():
    ...     x = np.linalg.solve(np.eye(3), np.ones(3))
    """
    return threadpool_limits(limits=1, user_api="blas")
