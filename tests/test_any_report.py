"""Any plant, end to end: design under a tracking bound, schedule, simulate and report for three
literature plants.

The plants (problem files in problems/): a DC servo with one delay on both measurements
(single delay), magnetic levitation with separate delays on the position and speed sensors
(measurement lines), and the quadruple tank with a delay on each pump (actuation lines, slow:
time constants of tens of seconds). Each has a [simulation] reference and a tracking_rms bound in
its [design] (set from the given gain's error on the linear twin, the reason next to it). The
design is re-simulated on the twin and its error compared with the bound; each report is opened
in headless Chromium and read as PDF, as the paper's report is (tests/test_report.py); every
recommended point is re-checked by CTCR (ctcr.point.point_stability) and by the certified
rightmost roots. Grids are small (12 x 12) and design searches reduced (--quick) to keep the
tests short.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ctcr.point import point_stability
from ctcr.roots import rightmost_roots
from problems.load import load_problem
from design.search.spec import parse_design
from design.twin import simulate
from tests.conftest import ROOT, run_cli
from tests.report_consistency import assert_consistent, sections
from tests.test_pdf_layout import assert_layout
from tests.test_report import CHROMIUM, Chromium, _blank

PLANTS = {"servo": "dc_servo.toml", "maglev": "maglev.toml", "tank": "quadruple_tank.toml"}
#: The three classes the tests must cover: (delays, kind of line) of each plant.
CLASSES = {"servo": (1, "measurement"), "maglev": (2, "measurement"), "tank": (2, "actuation")}

#: The twin is deterministic (seeded noise, exact zero-order hold): re-running the chosen design
#: gives the recorded error to the last few bits; 1e-9 relative leaves room only for summation
#: order, not for a different run.
RESIM_RTOL = 1e-9


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """{plant: (problem, result, out)}: each report made by the command line."""
    out = {}
    for key, name in PLANTS.items():
        d = tmp_path_factory.mktemp(key) / "out"
        path = ROOT / "problems" / name
        code, _, err = run_cli(
            "report", str(path), "--out", str(d), "--quick", "--grid", "12", "--workers", "1"
        )
        assert code == 0, err
        assert "Ipopt" not in err
        out[key] = (load_problem(path), json.loads((d / "result.json").read_text()), d)
    return out


@pytest.fixture(scope="module")
def chromium():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed; the HTML report cannot be checked in a browser")
    browser = Chromium(CHROMIUM)
    yield browser
    browser.close()


@pytest.mark.parametrize("plant", list(PLANTS))
def test_plant_classes(plant):
    prob = load_problem(ROOT / "problems" / PLANTS[plant])
    assert (prob.system.m, prob.line_kind) == CLASSES[plant]
    assert prob.design["constraints"]["tracking_rms"], "a tracking bound in [design]"


@pytest.mark.parametrize("plant", list(PLANTS))
def test_design_meets_the_tracking_bound_on_a_re_simulated_twin(reports, plant):
    prob, res, _ = reports[plant]
    bound = prob.design["constraints"]["tracking_rms"]
    by_key = {g["key"]: g for g in res["design"]["all_candidates"]}
    best = by_key[res["design"]["chosen_key"]]
    assert best["feasible"] and best["violations"] == []
    recorded = best["performance"]["tracking"]["rms"]
    # Re-simulate the chosen gain at its scheduled point on the twin the design used.
    spec = parse_design(prob)
    run = simulate(
        prob,
        np.array(best["K"]),
        at=best["schedule"]["tau"],
        scenario="tracking",
        duration=spec.twin_duration,
    )
    assert run.status == "completed" and run.feedforward == "model-inverting"
    for name, b in bound.items():
        assert run.tracking.rms[name] == pytest.approx(recorded[name], rel=RESIM_RTOL)
        assert run.tracking.rms[name] <= b, name


@pytest.mark.parametrize("plant", list(PLANTS))
def test_simulate_at_the_scheduled_point(reports, plant, tmp_path):
    prob, res, _ = reports[plant]
    tau = res["schedule"][0]["scheduled"]
    at = ",".join(f"{t:.10g}" for t in tau)
    path = str(ROOT / "problems" / PLANTS[plant])
    for scenario in ("tracking", "impulse"):
        out = tmp_path / f"{scenario}.json"
        code, _, err = run_cli(
            "simulate", path, "--at", at, "--scenario", scenario, "--json", str(out)
        )
        assert code == 0, err
        r = json.loads(out.read_text())
        assert r["status"] == "completed" and r["delays"]["realised_s"] == pytest.approx(tau)
        assert set(r["tracking"]["rms"]) == set(prob.state_names)
    assert r["disturbance"]["settling_time_s"] is not None


def test_a_tighter_tracking_bound_excludes_the_candidates_above_it(tmp_path):
    """The bound is a constraint, not a label: between the candidates' errors it splits them."""
    from dataclasses import replace

    from design.execution.pool import CandidateStore, Executor
    from design.engine import run_design

    prob = load_problem(ROOT / "problems" / "dc_servo.toml")
    spec = parse_design(prob)
    with Executor(CandidateStore(tmp_path / "a"), workers=1) as ex:
        loose = run_design(prob, ex, spec)
    err = sorted(g.performance["tracking"]["rms"]["angle"] for g in loose.candidates)
    cut = 0.5 * (err[0] + err[-1])
    tight = replace(spec, constraints={**spec.constraints, "tracking_rms": {"angle": cut}})
    with Executor(CandidateStore(tmp_path / "b"), workers=1) as ex:
        r = run_design(prob, ex, tight)
    for g in r.candidates:
        above = g.performance["tracking"]["rms"]["angle"] > cut
        assert g.feasible is not above
        assert any(v.startswith("tracking_rms.angle:") for v in g.violations) is above
    assert not all(g.feasible for g in r.candidates)
    assert r.best.performance["tracking"]["rms"]["angle"] <= cut


@pytest.mark.parametrize("plant", list(PLANTS))
def test_report_sections_that_apply(reports, plant):
    prob, res, out = reports[plant]
    case = res["cases"]["problem"]
    assert "reproduction" not in res  # only for the paper's problems
    # every plant is simulated on a twin (the linear twin here) at the scheduled point
    sims = {x["kind"]: x for x in res["simulations"]}
    assert "disturbance" in sims and "tracking" not in res["skipped"]
    assert sims["disturbance"]["tau"] == pytest.approx(res["schedule"][0]["scheduled"])
    assert res["design"]["candidates"] and "design" not in res["skipped"]
    assert res["schedule"][0]["scheduled"] is not None
    if prob.system.m == 1:
        assert case["map"]["delays"] == 1 and case["map"]["stable_intervals"]
        assert set(case["figures"]) == {"map", "dominant"}
    else:
        assert case["map"]["pockets"] and "schedule.png" in {
            f["file"] for f in res["schedule"][0]["figures"]
        }
    for name, q in case["dominant"]["points"].items():
        assert q["unstable_roots"] == q["ctcr_unstable_roots"], name
    for f in ("report.html", "report.pdf", "result.json", "map.png", "dominant.png"):
        assert (out / f).is_file()


@pytest.mark.parametrize("plant", list(PLANTS))
def test_recommended_points_rechecked_by_ctcr_and_certified_roots(reports, plant):
    prob, res, _ = reports[plant]
    # The schedule of the problem's own gain, then every feasible design (each with its gain).
    tau = res["schedule"][0]["scheduled"]
    assert point_stability(prob.system, [tau], prob.box[1])[0]["verdict"] == "stable"
    r = rightmost_roots(prob.system, tau, count=2)
    assert r.certified and r.dominant.real < 0
    assert r.dominant.real == pytest.approx(res["schedule"][0]["real"], abs=1e-9)
    feasible = [c for c in res["design"]["all_candidates"] if c["feasible"]]
    assert res["design"]["chosen_key"] in {g["key"] for g in feasible}
    for g in feasible:
        sys_k = prob.with_gain(np.array(g["K"])).system
        tau = g["schedule"]["tau"]
        assert point_stability(sys_k, [tau], prob.box[1])[0]["verdict"] == "stable"
        r = rightmost_roots(sys_k, tau, count=2)
        assert r.certified and r.dominant.real == pytest.approx(g["scheduled_re_sdom"], abs=1e-9)
        assert r.dominant.real <= parse_bound(prob)


def parse_bound(prob):
    """The ceiling on Re s_dom the design asked for (0: stable, when it names none)."""
    return prob.design.get("constraints", {}).get("max_re_sdom", 0.0)


@pytest.mark.parametrize("plant", list(PLANTS))
def test_report_in_chromium(reports, chromium, plant):
    _, _res, out = reports[plant]
    page = chromium.inspect(out / "report.html")
    assert page["errors"] == [] and page["requests"] == []
    # the package's one script, and a JSON data block per grid read out on the page
    grids = sum("grid" in (c.get("dominant") or {}) for c in _res["cases"].values())
    assert page["scripts"] == 1 + grids
    assert len(page["images"]) >= 3
    for im, shot in zip(page["images"], page["shots"]):
        assert im["complete"] and im["w"] > 0 and im["h"] > 0
        assert not _blank(shot)
    assert "design" in page["ids"] and "reproduction" not in page["ids"]
    assert "Input impulse at the scheduled point (linear twin)" in page["body"]


@pytest.mark.parametrize("plant", list(PLANTS))
def test_report_as_pdf(reports, plant):
    import pypdfium2 as pdfium
    from pypdfium2 import raw

    prob, _res, out = reports[plant]
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    n = len(pdf)
    assert n >= 3
    texts = [" ".join(pdf[i].get_textpage().get_text_range().split()) for i in range(n)]
    for i, t in enumerate(texts):
        assert f"Page {i + 1} of {n}" in t
    whole = " ".join(texts)
    assert prob.title in whole and "Delay-scheduling recommendation" in whole
    images = sum(o.type == raw.FPDF_PAGEOBJ_IMAGE for i in range(n) for o in pdf[i].get_objects())
    assert images == len([f for f in out.iterdir() if f.suffix == ".png"])
    # No page is left mostly empty before the last one (tables may break across pages).
    for i in range(n - 1):
        img = np.asarray(pdf[i].render(scale=0.5).to_pil().convert("L"), float)
        ink_rows = np.nonzero((img < 200).sum(axis=1) > 2)[0]
        assert ink_rows.size and ink_rows.max() > 0.6 * img.shape[0], f"page {i + 1} half empty"


@pytest.mark.parametrize("plant", list(PLANTS))
def test_the_recommendation_leads_page_1(reports, plant):
    """Page 1 holds the recommendation; its numbers are the chosen candidate's; its baseline is
    the given gain held at the inherent delays."""
    import pypdfium2 as pdfium

    prob, res, out = reports[plant]
    rec = res["recommendation"]
    first = " ".join(
        pdfium.PdfDocument(str(out / "report.pdf"))[0].get_textpage().get_text_range().split()
    )
    assert " ".join(rec["headline"].split()) in first
    by_key = {g["key"]: g for g in res["design"]["all_candidates"]}
    best = by_key[res["design"]["chosen_key"]]
    d = rec["design"]
    assert d["K"] == best["K"] and d["tau"] == best["schedule"]["tau"]
    assert d["re_sdom"] == best["scheduled_re_sdom"]
    assert d["delay_margin"] == best["boundary_distance"]
    assert [c["value"] for c in rec["constraints"]] == [c["value"] for c in best["constraints"]]
    assert rec["baseline"]["K"] == prob.K.tolist()
    assert rec["baseline"]["tau"] == list(prob.inherent)


@pytest.mark.parametrize("plant", list(PLANTS))
def test_pdf_layout(reports, plant):
    """No page less than a quarter full but the last, no heading or caption ending a page."""
    assert_layout(reports[plant][2] / "report.pdf")


def test_one_delay_design_and_schedule_use_the_intervals(tmp_path):
    from design.execution.pool import CandidateStore, Executor
    from design.engine import run_design

    prob = load_problem(ROOT / "problems" / "dc_servo.toml")
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        r = run_design(prob, ex)
    best = r.best
    assert r.status == "ok" and best.measure_unit == "s"
    m = prob.with_gain(np.array(best.K)).system
    from ctcr.stability_map import stability_map

    sm = stability_map(m, prob.box_list)
    assert best.stable_area == pytest.approx(sm.stable_length, rel=1e-12)
    code, out, err = run_cli(
        "schedule", str(ROOT / "problems" / "dc_servo.toml"), "--inherent", "0.05"
    )
    assert code == 0, err
    s = json.loads(out)
    assert s["feasible"] and s["regions"] == "intervals"
    assert point_stability(prob.system, [s["tau"]])[0]["verdict"] == "stable"


THREE = """
title = "three delays"
[plant]
A = [[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]]
B = [[0.0], [0.0], [1.0]]
[controller]
K = [[4.0, 3.0, 2.0]]
[delays]
lines = [[0], [1], [2]]
inherent = [0.1, 0.1, 0.1]
sample_period = 0.1
[analysis]
box = [[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]
"""


def test_three_delays_stability_roots_schedule_and_a_clear_map_message(tmp_path):
    f = tmp_path / "three.toml"
    f.write_text(THREE)
    code, out, _ = run_cli("stability", str(f), "--at", "0.1,0.2,0.3", "--json")
    assert code == 0 and json.loads(out)["points"][0]["verdict"] in ("stable", "unstable")
    code, out, _ = run_cli("roots", str(f), "--at", "0.1,0.2,0.3", "--count", "2", "--json")
    assert code == 0 and json.loads(out)["points"][0]["status"] == "certified"
    code, out, err = run_cli("schedule", str(f), "--margin", "1")
    assert code == 0, err
    s = json.loads(out)
    assert s["feasible"] and s["regions"] == "grid" and s["boundary_distance"] is None
    assert "no exact map" in s["boundary_note"]
    prob = load_problem(f)
    assert point_stability(prob.system, [s["tau"]])[0]["verdict"] == "stable"
    assert rightmost_roots(prob.system, s["tau"], count=2).dominant.real == pytest.approx(
        s["re_sdom"], abs=1e-9
    )
    code, _, err = run_cli("map", str(f))
    assert code == 2 and "one or two delays" in err and len(err.strip().splitlines()) == 1


def test_delay_cost_keeps_a_slow_plant_from_adding_seconds_for_nothing():
    from design.scheduling.regions import map_regions
    from design.scheduling.schedule import schedule_delays

    prob = load_problem(ROOT / "problems" / "quadruple_tank.toml")
    R = map_regions(prob.system, prob.box_list)
    free = schedule_delays(
        R, prob.system, prob.inherent, prob.sample_period, 2, delay_weight=0.0, coarse=40
    )
    costed = schedule_delays(R, prob.system, prob.inherent, prob.sample_period, 2, coarse=40)
    added_free = sum(free.samples_added) * prob.sample_period
    gain = (costed.inherent_re_sdom - free.re_sdom) / abs(costed.inherent_re_sdom)
    print(
        f"\nquadruple tank: Re s_dom {costed.inherent_re_sdom:.6f} at the inherent delays; "
        f"free search adds {added_free:.1f} s for {100 * gain:.2f} %; with the delay cost "
        f"(w = {costed.delay_weight:.3g}) adds {sum(costed.samples_added) * 0.1:.1f} s"
    )
    assert added_free > 1.0 and gain < 0.01  # the case: seconds for < 1 %
    added = sum(costed.samples_added) * prob.sample_period
    assert added < 0.5 * added_free
    # What the costed schedule adds pays for itself at the stated weight.
    assert costed.inherent_re_sdom - costed.re_sdom >= costed.delay_weight * added - 1e-12


def test_design_result_has_no_infinite_numbers_when_the_box_has_no_boundary():
    from design.grading.grader import grade
    from design.search.spec import parse_design

    prob = load_problem(ROOT / "problems" / "quadruple_tank.toml")
    from problems.load import Problem

    small = Problem.from_arrays(
        prob.plant_A,
        prob.plant_B,
        prob.K0,
        lines=prob.lines,
        kind="actuation",
        box=[[0.0, 2.0], [0.0, 2.0]],
        inherent=prob.inherent,
        sample_period=prob.sample_period,
        state_names=prob.state_names,
        input_names=prob.input_names,
        design=prob.design,
        simulation=prob.simulation,
    )
    g = grade(small, small.K, parse_design(small).grading_settings())
    json.dumps(g.to_dict(), allow_nan=False)
    assert g.boundary_distance is None
    assert g.schedule["boundary_note"] == "no stability boundary inside the box"


def test_paper_problem_report_has_its_reproduction_rows(tmp_path):
    from design.jobs.study import run_study

    result, _figures = run_study(load_problem("case_ii"), tmp_path / "out", lambda m: None, grid=12)
    rows = result["reproduction"]
    assert {r["point"] for r in rows} == {"P1", "P3", "P4", "P5", "P6", "P7", "Q"}
    assert all(isinstance(r["agree"], bool) for r in rows)
    assert {s["kind"] for s in result["simulations"]} == {"tracking", "disturbance"}
    assert "design" in result["skipped"]


@pytest.mark.parametrize("plant", list(PLANTS))
def test_sections_agree(reports, plant):
    """Every quantity printed in two places has one value: the recommendation against the
    candidate table, the schedule section and result.json; pockets numbered one way (checked
    against the map's geometry); time constants only where stable; single delays as values
    (tests/report_consistency.py)."""
    assert_consistent(reports[plant][2])


@pytest.mark.parametrize("plant", ["servo", "tank"])
def test_methods_text_follows_the_problem(reports, plant):
    """A linear plant's report describes its own model, delays and twin: no cart-pendulum, no
    seed paper; the delay equation has the problem's delays by name."""
    prob, _res, out = reports[plant]
    html = (out / "report.html").read_text()
    text = " ".join(re.sub(r"<[^>]+>", " ", html.split("<body>", 1)[1]).split()).lower()
    for word in ("cart-pendulum", "cart pendulum", "seed paper", "pendulum"):
        assert word not in text, word
    methods = " ".join(re.sub(r"<[^>]+>", " ", sections(html)["sec-methods"]).split())
    assert "linear sampled-data twin" in methods
    names = list(prob.system.names)
    assert " + ".join(f"A{k + 1} e(t - {n})" for k, n in enumerate(names)) in methods
    assert f"A{len(names) + 1} e(t" not in methods  # no delay the problem does not have
    assert f"{prob.line_kind} line" in methods
    # the references listed are the ones cited, numbered in order of first citation
    cited = sorted({int(n) for g in re.findall(r"\[([\d, ]+)\]", methods) for n in g.split(",")})
    refs = re.findall(r"<li>", sections(html)["sec-methods"].split('<ol class="refs">')[1])
    assert cited == list(range(1, len(refs) + 1))
