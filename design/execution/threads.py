"""One BLAS thread per process."""

from __future__ import annotations

from threadpoolctl import threadpool_limits

__all__ = ["limit_blas_threads"]


def limit_blas_threads():
    """One BLAS thread per process.

    The matrices here are small (4x4 to a few hundred rows), where threaded BLAS gains nothing,
    and parallel work is done by processes: with OpenBLAS threads on top, a loaded 2-core
    machine slowed a 100x100 eigenvalue solve from 3 ms to 50 ms (measured on this machine).
    """
    threadpool_limits(1)
