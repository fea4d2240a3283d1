"""The gradient-based structured searches: the area gradient, the ascents, the two-stage search
and their input checks."""

from types import SimpleNamespace

import numpy as np
import pytest

from ctcr.errors import InputError
from design.search.area_ascent import (
    area_and_gradient,
    area_ascent,
    gradient_structured_search,
)
from design.search.structure import default_bounds

ENTRIES = ((0, 0), (0, 2), (1, 1), (1, 3))


@pytest.fixture(scope="module")
def problem():
    from problems.load import load_problem

    return load_problem("case_ii")


def test_area_gradient_matches_central_differences(problem):
    """The boundary-flux gradient against central differences of the exact area, at case II's
    gain. Step h = 1e-4 (1 + |k|): truncation O(h^2 A''') ~ 1e-8 and the area's own error
    (~3e-8 s^2, ctcr.area_gradient Notes) divided by 2h ~ 1e-4 (1 + |k|), so 2e-3 absolute per
    s^2 per unit gain plus 2 % relative bounds both."""
    from ctcr.stability_map import stability_map

    K = problem.K
    _, g, info = area_and_gradient(problem, K, ENTRIES)
    assert info["method"] == "boundary flux"
    for q, (i, j) in enumerate(ENTRIES):
        h = 1e-4 * (1 + abs(K[i, j]))
        vals = []
        for sgn in (1, -1):
            Kh = np.array(K, float)
            Kh[i, j] += sgn * h
            vals.append(
                stability_map(problem.with_gain(Kh, 1.0).system, problem.box_list).stable_area
            )
        fd = (vals[0] - vals[1]) / (2 * h)
        assert abs(g[q] - fd) <= 2e-3 + 0.02 * abs(fd), (q, g[q], fd)


def test_ascent_increases_area_within_bounds(problem):
    bounds = ((0.5, 12.0), (0.0, 0.6), (0.5, 25.0), (0.0, 0.6))
    x0 = [problem.K[i, j] for i, j in ENTRIES]
    a0, _, _ = area_and_gradient(problem, problem.K, ENTRIES)
    r = area_ascent(problem, problem.K, ENTRIES, bounds, x0, maxfun=8)
    assert r["area"] >= a0
    lo, hi = np.array(bounds).T
    assert np.all(r["x"] >= lo) and np.all(r["x"] <= hi)
    assert [a for _, a in r["path"]] == sorted(a for _, a in r["path"])


def test_default_bounds_allow_either_sign_and_scale_with_the_gain():
    K = np.array([[40.0, 0.0, 1.0, 0.0], [0.0, 85.0, 0.0, 1.0]])
    lo, hi, w = default_bounds(K, ENTRIES)
    # entry (0, 0): 2 max(40, sqrt(40 * 40)) = 80; entry (0, 2): 2 max(1, sqrt(40 * 1))
    assert (lo[0], hi[0]) == (-40.0, 120.0)
    assert w[1] == pytest.approx(2 * np.sqrt(40.0), rel=1e-15)
    assert np.all(lo < 0) and np.all(hi > 0)
    # the box scales with the gain (rounding only: 1e-14 relative)
    _, _, w2 = default_bounds(-3.5 * K, ENTRIES)
    np.testing.assert_allclose(w2, 3.5 * w, rtol=1e-14)
    with pytest.raises(InputError, match="design.search.bounds"):
        default_bounds(np.zeros((2, 4)), ENTRIES)


def test_bad_input_is_named(problem):
    with pytest.raises(InputError, match=r"design.search.bounds\[1\]"):
        gradient_structured_search(
            problem, problem.K, ENTRIES, ((0, 1), (2, 1), (0, 1), (0, 1)), None
        )
    with pytest.raises(InputError, match="design.search.starts"):
        gradient_structured_search(problem, problem.K, ENTRIES, (), None, starts=0)


@pytest.fixture(scope="module")
def paper():
    from problems.load import load_problem

    return load_problem("problems/paper_structured.toml")


@pytest.fixture(scope="module")
def two_stage(paper, tmp_path_factory):
    """The two-stage search on the paper's structured problem at a small budget: one
    generation of 8 (the global stage), then one ascent with 6 grades; no CasADi."""
    import dataclasses

    from design.execution.pool import CandidateStore, Executor
    from design.search.area import structured_search
    from design.search.spec import parse_design

    spec = parse_design(paper)
    s = dataclasses.replace(spec.search, method="two_stage", budget=14, global_budget=8, ascents=1)
    spec = dataclasses.replace(spec, search=s)
    with Executor(CandidateStore(tmp_path_factory.mktemp("store")), workers=2) as ex:
        return spec, structured_search(paper, paper.K, s, spec, ex, refine=False)


def test_two_stage_is_feasible_and_not_below_its_first_stage(two_stage):
    spec, r = two_stage
    assert r["method"] == "two_stage"
    assert r["global_evaluations"] == 8 and r["evaluations"] <= spec.search.budget
    best = r["best"]
    assert best is not None and best.feasible and not best.violations
    rms = best.performance["tracking"]["rms"]
    for name, bound in spec.constraints["tracking_rms"].items():
        assert rms[name] <= bound, name
    assert best.stable_area >= r["global_best_area"]
    (a,) = r["ascents"]
    assert a["feasible"] and a["area"] >= a["start_area"] and a["stopped_by"]
    assert len(a["active_bounds"]) == len(spec.entries)
    lo, hi = np.array(spec.search.bounds).T
    assert np.all(np.array(a["x"]) >= lo) and np.all(np.array(a["x"]) <= hi)


def test_two_stage_candidates_recheck(paper, two_stage):
    """Every feasible candidate the search reports is re-checked: a fresh CTCR map gives the
    grade's area (the same computation: 1e-12 relative is rounding), and the certified
    rightmost root at the scheduled point is the grade's Re s_dom (1e-9: the root's own
    residual tolerance) and is in the left half plane."""
    from ctcr.roots import rightmost_roots
    from ctcr.stability_map import stability_map

    _, r = two_stage
    feas = [g for g in r["candidates"] if g.feasible]
    assert r["best"] in feas
    for g in feas:
        system = paper.with_gain(np.array(g.K), 1.0).system
        area = stability_map(system, paper.box_list).stable_area
        assert area == pytest.approx(g.stable_area, rel=1e-12, abs=1e-14)
        tau = g.schedule["tau"]
        dom = rightmost_roots(system, tau, count=2).dominant
        assert dom.real == pytest.approx(g.scheduled_re_sdom, abs=1e-9)
        assert dom.real < 0


def test_project_keeps_box_and_constraint_tangent():
    from design.search.two_stage import project_step

    u = np.array([0.0, 0.5, 1.0])
    c = np.array([0.0, 1.0, 1.0])
    d = project_step(np.array([-1.0, 1.0, 1.0]), u, [c])
    assert d[0] == 0 and d[2] == 0  # held at the active bounds
    assert d @ c <= 1e-12  # no increase of the binding constraint
    d = project_step(np.array([0.0, 1.0, -1.0]), u, [])
    np.testing.assert_allclose(d, [0.0, 1.0, -1.0])


def test_constrained_ascent_needs_a_feasible_start(paper):
    from design.search.two_stage import constrained_ascent

    with pytest.raises(InputError, match="feasible start"):
        constrained_ascent(
            paper,
            paper.K,
            ENTRIES,
            ((0, 1),) * 4,
            SimpleNamespace(feasible=False, label="start"),
            None,
            {},
            budget=2,
        )
    with pytest.raises(InputError, match="design.search.budget"):
        constrained_ascent(
            paper,
            paper.K,
            ENTRIES,
            ((0, 1),) * 4,
            SimpleNamespace(feasible=True, label="start"),
            None,
            {},
            budget=-1,
        )


def test_spec_two_stage_keys(paper):
    import dataclasses

    from design.search.spec import parse_design

    d = dict(paper.design)
    d["search"] = dict(d["search"], method="two_stage", ascents=0)
    with pytest.raises(InputError, match="design.search.ascents"):
        parse_design(dataclasses.replace(paper, design=d))
    d["search"] = {k: v for k, v in d["search"].items() if k != "bounds"} | {
        "ascents": 3,
        "global_budget": 8,
    }
    spec = parse_design(dataclasses.replace(paper, design=d))
    s = spec.search
    assert s.bounds == () and s.ascents == 3 and s.global_budget == 8
