"""The recommendation that leads every design's output, and the tie-break on Re s_dom.

The DC servo (problems/dc_servo.toml) with its box shortened to 50 ms: every alpha of the search
is stable over the whole box (the given gain is stable up to 87 ms, the weaker gains longer), so
every candidate scores the same interval length and the objective is saturated. The choice must
then fall to the most negative Re s_dom at the operating point, and say so; with the file's own
box (0.4 s) the lengths differ and the longest wins as before. The recommendation's numbers are
the chosen candidate's, the baseline's are the given gain's at the inherent delays, checked
against an independent spectral discretisation.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from ctcr.sensitivity import TIE_TOL
from ctcr.spectral import generator_eigenvalues
from problems.load import load_problem
from design.engine import design
from design.execution.pool import CandidateStore, Executor
from design.grading.grader import TIE_RTOL, choose_best, tie_break
from design.jobs.recommendation import (
    coalesced_modes,
    grade_baseline,
    recommendation,
    recommendation_lines,
)
from design.search.alpha import Alpha
from design.search.spec import parse_design
from reports.render import ReportError, render_html
from tests.conftest import ROOT, run_cli

SEARCH = Alpha(alpha_range=(0.3, 1.0), alpha_grid=3, refine=0)
#: The collocation's rightmost eigenvalue against the certified, Newton-polished root: at
#: N = 24 for a two-state loop with a 2 ms delay the discretisation error is far below 1e-8
#: relative (spectral convergence), so 1e-6 leaves margin and still catches another root.
SPECTRAL_RTOL = 1e-6


def _servo(tmp_path, box: str):
    src = (ROOT / "problems" / "dc_servo.toml").read_text()
    f = tmp_path / f"servo_{box.replace('.', '_')}.toml"
    src = src.replace("box = [[0.0, 0.4]]", f"box = [[0.0, {box}]]")
    # the file's search is SEARCH, so that the command line reuses the stored candidates
    src = src.replace("alpha_grid = 4, refine = 1", "alpha_grid = 3, refine = 0")
    assert "alpha_grid = 3, refine = 0" in src
    f.write_text(src)
    return f


@pytest.fixture(scope="module")
def saturated(tmp_path_factory):
    """(problem file, problem, design, baseline, store) of the DC servo on a 50 ms box."""
    d = tmp_path_factory.mktemp("servo")
    f = _servo(d, "0.05")
    prob = load_problem(f)
    store = d / "store"
    with Executor(CandidateStore(store), workers=1) as ex:
        r = design(prob, SEARCH, executor=ex)
        base = grade_baseline(prob, parse_design(prob), ex)
    return f, prob, r, base, store


def test_a_saturated_length_is_broken_by_re_sdom_and_said(saturated):
    _, prob, r, _, _ = saturated
    assert r.status == "ok" and len(r.candidates) == 3
    # every candidate is stable over the whole box: its one interval is the box itself
    for g in r.candidates:
        assert g.feasible and g.pockets == 1
        assert g.stable_area == pytest.approx(0.05, rel=TIE_RTOL)
    # the independent check of "whole box stable": the certified rightmost root at the box's
    # far end is in the left half plane for every candidate
    from ctcr.roots import rightmost_roots

    for g in r.candidates:
        s = prob.with_gain(np.array(g.K), 1.0).system
        assert rightmost_roots(s, [0.05], count=2).dominant.real < 0
    res = [g.scheduled_re_sdom for g in r.candidates]
    assert r.best.scheduled_re_sdom == min(res)
    assert r.best.alpha == pytest.approx(1.0)
    # without the tie-break the first of the equal lengths, the weakest gain, would be chosen
    first = max(r.candidates, key=lambda g: g.stable_area)
    assert first.alpha == pytest.approx(0.3) and first.scheduled_re_sdom > r.best.scheduled_re_sdom
    tie = r.search["tie_break"]
    assert tie["tied"] == 3 and tie["saturated"] and tie["chosen_key"] == r.best.key
    assert tie["text"] == (
        "the interval length is saturated (the whole box is stable): chosen by Re s_dom among "
        "3 tied candidates"
    )
    # the choice is the same from the stored candidates (the rule, not the search's order)
    assert choose_best(list(reversed(r.candidates)), "objective").key == r.best.key
    assert choose_best(r.candidates, "area").key == r.best.key


def test_lengths_that_differ_are_not_a_tie(tmp_path):
    prob = load_problem(_servo(tmp_path, "0.4"))
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        r = design(prob, SEARCH, executor=ex)
    areas = [g.stable_area for g in r.candidates]
    assert len(set(np.round(areas, 6))) == 3  # the interval lengths differ
    assert r.best.stable_area == max(areas)
    assert "tie_break" not in r.search and tie_break(prob, r.candidates, "objective") is None


def test_the_recommendation_holds_the_candidates_numbers(saturated):
    _, prob, r, base, _ = saturated
    rec = recommendation(prob, r, base)
    b, d = r.best, rec["design"]
    assert d["K"] == b.K and d["alpha"] == b.alpha
    assert d["tau"] == list(b.tau) and d["samples_added"] == list(b.schedule["samples_added"])
    assert d["re_sdom"] == b.scheduled_re_sdom and d["delay_margin"] == b.boundary_distance
    assert d["time_constant"] == pytest.approx(-1.0 / b.scheduled_re_sdom, rel=1e-12)
    assert [c["value"] for c in rec["constraints"]] == [c["value"] for c in b.constraints]
    assert [c["bound"] for c in rec["constraints"]] == [c["bound"] for c in b.constraints]
    # the baseline: the given gain held at the inherent delays, its constraints beside them
    bd = rec["baseline"]
    assert bd["K"] == prob.K.tolist() and bd["tau"] == list(prob.inherent)
    assert base.schedule["rule"] == "fixed"
    assert [c["baseline_value"] for c in rec["constraints"]] == [
        c["value"] for c in base.constraints
    ]
    s = prob.with_gain(prob.K, 1.0).system
    spectral = generator_eigenvalues(s.A0, s.A, tuple(prob.inherent), 24).real.max()
    assert bd["re_sdom"] == pytest.approx(spectral, rel=SPECTRAL_RTOL)
    # the given gain is alpha = 1 here: the design's point and the baseline coincide
    assert bd["re_sdom"] == pytest.approx(d["re_sdom"], rel=1e-9)
    assert any(w.startswith("Tie-break: the interval length is saturated") for w in rec["warnings"])
    assert any("alpha = 1 sits on the upper end" in w for w in rec["warnings"])
    lines = recommendation_lines(rec)
    assert lines[0] == "Recommendation: " + rec["headline"]
    assert f"{b.scheduled_re_sdom:.4g}" in rec["headline"]


def test_the_command_prints_the_recommendation_first(saturated, tmp_path):
    f, _, r, _, store = saturated
    out = tmp_path / "d.json"
    code, stdout, err = run_cli(
        "design", str(f), "--workers", "1", "--store", str(store), "--json", str(out)
    )
    assert code == 0, err
    d = json.loads(out.read_text())
    # nothing graded again: the three candidates and the baseline come from the store
    assert d["reused"] == 3 and d["computed"] == 0 and d["best"]["key"] == r.best.key
    rec = d["recommendation"]
    assert stdout.splitlines()[0] == "Recommendation: " + rec["headline"]
    assert "chosen by Re s_dom among 3 tied candidates" in stdout
    assert stdout.splitlines()[-1].startswith("best: ")


def test_the_report_shows_the_recommendation_first(saturated):
    _, prob, r, base, _ = saturated
    rec = recommendation(prob, r, base)
    html, _ = render_html(
        {"problem": {"title": prob.title}, "summary": "the summary", "recommendation": rec},
        figures={},
    )
    body = html.split("<body>", 1)[1]
    assert body.index('id="recommendation"') < body.index('id="summary"')
    sec = body.split('id="recommendation"', 1)[1].split("</section>", 1)[0]
    assert rec["headline"] in sec.replace("&#39;", "'")
    assert f"{r.best.scheduled_re_sdom:.4g}" in sec
    assert "chosen by Re s_dom among 3 tied candidates" in sec


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("headline"), "result.recommendation.headline: is required"),
        (lambda d: d["design"].update(re_sdom="fast"), "result.recommendation.design.re_sdom"),
        (lambda d: d["constraints"][0].update(bound=None), "constraints[0].bound"),
        (lambda d: d.update(warnings=[3]), "result.recommendation.warnings[0]"),
    ],
)
def test_a_bad_recommendation_is_refused_naming_the_field(saturated, mutate, field):
    _, prob, r, base, _ = saturated
    rec = json.loads(json.dumps(recommendation(prob, r, base)))
    mutate(rec)
    with pytest.raises(ReportError, match=field.replace("[", r"\[").replace("]", r"\]")):
        render_html({"recommendation": rec}, figures={})


def test_coalesced_root_warning(saturated):
    """Two rightmost modes whose real parts agree to the abscissa's tie tolerance make a
    coalesced optimum; a gap just beyond it does not (the roots here are set by hand: the
    servo's loop has one mode)."""
    _, prob, r, base, _ = saturated
    b = r.best
    assert coalesced_modes(b) == 1  # the servo's own roots: one pair dominates
    re = b.scheduled_re_sdom
    near = re - 0.5 * TIE_TOL * (1 + abs(re))
    far = re - 2.0 * TIE_TOL * (1 + abs(re))
    for other, count in ((near, 2), (far, 1)):
        roots = dict(b.roots, rightmost=[[re, 12.0], [other, 40.0]])
        g = replace(b, roots=roots)
        assert coalesced_modes(g) == count
        rec = recommendation(prob, replace(r, best=g), base)
        said = any("coalesced root: 2 rightmost modes" in w for w in rec["warnings"])
        assert said == (count == 2)


def test_no_design_recommends_nothing_and_shows_the_baseline(saturated):
    from design.grading.results import DesignStatus

    _, prob, r, base, _ = saturated
    none = replace(r, best=None, status=DesignStatus.NO_FEASIBLE_CANDIDATE)
    rec = recommendation(prob, none, base)
    assert rec["design"] is None and rec["warnings"] == []
    assert rec["headline"].startswith("No design to recommend: no graded candidate meets")
    assert [c["value"] for c in rec["constraints"]] == [None] * len(base.constraints)
    assert [c["baseline_value"] for c in rec["constraints"]] == [
        c["value"] for c in base.constraints
    ]
    html, _ = render_html({"recommendation": rec}, figures={})
    assert "No design to recommend" in html
