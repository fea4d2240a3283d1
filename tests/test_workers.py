"""Workers that may die and resources bounded where they start (design.execution.pool).

A task kills its own worker process (``os.kill(os.getpid(), SIGKILL)``, as the kernel's
out-of-memory killer would) on its first run, a marker file in ``tmp_path`` letting it succeed
when it runs again: the local pool must be made anew and every result must still be the task's
own (checked against the same function run in this process). A task that kills its worker every
time must stop the map in one line naming it, with the results finished before it kept in the
store. The pool starts no more processes than the cores it may use or the tasks it has; a Dask
address that accepts the connection and never answers ends in one line within the stated
timeout (a plain socket server in a thread); a killed scheduler ends a map in one line saying
how many results are kept.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ctcr.errors import InputError
from design.execution import pool
from design.execution.pool import PLAIN, CandidateStore, Executor, WorkerDied
from tests.cluster import DASK, ENV, Cluster, stored, time_limit
from tests.conftest import ROOT


def square_or_die_once(task):
    """``value ** 2``; first kills its own process when ``marker`` does not exist yet."""
    marker, value = task
    if marker is not None and not Path(marker).exists():
        Path(marker).write_text("died once\n")
        os.kill(os.getpid(), signal.SIGKILL)
    return {"value": value, "square": value * value, "pid": os.getpid()}


def always_kills(task):
    """``10 * task``, except task 2, which kills the process running it every time."""
    if task == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return {"value": task * 10}


def process_id(task):
    return os.getpid()


def slow_square(task):
    time.sleep(1.0)
    return {"square": task * task}


def _keys(n, tag):
    return [f"{tag}-{i:03d}" for i in range(n)]


def test_a_worker_killed_by_its_task_is_replaced_and_the_task_run_again(tmp_path):
    tasks = [(str(tmp_path / "marker") if i == 3 else None, i) for i in range(6)]
    store = CandidateStore(tmp_path / "store")
    with Executor(store, workers=2) as ex:
        out = ex.map(square_or_die_once, tasks, _keys(6, "sq"))
        restarts = ex.restarts
    assert (tmp_path / "marker").exists(), "the task never killed its worker"
    assert restarts >= 1
    # the same numbers as the function gives in this process, once the marker exists
    for (_, v), got in zip(tasks, out):
        assert got["value"] == v and got["square"] == v * v
        assert got["pid"] != os.getpid()
    assert len(stored(tmp_path / "store")) == 6
    for k, got in zip(_keys(6, "sq"), out):
        assert store.get(k, PLAIN) == got


def test_a_task_that_kills_every_worker_stops_the_map_in_one_line(tmp_path):
    store = CandidateStore(tmp_path / "store")
    keys = _keys(5, "k")
    with Executor(store, workers=2) as ex, pytest.raises(WorkerDied) as exc:
        ex.map(always_kills, list(range(5)), keys)
    msg = str(exc.value)
    print(f"\n{msg}")
    assert isinstance(exc.value, InputError) and exc.value.field == "workers"
    assert "\n" not in msg
    assert "task 3 of 5 (always_kills)" in msg
    assert f"ended the worker process running it {pool.TASK_DEATHS} times" in msg
    # the tasks before it finished (in the parallel rounds or one at a time) and are kept
    kept = [store.get(k, PLAIN) for k in keys]
    assert kept[0] == {"value": 0} and kept[1] == {"value": 10} and kept[2] is None
    n = sum(v is not None for v in kept)
    assert f"{n} of 5 results are kept in the store" in msg
    for i, v in enumerate(kept):
        assert v is None or v == {"value": 10 * i}


def test_the_worker_count_is_capped_by_the_cores():
    cores = len(os.sched_getaffinity(0))
    assert pool.usable_cores() == cores
    with Executor(workers=100_000) as ex:
        assert ex.processes == cores
        assert ex.note.startswith(f"100000 workers asked for, {cores} started")
        assert "\n" not in ex.note
        pids = ex.map(process_id, list(range(2 * cores + 1)))
        assert ex.pool_size <= cores
    assert len(set(pids)) <= cores and os.getpid() not in pids
    with Executor(workers=1) as ex:
        assert ex.processes == 1 and ex.note == ""


def test_the_pool_starts_no_more_processes_than_tasks(monkeypatch):
    monkeypatch.setattr(pool, "usable_cores", lambda: 16)
    with Executor(workers=16) as ex:
        assert ex.processes == 16 and ex.note == ""
        assert ex.pool_size == 0  # nothing started before a map
        pids = ex.map(process_id, [0, 1, 2])
        assert ex.pool_size == 3
    assert len(set(pids)) <= 3


@pytest.mark.parametrize("bad", [0, -3, 2.5, "4"])
def test_a_bad_worker_count_is_one_input_error(bad):
    with pytest.raises(InputError) as exc:
        Executor(workers=bad)
    assert exc.value.field == "workers"


class SilentServer(threading.Thread):
    """Accepts TCP connections on loopback and never says a word."""

    def __init__(self):
        super().__init__(daemon=True)
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.conns = []

    def run(self):
        try:
            while True:
                self.conns.append(self.sock.accept()[0])
        except OSError:  # closed
            pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.slow
def test_the_command_line_ends_on_a_silent_dask_address(tmp_path):
    """``design --dask`` onto the silent server: exit 2, one line naming the stated timeout (the
    subprocess is guarded by a timeout far above it, not timed)."""
    srv = SilentServer()
    srv.start()
    try:
        r = subprocess.run(
            [sys.executable, "-m", "design.cli", "design", str(ROOT / "problems" / "maglev.toml")]
            + ["--dask", srv.address, "--store", str(tmp_path / "store")],
            cwd=ROOT,
            env=ENV,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        srv.close()
    print(f"\n{r.stderr!r}")
    assert srv.conns, "the command never connected"
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert r.stderr.startswith("delaysched: error: --dask: the Dask scheduler accepted")
    assert f"within {pool.DASK_CONNECT_TIMEOUT:g} s" in r.stderr


@pytest.mark.cluster
@pytest.mark.slow
@pytest.mark.skipif(not DASK.exists(), reason="no dask command next to this Python")
def test_a_killed_scheduler_ends_the_map_saying_what_is_kept(tmp_path):
    pytest.importorskip("dask.distributed")
    c = Cluster(tmp_path / "logs", workers=1)
    store = tmp_path / "store"
    n = 8
    try:
        with Executor(CandidateStore(store), dask=c.address) as ex:

            def kill_after_two():
                while len(stored(store)) < 2:
                    time.sleep(0.02)
                os.killpg(c.scheduler.pid, signal.SIGKILL)

            killer = threading.Thread(target=kill_after_two, daemon=True)
            killer.start()
            with time_limit(150, "the map after its scheduler died"):
                with pytest.raises(InputError) as exc:
                    ex.map(slow_square, list(range(n)), _keys(n, "s"))
    finally:
        c.close()
    msg = str(exc.value)
    print(f"\n{msg}")
    kept = len(stored(store))
    assert 2 <= kept < n
    assert exc.value.field == "dask" and "\n" not in msg
    assert f"the Dask scheduler at {c.address} went away" in msg
    assert f"{kept} of {n} results are kept in the store" in msg


def _children(pid: int) -> list:
    """The process ids of ``pid``'s children (Linux /proc)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


@pytest.mark.slow
def test_a_whatif_survives_a_local_worker_killed_from_outside(tmp_path):
    """``whatif --workers 2`` in a subprocess; once a row is stored one of its worker processes
    is SIGKILLed (as the out-of-memory killer would): the run must finish (exit 0, one warning
    line on stderr) with every row what an uninterrupted one-process run gives."""
    import json

    from tests.cluster import timeless

    base = [sys.executable, "-m", "design.cli", "whatif", str(ROOT / "problems" / "dc_servo.toml")]
    base += ["--vary", "alpha=0.6:1.1:6", "--json", "-"]
    ref = subprocess.run(
        base + ["--workers", "1", "--store", str(tmp_path / "ref")],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert ref.returncode == 0, ref.stderr
    store = tmp_path / "store"
    run = subprocess.Popen(
        base + ["--workers", "2", "--store", str(store)],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    killed = None
    try:
        deadline = time.monotonic() + 120
        while killed is None and run.poll() is None and time.monotonic() < deadline:
            kids = _children(run.pid) if stored(store) else []
            if kids:
                killed = kids[0]
                os.kill(killed, signal.SIGKILL)
            time.sleep(0.02)
        out, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert killed is not None, "no worker process was running after the first row"
    print(f"\nkilled worker {killed}; stderr {err!r}")
    assert run.returncode == 0 and "Traceback" not in err and "error" not in err
    # the one line of a pool made anew: the process killed was one of its workers
    assert err.count("\n") == 1 and err.startswith("delaysched: a worker process died; ")
    got, want = json.loads(out), json.loads(ref.stdout)
    assert timeless(got["rows"]) == timeless(want["rows"])
    assert len(stored(store)) == 6


def test_the_command_line_says_when_the_workers_are_capped(capsys):
    from argparse import Namespace

    from design.cli.common import check_workers

    cores = len(os.sched_getaffinity(0))
    assert check_workers(Namespace(workers=100_000, dask=None)) == 100_000
    err = capsys.readouterr().err
    assert err == (
        f"delaysched: --workers: 100000 workers asked for, {cores} started: this process may "
        f"use {cores} core{'s' * (cores != 1)}\n"
    )
    check_workers(Namespace(workers=1, dask=None))
    check_workers(Namespace(workers=100_000, dask="tcp://127.0.0.1:1"))  # Dask: its workers
    assert capsys.readouterr().err == ""
    with pytest.raises(InputError) as exc:
        check_workers(Namespace(workers=0, dask=None))
    assert exc.value.field == "--workers"
