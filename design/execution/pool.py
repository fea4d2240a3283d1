"""The only place that starts processes: a local process pool by default or a Dask cluster on
request, with finished results kept in the content-keyed store (:mod:`design.execution.store`).

(About 440 lines, above the project's usual 400: the local pool's recovery from dead workers
and the Dask client's timeouts are both the executor's one map loop.)

Workers may die (killed, out of memory): the local pool is then made anew and the unfinished
tasks run again (:meth:`Executor.map`); a task that ends its worker each time it runs stops the
map with one line naming it (:class:`WorkerDied`), the finished results kept in the store. On
Dask the scheduler gives a dead worker's tasks to the others; losing the scheduler stops the map
in one line. The local pool never starts more processes than the cores this process may run on
(``os.sched_getaffinity``) or than there are tasks, and every wait on the network has a timeout.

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
import sys
import threading
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from ctcr.errors import InputError

from design.execution.store import PLAIN, CandidateStore, Codec
from design.execution.threads import limit_blas_threads

__all__ = [
    "PLAIN",
    "CandidateStore",
    "Codec",
    "Executor",
    "WorkerDied",
    "cap_workers",
    "usable_cores",
    "init_worker",
]

#: How many times the local pool may break (a worker process gone) with every unfinished task
#: run again in parallel; after that the rest run one at a time, so that a death names its task.
POOL_RESTARTS = 2
#: How many times one task may end the worker running it (one at a time) before the map stops.
TASK_DEATHS = 2
#: Seconds to wait for a Dask scheduler's first answer (its address accepted, nothing said).
DASK_CONNECT_TIMEOUT = 5.0
#: Seconds one call to the Dask scheduler (its list of workers, a result) may take.
DASK_CALL_TIMEOUT = 30.0


def usable_cores() -> int:
    """The number of cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def cap_workers(workers: int | None) -> tuple:
    """(processes to start at most, a one-line note or "") for ``workers`` asked.

    None asks for one per usable core; more than the usable cores (:func:`usable_cores`) are
    not started: on a shared machine more processes than cores only queue for them.
    """
    cores = usable_cores()
    if workers is None:
        return cores, ""
    if workers > cores:
        return cores, (
            f"{workers} workers asked for, {cores} started: this process may use "
            f"{cores} core{'s' * (cores != 1)}"
        )
    return max(1, workers), ""


_log = logging.getLogger(__name__)


class WorkerDied(InputError):
    """A task ended the worker process running it each time it ran (the map stops)."""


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
    (1 evaluates in this process). ``workers`` stays what was asked (searches size their batches
    by it, so that a result does not depend on the machine); :attr:`processes` is what the local
    pool may start, capped by :func:`cap_workers` (:attr:`note` says so when it is capped), and a
    map starts no more processes than it has tasks to run.
    """

    def __init__(
        self,
        store: CandidateStore | None = None,
        workers: int | None = None,
        dask: str | None = None,
        progress: bool = False,
    ):
        self.store = store
        if workers is not None and not (isinstance(workers, int) and workers >= 1):
            raise InputError("workers", workers, "must be a whole number at least 1")
        self.processes, self.note = cap_workers(workers)
        self.workers = workers if workers is not None else self.processes
        self.dask_address = dask
        self.progress = progress
        self._client = None
        self._pool = None
        self._bar = None
        self._pool_size = 0
        self.computed = 0
        self.reused = 0
        self.restarts = 0  # times the local pool was made anew after a worker died
        if dask:
            self._client = _connect(dask)

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        self._drop_pool()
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
        self._tally = [0, len(tasks)]  # results in hand (stored or finished), tasks of the map
        todo = []
        for i, k in enumerate(keys):
            got = self.store.get(k, codec) if self.store is not None and k else None
            if got is not None:
                results[i] = got
                self.reused += 1
                self._tally[0] += 1
            else:
                todo.append(i)
        # a bar only where a person watches: in a log its carriage-return updates pile up on
        # one line (each stage already writes its one "[stage] done" line)
        if self.progress and todo and self._bar is None and sys.stderr.isatty():
            from tqdm import tqdm  # lazy: about 50 ms of start-up, only for a terminal

            self._bar = tqdm(desc=desc, unit="task", leave=False, file=sys.stderr)
        bar = self._bar

        def finish(i, g):
            results[i] = g
            self.computed += 1
            self._tally[0] += 1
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
                self._local_map(fn, tasks, todo, finish, len(keys))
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
        futures, a result cannot be fetched, or the scheduler does not answer within
        :data:`DASK_CALL_TIMEOUT`), or a task that every worker running it died of
        (distributed's ``allowed-failures``, 3 by default).
        """
        from dask.distributed import KilledWorker, wait  # lazy: Dask loads in 0.7 s
        from distributed.comm.core import CommClosedError  # lazy: as dask.distributed

        futs = {self._client.submit(fn, tasks[i], pure=False): i for i in todo}
        pending = set(futs)
        idle = 0.0
        try:
            with _quiet("distributed.client"), _quiet("distributed.core"):
                while pending:
                    try:
                        done, pending = wait(
                            pending, timeout=self.DASK_POLL, return_when="FIRST_COMPLETED"
                        )
                    except TimeoutError:  # distributed's wait raises where nothing finished
                        done = set()
                    for f in done:
                        finish(futs[f], f.result(timeout=DASK_CALL_TIMEOUT))
                    if done:
                        idle = 0.0
                        continue
                    workers = self._dask_workers()
                    idle = idle + self.DASK_POLL if workers == 0 else 0.0
                    if idle >= self.DASK_NO_WORKER_GRACE:
                        for f in pending:
                            f.cancel()
                        raise InputError(
                            "dask",
                            self.dask_address,
                            f"the cluster has had no worker for {idle:.0f} s; " + self._stopped(),
                        )
        except (CancelledError, CommClosedError, OSError, TimeoutError):
            # FuturesCancelledError is a CancelledError: the client gave up reconnecting
            raise InputError(
                "dask",
                self.dask_address,
                "the connection to the Dask scheduler was lost (the Dask scheduler at "
                f"{self.dask_address} went away); " + self._stopped(),
            ) from None
        except KilledWorker as exc:
            for f in pending:
                f.cancel()
            n = exc.allowed_failures + 1
            raise InputError(
                "dask",
                self.dask_address,
                f"a task ended every worker that ran it ({n} worker{'s' * (n != 1)} died "
                f"running {exc.task}; see their logs); " + self._stopped(),
            ) from None

    def _dask_workers(self) -> int:
        """The number of workers the scheduler lists (0 when it does not answer in time)."""
        box: list = []

        def ask():
            try:
                box.append(len(self._client.scheduler_info().get("workers", {})))
            except Exception:  # the scheduler gone or confused: counted as no worker
                box.append(0)

        t = threading.Thread(target=ask, daemon=True)
        t.start()
        t.join(DASK_CALL_TIMEOUT)
        return box[0] if box else 0

    @property
    def pool_size(self) -> int:
        """Processes of the local pool now running (0: none started, or the pool is closed)."""
        return self._pool_size

    def _pool_for(self, size: int):
        """The local pool, of ``min(size, processes)`` workers (made, or made larger, here)."""
        size = max(1, min(size, self.processes))
        if self._pool is None or self._pool_size < size:
            self._drop_pool()
            self._pool = ProcessPoolExecutor(size, initializer=init_worker)
            self._pool_size = size
        return self._pool

    def _drop_pool(self, broken: bool = False):
        if self._pool is not None:
            self._pool.shutdown(wait=not broken, cancel_futures=broken)
            self._pool = None
            self._pool_size = 0

    def _local_map(self, fn, tasks, todo, finish, total):
        """The map on the local pool, surviving workers that die.

        A worker that dies breaks the pool (``BrokenProcessPool`` on every unfinished task):
        the results finished before it are kept, a new pool is made and the unfinished tasks
        are submitted again, :data:`POOL_RESTARTS` times. After that the rest run one at a time
        in a one-process pool, so that a death is the running task's; a task that ends its
        worker :data:`TASK_DEATHS` times stops the map with :class:`WorkerDied`. Each new pool
        is said in one warning line (the ``design.execution.pool`` logger).
        """
        left = list(todo)
        breaks = 0
        while left and breaks <= POOL_RESTARTS:
            pool = self._pool_for(len(left))
            futs = {pool.submit(fn, tasks[i]): i for i in left}
            broken = False
            for f in as_completed(futs):
                exc = f.exception()
                if isinstance(exc, BrokenProcessPool):
                    broken = True
                elif exc is not None:
                    raise exc
                else:
                    finish(futs[f], f.result())
            left = [i for f, i in futs.items() if not _succeeded(f)]
            if not broken:
                return
            breaks += 1
            self.restarts += 1
            self._drop_pool(broken=True)
            _log.warning(
                "delaysched: a worker process died; %d unfinished task(s) run again%s",
                len(left),
                "" if breaks <= POOL_RESTARTS else ", one at a time",
            )
        for i in left:  # one at a time: a death is this task's
            deaths = 0
            while True:
                pool = self._pool_for(1)
                fut = pool.submit(fn, tasks[i])
                exc = fut.exception()
                if exc is None:
                    finish(i, fut.result())
                    break
                if not isinstance(exc, BrokenProcessPool):
                    raise exc
                deaths += 1
                self.restarts += 1
                self._drop_pool(broken=True)
                if deaths >= TASK_DEATHS:
                    name = getattr(fn, "__name__", "the task")
                    raise WorkerDied(
                        "workers",
                        self.processes,
                        f"task {i + 1} of {total} ({name}) ended the worker "
                        f"process running it {deaths} times (killed, or out of memory: see "
                        f"--max-memory); " + self._stopped(),
                    )

    def _stopped(self) -> str:
        """How much of the stopped map is kept: "N of M results are kept in the store"."""
        done, total = self._tally
        where = "are kept in the store" if self.store is not None else "were finished"
        return f"{done} of {total} result{'s' * (total != 1)} {where}"


def _succeeded(fut) -> bool:
    return fut.done() and not fut.cancelled() and fut.exception() is None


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


def _connect(address: str, timeout: float | None = None):
    """A Dask client of the scheduler at ``address``, or a one-line InputError naming ``dask``.

    distributed's own ``timeout`` covers the TCP connection, not the scheduler's first answer
    (an address that accepts the connection and says nothing would hang for ever), so the
    client is made in a thread that is waited for ``timeout`` seconds at most (default
    :data:`DASK_CONNECT_TIMEOUT`).
    """
    timeout = DASK_CONNECT_TIMEOUT if timeout is None else timeout
    if not isinstance(address, str) or "://" not in address:
        raise InputError("dask", address, "must be a scheduler address like tcp://HOST:PORT")
    from dask.distributed import Client  # lazy: Dask loads in 0.7 s, only for a cluster

    box: dict = {}

    def connect():
        try:
            with _quiet("distributed.client"), _quiet("distributed.core"):
                box["client"] = Client(address, timeout=f"{timeout:g}s")
        except BaseException as exc:  # handed to the caller below
            box["error"] = exc

    t = threading.Thread(target=connect, name="dask-connect", daemon=True)
    t.start()
    t.join(timeout + 2.0)  # distributed's own connect timeout first, then ours
    if t.is_alive():
        raise InputError(
            "dask",
            address,
            f"the Dask scheduler accepted the connection but did not answer within "
            f"{timeout:g} s (is it a Dask scheduler?)",
        )
    exc = box.get("error")
    if exc is None:
        return box["client"]
    if isinstance(exc, (OSError, TimeoutError)):
        raise InputError(
            "dask", address, f"cannot reach the Dask scheduler ({exc.__class__.__name__})"
        ) from None
    if isinstance(exc, ValueError):  # e.g. an unknown address scheme
        raise InputError(
            "dask",
            address,
            f"is not a usable scheduler address ({' '.join(str(exc).split())[:120]})",
        ) from None
    raise exc
