"""The typed results above ctcr: round trips to plain data and back, and the status strings."""

import json

import numpy as np
import pytest

from design.grading.grader import GRADES, grade_all
from design.execution.pool import CandidateStore, Executor
from design.grading import grader as grading
from design.grading.grader import candidate_key, grade
from design.grading.results import DesignResult, DesignStatus, Candidate, CandidateStatus
from design.studies.whatif_results import WhatIfResult, WhatIfRow, WhatIfStatus
from design.search.spec import parse_design
from design.studies.whatif import ROW_KEYS, whatif, whatif_grid
from problems.load import load_problem

#: The keys of a candidate's plain data, in order (a feasible and an inconclusive one).
GRADED_KEYS = [
    "label",
    "status",
    "K",
    "gain_norm",
    "pockets",
    "stable_area",
    "measure_unit",
    "pocket_areas",
    "unstable_roots_at_origin",
    "delay_free_poles",
    "remarks",
    "schedule",
    "inherent_verdict",
    "inherent_re_sdom",
    "schedulable",
    "scheduled_re_sdom",
    "boundary_distance",
    "roots",
    "performance",
    "constraints",
    "violations",
    "feasible",
    "score",
    "seconds",
    "provenance",
]
INCONCLUSIVE_KEYS = GRADED_KEYS[:2] + ["reason"] + GRADED_KEYS[2:]


@pytest.fixture(scope="module")
def case_ii_grade():
    prob = load_problem("case_ii")
    return prob, grade(prob, prob.K, parse_design(prob).grading_settings(), "case II")


def test_enums_are_todays_strings():
    assert [s.value for s in CandidateStatus] == [
        "feasible",
        "infeasible",
        "unschedulable",
        "inconclusive",
        "uncertified",
    ]
    assert {s.value for s in DesignStatus} == {
        "ok",
        "no feasible candidate",
        "no stabilising gain found",
        "no schedulable design",
        "verification failed",
    }
    assert {s.value for s in WhatIfStatus} == {
        "feasible",
        "infeasible",
        "unschedulable",
        "inconclusive",
    }
    assert json.dumps([CandidateStatus.FEASIBLE, DesignStatus.OK]) == '["feasible", "ok"]'
    assert f"{DesignStatus.NO_FEASIBLE_CANDIDATE}" == "no feasible candidate"
    assert CandidateStatus("inconclusive") is CandidateStatus.INCONCLUSIVE


def test_a_real_grade_round_trips(case_ii_grade):
    prob, g = case_ii_grade
    assert isinstance(g, Candidate) and g.status is CandidateStatus.FEASIBLE and g.pockets == 2
    d = g.to_dict()
    assert (
        list(d) == GRADED_KEYS + ["sampled"]
        and d["status"] == "feasible"
        and type(d["status"]) is str
    )
    assert Candidate.from_dict(d) == g
    # through JSON (what the candidate store holds) too
    back = Candidate.from_dict(json.loads(json.dumps(d, allow_nan=False)))
    assert back == g and back.to_dict() == d


def test_keys_added_by_the_searches_round_trip(case_ii_grade):
    from dataclasses import replace

    _, g = case_ii_grade
    h = replace(g, key="abc", alpha=0.1, ascent={"start": 0, "step": 2}, casadi=True)
    d = h.to_dict()
    assert list(d)[-5:] == ["key", "alpha", "ascent", "sampled", "casadi"]
    assert Candidate.from_dict(d) == h
    assert "key" not in g.to_dict() and "casadi" not in g.to_dict()


def test_an_inconclusive_grade_round_trips(monkeypatch):
    from ctcr.errors import ConsistencyError

    prob = load_problem("case_ii")

    def refuse(system, box):
        raise ConsistencyError("counts differ (test)")

    monkeypatch.setattr(grading, "map_regions", refuse)
    g = grade(prob, prob.K, parse_design(prob).grading_settings(), "K")
    assert g.status is CandidateStatus.INCONCLUSIVE and g.inconclusive and not g.feasible
    d = g.to_dict()
    assert list(d) == INCONCLUSIVE_KEYS and d["status"] == "inconclusive"
    assert Candidate.from_dict(json.loads(json.dumps(d))) == g


def test_status_groups_carry_their_message():
    from design.grading.results import StatusGroup

    groups = {s: s.group for s in CandidateStatus}
    assert groups[CandidateStatus.FEASIBLE] is StatusGroup.FOUND
    assert {s for s, g in groups.items() if g is StatusGroup.NOT_FOUND} == {
        CandidateStatus.INFEASIBLE,
        CandidateStatus.UNSCHEDULABLE,
    }
    assert {s for s, g in groups.items() if g is StatusGroup.UNVERIFIED} == {
        CandidateStatus.INCONCLUSIVE,
        CandidateStatus.UNCERTIFIED,
    }
    assert all(s.message for s in CandidateStatus) and all(s.message for s in DesignStatus)
    assert DesignStatus.OK.group is StatusGroup.FOUND
    assert DesignStatus.VERIFICATION_FAILED.group is StatusGroup.UNVERIFIED


def test_a_store_entry_without_the_keys_of_a_candidate_is_refused(tmp_path):
    store = CandidateStore(tmp_path, warn=lambda m: None)
    entry = {"format": 1, "key": "k", "result": {"K": [[1.0]], "score": 5.0}}
    (tmp_path / "k.json").write_text(json.dumps(entry))
    assert store.get("k", GRADES) is None and (tmp_path / "k.json.damaged").exists()


def test_every_constraint_has_a_value_and_a_verdict(case_ii_grade):
    prob, g0 = case_ii_grade
    cons = {"tracking_rms": {"x": 0.011}, "max_re_sdom": -0.05, "hinf": 1e-3}
    st = dict(parse_design(prob).grading_settings(), constraints=cons)
    g = grade(prob, prob.K, st, "case II")
    assert [c["name"] for c in g.constraints] == ["tracking_rms.x", "max_re_sdom", "hinf"]
    for c in g.constraints:
        assert c["value"] is not None and c["holds"] is (c["value"] <= c["bound"])
    # the verdicts are the violations: the H-infinity bound of 1e-3 cannot hold
    assert [c["name"] for c in g.constraints if not c["holds"]] == [
        v.split(":")[0] for v in g.violations
    ] and not g.feasible
    assert g.roots["certified"] and g.roots["re_sdom"] == g.scheduled_re_sdom
    assert g.scheduled_re_sdom == g0.scheduled_re_sdom  # the constraints do not move the point


def test_the_store_gives_back_grades(tmp_path, case_ii_grade):
    prob, g = case_ii_grade
    st = parse_design(prob).grading_settings()
    key = candidate_key(prob, prob.K, st)
    store = CandidateStore(tmp_path)
    store.put(key, g, GRADES)
    entry = json.loads(store.path(key).read_text())
    assert entry == {"format": 1, "key": key, "result": json.loads(json.dumps(g.to_dict()))}
    assert store.get(key, GRADES) == g
    with Executor(store, workers=1) as ex:
        (got,) = grade_all(ex, [(prob, prob.K, st, "case II")], [key])
        assert ex.reused == 1 and ex.computed == 0
    assert got == g


def test_design_and_whatif_results_round_trip(tmp_path):
    from dataclasses import replace
    from design.engine import run_design
    from design.search import Given

    prob = load_problem("case_ii")
    spec = replace(parse_design(prob), search=Given())
    with Executor(CandidateStore(tmp_path / "s"), workers=1) as ex:
        r = run_design(prob, ex, spec)
        w = whatif(prob, "alpha", [0.08, 0.1], ex)
        wg = whatif_grid(prob, ("alpha", [0.1]), ("K[0,0]", [4.0, 4.2]), ex)
    assert isinstance(r, DesignResult) and r.status in (
        DesignStatus.OK,
        DesignStatus.NO_FEASIBLE_CANDIDATE,
    )
    assert isinstance(r.candidates[0], Candidate) and r.candidates[0].key is not None
    d = r.to_dict()
    assert json.loads(json.dumps(d)) == d and d["status"] == r.status.value
    assert DesignResult.from_dict(d) == r
    for res in (w, wg):
        assert isinstance(res, WhatIfResult) and all(isinstance(x, WhatIfRow) for x in res.rows)
        d = res.to_dict()
        assert all(list(row) == list(ROW_KEYS) for row in d["rows"])
        assert WhatIfResult.from_dict(json.loads(json.dumps(d))) == res
    assert "values" in w.to_dict() and "grid" not in w.to_dict()
    assert wg.is_grid and wg.to_dict()["names"] == ["alpha", "K[0,0]"]
    assert [x.value for x in wg.rows] == [[0.1, 4.0], [0.1, 4.2]]
    assert np.allclose(w.rows[1].K, prob.K)


def test_results_read_by_a_person_have_a_short_repr_and_a_table(case_ii_grade):
    _, g = case_ii_grade
    r = repr(g)
    assert r.startswith("Candidate('case II', feasible at [") and "\n" not in r and len(r) < 120
    html = g._repr_html_()
    assert html.startswith("<table>") and "feasible (found)" in html and "Re s_dom" in html


def test_a_fixed_point_shorter_than_the_inherent_delay_is_graded_and_simulated():
    """paper_abscissa.toml's rig has tau2 = 0.8 s; P1 = (0.02, 0.01) s is shorter, which no hold
    buffer can reach. Graded at P1 (in the origin's pocket of case II's gain) the gain gets its
    map verdict, certified roots and twin run: the twin takes P1 as the loop's own delays,
    where it used to refuse the point."""
    prob = load_problem("problems/paper_abscissa.toml")
    st = parse_design(prob).grading_settings()
    g = grade(prob, prob.K, st, "K at P1", at=prob.points["P1"])
    assert g.tau == tuple(prob.points["P1"]) and g.schedule["rule"] == "fixed"
    assert g.schedule["samples_added"] is None  # not reachable by prolonging the rig's delays
    assert g.schedulable and g.roots["certified"] and g.scheduled_re_sdom < 0
    assert set(g.performance["tracking"]["rms"]) == {"x", "theta"}


def test_a_candidate_from_minimal_plain_data_takes_the_defaults_and_a_damaged_one_is_refused():
    """The stored keys alone give a candidate whose other fields are the documented defaults
    (what an older store entry without them reads as); without one of them it is refused
    (KeyError naming every key missing), the store then sets the entry aside."""
    d = {
        "K": [[1.0, 2.0]],
        "status": "infeasible",
        "score": -1.5,
        "violations": ["max_re_sdom: -0.1 > -0.2"],
        "schedulable": True,
        "stable_area": 0.25,
        "pockets": 1,
        "schedule": None,
    }
    g = Candidate.from_dict(d)
    assert g.status is CandidateStatus.INFEASIBLE and g.K == [[1.0, 2.0]] and g.score == -1.5
    assert (g.label, g.pocket_areas, g.remarks, g.schedule, g.provenance) == ("", [], [], {}, {})
    assert g.gain_norm is None and g.scheduled_re_sdom is None and g.seconds == 0.0
    assert g.constraints == [] and g.casadi is False and g.key is None
    assert Candidate.from_dict(g.to_dict()) == g  # and it round-trips
    d["K"][0][0] = 9.0
    assert g.K == [[1.0, 2.0]]  # a copy, not the caller's lists
    for drop in (["score"], ["K", "pockets"]):
        with pytest.raises(KeyError, match="not a candidate: no " + ", ".join(drop)):
            Candidate.from_stored({k: v for k, v in d.items() if k not in drop})
