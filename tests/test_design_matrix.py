"""Every search kind on one, two and three delays, from a problem file and from the Python API.

For each pair that is defined, a small design runs from the Python API (``design.design``) and
from the command line on the same problem file, into one candidate store: the command line must
give the same best candidate (it reuses the stored grades); ``report`` and ``whatif`` then run
from the same file on the same store (the report's chosen candidate is the design's, its HTML
opened in Chromium and its PDF read back). The best gain is then re-checked by
routes that share nothing with the search: the exact CTCR map where one exists (one or two
delays) and the argument-principle count of roots right of the axis and right of the candidate's
Re s_dom (any number of delays). Where a pair is not defined (the stable area of three delays) the
refusal is one line naming the field.

The plants are not the cart-pendulum (the paper's plant has its own tests, test_design.py and
test_synthesis_modes.py): the DC servo (one delay), the magnetic levitation (two) and the
quarter-car on three sensor buses (three). The searches are kept small (two starts, three alpha
values, a budget of four); the three-delay plant is scheduled with no jitter margin, since its
margin test grades every point of the jitter cube by certified roots.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ctcr.argument import count_right_of
from ctcr.stability_map import stability_map
from design import Abscissa, Alpha, Area, Front, Given, Joint, design
from design.execution import CandidateStore, Executor
from problems.load import load_problem
from tests.conftest import run_cli
from tests.test_pdf_layout import assert_layout
from tests.test_report import CHROMIUM, Chromium

ROOT = Path(__file__).resolve().parents[1] / "problems"

PLANTS = {1: "dc_servo.toml", 2: "maglev.toml", 3: "quarter_car_three_buses.toml"}

#: the [design.search] table of each kind in the matrix (small budgets)
SEARCH = {
    "alpha": 'kind = "alpha"\nalpha_range = [0.7, 1.0]\nalpha_grid = 3\nrefine = 0',
    "structured": 'kind = "structured"\nmethod = "evolution"\nbudget = 4\ncasadi = false',
    "abscissa": 'kind = "abscissa"\nstarts = 2',
    "joint": 'kind = "joint"\nstarts = 2\nalternations = 1',
    "front": 'kind = "front"\nradii = [0.2, 0.5]',
    "none": 'kind = "none"',
}

#: the strategy object the API passes for each kind (the same settings as SEARCH)
API = {
    "alpha": Alpha(alpha_range=(0.7, 1.0), alpha_grid=3, refine=0),
    "structured": Area(method="evolution", budget=4, casadi=False),
    "abscissa": Abscissa(starts=2),
    "joint": Joint(starts=2, alternations=1),
    "front": Front(radii=(0.2, 0.5)),
    "none": Given(),
}


def problem_file(tmp_path, delays: int, kind: str, choose: str | None = None) -> Path:
    """The plant's file with its [design] replaced by the matrix's: the search of ``kind``, no
    constraints (so that every mode can succeed), margin 0 for three delays."""
    text = (ROOT / PLANTS[delays]).read_text()
    text = text[: text.index("[design]")]
    if choose is None:
        choose = "re_sdom" if delays == 3 else "objective"
    text += f'[design]\nchoose = "{choose}"\n[design.search]\n{SEARCH[kind]}\n'
    if delays == 3:
        text += "[design.schedule]\nmargin_samples = 0\n"
    f = tmp_path / f"{kind}_{delays}.toml"
    f.write_text(text)
    return f


def recheck(problem, best):
    """The best candidate re-checked by the exact map and the argument principle."""
    K, tau = np.array(best.K), np.array(best.tau)
    system = problem.with_gain(K, 1.0).system
    if system.m <= 2:
        v = stability_map(system, problem.box_list).query(tau)
        assert v.verdict == "stable" and v.unstable_roots == 0
    re = best.scheduled_re_sdom
    assert re < 0 and best.roots["certified"]
    # No root right of the axis, none right of Re s_dom + eps and some right of Re s_dom - eps:
    # eps = 1e-6 (1 + |Re s_dom|), far above the polished roots' error (~1e-12, ~1e-9 in a tied
    # cluster) and far below any difference that matters to a design.
    eps = 1e-6 * (1 + abs(re))
    s = complex(*best.roots["s_dom"])
    hints = np.array([s, s.conjugate()])
    assert count_right_of(system.A0, system.A, tau, 0.0, hints=hints) == 0
    assert count_right_of(system.A0, system.A, tau, re + eps, hints=hints) == 0
    assert count_right_of(system.A0, system.A, tau, re - eps, hints=hints) >= 1


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium for the reports, or None where it is not installed (the browser
    checks are then left out, the rest of each test kept)."""
    if CHROMIUM is None:
        yield None
        return
    b = Chromium(CHROMIUM)
    yield b
    b.close()


def report_and_whatif(f, store, out, browser, kind):
    """``report`` and ``whatif`` from the problem file on the design's store: the report's
    chosen candidate is the design's (its grades reused), its HTML loads in Chromium with
    every figure drawn and no error, its PDF opens with the recommendation on page 1 and the
    layout rules held; the what-if grades the gain at two alphas."""
    import pypdfium2 as pdfium

    code, _, err = run_cli(
        "report", str(f), "--store", str(store), "--out", str(out), "--grid", "10", "--workers", "1"
    )
    assert code == 0, err
    res = json.loads((out / "result.json").read_text())
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    first = " ".join(pdf[0].get_textpage().get_text_range().split())
    assert " ".join(res["recommendation"]["headline"].split()) in first
    assert_layout(out / "report.pdf")
    if browser is not None:
        page = browser.inspect(out / "report.html")
        assert page["errors"] == [] and page["requests"] == []
        assert page["images"] and all(
            im["complete"] and im["w"] > 0 and im["h"] > 0 for im in page["images"]
        )
        assert "design" in page["ids"]
    js = out / "whatif.json"
    code, _, err = run_cli(
        "whatif", str(f), "--vary", "alpha=0.9:1:2", "--store", str(store), "--json", str(js)
    )
    assert code == 0, err
    rows = json.loads(js.read_text())["rows"]
    assert [r["value"] for r in rows] == [0.9, 1.0]
    return res


DEFINED = [
    (kind, m)
    for kind in SEARCH
    for m in (1, 2, 3)
    if not (kind == "structured" and m == 3)  # no stable area without an exact map
]


@pytest.mark.parametrize("kind,delays", DEFINED)
def test_every_search_runs_from_a_file_and_from_the_api(tmp_path, kind, delays, browser):
    f = problem_file(tmp_path, delays, kind)
    p = load_problem(str(f))
    store = tmp_path / "store"
    with Executor(CandidateStore(store), workers=1) as ex:
        r = design(p, API[kind], executor=ex)
    assert r.status == "ok", (r.status, [(c.label, c.status, c.reason) for c in r.candidates])
    best = r.best
    assert best.feasible and best.mode == ("given" if kind == "none" else API[kind].kind)
    assert all(c.provenance.get("mode") == best.mode for c in r.candidates)
    assert len(best.tau) == delays == p.system.m
    recheck(p, best)
    # the same design from the problem file through the command line, reusing the store
    out = tmp_path / "d.json"
    code, stdout, err = run_cli("design", str(f), "--store", str(store), "--json", str(out))
    assert code == 0, err
    d = json.loads(out.read_text())
    assert d["status"] == "ok" and d["reused"] >= 1
    assert d["best"]["K"] == best.K and d["best"]["schedule"]["tau"] == list(best.tau)
    assert d["best"]["scheduled_re_sdom"] == best.scheduled_re_sdom
    assert "best:" in stdout and best.label in stdout
    # the report and the what-if of the same file, on the same store
    res = report_and_whatif(f, store, tmp_path / "report", browser, kind)
    assert res["design"]["chosen_key"] == best.key


def test_three_delays_refuse_the_stable_area_in_one_line(tmp_path):
    for kind, choose in (("structured", "re_sdom"), ("alpha", "objective")):
        f = problem_file(tmp_path, 3, kind, choose=choose)
        code, stdout, err = run_cli("design", str(f), "--json", str(tmp_path / "x.json"))
        assert code == 2 and stdout == "" and err.count("\n") == 1
        assert "design.search.kind" in err and "not defined for 3 delays" in err
        assert not (tmp_path / "x.json").exists()


def test_a_setting_of_another_search_is_refused_naming_it(tmp_path):
    f = problem_file(tmp_path, 1, "abscissa")
    f.write_text(f.read_text().replace("starts = 2", "starts = 2\nalpha_grid = 3"))
    code, _, err = run_cli("design", str(f))
    assert code == 2 and err.count("\n") == 1
    assert "design.search.alpha_grid" in err and "abscissa" in err


def test_an_abscissa_over_several_points_is_graded_at_each(tmp_path):
    """The gain minimises the largest Re s_dom over two points of the maglev's box: it is graded
    at both (a design only if feasible at both), the best is the binding point's, and the
    shorter of the two points (below the inherent delay of no line here) runs on the twin."""
    p = load_problem(str(problem_file(tmp_path, 2, "abscissa")))
    with Executor(workers=1) as ex:
        r = design(p, Abscissa(points=("A", "B"), starts=2), executor=ex)
    assert [c.tau for c in r.candidates] == [tuple(p.points["A"]), tuple(p.points["B"])]
    assert [c.provenance["point"] for c in r.candidates] == ["A", "B"]
    assert r.status == "ok" and all(c.feasible for c in r.candidates)
    worst = max(r.candidates, key=lambda c: c.scheduled_re_sdom)
    assert r.best.provenance["point"] == worst.provenance["point"]
    # the descent's certified value is the largest Re s_dom over the points (same roots)
    assert abs(worst.scheduled_re_sdom - r.search["re_sdom"]) <= 1e-8 * (1 + abs(worst.re_sdom))
    for c in r.candidates:
        recheck(p, c)
