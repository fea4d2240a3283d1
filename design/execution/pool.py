"""The only place that starts processes: a local process pool by default, a Dask cluster on
request, and the content-keyed store of finished results.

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
import json
import logging
import os
import signal
import sys
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ctcr.errors import InputError

from design.execution.atomic import write_json
from design.execution.threads import limit_blas_threads

__all__ = ["CandidateStore", "Codec", "Executor", "init_worker"]


@dataclass(frozen=True)
class Codec:
    """How results of one kind are stored: ``encode(result) -> dict`` (plain JSON data) and
    ``decode(dict) -> result``, which raises KeyError, TypeError or ValueError on data that is not
    such a result (the store then sets the entry aside and the result is recomputed)."""

    encode: Callable[[Any], dict]
    decode: Callable[[dict], Any]


#: Results that are plain data already: stored as they are (a dict is required).
PLAIN = Codec(
    encode=lambda r: r if isinstance(r, dict) else _not_a_dict(r),
    decode=lambda d: d if isinstance(d, dict) else _not_a_dict(d),
)


def _not_a_dict(d):
    raise TypeError(f"a plain result must be a dict (a JSON object), not {type(d).__name__}")


class CandidateStore:
    """A folder of finished results, ``<key>.json`` each.

    An entry is ``{"format": 1, "key": <key>, "result": <the codec's dict>}``: it names the key
    it was stored under, so an entry that is not the result of its key (copied from another
    store or renamed) is recognised. The store heals: an entry that does not parse, is not of
    this form, names another key (a foreign entry) or whose result the codec refuses is set
    aside (renamed ``<key>.json.damaged``, with a one-line warning naming the file) and the
    result is recomputed, never trusted.
    """

    #: The form of the entries written (an entry of another form is set aside).
    FORMAT = 1

    def __init__(self, root, warn=None):
        self.root = Path(root)
        self.warn = warn if warn is not None else (lambda msg: sys.stderr.write(msg + "\n"))
        if self.root.exists() and not self.root.is_dir():
            raise InputError("store", str(root), "is a file; the candidate store is a folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError("store", str(root), f"cannot be created ({exc.strerror})") from None

    def path(self, key):
        return self.root / f"{key}.json"

    def get(self, key: str, codec: Codec = PLAIN):
        """The stored result of ``key``, decoded by ``codec``, or None when there is none (or it
        was damaged or foreign and set aside)."""
        p = self.path(key)
        if not p.exists():
            return None
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            d = None
        what = "damaged"
        if (
            isinstance(d, dict)
            and d.get("format") == self.FORMAT
            and isinstance(d.get("result"), dict)
        ):
            if d.get("key") != key:
                what = "foreign"
            else:
                try:
                    return codec.decode(d["result"])
                except (KeyError, TypeError, ValueError, AttributeError, IndexError):
                    pass
        self._set_aside(p, what)
        return None

    def _set_aside(self, p: Path, what: str = "damaged"):
        dest = p.with_name(p.name + ".damaged")
        why = " (it holds another key's result)" if what == "foreign" else ""
        try:
            os.replace(p, dest)
            self.warn(
                f"delaysched: warning: {what} store entry {p}{why} set aside as {dest.name}; "
                "recomputing it"
            )
        except OSError:
            self.warn(f"delaysched: warning: {what} store entry {p}{why} ignored; recomputing it")

    def put(self, key: str, result, codec: Codec = PLAIN) -> None:
        """Store ``result`` under ``key`` as ``codec.encode`` writes it."""
        entry = {"format": self.FORMAT, "key": key, "result": codec.encode(result)}
        write_json(self.path(key), entry)

    def __len__(self):
        """The finished entries (not the temporary files of writes under way)."""
        return sum(1 for p in self.root.glob("*.json") if not p.name.startswith("."))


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
