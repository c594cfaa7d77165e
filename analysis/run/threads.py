"""BLAS threading for the project's workloads.

The model and the filters multiply small matrices (hundreds of rows) many thousands of times. On
such sizes extra BLAS threads only add synchronisation, and on a busy machine OpenBLAS threads
that spin-wait make a 400 x 400 SVD or a rank-1 memory update 20-100 times slower. Runs are
parallelised across processes instead (the runner's pool), so each process uses one BLAS thread.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits

__all__ = ["single_blas_thread"]


def single_blas_thread():
    """Context manager: BLAS (OpenBLAS/MKL) limited to one thread inside the ``with`` block."""
    return threadpool_limits(limits=1, user_api="blas")
