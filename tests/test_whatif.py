"""``delaysched whatif``: one row per value, agreement with a direct grade, the alpha trend of the
paper's case II, the store reused on a rerun, the figure, and one-line errors on bad input."""

import json

import numpy as np
import pytest

from tests.conftest import run_cli

ROW_KEYS = {
    "value",
    "K",
    "status",
    "pockets",
    "stable_area",
    "pocket_areas",
    "schedulable",
    "scheduled_tau",
    "scheduled_re_sdom",
    "boundary_distance",
    "inherent_verdict",
    "inherent_re_sdom",
    "tracking_rms",
    "gain_norm",
    "violations",
    "feasible",
    "score",
    "key",
    "points",
}
TOP_KEYS = {
    "problem",
    "problem_sha256",
    "name",
    "kind",
    "entry",
    "current",
    "values",
    "settings",
    "rows",
    "computed",
    "reused",
    "seconds",
}
ALPHAS = "alpha=0.05:0.2:4"  # 0.05, 0.1, 0.15, 0.2: holds case II's own alpha = 0.1


@pytest.fixture(scope="module")
def alpha_study(tmp_path_factory):
    d = tmp_path_factory.mktemp("whatif")
    out, png, store = d / "w.json", d / "w.png", d / "store"
    code, stdout, err = run_cli(
        "whatif",
        "case_ii",
        "--vary",
        ALPHAS,
        "--workers",
        "2",
        "--store",
        str(store),
        "--json",
        str(out),
        "--png",
        str(png),
    )
    assert code == 0, err
    return {"data": json.loads(out.read_text()), "png": png, "store": store, "stdout": stdout}


def test_json_has_one_row_per_value_with_the_documented_keys(alpha_study, case_ii):
    d = alpha_study["data"]
    assert set(d) == TOP_KEYS
    assert d["name"] == "alpha" and d["kind"] == "alpha" and d["entry"] is None
    assert d["current"] == pytest.approx(0.1, abs=1e-15)
    assert d["values"] == pytest.approx(list(np.linspace(0.05, 0.2, 4)), abs=1e-15)
    assert len(d["rows"]) == 4 and d["computed"] == 4 and d["reused"] == 0
    for row, a in zip(d["rows"], d["values"]):
        assert set(row) == ROW_KEYS
        assert row["value"] == a
        np.testing.assert_allclose(row["K"], a * case_ii.K0, rtol=0, atol=1e-14)
        assert row["stable_area"] == pytest.approx(sum(row["pocket_areas"]), abs=1e-12)
        assert row["pockets"] == len(row["pocket_areas"])
        assert row["status"] in ("feasible", "infeasible", "unschedulable")
        assert (row["status"] == "feasible") == row["feasible"]
        assert (row["scheduled_re_sdom"] is None) == (not row["schedulable"])
    assert len(alpha_study["stdout"].strip().splitlines()) == 1 + 4  # header and 4 rows


def test_row_at_the_problems_own_alpha_equals_a_direct_grade(alpha_study, case_ii):
    from design.grading.grader import grade
    from design.search.spec import parse_design

    rows = alpha_study["data"]["rows"]
    row = min(rows, key=lambda r: abs(r["value"] - case_ii.alpha))
    assert row["value"] == pytest.approx(case_ii.alpha, abs=1e-15)
    g = grade(case_ii, case_ii.K, parse_design(case_ii).grading_settings(), "direct")
    assert row["pockets"] == g.pockets
    assert row["stable_area"] == pytest.approx(g.stable_area, abs=1e-12)
    np.testing.assert_allclose(row["pocket_areas"], g.pocket_areas, rtol=0, atol=1e-12)
    assert row["scheduled_tau"] == pytest.approx(g.schedule["tau"], abs=1e-12)
    assert row["scheduled_re_sdom"] == pytest.approx(g.scheduled_re_sdom, abs=1e-9)
    assert row["feasible"] == g.feasible


def test_case_ii_stable_area_shrinks_as_alpha_grows(alpha_study):
    # The paper (section III, step iii) shrinks K by alpha to enlarge the pockets; case II's
    # alpha = 0.1 map has two pockets (Fig. 4).
    rows = {round(r["value"], 12): r for r in alpha_study["data"]["rows"]}
    a05, a10, a20 = rows[0.05], rows[0.1], rows[0.2]
    assert a05["stable_area"] > a10["stable_area"] > a20["stable_area"] > 0
    assert a10["pockets"] == 2


def test_rerun_reuses_the_store(alpha_study):
    code, out, err = run_cli(
        "whatif",
        "case_ii",
        "--vary",
        ALPHAS,
        "--workers",
        "1",
        "--store",
        str(alpha_study["store"]),
        "--json",
        "-",
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["computed"] == 0 and d["reused"] == 4
    assert [r["stable_area"] for r in d["rows"]] == [
        r["stable_area"] for r in alpha_study["data"]["rows"]
    ]


def test_png_is_written_and_not_blank(alpha_study):
    import matplotlib.image as mpimg

    png = alpha_study["png"]
    assert png.stat().st_size > 10_000
    img = mpimg.imread(png)[..., :3]
    dark = (img.mean(axis=2) < 0.5).mean()
    assert 0.005 < dark < 0.5  # axes, text and markers, not a flat image
    assert not list(png.parent.glob(".w.png.*"))  # no temporary left by the atomic write


def test_vary_one_entry_of_k(tmp_path, case_ii):
    # The entry is of the gain in use, K = alpha K0 (case II: alpha = 0.1, so K[1,1] = 8.5).
    code, out, err = run_cli(
        "whatif",
        "case_ii",
        "--vary",
        "K[1, 1]=8:9:3",
        "--workers",
        "2",
        "--store",
        str(tmp_path / "store"),
        "--json",
        "-",
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["name"] == "K[1,1]" and d["kind"] == "entry" and d["entry"] == [1, 1]
    assert d["current"] == pytest.approx(8.5, abs=1e-14)
    assert d["values"] == [8.0, 8.5, 9.0]
    for row in d["rows"]:
        K = np.array(case_ii.K, float)
        K[1, 1] = row["value"]
        assert row["K"] == K.tolist()
    assert len({r["key"] for r in d["rows"]}) == 3
    assert all(r["pockets"] >= 1 and r["schedulable"] for r in d["rows"])


RAW = """
[system]
A0 = [[0.3]]
A = [ [[-1.0]], [[-0.8]] ]
[analysis]
box = [[0.0, 8.0], [0.0, 8.0]]
"""


@pytest.mark.parametrize(
    "vary, extra, field, words",
    [
        ("K1,1=1:2:3", (), "--vary", "alpha or K[row,col]"),
        ("gain=1:2:3", (), "--vary", "alpha or K[row,col]"),
        ("alpha:0.1:0.2:3", (), "--vary", "NAME=START:STOP:STEPS"),
        ("K[2,0]=1:2:3", (), "--vary", "outside K (2x4"),
        ("K[0,4]=1:2:3", (), "--vary", "outside K (2x4"),
        ("K[-1,0]=1:2:3", (), "--vary", "outside K (2x4"),
        ("alpha=0.1:0.2:1", (), "--vary", "STEPS must be at least 2"),
        ("alpha=0.1:0.2:2.5", (), "--vary", "STEPS must be a whole number"),
        ("alpha=0.1:0.2", (), "--vary", "START:STOP:STEPS"),
        ("alpha=0.2:0.1:3", (), "--vary", "START must be below STOP"),
        ("alpha=nan:0.2:3", (), "--vary", "finite"),
        ("K[0,0]=1:inf:3", (), "--vary", "finite"),
        ("alpha=x:0.2:3", (), "--vary", "must be numbers"),
        ("alpha=-0.1:0.2:3", (), "--vary", "alpha must be positive"),
        ("alpha=0:0.2:3", (), "--vary", "alpha must be positive"),
        ("alpha=0.05:0.2:3", ("--workers", "0"), "--workers", "at least 1"),
        ("alpha=0.05:0.2:3", ("--png", "{d}/w.jpg"), "--png", ".png or .svg"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, vary, extra, field, words):
    extra = [e.format(d=tmp_path) for e in extra]
    if "--png" not in extra:
        extra += ["--png", str(tmp_path / "w.png")]
    code, out, err = run_cli(
        "whatif",
        "case_ii",
        "--vary",
        vary,
        "--json",
        str(tmp_path / "w.json"),
        "--store",
        str(tmp_path / "store"),
        *extra,
    )
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("delaysched: error: ")
    assert field in err and words in err
    assert list(tmp_path.iterdir()) == []  # no JSON, no figure, not even the store


def test_raw_form_problem_has_no_gain_to_vary(tmp_path):
    p = tmp_path / "raw.toml"
    p.write_text(RAW)
    code, out, err = run_cli(
        "whatif",
        str(p),
        "--vary",
        "alpha=0.1:0.2:2",
        "--json",
        str(tmp_path / "w.json"),
        "--store",
        str(tmp_path / "s"),
    )
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert "--vary" in err and "raw-form problem has no gain K" in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["raw.toml"]


def test_library_entry_checks_its_values(case_ii):
    from ctcr.errors import InputError
    from design.studies.whatif import whatif

    class NoWork:  # whatif must refuse before grading
        computed = reused = 0

        def map(self, tasks, keys):
            raise AssertionError("graded despite bad input")

    # the library names its own arguments (the command line names --vary, tested above)
    for name, values, words, field in (
        ("alpha", [0.1, float("nan")], "finite", "values"),
        ("alpha", [0.1, -1.0], "positive", "values"),
        ("K[0,0]", [], "at least one value", "values"),
        ("K[9,0]", [1.0], "outside K", "name"),
    ):
        with pytest.raises(InputError, match=words) as exc:
            whatif(case_ii, name, values, NoWork())
        assert exc.value.field == field
