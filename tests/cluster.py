"""A Dask cluster of separate processes on loopback for the tests, and the runs they compare.

:class:`Cluster` starts ``dask scheduler`` and ``dask worker`` (no nanny: one process per
worker, so that a killed worker stays dead and its tasks must be given to another) as
subprocesses of the test on 127.0.0.1 with free ports, and ends every one of them.
:class:`KillWhenStored` kills one busy worker once the first result is in a candidate store.
The runs both test files compare (:data:`RUNS`: an abscissa and a joint design, a what-if grid)
are small: two-state plants, two or three starts, a 3 x 3 grid.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from tests.conftest import ROOT

DASK = Path(sys.executable).with_name("dask")
MAGLEV = ROOT / "problems" / "maglev.toml"
DC_SERVO = ROOT / "problems" / "dc_servo.toml"
#: The environment of the cluster's processes: one BLAS thread each (as the command line runs;
#: the scheduler and two workers share the machine with the test).
ENV = dict(
    os.environ,
    PYTHONPATH=str(ROOT),
    OPENBLAS_NUM_THREADS="1",
    OMP_NUM_THREADS="1",
    MKL_NUM_THREADS="1",
)


#: The what-if grid: dc_servo's gain scale and speed gain.
GRID = (("alpha", [0.7, 0.85, 1.0]), ("K[0,1]", [0.05, 0.1, 0.15]))


def abscissa_run(executor, path=MAGLEV, starts: int = 3):
    """An abscissa design of the maglev's gain (``starts`` seeded starts), graded on the
    continuous loop: these runs count the executor's tasks (each start's descent and the
    final grade); the sampled loop's own re-tune, which adds a grade where it decides, is
    tested in tests/test_sampled_loop.py."""
    from dataclasses import replace

    from design.engine import design
    from design.search import Abscissa
    from problems.load import load_problem

    prob = load_problem(path)
    prob = replace(prob, design={**(prob.design or {}), "loop": "continuous"})
    return design(prob, Abscissa(starts=starts, seed=1), executor=executor)


def joint_run(executor, starts: int = 3):
    """A joint design of dc_servo (``starts`` seeded starts, one alternation)."""
    from design.engine import design
    from design.search import Joint
    from problems.load import load_problem

    return design(
        load_problem(DC_SERVO), Joint(starts=starts, seed=1, alternations=1), executor=executor
    )


def grid_run(executor):
    """The what-if grid :data:`GRID` of dc_servo."""
    from design.studies.whatif import whatif_grid
    from problems.load import load_problem

    return whatif_grid(load_problem(DC_SERVO), *GRID, executor)


RUNS = {"abscissa": abscissa_run, "joint": joint_run, "grid": grid_run}


def timeless(x):
    """Plain data without its wall times (the one thing two runs may differ in)."""
    if isinstance(x, dict):
        return {k: timeless(v) for k, v in x.items() if k != "seconds"}
    if isinstance(x, list):
        return [timeless(v) for v in x]
    return x


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and ``workers`` worker processes; ``client`` watches them from the test."""

    def __init__(self, logs: Path, workers: int = 2, env: dict | None = None):
        from distributed import Client

        self.logs = Path(logs)
        self.logs.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs: list = []
        self.workers: dict = {}  # name -> Popen
        self.client = None
        self.env = dict(ENV, **(env or {}))
        self._n = 0
        try:
            self.scheduler = self._start(
                "scheduler",
                ["scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard"],
            )
            for _ in range(workers):
                self.add_worker()
            self.client = Client(self.address, timeout="30s")
            self.wait_for_workers(workers)
        except BaseException:
            self.close()
            raise

    def _start(self, name, args):
        log = open(self.logs / f"{name}.log", "w")
        p = subprocess.Popen(
            [str(DASK), *args],
            cwd=ROOT,
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        log.close()
        self.procs.append(p)
        return p

    def add_worker(self):
        """Start one more worker process (one thread, no nanny, no memory limit)."""
        self._n += 1
        name = f"w{self._n}"
        self.workers[name] = self._start(
            name,
            [
                "worker",
                self.address,
                "--name",
                name,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--memory-limit",
                "0",
            ],
        )
        return name

    def wait_for_workers(self, n: int, timeout: float = 60.0):
        self.client.wait_for_workers(n, timeout=timeout)
        # a worker killed a moment ago may still be listed: wait until exactly n are
        deadline = time.monotonic() + timeout
        while len(self.client.scheduler_info()["workers"]) != n:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the cluster did not settle at {n} workers")
            time.sleep(0.1)

    def pid_of(self) -> dict:
        """Worker address -> the process id of our worker process there."""
        ours = {p.pid for p in self.workers.values()}
        pids = self.client.run(os.getpid)
        assert set(pids.values()) <= ours, "a worker of the cluster is not one the test started"
        return pids

    def log_tail(self, name: str, lines: int = 20) -> str:
        try:
            return "\n".join((self.logs / f"{name}.log").read_text().splitlines()[-lines:])
        except OSError:
            return ""

    def close(self):
        if self.client is not None:
            self.client.close()
            self.client = None
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait(timeout=30)
        self.procs.clear()


def end_this_process(task):
    """A task that ends the process running it at once (as a worker killed by its task)."""
    os._exit(1)


def stored(root: Path) -> list:
    """The finished entries of a candidate store (not the temporary files of a write)."""
    return [p for p in Path(root).glob("*.json") if not p.name.startswith(".")]


class KillWhenStored(threading.Thread):
    """Once ``store`` holds a result, SIGKILL a worker process that has tasks in hand.

    ``killed`` is then ``(address, number of tasks it held)``; None if no worker was busy
    before the run ended (``stop()``).
    """

    def __init__(self, cluster: Cluster, store: Path):
        super().__init__(daemon=True)
        self.cluster, self.store = cluster, Path(store)
        self.pids = cluster.pid_of()
        self.killed = None
        self._done = threading.Event()

    def run(self):
        while not self._done.is_set() and not stored(self.store):
            time.sleep(0.02)
        while not self._done.is_set():
            busy = {a: k for a, k in self.cluster.client.processing().items() if k}
            if busy:
                addr = sorted(busy)[0]
                os.kill(self.pids[addr], signal.SIGKILL)
                self.killed = (addr, len(busy[addr]))
                return
            time.sleep(0.02)

    def stop(self):
        self._done.set()
        self.join(timeout=30)


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Raise TimeoutError in the block after ``seconds`` (a run that would hang fails instead;
    the main thread only)."""

    def expired(signum, frame):
        raise TimeoutError(f"{what} did not finish in {seconds:g} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
