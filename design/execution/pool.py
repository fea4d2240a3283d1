"""Evaluation of candidate sweeps: a local process pool by default, a Dask cluster on request.

Finished candidates are stored as they finish, one JSON file each in a content-keyed store
(:func:`design.synthesis.grading.candidate_key`), so a sweep that is killed and restarted recomputes
nothing already done and loses nothing (each file is written atomically).

The store is an edge of the design layer: it holds each grade as plain data
(:meth:`design.synthesis.results.Grade.to_dict`) and gives back
:class:`~design.synthesis.results.Grade` objects; the workers return Grades (they pickle).
"""

from __future__ import annotations

import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from ctcr.errors import InputError

from .atomic import write_json

__all__ = ["CandidateStore", "Executor", "evaluate_one", "init_worker"]


#: Keys every stored grade has (:func:`design.synthesis.grading.grade`); an entry without them
#: is damaged, whatever else it holds.
GRADE_KEYS = ("K", "feasible", "score", "violations", "schedulable", "stable_area", "pockets")


class CandidateStore:
    """A folder of finished grades, ``<key>.json`` each.

    The store heals: an entry that does not parse or does not have the shape of a grade is set
    aside (renamed ``<key>.json.damaged``, with a one-line warning naming the file) and the
    candidate is recomputed, never trusted.
    """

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

    def get(self, key: str):
        """The stored grade of ``key`` (a :class:`~design.synthesis.results.Grade`), or None
        when there is none (or it was damaged and set aside)."""
        from ..synthesis.results import Grade

        p = self.path(key)
        if not p.exists():
            return None
        try:
            g = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            g = None
        if isinstance(g, dict) and all(k in g for k in GRADE_KEYS):
            try:
                return Grade.from_dict(g)
            except (KeyError, TypeError, ValueError):
                pass
        self._set_aside(p)
        return None

    def _set_aside(self, p: Path):
        dest = p.with_name(p.name + ".damaged")
        try:
            os.replace(p, dest)
            self.warn(
                f"delaysched: warning: damaged store entry {p} set aside as {dest.name}; "
                "recomputing it"
            )
        except OSError:
            self.warn(f"delaysched: warning: damaged store entry {p} ignored; recomputing it")

    def put(self, key: str, grade) -> None:
        """Store ``grade`` (a Grade, or its plain data) under ``key``."""
        write_json(self.path(key), grade if isinstance(grade, dict) else grade.to_dict())

    def __len__(self):
        return len(list(self.root.glob("*.json")))


def init_worker():
    """Initialise a worker process: one BLAS thread, and it ends when its parent does."""
    from .threads import limit_blas_threads

    limit_blas_threads()
    _die_with_parent()


def _die_with_parent():
    """Ask Linux to end this worker when its parent dies (prctl PR_SET_PDEATHSIG), so that a
    killed run leaves no idle pool workers behind; elsewhere nothing is done."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def evaluate_one(task):
    """Grade one candidate: ``task`` = (problem, K, settings, label). Top level: picklable."""
    from ..synthesis.grading import grade

    problem, K, settings, label = task
    return grade(problem, K, settings, label)


class Executor:
    """Maps grading tasks over workers, with the store consulted first and filled as results come.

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
            self._client.close()
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def map(self, tasks: list, keys: list[str]) -> list:
        """Grades (:class:`~design.synthesis.results.Grade`) for ``tasks`` (in order); ``keys``
        their content keys."""
        results = [None] * len(tasks)
        todo = []
        for i, k in enumerate(keys):
            got = self.store.get(k) if self.store is not None else None
            if got is not None:
                results[i] = got
                self.reused += 1
            else:
                todo.append(i)
        if self.progress and todo and self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(desc="candidates graded", unit="cand", leave=False)
        bar = self._bar

        def finish(i, g):
            results[i] = g
            self.computed += 1
            if self.store is not None:
                self.store.put(keys[i], g)
            if bar is not None:
                bar.update(1)

        try:
            if self._client is not None:
                self._dask_map(tasks, todo, finish)
            elif self.workers == 1 or len(todo) <= 1:
                for i in todo:
                    finish(i, evaluate_one(tasks[i]))
            else:
                if self._pool is None:
                    self._pool = ProcessPoolExecutor(self.workers, initializer=init_worker)
                futs = {self._pool.submit(evaluate_one, tasks[i]): i for i in todo}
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

    def _dask_map(self, tasks, todo, finish):
        from dask.distributed import wait

        futs = {self._client.submit(evaluate_one, tasks[i], pure=False): i for i in todo}
        pending = set(futs)
        idle = 0.0
        while pending:
            try:
                done, pending = wait(pending, timeout=self.DASK_POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:  # distributed's wait raises where nothing finished
                done = set()
            for f in done:
                finish(futs[f], f.result())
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
                    f"the cluster has had no worker for {idle:.0f} s; stopped with "
                    f"{self.computed} candidates finished and kept in the store "
                    f"({len(pending)} not graded)",
                )


def _connect(address: str):
    if not isinstance(address, str) or "://" not in address:
        raise InputError("dask", address, "must be a scheduler address like tcp://HOST:PORT")
    try:
        from dask.distributed import Client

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
