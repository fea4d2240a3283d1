"""The design layer end to end: alpha and structured searches, execution, restart, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ctcr.stability_map import stability_map
from design.grading.grader import grade_all
from design.execution.pool import CandidateStore, Executor
from design.grading.grader import grade
from design.engine import run_design
from design.search.spec import parse_design, with_search_settings
from problems.load import load_problem
from tests.conftest import ROOT, run_cli

ALPHA = ROOT / "problems" / "paper_alpha.toml"
STRUCT = ROOT / "problems" / "paper_structured.toml"


@pytest.fixture(scope="module")
def alpha_result(tmp_path_factory):
    """The paper's alpha search on a range about its optimum (0.05-0.3 instead of the file's
    0.02-1: the same best alpha, about 0.093, at half the maps)."""
    prob = load_problem(ALPHA)
    spec = with_search_settings(parse_design(prob), alpha_range=(0.05, 0.3), alpha_grid=6, refine=4)
    with Executor(CandidateStore(tmp_path_factory.mktemp("store")), workers=2) as ex:
        return prob, run_design(prob, ex, spec)


def test_alpha_search_finds_two_pockets_and_states_area_against_alpha_01(alpha_result):
    prob, r = alpha_result
    best = r.best
    assert r.status == "ok" and best.feasible
    assert best.pockets >= 2
    spec = parse_design(prob)
    ref = grade(prob, 0.1 * prob.K0, spec.grading_settings(), "alpha=0.1")
    print(
        f"\nalpha search: best alpha {best.alpha:.5f}, area {best.stable_area:.5f} s^2, "
        f"{best.pockets} pockets; alpha = 0.1 (paper): area {ref.stable_area:.5f} s^2, "
        f"{ref.pockets} pockets"
    )
    # The tracking bound is active: a smaller alpha has a larger area but tracks too badly.
    assert best.stable_area > ref.stable_area
    assert best.performance["tracking"]["rms"]["x"] <= spec.constraints["tracking_rms"]["x"]
    smaller = [g for g in r.candidates if g.alpha < best.alpha and g.schedulable]
    assert smaller and all(not g.feasible or g.score <= best.score for g in smaller)
    # Re-check the chosen gain by CTCR, independently of the stored grade.
    m = stability_map(prob.with_gain(np.array(best.K)).system, prob.box_list)
    assert len(m.pockets) == best.pockets
    assert m.stable_area == pytest.approx(best.stable_area, rel=1e-9)
    assert m.query(best.schedule["tau"]).verdict == "stable"


def test_structured_search_beats_case_ii_area_under_the_same_bound(tmp_path):
    prob = load_problem(STRUCT)
    # one population of the evolution (8 gains) and the CasADi refinement of its best: the
    # file's own search (24 grades) finds more area, not a different property
    spec = with_search_settings(parse_design(prob), budget=8, global_budget=8, method="two_stage")
    with Executor(CandidateStore(tmp_path / "store"), workers=2) as ex:
        r = run_design(prob, ex, spec)
    best = r.best
    case2 = grade(prob, prob.K, spec.grading_settings(), "case II")
    bound = spec.constraints["tracking_rms"]
    rms, rms2 = best.performance["tracking"]["rms"], case2.performance["tracking"]["rms"]
    print(
        f"\nstructured search: best {best.label} area {best.stable_area:.5f} s^2 "
        f"vs case II {case2.stable_area:.5f} s^2 under RMS bounds x <= "
        f"{bound['x']} m, theta <= {bound['theta']} rad "
        f"(best: {rms['x']:.4f} m, {rms['theta']:.4f} "
        f"rad; case II: {rms2['x']:.4f} m, {rms2['theta']:.4f} rad)"
    )
    assert case2.feasible  # case II meets the same bound
    assert best.feasible
    assert best.stable_area > case2.stable_area
    assert rms["x"] <= bound["x"] and rms["theta"] <= bound["theta"]
    # The CasADi refinement ran and its claim was verified by the certified engine.
    assert "casadi" in r.search
    c = r.search["casadi"]
    assert c["re_sdom_after"] <= c["re_sdom_before"]
    if c["re_sdom_after"] < c["re_sdom_before"]:
        from ctcr.roots import rightmost_roots

        got = rightmost_roots(prob.with_gain(np.array(c["K"])).system, c["tau"], count=2)
        assert got.dominant.real == pytest.approx(c["re_sdom_after"], abs=1e-9)
    # Only the free entries moved.
    K = np.array(best.K)
    mask = np.zeros_like(K, bool)
    for i, j in spec.entries:
        mask[i, j] = True
    np.testing.assert_array_equal(K[~mask], prob.K[~mask])


def test_store_makes_a_rerun_free(tmp_path):
    prob = load_problem("case_ii")
    spec = parse_design(prob)
    st = spec.grading_settings()
    from design.grading.grader import candidate_key

    Ks = [a * prob.K0 for a in (0.08, 0.1)]
    tasks = [(prob, K, st, "x") for K in Ks]
    keys = [candidate_key(prob, K, st) for K in Ks]
    with Executor(CandidateStore(tmp_path), workers=1) as ex:
        first = grade_all(ex, tasks, keys)
        assert ex.computed == 2
    with Executor(CandidateStore(tmp_path), workers=1) as ex:
        again = grade_all(ex, tasks, keys)
        assert ex.computed == 0 and ex.reused == 2
    assert again == first  # Grades read back from the store
    assert [g.to_dict() for g in again] == json.loads(json.dumps([g.to_dict() for g in first]))


def test_killed_sweep_restarts_without_recomputing(tmp_path):
    store = tmp_path / "store"
    out = tmp_path / "d.json"
    # the paper's alpha search on a grid of 6 (the file's 16 is a long wait for the same test)
    old = "alpha_grid = 16, refine = 5"
    text = ALPHA.read_text()
    assert old in text
    problem = tmp_path / "alpha.toml"
    problem.write_text(text.replace(old, "alpha_grid = 6, refine = 0"))
    cmd = [
        sys.executable,
        "-m",
        "design.cli",
        "design",
        str(problem),
        "--workers",
        "1",
        "--store",
        str(store),
        "--json",
        str(out),
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list(store.glob("*.json"))) < 3:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done = {f.name: f.read_text() for f in store.glob("*.json")}
    assert len(done) >= 3 and not out.exists()
    # Every stored entry is whole (written atomically) and is reused, not recomputed.
    for text in done.values():
        json.loads(text)
    prob = load_problem(problem)
    spec = parse_design(prob)
    with Executor(CandidateStore(store), workers=2) as ex:
        run_design(prob, ex, spec)
    assert ex.reused >= len(done)
    assert ex.computed == spec.search.alpha_grid - ex.reused
    for f, text in done.items():
        assert (store / f).read_text() == text


def test_dask_local_cluster_gives_the_same_grades(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    prob = load_problem("case_ii")
    st = parse_design(prob).grading_settings()
    from design.grading.grader import candidate_key

    Ks = [a * prob.K0 for a in (0.1, 0.12)]
    tasks = [(prob, K, st, "x") for K in Ks]
    keys = [candidate_key(prob, K, st) for K in Ks]
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        with Executor(None, dask=cluster.scheduler_address) as ex:
            remote = grade_all(ex, tasks, keys)
    with Executor(None, workers=1) as ex:
        local = grade_all(ex, tasks, keys)
    for a, b in zip(remote, local):
        for k in ("pockets", "stable_area", "scheduled_re_sdom", "feasible"):
            assert getattr(a, k) == getattr(b, k)


def _variant(tmp_path, old, new, base=ALPHA):
    text = Path(base).read_text()
    assert old in text
    p = tmp_path / "v.toml"
    p.write_text(text.replace(old, new))
    return str(p)


@pytest.mark.parametrize(
    "old,new,field",
    [
        (
            'nominal = { method = "given" }',
            'nominal = { method = "lmi", region = { decay = 50.0 }, max_gain = 1.0 }',
            "design.nominal.region",
        ),
        (
            'nominal = { method = "given" }',
            'nominal = { method = "lqr", Q = [[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 1, 0], '
            "[0, 0, 0, 1]], R = [[1, 0], [0, 1]] }",
            "design.nominal.Q",
        ),
        (
            'search = { kind = "alpha", alpha_range = [0.02, 1.0]',
            'search = { kind = "alpha", alpha_range = [0.5, 0.2]',
            "design.search.alpha_range",
        ),
    ],
)
def test_bad_design_input(tmp_path, old, new, field):
    p = _variant(tmp_path, old, new)
    out = tmp_path / "d.json"
    code, stdout, err = run_cli(
        "design", p, "--workers", "1", "--store", str(tmp_path / "s"), "--json", str(out)
    )
    assert code == 2, err
    assert err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not out.exists() and stdout == ""


def test_structured_bounds_min_above_max(tmp_path):
    p = _variant(tmp_path, "bounds = [[0.5, 12.0]", "bounds = [[12.0, 0.5]", base=STRUCT)
    code, _, err = run_cli("design", p, "--workers", "1", "--json", str(tmp_path / "d.json"))
    assert code == 2 and "design.search.bounds[0]" in err and err.count("\n") == 1
    assert not (tmp_path / "d.json").exists()


def test_unreachable_dask_address(tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    code, _, err = run_cli(
        "design",
        str(ALPHA),
        "--dask",
        f"tcp://127.0.0.1:{port}",
        "--json",
        str(tmp_path / "d.json"),
    )
    assert code == 2 and "--dask" in err and err.count("\n") == 1
    assert not (tmp_path / "d.json").exists()


def test_schedule_command(tmp_path):
    code, out, err = run_cli("schedule", "case_ii", "--inherent", "0.03,0.5", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["feasible"] and d["inherent_verdict"] == "unstable"
    assert d["tau"][0] >= 0.03 and d["tau"][1] >= 0.5
    code, _, err = run_cli("schedule", "case_ii", "--inherent", "0.03,-0.5")
    assert code == 2 and "--inherent" in err and err.count("\n") == 1
