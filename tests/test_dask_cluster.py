"""The executor on a real Dask cluster: a scheduler and two workers as separate processes on
loopback, one worker killed (SIGKILL) in the middle of each run.

An abscissa design, a joint design and a what-if grid run through ``Executor(store,
dask=address)``; once the first result is in the store, a worker that holds tasks is killed.
The run must finish on the other worker and give what a local run (``Executor(workers=1)``)
gives. The code is deterministic (seeded starts, the same functions on the same data in every
process), so the numbers must be the same, not merely close: the best candidate's K, Re s_dom
and status, every descent's value, every what-if row. A killed scheduler ends a design from the
command line with one line naming ``dask`` (exit status 2), not a traceback.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.cluster import (
    DASK,
    ENV,
    GRID,
    MAGLEV,
    Cluster,
    KillWhenStored,
    abscissa_run,
    end_this_process,
    grid_run,
    joint_run,
    stored,
    time_limit,
    timeless,
)
from tests.conftest import ROOT

pytest.importorskip("dask.distributed")
pytestmark = [
    pytest.mark.cluster,
    pytest.mark.skipif(not DASK.exists(), reason="no dask command next to this Python"),
]


#: Two starts on two workers: when the first descent is stored the other worker holds the second.
ABSCISSA = functools.partial(abscissa_run, starts=2)
JOINT = functools.partial(joint_run, starts=2)


def _local(make):
    from design.execution.pool import Executor

    with Executor(workers=1) as ex:
        return make(ex)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask-logs"), workers=2)
    try:
        yield c
    finally:
        c.close()


def _with_a_worker_killed(cluster, tmp_path, make):
    """``make(executor)`` on the cluster, a busy worker killed once a result is stored:
    (its result, the executor, the entries stored). Two workers again afterwards."""
    from design.execution.pool import CandidateStore, Executor

    cluster.wait_for_workers(2)
    store = tmp_path / "store"
    killer = KillWhenStored(cluster, store)
    killer.start()
    try:
        with time_limit(180, "the run on the cluster"):
            with Executor(CandidateStore(store), dask=cluster.address) as ex:
                out = make(ex)
    finally:
        killer.stop()
    assert killer.killed is not None, "no worker was busy after the first result"
    addr, held = killer.killed
    assert held >= 1
    # the killed process is gone, and the scheduler no longer lists it
    dead = [p for p in cluster.workers.values() if p.poll() is not None]
    assert len(dead) == 1 and dead[0].returncode == -signal.SIGKILL
    deadline = time.monotonic() + 30
    while addr in cluster.client.scheduler_info()["workers"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert addr not in cluster.client.scheduler_info()["workers"]
    cluster.workers = {n: p for n, p in cluster.workers.items() if p.poll() is None}
    cluster.add_worker()
    return out, ex, len(stored(store))


def _same_design(remote, local):
    assert remote.status == local.status
    assert len(remote.candidates) == len(local.candidates) >= 1
    a, b = remote.candidates[0], local.candidates[0]
    assert a.K == b.K  # exactly: the same arithmetic in every process
    assert a.scheduled_re_sdom == b.scheduled_re_sdom and a.status == b.status
    for x, y in zip(remote.candidates, local.candidates):
        assert timeless(x.to_dict()) == timeless(y.to_dict())
    assert timeless(remote.search) == timeless(local.search)


def test_abscissa_design_survives_a_killed_worker(cluster, tmp_path):
    remote, ex, n = _with_a_worker_killed(cluster, tmp_path, ABSCISSA)
    local = _local(ABSCISSA)
    best = remote.candidates[0]
    print(
        f"\nabscissa on the cluster: {remote.status.value}, best K {best.K}, "
        f"Re s_dom {best.scheduled_re_sdom:.6g} 1/s; {ex.computed} computed"
    )
    assert remote.status.value == "ok"
    assert ex.computed == n == 2 + 1  # every start's descent and the final grade
    _same_design(remote, local)


def test_joint_design_survives_a_killed_worker(cluster, tmp_path):
    remote, ex, n = _with_a_worker_killed(cluster, tmp_path, JOINT)
    local = _local(JOINT)
    assert ex.computed == n > 2
    _same_design(remote, local)


def test_whatif_grid_survives_a_killed_worker(cluster, tmp_path):
    remote, ex, n = _with_a_worker_killed(cluster, tmp_path, grid_run)
    local = _local(grid_run)
    rows = len(GRID[0][1]) * len(GRID[1][1])
    assert ex.computed == n == rows and len(remote.rows) == rows
    assert [r.to_dict() for r in remote.rows] == [r.to_dict() for r in local.rows]
    assert remote.grid == local.grid and remote.current == local.current


def test_a_killed_scheduler_ends_the_design_in_one_line(tmp_path):
    """The command line's design on a cluster whose scheduler is SIGKILLed after the first
    result: exit status 2 and one line naming dask, with the finished results kept."""
    text = MAGLEV.read_text()
    old = 'search = { kind = "alpha", alpha_range = [0.8, 1.0], alpha_grid = 3, refine = 0 }'
    assert old in text
    prob = tmp_path / "maglev_abscissa.toml"
    prob.write_text(text.replace(old, 'search = { kind = "abscissa", starts = 2, seed = 1 }'))
    store = tmp_path / "store"
    c = Cluster(tmp_path / "logs", workers=1)
    run = None
    try:
        run = subprocess.Popen(
            [sys.executable, "-m", "design.cli", "design", str(prob), "--dask", c.address]
            + ["--store", str(store)],
            cwd=ROOT,
            env=ENV,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        deadline = time.monotonic() + 60
        while not stored(store) and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert stored(store), "no result was stored before the deadline"
        os.killpg(c.scheduler.pid, signal.SIGKILL)
        c.scheduler.wait()
        _, err = run.communicate(timeout=60)
    finally:
        if run is not None and run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
        c.close()
    print(f"\nstderr after the scheduler was killed: {err!r}")
    assert run.returncode == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(
        "delaysched: error: --dask: the connection to the Dask scheduler was lost"
    )
    assert "kept in the store" in err and len(stored(store)) >= 1


def test_a_task_that_ends_its_workers_is_one_input_error(tmp_path):
    """A task every worker dies of (here the scheduler allows no failure, so one death does it)
    stops the map with an InputError naming dask, not distributed's KilledWorker."""
    from ctcr.errors import InputError
    from design.execution.pool import Executor

    c = Cluster(
        tmp_path / "logs",
        workers=1,
        env={"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"},
    )
    try:
        with time_limit(120, "the map of a task that ends its worker"):
            with Executor(None, dask=c.address) as ex, pytest.raises(InputError) as exc:
                ex.map(end_this_process, [0])
    finally:
        c.close()
    print(f"\n{exc.value}")
    assert exc.value.field == "dask"
    assert "a task ended every worker that ran it" in str(exc.value)
    assert "\n" not in str(exc.value)
