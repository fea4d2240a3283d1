"""Robust design over a model set and a delay-jitter box (issue 19, items 3 and 6).

The small plant is an unstable second-order loop x1' = x2, x2' = x1 + u with the measurements
of x1 and x2 on their own delays; the paper's cart-pendulum is the benchmark's
(tests/benchmarks/bench_robust.py). Every verdict of :func:`design.search.robust.box_verdict` is
laid beside certified root counts on a grid of the same box, an independent route (the
argument-principle count of :func:`ctcr.roots.rightmost_roots` at each point, no map).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from problems.load import load_problem, parse_problem
from problems.problem import Problem
from tests.conftest import ROOT, run_cli

SMALL = """
title = "unstable second-order loop, two measurement delays"
[plant]
A = [[0.0, 1.0], [1.0, 0.0]]
B = [[0.0], [1.0]]
[controller]
K = [[{k1}, {k2}]]
[delays]
kind = "measurement"
lines = [[0], [1]]
inherent = [0.2, 0.1]
sample_period = 0.01
[analysis]
box = [[0.0, 1.0], [0.0, 1.0]]
[design]
choose = "re_sdom"
search = {{ kind = "abscissa", entries = [[0, 0], [0, 1]], starts = 1 }}
robust = {{ jitter_box = [[-0.05, 0.05], [-0.05, 0.05]], grid = 3 }}
"""


def small(K=(3.0, 2.0), sample_period=0.01, box=1.0) -> Problem:
    return Problem.from_arrays(
        [[0, 1], [1, 0]],
        [[0], [1]],
        [list(K)],
        lines=[[0], [1]],
        box=[[0, box], [0, box]],
        inherent=[0.2, 0.1],
        sample_period=sample_period,
        title="small",
    )


def grid_counts(system, lo, hi, n=5) -> list:
    """Certified unstable-root counts on an n x n grid of the box (each certified)."""
    out = []
    for tau in itertools.product(*[np.linspace(a, b, n) for a, b in zip(lo, hi)]):
        r = rightmost_roots(system, tau, 4)
        assert r.certified
        out.append(int(np.sum(r.roots.real > 0)))
    return out


def test_model_and_delay_sets_from_the_problem_file():
    from design.search.robust import parse_robust
    from design.search.spec import parse_design

    p = load_problem("case_ii")
    r = parse_robust({"readings": "all", "jitter_samples": 2}, p)
    assert [m.name for m in r.models] == ["printed", *p.readings]
    # the operating point and the four vertices of +-2 samples of 1 ms
    assert r.offsets[0] == (0.0, 0.0) and len(r.offsets) == 5
    assert {abs(x) for o in r.offsets[1:] for x in o} == {0.002}
    assert len(r.members([("P5", p.points["P5"])])) == 25
    mid = parse_robust({"readings": ["printed"], "jitter_samples": 1, "midpoints": True}, p)
    assert len(mid.offsets) == 9  # centre, 4 vertices, 4 edge midpoints
    par = parse_robust({"params": {"c": [0.0011, 0.0088]}}, p)
    assert [dict(m.parameters) for m in par.models] == [
        {"c": 0.0011},
        {"c": 0.0088},
        {"c": pytest.approx(0.00495)},
    ]
    assert par.models[1].problem(p).parameters.c == 0.0088
    # the problem file reaches the same sets as the Python API
    text = SMALL.format(k1=3.0, k2=2.0)
    spec = parse_design(parse_problem(text))
    assert spec.robust == parse_robust(
        {"jitter_box": [[-0.05, 0.05], [-0.05, 0.05]], "grid": 3}, small()
    )
    assert spec.to_dict()["robust"]["box"] == [[-0.05, 0.05], [-0.05, 0.05]]


@pytest.mark.parametrize(
    "table, key",
    [
        ({"readings": []}, "design.robust.readings"),
        ({"readings": ["printed", "hub_constnat"]}, "design.robust.readings[1]"),
        ({"readings": "printed"}, "design.robust.readings"),
        ({"params": {"cc": [0.001, 0.002]}}, "design.robust.params.cc"),
        ({"params": {"c": [0.002, 0.001]}}, "design.robust.params.c"),
        ({"jitter_box": [[-0.004, 0.004]]}, "design.robust.jitter_box"),
        ({"jitter_box": [[0.001, 0.004], [-0.004, 0.004]]}, "design.robust.jitter_box[0]"),
        ({"jitter_samples": -2}, "design.robust.jitter_samples"),
        ({"jitter_samples": 2, "jitter_box": [[0, 0], [0, 0]]}, "design.robust.jitter_box"),
        ({"grid": 1}, "design.robust.grid"),
    ],
)
def test_bad_robust_tables_name_the_key(table, key):
    from design.search.robust import parse_robust

    with pytest.raises(InputError) as exc:
        parse_robust(table, load_problem("case_ii"))
    assert exc.value.field == key


def test_bad_robust_designs_exit_2_at_load(tmp_path):
    # a matrix plant has no named parameters; a jitter box reaching below zero delay; a search
    # that does not minimise a worst case; an unknown key (the loader's schema)
    base = SMALL.format(k1=3.0, k2=2.0)
    cases = {
        "params": ("robust = { params = { c = [1.0, 2.0] } }", "design.robust.params"),
        "negative": (
            "robust = { jitter_box = [[-0.3, 0.0], [0.0, 0.0]] }",
            "design.robust.jitter_box",
        ),
        "alpha": (
            'robust = { readings = ["printed"] }\nsearch = { kind = "alpha" }',
            "design.robust",
        ),
        "unknown": ("robust = { jitter = 2 }", "design.robust.jitter"),
        "empty": ("robust = { readings = [] }", "design.robust.readings"),
        "reading": ('robust = { readings = ["hub_constant"] }', "design.robust.readings[0]"),
        "delays": ("robust = { jitter_box = [[-0.01, 0.01]] }", "design.robust.jitter_box"),
        "samples": ("robust = { jitter_samples = -1 }", "design.robust.jitter_samples"),
    }
    for name, (line, key) in cases.items():
        text = base.replace(
            'search = { kind = "abscissa", entries = [[0, 0], [0, 1]], starts = 1 }\n', ""
        )
        text = text.replace(
            "robust = { jitter_box = [[-0.05, 0.05], [-0.05, 0.05]], grid = 3 }",
            line
            if name == "alpha"
            else 'search = { kind = "abscissa", entries = [[0, 0], [0, 1]] }\n' + line,
        )
        f = tmp_path / f"{name}.toml"
        f.write_text(text)
        code, _, err = run_cli("design", str(f), "--workers", "1", "--store", str(tmp_path / "s"))
        assert code == 2, (name, err)
        assert key in err and "Traceback" not in err, (name, err)
        assert len(err.strip().splitlines()) == 1


def test_box_verdict_against_certified_grid():
    from design.search.robust import box_verdict

    sysK = small().system
    # inside a pocket: the crossing curves miss the box, every grid point is stable
    lo, hi = [0.15, 0.05], [0.25, 0.15]
    v = box_verdict(sysK, lo, hi)
    assert v["verdict"] == "inside"
    assert set(grid_counts(sysK, lo, hi)) == {0}
    # astride the boundary (along tau2 = 0.1 the loop loses stability between tau1 = 0.70 and
    # 0.75): the map says crossed, the grid holds stable and unstable points
    lo, hi = [0.70, 0.05], [0.80, 0.15]
    v = box_verdict(sysK, lo, hi)
    assert v["verdict"] == "crossed"
    counts = grid_counts(sysK, lo, hi)
    assert 0 in counts and max(counts) > 0
    # beyond the boundary, no curve in the box: unstable everywhere, two roots (the map's count)
    lo, hi = [0.85, 0.05], [0.95, 0.15]
    v = box_verdict(sysK, lo, hi)
    assert v["verdict"] == "unstable" and v["unstable_roots"] == 2
    assert set(grid_counts(sysK, lo, hi)) == {2}


@pytest.mark.slow
def test_robust_optimum_beats_the_nominal_optimum_in_the_worst_case(tmp_path, monkeypatch):
    from design import design
    from design.execution import CandidateStore, Executor
    from design.search.abscissa import Abscissa
    from design.search.robust import certify_robust
    from design.search.spec import DesignSpec, parse_design

    p = small()
    point = (("inherent", (0.2, 0.1)),)
    with Executor(workers=1) as ex:
        # the nominal optimum at the operating point (Python API)
        # on the continuous loop, as the robust design is certified: the sampled loop's re-tune
        # (tests/test_sampled_loop.py) would move the nominal optimum off the delay equation's
        spec = DesignSpec(
            search=Abscissa(entries=((0, 0), (0, 1)), starts=1), choose="re_sdom", loop="continuous"
        )
        nom = design(p, executor=ex, spec=spec)
        Kn = np.array(nom.best.K)
        # the robust optimum over the +-0.05 s box from the nominal optimum (problem file)
        f = tmp_path / "small.toml"
        f.write_text(SMALL.format(k1=Kn[0, 0], k2=Kn[0, 1]))
        prob = load_problem(f)
    store = CandidateStore(tmp_path / "store")
    with Executor(store, workers=1) as ex:
        rob = design(prob, executor=ex)
    # resumed from the store: the descents are checked against their tasks, the chosen one
    # re-graded at its members, and the answer is the same
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        again = design(prob, executor=ex)
    assert again.reused > 0 and again.best.K == rob.best.K
    assert again.search["robust"]["worst"] == rob.search["robust"]["worst"]
    # a gain whose box a crossing curve meets is not a design, however good its members
    import design.search.abscissa as abscissa_mode

    real = abscissa_mode.certify_robust

    def crossed(*args):
        c = real(*args)
        c["boxes"][0] |= {"verdict": "crossed"}
        return c | {"certified": False, "boxes_inside": False, "definite_failure": True}

    monkeypatch.setattr(abscissa_mode, "certify_robust", crossed)
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        refused = design(prob, executor=ex)
    assert refused.status == "no feasible candidate" and refused.best is None
    monkeypatch.undo()
    assert nom.status == "ok" and rob.status == "ok"
    c_nom = certify_robust(p, Kn, point, parse_design(prob).robust)
    c_rob = rob.search["robust"]
    assert c_nom["certified"] and c_rob["certified"]
    # the objective value is the worst member's certified Re s_dom
    assert rob.search["re_sdom"] == pytest.approx(c_rob["worst"]["re_sdom"], abs=1e-8)
    # the nominal optimum is fastest at the point and slower in the worst case; the certified
    # descent starts from it and accepts only certified improvements of the worst case, far
    # above the polished roots' 1e-9
    nominal_at_point = nom.search["re_sdom"]
    assert nominal_at_point < c_rob["members"][0]["re_sdom"]
    assert c_rob["worst"]["re_sdom"] < c_nom["worst"]["re_sdom"] - 0.02
    # certified at every member, and the box verdict against certified counts on a 5 x 5 grid
    Kr = np.array(rob.best.K)
    sysR = p.with_gain(Kr).system
    for m in c_rob["members"]:
        r = rightmost_roots(sysR, m["tau"], 4)
        assert r.certified and r.dominant.real == pytest.approx(m["re_sdom"], abs=1e-8)
    (box,) = c_rob["boxes"]
    assert box["verdict"] == "inside"
    lo, hi = zip(*box["box"])
    assert set(grid_counts(sysR, lo, hi)) == {0}
    # the 3 x 3 grid of the check holds the members (centre and vertices) and the edge
    # midpoints: its worst is the members' worst or a midpoint's, reported beside it
    assert box["grid_points"] == 9
    assert box["grid_worst"] >= c_rob["worst"]["re_sdom"] - 1e-9


@pytest.mark.slow
def test_joint_robust_routes_ranked_by_their_certified_worst_case():
    from design import design
    from design.execution import Executor
    from design.search.joint import Joint
    from design.search.robust import parse_robust
    from design.search.spec import DesignSpec

    # a coarse sample grid and a small box keep the schedule's lattice search short
    p = small(sample_period=0.02, box=0.5)
    rob = parse_robust({"jitter_samples": 2, "grid": 3}, p)
    spec = DesignSpec(
        search=Joint(entries=((0, 0), (0, 1)), starts=1, alternations=1),
        choose="re_sdom",
        robust=rob,
    )
    with Executor(workers=1) as ex:
        r = design(p, executor=ex, spec=spec)
    assert r.status == "ok"
    feas = [rt for rt in r.search["routes"] if rt["feasible"]]
    assert feas and all(rt["robust"]["certified"] for rt in feas)
    # the winner is the feasible route of lowest worst case, not of lowest Re s_dom at its point
    win = min(feas, key=lambda rt: rt["worst_re_sdom"])
    assert r.search["winner"] == win["route"] == r.best.provenance["route"]
    # its worst case recomputed at the members of its operating point (+-2 samples of 0.02 s)
    sysK = p.with_gain(np.array(r.best.K)).system
    tau = np.array(win["tau"])
    worst = max(
        rightmost_roots(sysK, tau + np.array(o), 4).dominant.real
        for o in itertools.product([-0.04, 0.0, 0.04], repeat=2)
        if o == (0.0, 0.0) or 0.0 not in o
    )
    assert worst == pytest.approx(win["worst_re_sdom"], abs=1e-8)
    (box,) = win["robust"]["boxes"]
    assert box["verdict"] == "inside"
    lo, hi = zip(*box["box"])
    assert set(grid_counts(sysK, lo, hi)) == {0}


def test_a_box_of_matrix_entries_gives_its_vertices_and_centre():
    from design.search.robust import certify_robust, parse_robust

    p = small()
    r = parse_robust({"params": {"A[1][0]": [0.5, 1.5], "B[1][0]": [0.8, 1.2]}}, p)
    assert len(r.models) == 5  # four vertices and the centre
    probs = [m.problem(p) for m in r.models]
    assert [(q.plant_A[1, 0], q.plant_B[1, 0]) for q in probs] == [
        (0.5, 0.8),
        (0.5, 1.2),
        (1.5, 0.8),
        (1.5, 1.2),
        (1.0, 1.0),
    ]
    assert p.plant_A[1, 0] == 1.0  # the printed plant is unchanged
    # each member's closed loop is its own: x2' = a x1 + b u, u = -K x, no delay box here
    c = certify_robust(p, p.K, (("inherent", (0.2, 0.1)),), r)
    for m, q in zip(c["members"], probs):
        ref = rightmost_roots(q.system, (0.2, 0.1), 4)
        assert m["re_sdom"] == pytest.approx(float(ref.dominant.real), abs=1e-9)
    with pytest.raises(InputError) as exc:
        parse_robust({"params": {"A[2][0]": [0.5, 1.5]}}, p)
    assert exc.value.field == "design.robust.params.A[2][0]"


def test_box_verdict_of_one_delay_against_certified_grid():
    """One delay: the crossings of the exact single-delay map, against certified counts."""
    from design.search.robust import box_verdict

    sysK = load_problem(str(ROOT / "problems" / "dc_servo.toml")).system
    v = box_verdict(sysK, [0.0], [0.01])
    assert v["verdict"] == "inside"
    assert set(grid_counts(sysK, [0.0], [0.01], n=6)) == {0}
    v = box_verdict(sysK, [0.0], [0.4])
    assert v["verdict"] == "crossed"
    counts = grid_counts(sysK, [0.0], [0.4], n=9)
    assert counts[0] == 0 and max(counts) > 0
