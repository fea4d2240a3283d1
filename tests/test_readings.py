"""Readings of the paper's model: loaded and checked key by key, scored by the reproduction rules,
equal to a direct computation of the problem file with the parameter changed; the K_T2 scan's
transitions; the side-by-side table in the report."""

from __future__ import annotations

import re

import numpy as np
import pytest

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map
from design.jobs.paper.readings import readings_section, readings_task
from problems.load import BUILTIN, load_problem, parse_problem
from tests.conftest import run_cli


def _with_kt2(case: str, value: float):
    """A case parsed from its file text with K_T2 replaced (and no readings): an independent
    route to the reading's plant."""
    text = BUILTIN[case].read_text()
    text, n = re.subn(r"K_T2 = 0\.045", f"K_T2 = {value!r}", text)
    assert n == 1
    return parse_problem(text.split("[readings]")[0], f"{case}_modified.toml")


def _bad(readings: str) -> str:
    """case_ii's text with its [readings] table replaced."""
    return BUILTIN["case_ii"].read_text().split("[readings]")[0] + "[readings]\n" + readings


# ------------------------------------------------------------------ loading


def test_readings_load_from_both_case_files():
    for case in ("case_i", "case_ii"):
        p = load_problem(case)
        r = p.readings["hub_constant"]
        assert r["changes"] == {"K_T2": 0.022} and "K_e" in r["why"]
        q = p.with_reading("hub_constant")
        assert q.parameters.K_T2 == 0.022 and q.parameters.K_T1 == 0.045
        assert "reading: hub_constant" in q.title and q.readings == {}
        assert p.parameters.K_T2 == 0.045  # the problem itself is unchanged
    swapped = load_problem("case_ii").with_reading("lines_swapped")
    assert swapped.lines == ((1, 3), (0, 2))
    assert swapped.parameters == load_problem("case_ii").parameters


@pytest.mark.parametrize(
    "table, field",
    [
        ('x = { K_T3 = 0.022, why = "w" }', "readings.x.K_T3"),
        ("x = { K_T2 = 0.022 }", "readings.x.why"),
        ('x = { K_T2 = 0.022, why = "" }', "readings.x.why"),
        ('x = { K_T2 = "a", why = "w" }', "readings.x.K_T2"),
        ('x = { K_T2 = -1.0, why = "w" }', "readings.x.K_T2"),
        ('x = { lines = [[0, 2]], why = "w" }', "readings.x.lines"),
        ('x = { lines = 3, why = "w" }', "readings.x.lines"),
        ('x = { why = "w" }', "readings.x"),
        ("x = 3", "readings.x"),
    ],
)
def test_bad_reading_keys_are_refused_naming_the_key(table, field):
    with pytest.raises(InputError) as exc:
        parse_problem(_bad(table + "\n"), "bad.toml")
    assert exc.value.field == field


def test_readings_on_a_matrix_plant_and_an_unknown_reading_are_refused():
    text = BUILTIN["case_ii"].read_text().split("[readings]")[0]
    p = parse_problem(text, "case_ii.toml")
    with pytest.raises(InputError, match="no such reading"):
        p.with_reading("hub_constant")
    raw = (
        "[system]\nA0 = [[-1.0]]\nA = [[[0.5]]]\n[analysis]\nbox = [[0.0, 1.0]]\n"
        '[readings]\nx = { K_T2 = 1.0, why = "w" }\n'
    )
    with pytest.raises(InputError) as exc:
        parse_problem(raw, "raw.toml")
    assert exc.value.field == "readings"


def test_the_command_line_refuses_a_bad_reading_in_one_line_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(_bad('x = { K_T3 = 0.022, why = "w" }\n'))
    code, out, err = run_cli("stability", str(path), "--at", "0.01,0.01")
    assert code == 2
    assert err.count("\n") == 1 and "readings.x.K_T3" in err


# ------------------------------------------------------------------ scoring


@pytest.fixture(scope="module")
def scored():
    """The printed model and the hub_constant reading scored by the same lean route (maps,
    certified roots at the points, schedules, twin runs)."""
    from design.execution.pool import Executor

    c1, c2 = load_problem("case_i"), load_problem("case_ii")
    tasks = [
        ("reading", c1, c2, "printed"),
        (
            "reading",
            c1.with_reading("hub_constant"),
            c2.with_reading("hub_constant"),
            "hub_constant",
        ),
    ]
    with Executor(workers=2) as ex:  # the two run side by side
        printed, hub = ex.map(readings_task, tasks, desc="readings")
    return {"printed": printed, "hub_constant": hub}


def _row(s, cid):
    return next(r for r in s["rows"] if r["id"] == cid)


def test_under_kt2_0022_p5_is_stable_and_the_count_differs(scored):
    hub, printed = scored["hub_constant"], scored["printed"]
    assert _row(hub, "p5_stable")["agree"] is True
    assert hub["numbers"]["re_sdom"]["case_ii P5"] < 0
    assert _row(printed, "p5_stable")["agree"] is False
    assert printed["numbers"]["re_sdom"]["case_ii P5"] > 0
    assert hub["agree"] != printed["agree"]
    assert hub["total"] == printed["total"] == 15
    assert hub["agree"] == sum(1 for r in hub["rows"] if r["agree"] is True)


def test_the_reading_equals_a_direct_computation_of_the_changed_file(scored):
    hub = scored["hub_constant"]["numbers"]
    for case, names in (("case_i", ("P2",)), ("case_ii", ("P3", "P4", "P5"))):
        direct = _with_kt2(case, 0.022)
        m = stability_map(direct.system, direct.box_list)
        assert hub["pockets"][case] == len(m.pockets)
        assert hub["stable_area"][case] == pytest.approx(m.stable_area, rel=1e-9)
        for name in names:
            r = rightmost_roots(direct.system, direct.points[name])
            # the same certified engine on the same matrices: agreement to Newton's tolerance
            assert hub["re_sdom"][f"{case} {name}"] == pytest.approx(
                float(r.dominant.real), abs=1e-9
            )


def test_the_printed_model_by_the_lean_route_matches_the_main_jobs_rules(scored):
    """The lean route (no dominant-root map) gives the printed model the verdicts the main job's
    reproduction table records (8 of 15, tests/test_main_job.py checks the job itself)."""
    assert scored["printed"]["agree"] == 8


def test_side_by_side_section_and_its_rendering(scored):
    from reports.render import render_html

    meta = {"hub_constant": load_problem("case_ii").readings["hub_constant"]}
    sec = readings_section(
        scored["printed"]["rows"], scored["printed"]["numbers"], [scored["hub_constant"]], meta
    )
    assert [c["key"] for c in sec["columns"]] == ["printed", "hub_constant"]
    assert [c["agree"] for c in sec["columns"]] == [
        scored["printed"]["agree"],
        scored["hub_constant"]["agree"],
    ]
    assert all(len(r["cells"]) == 2 for r in sec["rows"]) and len(sec["rows"]) == 15
    best = max(sec["columns"], key=lambda c: c["agree"])
    assert sec["closest"]["key"] == best["key"]
    html, _ = render_html({"title": "t", "readings": sec}, figures={})
    assert "Reading &#39;hub_constant&#39; (not the paper)" in html
    assert f"{scored['hub_constant']['agree']} of 15" in html


# ------------------------------------------------------------------ the K_T2 transitions


def test_p5_transition_is_where_the_certified_root_crosses():
    from design.studies.transitions import transitions

    tr = transitions(
        load_problem("case_ii"), "plant.K_T2", [0.03, 0.0325], points=("P5",), extend=0
    )
    (t,) = [t for t in tr["transitions"] if t["point"] == "P5"]
    assert t["what"] == "P5 turns unstable" and 0.03 < t["at"] < 0.0325
    below, above = _with_kt2("case_ii", t["at"] - 1e-5), _with_kt2("case_ii", t["at"] + 1e-5)
    p5 = below.points["P5"]
    assert float(rightmost_roots(below.system, p5).dominant.real) < 0
    assert float(rightmost_roots(above.system, p5).dominant.real) > 0
    assert np.isfinite(tr["rows"][0]["stable_area"])


def test_upper_pocket_split_is_bracketed_by_direct_maps():
    """The bisection's bracket: below it the upper stable region is part of the inherent delays'
    pocket, above it a pocket of its own (direct maps of the file with K_T2 changed)."""
    from design.studies.transitions import UPPER_BAND, upper_state, transitions

    tr = transitions(load_problem("case_ii"), "plant.K_T2", [0.02, 0.0225], points=(), extend=0)
    (t,) = tr["transitions"]
    assert (t["from"], t["to"]) == ("merged", "separate")
    assert 0.02 <= t["lo"] < t["hi"] <= 0.0225 and t["hi"] - t["lo"] <= tr["xtol"]
    for value, state in ((t["lo"], "merged"), (t["hi"], "separate")):
        direct = _with_kt2("case_ii", value)
        m = stability_map(direct.system, direct.box_list)
        assert upper_state(m, direct.inherent, UPPER_BAND)[0] == state
