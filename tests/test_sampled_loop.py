"""The loop that runs, against the twin (issue 19 item 5, issue 20 item 6): on three linear
plants whose continuous rightmost root misses the twin's measured decay by more than 10 %, the
exact discrete-time loop's decay rate (ctcr.sampled through design.grading.sampled) meets it
within 2 %; its spectral radius cross-checked by a dense solve of the state-buffer companion;
the grade records both loops and the rule that picks one.

Plants (gains designed for the continuous abscissa, where the delay sensitivity is largest):
    - problems/cstr_sampled.toml, the exothermic CSTR, its own gain at its inherent delays;
    - problems/dc_servo.toml with the continuous abscissa optimum K = [3.045, 0.211] over the
      one delay at 20 ms, sampled at 2 ms;
    - problems/maglev.toml with the continuous abscissa optimum K = [86.82, 2.261] at its point A.
The twin runs with ideal sensors (the delay equations describe no noise nor quantiser).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ctcr.roots import rightmost_roots
from ctcr.sampled import sampled_roots
from design.grading.sampled import deciding_loop, sampled_loop, sampled_record
from design.twin import realise_delays, simulate
from design.twin.linear_settings import LinearTwinSettings
from problems.load import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]


def _with(name: str, K, Ts=None):
    text = (ROOT / "problems" / f"{name}.toml").read_text()
    text = re.sub(r"(?m)^K = \[\[.*\]\]", "K = [[" + ", ".join(map(repr, K)) + "]]", text)
    if Ts is not None:
        text = re.sub(r"(?m)^sample_period = .*$", f"sample_period = {Ts!r}", text)
    return parse_problem(text)


PLANTS = {
    # name: (problem, operating point, twin duration (s), fit start (s) after the impulse)
    "cstr": (lambda: load_problem(ROOT / "problems" / "cstr_sampled.toml"), [0.2, 0.05], 6.0, 0.3),
    "servo": (lambda: _with("dc_servo", [3.0454, 0.2112], Ts=0.002), [0.02], 1.5, 0.1),
    "maglev": (lambda: _with("maglev", [86.8204, 2.2611]), [0.005, 0.01], 1.0, 0.05),
}


@pytest.fixture(scope="module", params=sorted(PLANTS))
def measured(request):
    make, at, duration, fit_start = PLANTS[request.param]
    p = make()
    delays = realise_delays(p, at)
    cont = rightmost_roots(p.system, delays.realised)
    loop, samples = sampled_loop(p, p.K, at)
    samp = sampled_roots(loop)
    run = simulate(
        p,
        at=at,
        scenario="impulse",
        duration=duration,
        settings=LinearTwinSettings(transient=0.1, fit_start=fit_start),
    )
    return request.param, p, at, cont, loop, samp, run


def test_the_sampled_loop_meets_the_twin_where_the_continuous_root_misses_it(measured):
    """Measured: continuous against twin 17.5 % (CSTR), 28 % (servo), 28 % (maglev); sampled
    against twin below 1e-6 on all three (on ideal sensors the twin is this discrete loop, run
    sample by sample, and its pencil fit resolves the modes to rounding). The bounds are the
    issue's: a gap above 10 %, an agreement within 2 %."""
    name, _p, _at, cont, _loop, samp, run = measured
    assert cont.certified and samp.certified, (cont.status, samp.notes)
    twin = run.disturbance.decay_rate
    assert run.status == "completed" and twin is not None
    assert abs(-cont.dominant.real / twin - 1) > 0.10, (name, cont.dominant, twin)
    assert abs(-samp.decay_rate / twin - 1) <= 0.02, (name, samp.decay_rate, twin)


def test_the_radius_by_a_second_route(measured):
    """The dense eigenvalues of the state-buffer companion (size n (1 + D), another matrix than
    the solver's input-buffer one): the same spectral radius to rounding."""
    _, _p, _at, _cont, loop, samp, _run = measured
    rho = np.abs(np.linalg.eigvals(loop.companion())).max()
    assert abs(samp.rho - rho) <= 1e-10 * rho


def test_the_grade_records_both_loops_and_the_rule(measured):
    """The record holds the continuous Re s_dom and the sampled rate; auto picks the sampled
    loop on all three (Ts |Re s_dom| is 0.21, 0.062 and 0.028 here, above the 0.02 of the rule), and
    the explicit settings are obeyed."""
    _, p, at, cont, _loop, samp, _run = measured
    re = cont.dominant.real
    rec = sampled_record(p, p.K, at, re, "auto")
    assert rec["loop"] == "sampled" and rec["certified"] is True
    assert rec["decay_rate_per_s"] == pytest.approx(samp.decay_rate, rel=1e-12)
    assert rec["continuous_re_sdom"] == re
    assert deciding_loop("continuous", p.sample_period, re)[0] == "continuous"
    assert deciding_loop("auto", p.sample_period, re * 1e-3)[0] == "continuous"


@pytest.mark.slow
def test_the_abscissa_design_is_retuned_for_the_loop_that_runs():
    """problems/cstr_sampled.toml (its two starts): the continuous abscissa optimum (Re s_dom about
    -7.4 1/s) runs at about -1.7 1/s once sampled (the hold splits its tied roots); auto grades
    on the sampled loop there, so the search re-tunes for it and chooses the re-tuned gain,
    whose certified sampled rate is faster than the continuous optimum's, and the twin (ideal
    sensors) measures that rate within 2 %. About 7 s."""
    from design.engine import design

    p = load_problem(ROOT / "problems" / "cstr_sampled.toml")
    r = design(p)
    assert r.status.value == "ok"
    info = r.search["sampled"]
    assert info["chosen"] and info["retuned_rate"] < info["continuous_optimum_rate"] < 0
    best = r.best
    assert best.loop == "sampled" and best.sampled["certified"] is True
    assert best.rate == pytest.approx(info["retuned_rate"], rel=1e-9)
    # the continuous optimum is among the candidates, faster on paper, slower as it runs
    cont = [c for c in r.candidates if c is not best and "sampled" not in c.label]
    assert cont and cont[0].scheduled_re_sdom < best.scheduled_re_sdom
    assert cont[0].rate > best.rate
    run = simulate(
        p.with_gain(np.array(best.K), 1.0),
        at=best.tau,
        scenario="impulse",
        duration=6.0,
        settings=LinearTwinSettings(transient=0.1, fit_start=0.3),
    )
    assert abs(-best.rate / run.disturbance.decay_rate - 1) <= 0.02


def test_the_report_sets_the_three_rates_side_by_side():
    """The study's impulse entry (design.jobs.study_twin.loop_comparison): the sampled loop's
    rate as a metric beside -Re s_dom, and the sentence naming the hold's half sample with the
    three numbers as printed (to four figures)."""
    from design.jobs.study_twin import loop_comparison

    p = load_problem(ROOT / "problems" / "cstr_sampled.toml")
    at = [0.25, 0.1]
    re = rightmost_roots(p.system, realise_delays(p, at).realised).dominant.real
    loop, _ = sampled_loop(p, p.K, at)
    rate = -sampled_roots(loop).decay_rate
    metric, sentence = loop_comparison(p, at, re, 2.7)
    assert metric["value"] == pytest.approx(rate, rel=1e-12) and metric["unit"] == "1/s"
    assert "not certified" not in metric["name"]
    assert f"{rate:.4g} 1/s" in sentence and f"{-re:.4g} 1/s" in sentence
    assert "2.7 1/s" in sentence and "half a sample (0.025 s)" in sentence


def test_simulate_prints_the_sampled_loop_beside_the_root(tmp_path):
    """``delaysched simulate --scenario impulse`` on the CSTR: the JSON's decay holds the sampled
    loop's rate, certified, within 2 % of the twin's measured decay, where -Re s_dom is more
    than 10 % away; the line on stdout names all three."""
    import json

    from tests.conftest import run_cli

    js = tmp_path / "r.json"
    path = str(ROOT / "problems" / "cstr_sampled.toml")
    code, out, err = run_cli(
        "simulate", path, "--at", "0.25,0.1", "--scenario", "impulse", "--json", str(js)
    )
    assert code == 0, err
    d = json.loads(js.read_text())["decay"]
    assert d["sampled_status"] == "certified"
    assert abs(d["sampled_rate_per_s"] / d["rate_per_s"] - 1) <= 0.02
    assert abs(d["minus_re_sdom_per_s"] / d["rate_per_s"] - 1) > 0.10
    assert "sampled loop" in out and "-Re s_dom" in out
