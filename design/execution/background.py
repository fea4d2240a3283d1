"""One-off background work in one forked process: :func:`background`.

The dominant-root sweep of :func:`ctcr.dominant.dominant_map` hands its switch verifications
to a ``submit`` callable and goes on sweeping; here that callable is the ``submit`` of a
one-process pool. The process is started by fork, so it inherits the loaded modules and the
arrays it is sent need no imports on arrival; a spawned process would first import numpy, scipy
and the project (about a second), a good part of what the verifications save on a 200 x 200
map.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

from design.execution.pool import init_worker

__all__ = ["background"]


@contextlib.contextmanager
def background(enabled: bool | None = None):
    """A submitter for background work, ``submit(fn, *args) -> future``, or None.

    Parameters
    ----------
    enabled : bool, optional
        Whether to start the background process; default when the machine has two or more
        cores (on one core the process would only take turns with this one).

    Yields
    ------
    callable or None
        The ``submit`` of a one-process pool (started by fork, one BLAS thread, ended with its
        parent); None when not enabled or where fork is not available, so that the caller runs
        the work itself. The pool is shut down when the block ends (work not yet started is
        cancelled if the block ends by an exception).
    """
    if enabled is None:
        enabled = (os.cpu_count() or 1) >= 2
    if not enabled or "fork" not in mp.get_all_start_methods():
        yield None
        return
    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("fork"), initializer=init_worker)
    ok = False
    try:
        yield pool.submit
        ok = True
    finally:
        pool.shutdown(wait=True, cancel_futures=not ok)
