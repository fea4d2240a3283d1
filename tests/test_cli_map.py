"""The map and stability commands: documented JSON, figures, and one-line errors on bad input."""

import json

import pytest

from tests.conftest import run_cli

RAW = """
[system]
A0 = {A0}
A = {A}
[analysis]
box = {box}
"""


def raw(
    tmp_path, A0="[[0.3]]", A="[ [[-1.0]], [[-0.8]] ]", box="[[0.0, 8.0], [0.0, 8.0]]", extra=""
):
    p = tmp_path / "p.toml"
    p.write_text(RAW.format(A0=A0, A=A, box=box) + extra)
    return str(p)


def test_map_json_has_the_documented_keys(tmp_path):
    out = tmp_path / "m.json"
    png = tmp_path / "m.png"
    code, _, err = run_cli("map", "case_ii", "--json", str(out), "--png", str(png))
    assert code == 0, err
    d = json.loads(out.read_text())
    for key in ("box", "curves", "pockets", "stable_area", "unstable_roots_at_origin"):
        assert key in d
    assert d["box"] == [[0.0, 0.3], [0.0, 1.5]]
    c = d["curves"][0]
    assert len(c["points"]) == len(c["omega"]) and len(c["points"][0]) == 2
    assert all(w > 0 for cv in d["curves"] for w in cv["omega"])
    assert len(d["pockets"]) == 2
    assert d["stable_area"] == pytest.approx(sum(p["area"] for p in d["pockets"]))
    assert png.stat().st_size > 10_000


def test_map_box_override(tmp_path):
    code, out, err = run_cli("map", "case_ii", "--box", "0,0.1,0,0.2", "--json", "-")
    assert code == 0, err
    d = json.loads(out)
    assert d["box"] == [[0.0, 0.1], [0.0, 0.2]]
    assert all(
        0 <= x <= 0.1 + 1e-12 and 0 <= y <= 0.2 + 1e-12 for c in d["curves"] for x, y in c["points"]
    )


def test_one_delay_problem_reports_crossings_and_intervals(tmp_path):
    p = raw(tmp_path, A0="[[0.0]]", A="[ [[-1.0]] ]", box="[[0.0, 10.0]]")
    code, out, err = run_cli("map", p, "--json", "-")
    assert code == 0, err
    d = json.loads(out)
    assert d["crossings"][0]["tau"] == pytest.approx(1.5707963267948966, abs=1e-12)
    assert d["crossings"][0]["omega"] == pytest.approx(1.0, abs=1e-12)
    assert d["crossings"][0]["direction"] == 1
    assert d["stable_intervals"] == [[0.0, pytest.approx(1.5707963267948966, abs=1e-12)]]
    code, out, err = run_cli("stability", p, "--at", "1.0", "--at", "2.0", "--json")
    assert code == 0, err
    verdicts = [q["verdict"] for q in json.loads(out)["points"]]
    assert verdicts == ["stable", "unstable"]


def test_stability_points(tmp_path):
    code, out, err = run_cli(
        "stability", "case_ii", "--at", "0.02,0.01", "--at", "0.03,0.5", "--at", "0.1,1.0", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    assert [q["verdict"] for q in d["points"]] == ["stable", "unstable", "stable"]
    assert d["points"][1]["unstable_roots"] == 2
    assert d["points"][0]["tau"] == [0.02, 0.01]


BAD = [
    (dict(A0="[[1.0, 2.0]]"), "system.A0"),  # not square
    (dict(A="[ [[1.0, 0.0], [0.0, 1.0]], [[1.0]] ]"), "system.A[0]"),  # mismatched
    (dict(A0="[[nan]]"), "system.A0"),  # NaN
    (dict(A="[ [[inf]], [[1.0]] ]"), "system.A[0]"),  # infinite
    (dict(box="[[0.0, 1.0], [-1.0, 1.0]]"), "analysis.box"),  # negative delay
    (dict(box="[[2.0, 1.0], [0.0, 1.0]]"), "analysis.box"),  # min above max
    (dict(extra="colour = 3\n"), "analysis.colour"),  # unknown key
    (
        dict(A="[ [[-1.0]], [[-0.5]], [[-0.2]] ]", box="[[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]"),
        "delays",
    ),  # three delays
]


@pytest.mark.parametrize("kw,field", BAD)
def test_bad_input_is_one_line_naming_the_field(tmp_path, kw, field):
    p = raw(tmp_path, **kw)
    out = tmp_path / "out.json"
    png = tmp_path / "out.png"
    code, stdout, err = run_cli("map", p, "--json", str(out), "--png", str(png))
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert field in err
    assert not out.exists() and not png.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / "p.toml"]


@pytest.mark.parametrize(
    "args,field",
    [
        (("--at", "0.1,-0.2"), "--at"),
        (("--at", "0.1"), "--at"),
        (("--at", "0.1,nan"), "--at"),
    ],
)
def test_bad_points(args, field):
    code, _, err = run_cli("stability", "case_ii", *args)
    assert code == 2 and err.count("\n") == 1 and field in err


def test_bad_box_override():
    code, _, err = run_cli("map", "case_ii", "--box", "0.2,0.1,0,1", "--json", "-")
    assert code == 2 and "box" in err and err.count("\n") == 1


def test_missing_problem_file():
    code, _, err = run_cli("map", "no/such/problem.toml")
    assert code == 2 and "problem" in err and err.count("\n") == 1
