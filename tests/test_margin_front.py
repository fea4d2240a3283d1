"""Speed against delay margin: the epsilon-constraint front on a 2-state plant (every point
certified, the margin recomputed exactly, non-dominated), the margin objective and floor in
the abscissa search, and the bad input of the problem-file spelling."""

from pathlib import Path

import numpy as np
import pytest

from ctcr import InputError, rightmost_roots
from ctcr.margin import delay_margin
from problems.load import load_problem
from problems.problem import Problem

from design.search.margin_front import margin_sweep, non_dominated_pairs
from design.search.spec import parse_design
from design.search.structure import GainStructure
from tests.conftest import run_cli

A = np.array([[0.0, 1.0], [0.0, 0.0]])  # a double integrator, position and velocity fed back
B = np.array([[0.0], [1.0]])
TAU = (0.1, 0.1)


def _plant(
    design=None, lines=((0,), (1,)), box=((0, 1), (0, 1)), inherent=TAU, plant=(A, B, [[1.0, 1.5]])
):
    return Problem.from_arrays(
        *plant,
        lines=[list(x) for x in lines],
        box=[list(b) for b in box],
        inherent=list(inherent),
        sample_period=0.001,
        design=design,
    )


def test_non_dominated_pairs():
    pts = [(-1.0, -0.3), (-2.0, -0.1), (-1.5, -0.3), (-1.5, -0.3), (-0.5, -0.2)]
    # (-1.0, -0.3) is dominated by (-1.5, -0.3); (-0.5, -0.2) by both; the repeat kept once
    assert non_dominated_pairs(pts) == [1, 2]


@pytest.mark.slow
def test_small_front_certified_and_non_dominated():
    """Four sweep points at (0.1, 0.1) on the double integrator (about 20 s on 2 cores)."""
    p = _plant()
    st = GainStructure.resolve(p.K, ((0, 0), (0, 1)), (), 2.0)
    recs = margin_sweep(p, p.K, st, TAU, points=4, max_descents=4)
    front = non_dominated_pairs([(r["re_sdom"], -r["delay_margin"]) for r in recs])
    assert len(front) >= 3  # a trade-off exists: the speed optimum is not the margin optimum
    for i in front:
        r = recs[i]
        K = np.array(r["K"])
        system = p.with_gain(K, 1.0).system
        # certified roots, recomputed independently of the descent: the same rightmost root
        roots = rightmost_roots(system, TAU, 6)
        assert r["certified"] and roots.certified
        assert roots.dominant.real == pytest.approx(r["re_sdom"], abs=1e-8)
        # the margin recomputed from a fresh map (another resolution: the same polished point)
        m = delay_margin(system, TAU, reach=0.9, resolution=250)
        assert m.value == pytest.approx(r["delay_margin"], rel=1e-9)
        if r["floor"] is not None:
            assert r["delay_margin"] >= r["floor"] * (1 - 1e-6)  # the floor met, exactly
    # along the front, faster means a smaller margin (strictly: non-dominated and distinct)
    ms = [recs[i]["delay_margin"] for i in front]
    assert all(a < b for a, b in zip(ms, ms[1:]))


def _design(search, constraints=None):
    d = {"search": search}
    if constraints is not None:
        d["constraints"] = constraints
    return d


@pytest.mark.parametrize(
    "search, constraints, field",
    [
        ({"kind": "abscissa", "objective": "speed"}, None, "design.search.objective"),
        (
            {"kind": "front", "against": "delay_margin", "objective": "delay_margin"},
            None,
            "design.search.objective",
        ),
        ({"kind": "front", "against": "robustness"}, None, "design.search.against"),
        ({"kind": "front", "against": "delay_margin", "points": 1}, None, "design.search.points"),
        ({"kind": "abscissa"}, {"min_delay_margin": -0.05}, "design.constraints.min_delay_margin"),
        ({"kind": "abscissa"}, {"min_delay_margin": "wide"}, "design.constraints.min_delay_margin"),
    ],
)
def test_bad_input(search, constraints, field):
    with pytest.raises(InputError) as exc:
        parse_design(_plant(_design(search, constraints)))
    assert exc.value.field == field


def test_margin_needs_one_or_two_delays():
    chain = (np.eye(3, k=1), np.array([[0.0], [0.0], [1.0]]), [[1.0, 2.0, 2.0]])
    three = dict(lines=((0,), (1,), (2,)), box=((0, 1),) * 3, inherent=(0.1, 0.1, 0.1), plant=chain)
    for search, cons, field in [
        ({"kind": "abscissa"}, {"min_delay_margin": 0.05}, "design.constraints.min_delay_margin"),
        ({"kind": "abscissa", "objective": "delay_margin"}, None, "design.search.objective"),
        ({"kind": "front", "against": "delay_margin"}, None, "design.search.against"),
    ]:
        with pytest.raises(InputError) as exc:
            parse_design(_plant(_design(search, cons), **three))
        assert exc.value.field == field


def test_cli_exit_2_names_the_key(tmp_path):
    text = Path("problems/paper_abscissa.toml").read_text()
    old = "constraints = { tracking_rms = { x = 0.011, theta = 0.02 } }"
    assert old in text
    p = tmp_path / "v.toml"
    p.write_text(text.replace(old, "constraints = { min_delay_margin = 0 }"))
    code, stdout, err = run_cli("design", str(p), "--workers", "1", "--json", str(tmp_path / "d"))
    assert code == 2 and "design.constraints.min_delay_margin" in err
    assert err.count("\n") == 1 and "Traceback" not in err and stdout == ""


def test_spelling_parses():
    spec = parse_design(_plant(_design({"kind": "front", "against": "delay_margin", "points": 10})))
    assert spec.search.against == "delay_margin" and spec.search.points == 10
    spec = parse_design(
        _plant(
            _design({"kind": "abscissa", "objective": "delay_margin"}, {"min_delay_margin": 0.05})
        )
    )
    assert spec.search.objective == "delay_margin"
    assert spec.constraints["min_delay_margin"] == 0.05
    assert load_problem("problems/paper_abscissa.toml") is not None


@pytest.mark.slow
def test_abscissa_search_floor_and_objective():
    """The abscissa search on the double integrator at (0.1, 0.1) (about 15 s on 2 cores):
    unconstrained, then with a margin floor 20 % above the unconstrained optimum's margin
    (imposed: the result meets it exactly, graded again by the grader, and is slower), then
    with the margin as the objective (at least the floor's margin)."""
    from design.engine import design
    from design.execution import Executor

    base = {"kind": "abscissa", "starts": 1}
    with Executor(workers=1) as ex:
        free = design(_plant(_design(base)), executor=ex)
        r0 = free.search["delay_margin"]
        assert r0 is None
        K0 = np.array(free.best.K)
        m0 = delay_margin(_plant().with_gain(K0, 1.0).system, TAU, reach=0.9).value
        floor = 1.2 * m0
        tight = design(_plant(_design(base, {"min_delay_margin": floor})), executor=ex)
        wide = design(_plant(_design(base | {"objective": "delay_margin"})), executor=ex)
    b = tight.best
    assert b is not None and b.feasible
    rec = next(c for c in b.constraints if c["name"] == "min_delay_margin")
    assert rec["holds"] and rec["value"] >= floor
    assert tight.search["delay_margin"] == pytest.approx(rec["value"], rel=1e-9)
    assert b.scheduled_re_sdom > free.best.scheduled_re_sdom  # the floor costs speed
    # the grade with its ">=" record goes through the candidate store's codec unchanged
    from design.grading.grader import GRADES

    back = GRADES.decode(GRADES.encode(b))
    assert back.constraints == b.constraints and back.feasible
    assert wide.search["delay_margin"] >= tight.search["delay_margin"] * (1 - 1e-9)


@pytest.mark.slow
def test_tracking_front_by_epsilon_constraint():
    """Speed against tracking on the two-mass-spring test plant, where the tracking error is
    the loop's frequency response (about 15 s on 2 cores): the sweep of RMS bounds gives
    several non-dominated points, each certified, every bound met that the sweep claims met
    (the frequency response, exact), and on the front faster means a larger twin error."""
    from dataclasses import replace

    from design.engine import design
    from design.execution import Executor
    from design.search.front import Front
    from tests.test_tracking_constraint import ENTRIES, rigid_move

    p = rigid_move()
    spec = replace(
        parse_design(p), search=Front(entries=ENTRIES, against="tracking", points=4, state="x2")
    )
    with Executor(workers=2) as ex:
        res = design(p, spec=spec, executor=ex)
    front = res.search["front"]
    assert len(front) >= 3
    from design.grading.tracking import tracking_setup

    members = res.search["members"]
    assert all(res.candidates[i].roots["certified"] for i in front)
    setup = tracking_setup(p, (0.05,), spec.twin_duration, "sampled")
    bounded = [g for g in res.candidates if g.provenance["bound"] is not None]
    for g in bounded[:-1]:  # the sweep stops at the first bound it cannot meet
        rms = setup.model(np.array(g.K), ENTRIES).measures()["rms"]["x2"]
        assert rms <= g.provenance["bound"] * (1 + 1e-6)  # IPOPT's 1e-10 on the squared ratio
    pts = sorted((members[i]["re_sdom"], members[i]["rms_x2"]) for i in front)
    assert all(a[1] > b[1] for a, b in zip(pts, pts[1:]))
