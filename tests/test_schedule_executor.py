"""The delay schedule's search graded over an executor: the same schedule as in-process.

:func:`design.scheduling.schedule.schedule_delays` grades its points in batches over an
:class:`~design.execution.pool.Executor` handed in (Re s_dom of the lattice and of a descent
step's neighbours; for three or more delays the verdicts of the jitter cubes), or one by one in
this process without one. The search takes its decisions from the same numbers either way (the
same functions on the same points, one BLAS thread in every process), so the schedules must be
equal, not merely close: every field of :meth:`Schedule.to_dict`, ``graded_points`` and the
``fastest`` point included. Checked for three delays on the local pool (two workers), through
the command line (``--workers 2``), on a real Dask cluster (separate scheduler and worker
processes), for two delays (the CTCR map's pockets), and with the store: a run again computes
nothing, a damaged entry is set aside and recomputed. The scheduled point's jitter margin is
checked independently, by verdicts computed here and not through the search's caches.

The three-delay plant is small (three states, a 0.3 s box of 0.1 s samples: 4^3 grid points,
about 90 graded in all); measured on the shared 2-core machine at a load of 7: about 3 s for a
schedule in-process, 3-4 s on the local pool, 5 s through the command line.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli

#: A three-state loop with one delay on each measured state; the schedule moves it off its
#: inherent 0.1 s (to 0.1, 0.2, 0.2 s: Re s_dom -0.548 -> -0.575 1/s).
THREE = """
title = "Three delays, three states (the executor's test plant)"

[plant]
A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]]
B = [[0.0], [0.0], [1.0]]

[controller]
K = [[2.0, 1.0, 0.5]]

[delays]
kind = "measurement"
lines = [[0], [1], [2]]
inherent = [0.1, 0.1, 0.1]
sample_period = 0.1

[analysis]
box = [[0.0, 0.3], [0.0, 0.3], [0.0, 0.3]]
"""
MARGIN = 1
COARSE = 30  # the command line's lattice size for three or more delays


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    from problems.load import load_problem

    path = tmp_path_factory.mktemp("three") / "three.toml"
    path.write_text(THREE)
    return path, load_problem(path)


def _schedule(prob, executor=None, key=None):
    from design.scheduling.schedule import schedule_delays

    return schedule_delays(
        None,
        prob.system,
        prob.inherent,
        prob.sample_period,
        margin_samples=MARGIN,
        coarse=COARSE,
        box=prob.box_list,
        executor=executor,
        key=key,
    )


@pytest.fixture(scope="module")
def in_process(three):
    """The schedule of today's path: no executor, each point graded here when asked for."""
    return _schedule(three[1])


def _plain(s) -> dict:
    return json.loads(json.dumps(s.to_dict()))


def _pool_run(prob, root, workers=2):
    from design.cli.schedule import point_keys
    from design.execution.pool import CandidateStore, Executor

    with Executor(CandidateStore(root), workers=workers) as ex:
        s = _schedule(prob, ex, point_keys(prob.system))
        return s, ex.computed, ex.reused


def test_three_delays_local_pool_equal_and_stored(three, in_process, tmp_path):
    _, prob = three
    assert in_process.feasible and in_process.regions == "grid"
    assert in_process.samples_added != (0, 0, 0)  # the descent moved: the test has teeth
    s, computed, reused = _pool_run(prob, tmp_path / "store")
    assert s.to_dict() == in_process.to_dict()
    # every point graded ahead went through the executor and into the store
    assert reused == 0 and computed >= in_process.graded_points
    stored = sorted((tmp_path / "store").glob("*.json"))
    assert len(stored) == computed
    # run again over the same store: every point is reused, the same schedule; what is
    # computed is only the re-verification of what decides it (the chosen and the fastest
    # point's Re s_dom, the verdicts of the chosen point's two jitter cubes), never stored
    again, computed2, reused2 = _pool_run(prob, tmp_path / "store")
    assert again.to_dict() == in_process.to_dict()
    assert reused2 == computed and 0 < computed2 <= 2 + 2 * 27
    assert len(list((tmp_path / "store").glob("*.json"))) == computed


def test_damaged_entries_are_recomputed(three, in_process, tmp_path):
    """Entries of the wrong shape (a string for the count, a verdict of no kind, not JSON) are
    set aside and graded again: the schedule does not change."""
    _, prob = three
    root = tmp_path / "store"
    _, computed, _ = _pool_run(prob, root, workers=1)
    entries = sorted(root.glob("*.json"))
    rng = np.random.default_rng(7)
    bad = [entries[i] for i in rng.choice(len(entries), size=4, replace=False)]
    junk = [
        {"verdict": "stable", "unstable_roots": "0"},  # a string for the count
        {"verdict": "stable", "unstable_roots": 2},  # stable with unstable roots
        {"re_sdom": "fast"},  # a string for the number
    ]
    for p, result in zip(bad, junk):
        entry = json.loads(p.read_text())
        p.write_text(json.dumps(entry | {"result": result}))  # the envelope kept: only the result
    bad[-1].write_text("not json")
    s, computed2, reused2 = _pool_run(prob, root, workers=1)
    assert s.to_dict() == in_process.to_dict()
    assert reused2 == computed - len(bad) and computed2 >= len(bad)
    assert len(list(root.glob("*.json"))) == computed  # graded again and stored again
    assert len(list(root.glob("*.json.damaged"))) == len(bad)


def test_forged_values_cannot_change_the_schedule(three, in_process, tmp_path):
    """Valid entries with false numbers (Re s_dom -100 1/s at every point graded) would make a
    forged point the best: the values that decide the schedule are recomputed, the forged ones
    set aside as disproved, and the search runs again, until it stands on true numbers only."""
    _, prob = three
    root = tmp_path / "store"
    _pool_run(prob, root, workers=1)
    forged = [p for p in sorted(root.glob("*.json")) if "re_sdom" in p.read_text()]
    for p in forged:  # every graded Re s_dom: the search is misled at each step it takes
        entry = json.loads(p.read_text())
        p.write_text(json.dumps(entry | {"result": {"re_sdom": -100.0}}))
    s, _, _ = _pool_run(prob, root, workers=1)
    assert s.to_dict() == in_process.to_dict()
    assert s.fastest["re_sdom"] > -1  # no forged number is reported
    assert 1 <= len(list(root.glob("*.damaged"))) <= len(forged)


def test_margin_holds_by_verdicts_computed_here(three, in_process):
    """Independent of the search's caches: every point of the jitter cube of the margin found
    around the scheduled point is stable by :func:`ctcr.point.point_stability`, and the
    certified rightmost roots there count no unstable root; one sample more is not safe (a
    cube point unstable or outside the box) unless the search's cap stopped it."""
    from ctcr.point import point_stability
    from ctcr.roots import rightmost_roots

    _, prob = three
    s = in_process
    tau, Ts, q = np.array(s.tau), prob.sample_period, s.safe_margin_samples
    lo, hi = np.array(prob.box_list).T
    assert q >= MARGIN

    def cube(h):
        return [tau + h * Ts * np.array(d) for d in itertools.product((-1, 0, 1), repeat=3)]

    pts = cube(q)
    assert all(np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12) for p in pts)
    assert all(r["verdict"] == "stable" for r in point_stability(prob.system, pts))
    r = rightmost_roots(prob.system, tau, count=2, certify=True)
    assert r.unstable_count() == 0
    # the same certified computation as the schedule's final check: agreement to rounding
    assert abs(float(r.dominant.real) - s.re_sdom) <= 1e-9 * abs(s.re_sdom)
    if q < MARGIN + 4:
        wider = cube(q + 1)
        inside = [p for p in wider if np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)]
        assert len(inside) < len(wider) or any(
            r["verdict"] != "stable" for r in point_stability(prob.system, inside)
        )


def test_two_delays_equal_with_and_without_the_pool(tmp_path):
    """Two delays (the maglev's CTCR pockets): Re s_dom of the lattice and of each step's
    neighbours graded over the pool, the same schedule as in-process."""
    from design.cli.schedule import point_keys
    from design.execution.pool import CandidateStore, Executor
    from design.scheduling.regions import map_regions
    from design.scheduling.schedule import schedule_delays
    from problems.load import load_problem

    p = load_problem(ROOT / "problems" / "maglev.toml")
    R = map_regions(p.system, p.box_list)
    args = (R, p.system, p.inherent, p.sample_period)
    here = schedule_delays(*args, margin_samples=2)
    with Executor(CandidateStore(tmp_path / "store"), workers=2) as ex:
        pooled = schedule_delays(*args, margin_samples=2, executor=ex, key=point_keys(p.system))
        computed = ex.computed
    assert here.feasible and here.regions == "plane" and here.graded_points > 10
    assert pooled.to_dict() == here.to_dict()
    assert computed >= here.graded_points - 1  # the far corner's certified N is graded here
    assert len(list((tmp_path / "store").glob("*.json"))) == computed


def test_cli_workers_two_equal(three, in_process, tmp_path):
    path, _ = three
    code, out, err = run_cli(
        "schedule", str(path), "--workers", "2", "--margin", str(MARGIN), "--store",
        str(tmp_path / "store"),
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out) == _plain(in_process)
    assert len(list((tmp_path / "store").glob("*.json"))) > in_process.graded_points


@pytest.mark.parametrize(
    "flag, value, field",
    [("--workers", "0", "--workers"), ("--dask", "127.0.0.1:1", "--dask")],
)
def test_cli_bad_executor_flags_one_line(three, tmp_path, flag, value, field):
    path, _ = three
    code, out, err = run_cli("schedule", str(path), flag, value, "--store", str(tmp_path / "store"))
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err


@pytest.mark.cluster
@pytest.mark.slow
def test_three_delays_on_a_dask_cluster_equal(three, in_process, tmp_path):
    """A real scheduler and two worker processes on loopback: the same schedule, every graded
    point in the store."""
    pytest.importorskip("dask.distributed")
    from design.cli.schedule import point_keys
    from design.execution.pool import CandidateStore, Executor
    from tests.cluster import DASK, Cluster, time_limit

    if not DASK.exists():
        pytest.skip("no dask command next to this Python")
    _, prob = three
    cluster = Cluster(tmp_path / "logs", workers=2)
    try:
        with time_limit(180, "the schedule on the cluster"):
            with Executor(CandidateStore(tmp_path / "store"), dask=cluster.address) as ex:
                s = _schedule(prob, ex, point_keys(prob.system))
                computed = ex.computed
    finally:
        cluster.close()
    assert s.to_dict() == in_process.to_dict()
    assert computed >= in_process.graded_points
    assert len(list((tmp_path / "store").glob("*.json"))) == computed
