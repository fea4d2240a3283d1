"""The README's main job end to end (reduced: a coarse dominant grid, small design searches)."""

import json
import re

import pytest

from tests.conftest import run_cli
from tests.report_consistency import assert_consistent, pdf_text, sections
from tests.test_pdf_layout import assert_layout


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    out = tmp_path_factory.mktemp("job") / "out"
    code, stdout, err = run_cli(
        "report", "--out", str(out), "--grid", "24", "--quick", "--workers", "2"
    )
    assert code == 0, err
    return out, err


def test_writes_report_figures_and_result(job):
    out, err = job
    for name in (
        "report.html",
        "report.pdf",
        "result.json",
        "fig3_map_case_i.png",
        "fig4_map_case_ii.png",
        "fig7_dominant_case_i.png",
        "fig8_dominant_case_ii.png",
        "twin_tracking_P1.png",
        "twin_disturbance.png",
        "schedule_case_ii.png",
        "design_alpha_scan.png",
        "pareto_case_ii_P5.png",
    ):
        assert (out / name).stat().st_size > 1000, name
    assert not (out / ".figures-tmp").exists()
    # Progress is shown stage by stage.
    for stage in (
        "CTCR maps",
        "dominant-root maps",
        "delay scheduling",
        "digital twin",
        "design search",
        "schedule or re-tune",
        "Pareto front at P5",
        "reproduction table",
    ):
        assert f"[{stage}] done" in err


def test_result_json_holds_every_number_the_report_shows(job):
    out, _ = job
    r = json.loads((out / "result.json").read_text())
    for key in (
        "problem",
        "cases",
        "schedule",
        "simulations",
        "design",
        "reproduction",
        "provenance",
        "summary",
        "schedule_or_retune",
        "pareto",
    ):
        assert key in r
    html = (out / "report.html").read_text()
    # Numbers in the report come from the result: spot-check a few.
    c2 = r["cases"]["case_ii"]["map"]
    assert f"{c2['stable_area']:.4g}" in html
    assert len(r["reproduction"]) >= 12
    assert all(set(row) >= {"claim", "paper", "computed", "agree"} for row in r["reproduction"])
    # P6 -> stable pocket, with the printed model (docs/theory.md, section 5).
    p6 = [s for s in r["schedule"] if "P6" in s["title"]][0]
    assert p6["scheduled"] is not None
    assert r["provenance"]["command"].startswith("delaysched report")
    assert r["provenance"]["problems"][0]["sha256"]


def test_schedule_or_retune_and_pareto_sections(job):
    import pypdfium2 as pdfium

    from reports.render import fmt_num

    out, _ = job
    r = json.loads((out / "result.json").read_text())
    html = (out / "report.html").read_text()
    sor = r["schedule_or_retune"]
    assert [p["start"] for p in sor["points"]] == ["P5", "P6"]
    sec = html.split('<h2 id="retune">')[1].split("<h2 ")[0]
    for p in sor["points"]:
        routes = [row["route"] for row in p["rows"]]
        assert {"schedule only", "retune only"} <= set(routes)
        assert any(x.startswith("joint") for x in routes)
        for row in p["rows"]:
            for key in ("tau", "re_sdom", "pocket_area", "tracking_rms", "seconds"):
                assert key in row, (p["start"], row["route"], key)
            if row["feasible"]:
                assert f'<td class="n">{fmt_num(row["re_sdom"])}</td>' in sec
                assert f'<td class="n">{fmt_num(row["pocket_area"])}</td>' in sec
    assert sor["answer"].split(":")[0] in sec
    par = r["pareto"]
    assert par["tau"] == [0.01, 0.8] and par["bound_x_m"] == 0.011
    assert par["chosen"] is not None
    assert par["candidates"][par["chosen"]]["K"] == sor["points"][0]["rows"][0]["K"]
    sec = html.split('<h2 id="pareto">')[1].split("<h2 ")[0]
    for i in par["front"]:
        assert f'<td class="n">{fmt_num(par["candidates"][i]["re_sdom"])}</td>' in sec
    if par["best_meeting"] is not None:
        best = par["candidates"][par["best_meeting"]]
        assert f"{fmt_num(best['re_sdom'])} 1/s</strong>" in sec
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    whole = " ".join(
        " ".join(pdf[i].get_textpage().get_text_range().split()) for i in range(len(pdf))
    )
    assert "Schedule the delays or re-tune the gain?" in whole
    assert "Speed against tracking" in whole
    assert " ".join(sor["answer"].split()) in whole


def test_margin_front_section(job):
    """The speed-against-delay-margin front at P5 (quick: three sweep points): the chosen
    design on it, every non-dominated point certified with a margin that grows as the speed
    falls, the figure written and the table in the report."""
    out, err = job
    assert "[speed against delay margin at P5] done" in err
    r = json.loads((out / "result.json").read_text())
    mf = r["margin_front"]
    assert mf["tau"] == [0.01, 0.8] and len(mf["front"]) >= 2
    pts = [mf["points"][i] for i in mf["front"]]
    assert all(p["certified"] and p["re_sdom"] < 0 for p in pts)
    pts.sort(key=lambda p: p["re_sdom"])
    assert all(a["delay_margin"] < b["delay_margin"] for a, b in zip(pts, pts[1:]))
    # the chosen design (the re-tuned gain at P5) is no faster than the front's fastest
    assert mf["chosen"]["re_sdom"] >= pts[0]["re_sdom"] - 1e-9
    assert (out / "margin_front_case_ii_P5.png").stat().st_size > 1000
    html = (out / "report.html").read_text(encoding="utf-8")
    sec = html.split('<h2 id="margin_front">')[1].split("<h2 ")[0]
    assert "Speed against delay margin" in html and mf["statement"].split(":")[0] in sec


def test_the_recommendation_leads_page_1(job):
    """The paper's report opens with its recommendation; its numbers are the chosen
    candidate's; the reproduction of the paper's claims comes after it."""
    import pypdfium2 as pdfium

    out, _ = job
    r = json.loads((out / "result.json").read_text())
    rec = r["recommendation"]
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    first = " ".join(pdf[0].get_textpage().get_text_range().split())
    assert "Recommendation" in first and " ".join(rec["headline"].split()) in first
    assert "Reproduction of the paper's claims" not in first.split("Contents")[0]
    everything = [g for gs in r["design"]["all_candidates"].values() for g in gs]
    (chosen,) = {g["key"]: g for g in everything if g["K"] == rec["design"]["K"]}.values()
    assert rec["design"]["re_sdom"] == chosen["scheduled_re_sdom"]
    assert rec["design"]["tau"] == chosen["schedule"]["tau"]
    assert rec["design"]["delay_margin"] == chosen["boundary_distance"]
    assert rec["baseline"]["tau"] == [0.005, 0.005]  # the inherent delays


def test_pdf_layout(job):
    """No page less than a quarter full but the last, no heading or caption ending a page."""
    assert_layout(job[0] / "report.pdf")


def test_bad_report_options(tmp_path):
    code, _, err = run_cli("report", "--out", str(tmp_path / "o"), "--grid", "3")
    assert code == 2 and "--grid" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run_cli("report", "--out", str(f))
    assert code == 2 and "--out" in err


def test_sections_agree(job):
    """Every quantity printed in two places has one value (tests/report_consistency.py): the
    recommendation against the candidate table, the schedule section and result.json, the
    dominant-root section's scheduled point against the schedule's, pockets numbered one way
    (checked against the maps' polygons), time constants only where stable."""
    assert_consistent(job[0])


#: At most half of the 26 pages the paper's report had before the appendix (issue 20).
MAX_PAGES_BEFORE_APPENDIX = 13


def test_the_paper_reproduction_is_an_appendix_after_at_most_13_pages(job):
    """Page 1 holds the recommendation; the evidence behind it follows; the reproduction of
    the paper (claims, readings, the K_T2 what-if, the analogues of the paper's figures) is
    Appendix A, at the end, after at most 13 pages."""
    out, _ = job
    pages = pdf_text(out / "report.pdf")
    heading = "Appendix A: reproduction of the paper"
    # the heading itself (the contents list names it too, on an earlier page)
    at = [i for i, t in enumerate(pages) if heading in t and "Contents" not in t]
    assert at, "no appendix heading in the PDF"
    first = at[0]
    assert first <= MAX_PAGES_BEFORE_APPENDIX, f"{first} pages before the appendix"
    assert "Recommendation" in pages[0]
    after = " ".join(pages[first:])
    # the main body's text, but for the contents list's page (it names the appendix's sections)
    before = " ".join(t for t in pages[:first] if "Contents" not in t)
    for text in ("Graded candidates", "Schedule the delays or re-tune the gain?"):
        assert text in " ".join(pages[:first]), text
    for text in (
        "Reproduction of the paper's claims",
        "The claims under other readings of the model",
        "What if the hub motor's constant changes",
        "analogue of the paper's Figs. 5, 6",
        "analogue of the paper's Fig. 9",
        "analogue of the paper's Fig. 3",
    ):
        assert text in after and text not in before, text
    # the figures are numbered in the order they are printed
    nums = [int(n) for n in re.findall(r"Figure (\d+)\.", " ".join(pages))]
    assert nums == sorted(nums) and nums[0] == 1
    # the methods cite the seed paper here (its model and its claims), and say which twin ran
    html = (out / "report.html").read_text()
    methods = " ".join(re.sub(r"<[^>]+>", " ", sections(html)["sec-methods"]).split())
    assert "the seed paper" in methods and "nonlinear cart-pendulum" in methods


def test_robust_design_at_p5_beside_the_nominal_optimum(job):
    """Issue 19: the gain fastest in the worst case over the readings and +-2 samples at P5,
    certified at every member and over every box, beside the nominal optimum's worst case; the
    quick run keeps two models and one start (design.jobs.paper.robust)."""
    out, err = job
    assert "[robust design at P5] done" in err
    r = json.loads((out / "result.json").read_text())
    rob = r["robust"]
    g = rob["gains"]
    assert rob["status"] == "ok" and rob["quick"]
    assert g["robust"]["model_set"]["certified"] and g["nominal"]["model_set"]["certified"]
    # the nominal optimum is the re-tuned gain of the comparison above; the robust gain's
    # worst case is the design's certified objective value, and better than the nominal's
    p5 = r["schedule_or_retune"]["points"][0]
    assert p5["start"] == "P5"
    retuned = next(row for row in p5["rows"] if row["route"] == "retune only")
    assert g["nominal"]["K"] == retuned["K"]
    assert rob["search"]["re_sdom"] == g["robust"]["model_set"]["worst"]["re_sdom"]
    assert (
        g["robust"]["model_set"]["worst"]["re_sdom"] < g["nominal"]["model_set"]["worst"]["re_sdom"]
    )
    # tracking on the twin under every model of the set and the reading outside it
    assert [t["model"] for t in g["robust"]["twin"]] == rob["models"] + rob["outside"]
    assert rob["text"] in r["summary"]
    html = (out / "report.html").read_text()
    assert "Robust design at P5" in html
