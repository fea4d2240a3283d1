"""Acting on a design: ``--gain FILE`` on the commands, named points, readable tables."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctcr.argument import count_right_of
from ctcr.roots import rightmost_roots
from problems.load import load_problem
from tests.conftest import ROOT, run_cli

SERVO = ROOT / "problems" / "dc_servo.toml"


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """The DC servo's own design (its alpha search) written by ``design --json`` (one delay:
    its "area" is the stable length)."""
    d = tmp_path_factory.mktemp("gain")
    f = d / "design.json"
    code, _, err = run_cli("design", str(SERVO), "--store", str(d / "store"), "--json", str(f))
    assert code == 0, err
    res = json.loads(f.read_text())
    return d, f, res


def test_the_commands_act_on_the_designed_gain(designed):
    """stability, roots and simulate at the point ``design`` with ``--gain`` give what the
    design's own grade gives, and an independent count agrees."""
    d, f, res = designed
    K, tau = res["best"]["K"], res["best"]["schedule"]["tau"]
    code, out, err = run_cli("roots", str(SERVO), "--gain", str(f), "--at", "design", "--json")
    assert code == 0, err
    (pt,) = json.loads(out)["points"]
    assert pt["tau"] == tau
    # the design's certified Re s_dom, to the roots' polishing (1e-9)
    assert pt["roots"][0][0] == pytest.approx(res["best"]["scheduled_re_sdom"], abs=1e-9)
    # an independent route: the argument principle on the designed loop built here
    system = load_problem(SERVO).with_gain(np.array(K), 1.0).system
    re = pt["roots"][0][0]
    eps = 1e-6 * (1 + abs(re))
    assert count_right_of(system.A0, system.A, tau, re + eps) == 0
    assert count_right_of(system.A0, system.A, tau, re - eps) >= 1
    code, out, err = run_cli("stability", str(SERVO), "--gain", str(f), "--at", "design", "--json")
    assert code == 0, err
    assert json.loads(out)["points"][0]["verdict"] == "stable"
    js = d / "sim.json"
    code, _, err = run_cli(
        "simulate", str(SERVO), "--gain", str(f), "--at", "design", "--json", str(js)
    )
    assert code == 0, err
    sim = json.loads(js.read_text())
    assert sim["status"] != "diverged"
    # the gain really changed: the problem's own gain gives another rightmost root there
    own = rightmost_roots(load_problem(SERVO).system, tau, 2).dominant.real
    assert abs(own - re) > 1e-6


def test_map_schedule_whatif_and_plain_gain_files(designed):
    d, f, res = designed
    K = res["best"]["K"]
    plain = d / "plain.json"
    plain.write_text(json.dumps({"K": K}))
    for gain in (f, plain):
        code, out, err = run_cli("map", str(SERVO), "--gain", str(gain), "--json", "-")
        assert code == 0, err
        m = json.loads(out)
        assert m["stable_length"] == pytest.approx(res["best"]["stable_area"], rel=1e-12)
    code, out, err = run_cli("schedule", str(SERVO), "--gain", str(f))
    assert code == 0, err
    assert json.loads(out)["tau"] == res["best"]["schedule"]["tau"]
    js = d / "w.json"
    code, _, err = run_cli(
        "whatif", str(SERVO), "--gain", str(f), "--vary", "alpha=0.5:1:2", "--json", str(js)
    )
    assert code == 0, err
    row = json.loads(js.read_text())["rows"][1]  # alpha = 1: the designed gain itself
    assert row["value"] == 1.0
    assert row["scheduled_re_sdom"] == pytest.approx(res["best"]["scheduled_re_sdom"], abs=1e-9)


def test_tables_by_default_and_named_points():
    code, out, err = run_cli("stability", "case_ii", "--at", "P5", "--at", "0.02,0.01")
    assert code == 0, err
    lines = out.splitlines()
    assert "verdict" in lines[1] and "unstable roots" in lines[1]
    assert "0.01, 0.8" in out and "unstable" in out and "0.02, 0.01" in out
    code, out, err = run_cli("roots", "case_ii", "--at", "P2", "--count", "2")
    assert code == 0, err
    r = rightmost_roots(load_problem("case_ii").system, [0.005, 0.005], 2)
    assert f"{r.dominant.real:.10g}" in out and "certified" in out


@pytest.mark.parametrize(
    "content,why",
    [
        ('{"best": null, "status": "infeasible"}', "found no gain"),
        ('{"K": [[1, 2, 3]]}', "--gain"),
        ('{"K": [[1.0]], "tau": [0.1, 0.2]}', "--gain"),
        ("[1, 2]", "JSON object"),
        ("{not json", "not JSON"),
        ('{"K": NaN}', "not JSON"),
        ('{"other": 1}', "holds no gain"),
    ],
)
def test_bad_gain_files_are_one_line(tmp_path, content, why):
    f = tmp_path / "g.json"
    f.write_text(content)
    code, out, err = run_cli("stability", str(SERVO), "--gain", str(f), "--at", "0.01")
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "--gain" in err and why in err


def test_gain_refusals_of_the_commands(tmp_path):
    code, _, err = run_cli("stability", str(SERVO), "--gain", str(tmp_path), "--at", "0.01")
    assert code == 2 and "--gain" in err and "folder" in err
    code, _, err = run_cli("stability", "case_ii", "--at", "P9")
    assert code == 2 and "P9" in err and "P5" in err
    f = tmp_path / "g.json"
    f.write_text('{"K": [[1, 0, 0, 0], [0, 1, 0, 0]]}')
    code, _, err = run_cli("report", "--gain", str(f), "--out", str(tmp_path / "o"))
    assert code == 2 and "--gain" in err and not (tmp_path / "o").exists()
