"""The only place that starts processes: a local process pool by default or a Dask cluster on
request, with finished results kept in the content-keyed store (:mod:`design.execution.store`).

:meth:`Executor.map` runs a top-level (picklable) function over tasks; results with a content
key are stored as they finish, one JSON file each, so a sweep that is killed and restarted
recomputes nothing already done and loses nothing (each file is written atomically). What is
stored is plain data: a :class:`Codec` given with the map turns a result into a dict and back,
and refuses (raises) on a dict that does not have the shape of its results. The executor knows
nothing of what it runs: grades, descent starts and what-if rows all come through the same
:meth:`~Executor.map` (:mod:`design.grading.grader` hands it the grading function and codec).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from typing import Callable

from ctcr.errors import InputError

from design.execution.store import PLAIN, CandidateStore, Codec
from design.execution.threads import limit_blas_threads

__all__ = ["PLAIN", "CandidateStore", "Codec", "Executor", "init_worker"]


def init_worker():
    """Initialise a worker process: one BLAS thread, and it ends when its parent does."""
    limit_blas_threads()
    _die_with_parent()


def _die_with_parent():
    """Ask Linux to end this worker when its parent dies (prctl PR_SET_PDEATHSIG), so that a
    killed run leaves no idle pool workers behind; elsewhere nothing is done."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Executor:
    """Maps tasks over workers, with the store consulted first and filled as results come.

    ``dask`` is a scheduler address (``tcp://host:port``); otherwise ``workers`` local processes
    (1 evaluates in this process).
    """

    def __init__(
        self,
        store: CandidateStore | None = None,
        workers: int | None = None,
        dask: str | None = None,
        progress: bool = False,
    ):
        self.store = store
        self.workers = max(1, workers if workers is not None else (os.cpu_count() or 1))
        self.dask_address = dask
        self.progress = progress
        self._client = None
        self._pool = None
        self._bar = None
        self.computed = 0
        self.reused = 0
        if dask:
            self._client = _connect(dask)

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._client is not None:
            with _quiet("distributed.client"):
                self._client.close()
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def map(
        self,
        fn: Callable,
        tasks: list,
        keys: list | None = None,
        *,
        codec: Codec = PLAIN,
        desc: str = "candidates graded",
    ) -> list:
        """``[fn(t) for t in tasks]``, in order, over the workers.

        ``fn`` is a top-level function (it is pickled to the workers). ``keys`` (one per task,
        or None for no storing) are the tasks' content keys: a result already in the store is
        taken from it, and every new result is stored as it finishes, encoded by ``codec``.
        """
        keys = list(keys) if keys is not None else [None] * len(tasks)
        if len(keys) != len(tasks):
            raise ValueError(f"{len(keys)} keys for {len(tasks)} tasks")
        results = [None] * len(tasks)
        todo = []
        for i, k in enumerate(keys):
            got = self.store.get(k, codec) if self.store is not None and k else None
            if got is not None:
                results[i] = got
                self.reused += 1
            else:
                todo.append(i)
        if self.progress and todo and self._bar is None:
            from tqdm import tqdm  # lazy: about 50 ms of start-up, only for a terminal

            self._bar = tqdm(desc=desc, unit="task", leave=False)
        bar = self._bar

        def finish(i, g):
            results[i] = g
            self.computed += 1
            if self.store is not None and keys[i]:
                self.store.put(keys[i], g, codec)
            if bar is not None:
                bar.update(1)

        try:
            if self._client is not None:
                self._dask_map(fn, tasks, todo, finish)
            elif self.workers == 1 or len(todo) <= 1:
                for i in todo:
                    finish(i, fn(tasks[i]))
            else:
                if self._pool is None:
                    self._pool = ProcessPoolExecutor(self.workers, initializer=init_worker)
                futs = {self._pool.submit(fn, tasks[i]): i for i in todo}
                for f in as_completed(futs):
                    finish(futs[f], f.result())
        finally:
            if bar is not None:
                bar.refresh()
        return results

    #: Seconds a Dask cluster may have no worker at all before the sweep stops (what finished
    #: is in the store); polled every ``DASK_POLL`` seconds.
    DASK_NO_WORKER_GRACE = 30.0
    DASK_POLL = 2.0

    def _dask_map(self, fn, tasks, todo, finish):
        """The map on the Dask cluster.

        A worker that dies (killed, out of memory, its machine gone) is not an error here: the
        scheduler gives its tasks to the other workers and they finish there. What stops the map
        with a one-line :class:`~ctcr.errors.InputError` naming ``dask`` (every finished result
        kept in the store): no worker at all for :attr:`DASK_NO_WORKER_GRACE` seconds, the
        scheduler lost (the client cannot reconnect within its timeout and cancels the
        futures, or a result cannot be fetched), or a task that every worker running it died
        of (distributed's ``allowed-failures``, 3 by default).
        """
        from dask.distributed import KilledWorker, wait  # lazy: Dask loads in 0.7 s
        from distributed.comm.core import CommClosedError  # lazy: as dask.distributed

        futs = {self._client.submit(fn, tasks[i], pure=False): i for i in todo}
        pending = set(futs)
        finished = 0
        idle = 0.0
        try:
            with _quiet("distributed.client"):
                while pending:
                    try:
                        done, pending = wait(
                            pending, timeout=self.DASK_POLL, return_when="FIRST_COMPLETED"
                        )
                    except TimeoutError:  # distributed's wait raises where nothing finished
                        done = set()
                    for f in done:
                        finish(futs[f], f.result())
                        finished += 1
                    if done:
                        idle = 0.0
                        continue
                    try:
                        workers = len(self._client.scheduler_info().get("workers", {}))
                    except (OSError, TimeoutError):
                        workers = 0
                    idle = idle + self.DASK_POLL if workers == 0 else 0.0
                    if idle >= self.DASK_NO_WORKER_GRACE:
                        for f in pending:
                            f.cancel()
                        raise InputError(
                            "dask",
                            self.dask_address,
                            f"the cluster has had no worker for {idle:.0f} s; "
                            + self._stopped(len(futs) - finished),
                        )
        except (CancelledError, CommClosedError):
            raise InputError(
                "dask",
                self.dask_address,
                "the connection to the Dask scheduler was lost; "
                + self._stopped(len(futs) - finished),
            ) from None
        except KilledWorker as exc:
            for f in pending:
                f.cancel()
            n = exc.allowed_failures + 1
            raise InputError(
                "dask",
                self.dask_address,
                f"a task ended every worker that ran it ({n} worker{'s' * (n != 1)} died "
                f"running {exc.task}; see their logs); " + self._stopped(len(futs) - finished),
            ) from None

    def _stopped(self, left: int) -> str:
        kept = " and kept in the store" if self.store is not None else ""
        return f"stopped with {self.computed} results finished{kept} ({left} not finished)"


@contextlib.contextmanager
def _quiet(name: str):
    """Keep the ``name`` logger to critical messages for the block: the Dask client logs its
    failed reconnections with tracebacks, which :meth:`Executor._dask_map` reports in one line."""
    log = logging.getLogger(name)
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def _connect(address: str):
    if not isinstance(address, str) or "://" not in address:
        raise InputError("dask", address, "must be a scheduler address like tcp://HOST:PORT")
    try:
        from dask.distributed import Client  # lazy: Dask loads in 0.7 s, only for a cluster

        return Client(address, timeout="5s")
    except (OSError, TimeoutError) as exc:
        raise InputError(
            "dask", address, f"cannot reach the Dask scheduler ({exc.__class__.__name__})"
        ) from None
    except ValueError as exc:  # e.g. an unknown address scheme
        raise InputError(
            "dask",
            address,
            f"is not a usable scheduler address ({' '.join(str(exc).split())[:120]})",
        ) from None
