"""A candidate whose exact map is inconclusive is marked, and the sweep around it goes on."""

from __future__ import annotations

import numpy as np

from ctcr.errors import ConsistencyError
from design.grading import grader as grading
from design.search.spec import parse_design
from design.studies.whatif import whatif_row
from problems.load import load_problem


def test_inconclusive_map_gives_an_inconclusive_grade(monkeypatch):
    prob = load_problem("case_ii")
    settings = parse_design(prob).grading_settings()

    def refuse(system, box):
        raise ConsistencyError("counts differ between the two counting paths (test)")

    monkeypatch.setattr(grading, "map_regions", refuse)
    g = grading.grade(prob, prob.K, settings, "K")
    assert g.status == "inconclusive" and not g.feasible and not g.schedulable
    assert "two counting paths" in g.reason and g.violations[0].startswith("inconclusive")
    row = whatif_row(1.0, prob.K, g, "key")
    assert row.status == "inconclusive" and row.scheduled_tau is None
    # ranks below every feasible candidate, like any infeasible one
    from design.search.alpha import loss

    assert loss(g) > 0


def test_conclusive_grade_says_feasible(case_ii):
    settings = parse_design(case_ii).grading_settings()
    g = grading.grade(case_ii, np.asarray(case_ii.K), settings, "case II")
    assert g.status == "feasible" and g.status.group == "found" and g.pockets == 2
