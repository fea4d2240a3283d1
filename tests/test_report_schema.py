"""The report's input as typed sections: the same plain data back, the same checks and messages.

A real input is built by the code (the study of a fast problem, as ``delaysched report`` makes
it) and a hand-written one has every section, keys outside the schema and keys given as null.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import pytest

import reports
from reports import ReportError, ReportInput, render_html
from reports.schema import (
    CaseSection,
    DelayLines,
    ProblemSection,
    ReproductionRow,
    ScheduleEntry,
    Simulation,
)

ROOT = Path(__file__).resolve().parents[1]


def _full() -> dict:
    """Every section of the schema, some keys outside it and some given as null."""
    row = {
        "claim": "P1 stable",
        "paper": "stable",
        "computed": "stable (0 unstable roots)",
        "agree": None,
        "point": "P1",
        "case": "c",
        "tau": [0.1, 0.2],
        "flag": "kept",
    }
    return {
        "title": "Report",
        "summary": "What was found.\n\nSecond paragraph.",
        "problem": {
            "title": "Plant",
            "description": None,
            "source": "p.toml",
            "sha256": "ab",
            "parameters": {"m": {"value": 1.0, "unit": "kg"}, "k": 2},
            "state_names": ["x", "v"],
            "input_names": ["u"],
            "A": [[0.0, 1.0], [-2, -0.5]],
            "B": [[0.0], [1.0]],
            "lines": {"kind": "measurement", "names": ["t1", "t2"], "groups": [[0], [1]]},
            "box": [[0.0, 1.0], [0.0, 2.0]],
            "inherent": [0.1, 0.2],
            "sample_period": 0.01,
            "points": {"P1": [0.1, 0.2]},
            "note": "extra",
        },
        "design": {
            "method": "alpha scan",
            "chosen": "a",
            "candidates": [
                {"name": "a", "alpha": 0.5, "chosen": True, "grade": None},
                {"name": "b", "status": "infeasible", "score": 3},
            ],
            "notes": ["n"],
        },
        "cases": {
            "c": {
                "title": "Case",
                "alpha": 0.5,
                "K": [[1.0, 2.0]],
                "map": {
                    "pockets": [{"area": 0.1, "point": [0.1, 0.2]}],
                    "points": {"P1": {"tau": [0.1, 0.2], "unstable_roots": 0, "verdict": "stable"}},
                },
                "dominant": {"method": "m", "points": {}},
                "problem_sha256": "cd",
            }
        },
        "schedule": [
            {
                "case": "c",
                "inherent": [0.1, 0.2],
                "scheduled": [0.3, 0.2],
                "alternatives": [{"tau": [0.3, 0.3], "note": "x"}],
            }
        ],
        "simulations": [
            {
                "kind": "tracking",
                "title": "Tracking",
                "tau": [0.3, 0.2],
                "metrics": [{"name": "rms", "value": 0.1, "unit": "m"}],
            }
        ],
        "reproduction": [row],
        "reproduction_variants": [{"label": "v", "rows": [dict(row, agree=True)]}],
        "readings": None,
        "skipped": {"pareto": "no front"},
        "methods": [{"title": "t", "text": "x"}],
        "provenance": {
            "command": "delaysched report",
            "versions": {"numpy": "2"},
            "timings": {"map": 0.5},
            "host": "kept",
        },
        "extra_top": {"kept": [1, 2]},
    }


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """(result, figures) of the quick study of the two-mass spring, as the command makes it."""
    from design.jobs.study import run_study
    from problems.load import load_problem

    out = tmp_path_factory.mktemp("study") / "out"
    prob = load_problem(ROOT / "problems" / "two_mass_spring.toml")
    return run_study(prob, out, progress=lambda msg: None, workers=1, grid=12, quick=True)


def _same(d: dict):
    inp = ReportInput.from_dict(d)
    back = inp.to_dict()
    assert back == d
    assert json.dumps(back) == json.dumps(d)  # key order too
    return inp


def test_study_result_round_trips(study):
    result, figures = study
    inp = _same(result)
    assert isinstance(inp.problem, ProblemSection)
    assert inp.problem.title == result["problem"]["title"]
    assert all(isinstance(c, CaseSection) for c in inp.cases.values())
    assert all(isinstance(s, ScheduleEntry) for s in inp.schedules)
    assert all(isinstance(s, Simulation) for s in inp.simulations or [])
    assert inp.provenance.command == result["provenance"]["command"]
    # The report of the typed input is the report of the dict.
    assert render_html(inp, figures)[0] == render_html(result, figures)[0]


def test_full_input_round_trips_with_extra_and_null_keys():
    d = _full()
    inp = _same(d)
    assert inp.problem.lines == DelayLines(
        groups=[[0], [1]], kind="measurement", names=["t1", "t2"]
    )
    assert inp.problem.extra == {"note": "extra"} and inp.problem.description is None
    assert "description" in inp.problem.to_dict()  # given as null: kept
    assert inp.design.candidates[1].extra == {"score": 3}
    assert inp.reproduction[0].agree is None and inp.reproduction[0].extra == {"flag": "kept"}
    assert inp.reproduction_variants[0].rows[0].agree is True
    assert inp.extra == {"extra_top": {"kept": [1, 2]}}
    # to_dict is plain data, not the input's own containers
    back = inp.to_dict()
    back["problem"]["A"][0][0] = 99.0
    assert d["problem"]["A"][0][0] == 0.0


def test_one_schedule_stays_one():
    d = {"schedule": {"case": "c", "scheduled": [0.2]}}
    inp = _same(d)
    assert isinstance(inp.schedule, ScheduleEntry) and inp.schedules == [inp.schedule]
    assert _same({"schedule": []}).schedules == []


def test_absent_sections_are_none():
    inp = _same({"problem": {"title": "p"}})
    assert inp.design is None and inp.cases is None and inp.schedule is None
    assert inp.schedules == [] and inp.provenance is None and inp.readings is None
    assert inp.problem.lines is None and inp.problem.A is None


def test_input_made_in_code():
    inp = ReportInput(
        problem=ProblemSection(title="Small", A=[[0.0, 1.0], [-1.0, -0.5]]),
        reproduction=[ReproductionRow(claim="c", paper="p", computed="c", agree=None)],
    )
    assert inp.to_dict() == {
        "problem": {"title": "Small", "A": [[0.0, 1.0], [-1.0, -0.5]]},
        "reproduction": [{"claim": "c", "paper": "p", "computed": "c", "agree": None}],
    }
    html, info = render_html(inp, figures={})
    # the reproduction of a paper is the appendix, after the main body
    assert info["sections"] == ["problem", "methods", "reproduction"]
    assert html == render_html(inp.to_dict(), figures={})[0]
    # A field set after from_dict is written too, after the keys the input gave.
    later = dataclasses.replace(ReportInput.from_dict({"title": "t"}), summary="s")
    assert later.to_dict() == {"title": "t", "summary": "s"}
    # A typed input is checked like its plain data.
    with pytest.raises(ReportError, match=r"^result\.problem\.A\[1\]: has 1 entries"):
        render_html(ReportInput(problem=ProblemSection(title="x", A=[[1.0, 2.0], [3.0]])), {})


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda r: r.update(problem={"title": None}), "result.problem.title: is required"),
        (lambda r: r.update(problem=[1]), "result.problem: must be dict, got list"),
        (
            lambda r: r["problem"].update(A=[[1.0, 2.0], [3.0]]),
            "result.problem.A[1]: has 1 entries, row 0 has 2",
        ),
        (
            lambda r: r["problem"].update(B=[[1.0], [True]]),
            "result.problem.B[1][0]: must be a number, got True",
        ),
        (lambda r: r["problem"].update(B=[]), "result.problem.B: must be a non-empty list of rows"),
        (lambda r: r["problem"]["lines"].pop("groups"), "result.problem.lines.groups: is required"),
        (
            lambda r: r["problem"]["lines"].update(names=["a"]),
            "result.problem.lines.names: has 1 names for 2 delay groups",
        ),
        (
            lambda r: r["design"]["candidates"].append("c"),
            "result.design.candidates[2]: must be a dict",
        ),
        (
            lambda r: r["design"]["candidates"][1].update(name=7),
            "result.design.candidates[1].name: must be str, got int",
        ),
        (lambda r: r["cases"].update(d=3), "result.cases.d: must be a dict"),
        (lambda r: r["cases"]["c"].update(map=[1]), "result.cases.c.map: must be dict, got list"),
        (lambda r: r.update(schedule="soon"), "result.schedule: must be a dict or a list of dicts"),
        (lambda r: r.update(schedule=[{}, 2]), "result.schedule[1]: must be a dict"),
        (
            lambda r: r["simulations"][0].update(kind="step"),
            "result.simulations[0].kind: must be 'tracking' or 'disturbance', got 'step'",
        ),
        (lambda r: r["simulations"][0].pop("title"), "result.simulations[0].title: is required"),
        (
            lambda r: r["reproduction"][0].pop("agree"),
            "result.reproduction[0].agree: is required (true, false or null)",
        ),
        (
            lambda r: r["reproduction"][0].update(agree="yes"),
            "result.reproduction[0].agree: must be true, false or null, got 'yes'",
        ),
        (
            lambda r: r["reproduction_variants"][0]["rows"][0].pop("computed"),
            "result.reproduction_variants[0].rows[0].computed: is required",
        ),
        (
            lambda r: r["reproduction_variants"][0].pop("rows"),
            "result.reproduction_variants[0].rows: is required",
        ),
        (lambda r: r.update(provenance="now"), "result.provenance: must be dict, got str"),
        (lambda r: r["skipped"].update(maps=1), "result.skipped.maps: must be text, got int"),
    ],
)
def test_bad_input_names_the_field_and_value(mutate, message):
    r = copy.deepcopy(_full())
    mutate(r)
    with pytest.raises(ReportError) as exc:
        ReportInput.from_dict(r)
    assert str(exc.value) == message and "\n" not in str(exc.value)
    with pytest.raises(ReportError) as again:  # the report refuses it with the same words
        render_html(r, figures={})
    assert str(again.value) == message


def test_not_a_dict_or_not_json():
    with pytest.raises(ReportError, match=r"^result: must be a dict, got list$"):
        ReportInput.from_dict([])
    with pytest.raises(ReportError, match=r"^result: is not plain JSON data \(Out of range"):
        ReportInput.from_dict({"problem": {"title": "p", "sample_period": float("nan")}})


def test_package_exports():
    for name in reports.__all__:
        assert getattr(reports, name) is not None, name
    from reports.figures import stability_map_figure
    from reports.render import write_report

    assert reports.stability_map_figure is stability_map_figure
    assert reports.write_report is write_report
