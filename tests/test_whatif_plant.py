"""What-if on the plant's parameters: each row equals a direct map and root computation of the
problem written with that parameter, a grid of two parameters, and one-line errors."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map
from design.execution.pool import CandidateStore, Executor
from design.studies.whatif import whatif, whatif_grid
from problems.load import BUILTIN, load_problem, parse_problem
from tests.conftest import run_cli

K_T2 = (0.015, 0.022, 0.05)


def _case_ii_with(K_T2: float):
    """Case II parsed from its file text with K_T2 replaced: an independent route to the plant."""
    text = BUILTIN["case_ii"].read_text()
    text, n = re.subn(r"K_T2 = [0-9.]+", f"K_T2 = {K_T2!r}", text, count=1)  # [plant]
    assert n == 1
    return parse_problem(text, "case_ii_modified.toml")


@pytest.fixture(scope="module")
def kt2_study(tmp_path_factory):
    prob = load_problem("case_ii")
    store = CandidateStore(tmp_path_factory.mktemp("store"))
    with Executor(store, workers=2) as ex:
        return whatif(prob, "plant.K_T2", K_T2, ex)


def test_rows_equal_a_direct_computation_of_the_modified_problem(kt2_study):
    assert kt2_study.kind == "parameter" and kt2_study.entry == "K_T2"
    assert kt2_study.current == 0.045
    for v, row in zip(K_T2, kt2_study.rows):
        direct = _case_ii_with(v)
        m = stability_map(direct.system, direct.box_list)
        assert row.pockets == len(m.pockets)
        assert row.stable_area == pytest.approx(m.stable_area, rel=1e-9, abs=1e-12)
        for name in ("P3", "P5", "P7"):
            r = rightmost_roots(direct.system, direct.points[name])
            assert row.points[name]["re_sdom"] == pytest.approx(float(r.dominant.real), abs=1e-9)
            assert row.points[name]["verdict"] == m.query(direct.points[name]).verdict


def test_the_second_reading_makes_p5_stable(kt2_study):
    """K_T2 = 0.022 (the table's 'K_e' read as the hub motor's constant) stabilises P5, which
    the printed K_T2 = 0.045 leaves unstable (computed here, not assumed: both directions)."""
    by = {row.value: row for row in kt2_study.rows}
    assert by[0.022].points["P5"]["verdict"] == "stable"
    direct = _case_ii_with(0.045)
    assert float(rightmost_roots(direct.system, direct.points["P5"]).dominant.real) > 0


def test_grid_of_two_parameters_and_its_heat_map(tmp_path):
    out, png = tmp_path / "g.json", tmp_path / "g.png"
    code, stdout, err = run_cli(
        "whatif",
        "case_ii",
        "--vary",
        "plant.K_T2=0.02:0.045:2",
        "--vary",
        "alpha=0.08:0.1:2",
        "--workers",
        "2",
        "--store",
        str(tmp_path / "store"),
        "--json",
        str(out),
        "--png",
        str(png),
    )
    assert code == 0, err
    data = json.loads(out.read_text())
    assert data["names"] == ["plant.K_T2", "alpha"] and len(data["rows"]) == 4
    assert [r["value"] for r in data["rows"]] == [
        [0.02, 0.08],
        [0.02, 0.1],
        [0.045, 0.08],
        [0.045, 0.1],
    ]
    assert png.stat().st_size > 1000
    # the (0.045, 0.1) cell is case II itself
    case = load_problem("case_ii")
    m = stability_map(case.system, case.box_list)
    assert data["rows"][3]["stable_area"] == pytest.approx(m.stable_area, rel=1e-9)


MATRIX = """
[plant]
A = [[0.0, 1.0], [-2.0, -0.3]]
B = [[0.0], [1.0]]
[controller]
K = [[1.0, 0.8]]
[delays]
kind = "measurement"
lines = [[0], [1]]
inherent = [0.01, 0.01]
sample_period = 0.01
[analysis]
box = [[0.0, 2.0], [0.0, 2.0]]
points = { a = [0.1, 0.1] }
"""


def test_matrix_plant_entry(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(MATRIX)
    prob = load_problem(f)
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        res = whatif(prob, "plant.A[1,0]", [-3.0, -1.0], ex)
    for v, row in zip((-3.0, -1.0), res.rows):
        direct = load_problem(f).with_plant(A=np.array([[0.0, 1.0], [v, -0.3]]))
        m = stability_map(direct.system, direct.box_list)
        assert row.stable_area == pytest.approx(m.stable_area, rel=1e-9, abs=1e-12)
        assert row.points["a"]["verdict"] == m.query((0.1, 0.1)).verdict


@pytest.mark.parametrize(
    "vary, says",
    [
        ("plant.K_X=1:2:2", "unknown plant parameter"),
        ("plant.A[0,0]=1:2:2", "is a model"),
        ("plant.K_T2=-0.01:0.02:2", "must be positive"),
    ],
)
def test_bad_plant_parameters(vary, says):
    code, out, err = run_cli("whatif", "case_ii", "--vary", vary)
    assert code == 2 and err.count("\n") == 1 and says in err


def test_grid_needs_two_different_parameters(tmp_path):
    prob = load_problem("case_ii")
    with Executor(None, workers=1) as ex:
        with pytest.raises(Exception, match="must differ"):
            whatif_grid(prob, ("alpha", [0.1]), ("alpha", [0.2]), ex)
