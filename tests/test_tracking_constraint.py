"""Tracking bounds imposed inside the searches (design.grading.tracking, design.search.epigraph).

The test plant is the two-mass-spring benchmark (Wie & Bernstein 1992) asked to move both bodies
together along a slow sine: no force acts on body 2 but the spring's, so the reference is not a
trajectory of the plant and the linear twin tracks it by feedback only. Its tracking error is then
the loop's response to the reference, a few centimetres, shaped by the gain: the case the
frequency-response bound is for. Checked here: the exact error against the linear twin's measured
steady state (and its own window), the analytic gradient against finite differences, and the
issue's must-show: a bound tighter than the unconstrained optimum's tracking is met on the twin by
a slower design, both certified.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from problems.load import load_problem, parse_problem

from design.engine import design
from design.grading.grader import grade
from design.grading.tracking import (
    EXPLAINED_RATIO,
    RECHECK_TOL,
    tracking_model,
    tracking_options,
    twin_gap,
)
from design.search.spec import parse_design
from design.twin import simulate

RIGID_MOVE = """
title = "Two-mass-spring, both bodies moved together along a slow sine (feedback-only tracking)"

[plant]
A = [[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [-1.0, 1.0, 0.0, 0.0], [1.0, -1.0, 0.0, 0.0]]
B = [[0.0], [0.0], [1.0], [0.0]]
state_names = ["x1", "x2", "v1", "v2"]
input_names = ["force"]

[controller]
K = [[1.7212, -0.307, 2.1077, 1.1365]]

[delays]
kind = "measurement"
lines = [[0, 1, 2, 3]]
names = ["tau"]
inherent = [0.05]
sample_period = 0.01

[analysis]
box = [[0.0, 0.6]]

[simulation]
duration = 40.0
reference = REFERENCE
transient = 5.0

[design]
choose = "re_sdom"
search = { kind = "abscissa", entries = [[0, 0], [0, 1], [0, 2], [0, 3]], starts = 4, seed = 0 }
"""

ONE_SINE = "{ x1 = [0.5, 0.05], x2 = [0.5, 0.05] }"
TWO_SINES = "{ x1 = [0.5, 0.05], x2 = [0.3, 0.1] }"


def rigid_move(reference: str = ONE_SINE):
    """The test plant (module docstring) with the given ``simulation.reference`` table."""
    return parse_problem(RIGID_MOVE.replace("REFERENCE", reference))


ENTRIES = ((0, 0), (0, 1), (0, 2), (0, 3))


def steady_amplitudes(t, e, omegas, periods: int = 2):
    """Amplitude per frequency of ``omegas`` (rows) and column of ``e``, by a joint least-squares
    fit of their sines over the last whole ``periods`` of the slowest (after the transient)."""
    omegas = np.atleast_1d(omegas)
    sel = t >= t[-1] - periods * 2 * np.pi / omegas.min()
    X = np.column_stack([f(w * t[sel]) for w in omegas for f in (np.cos, np.sin)])
    coef, *_ = np.linalg.lstsq(X, e[sel], rcond=None)
    return np.hypot(coef[0::2], coef[1::2])


def test_exact_error_matches_the_twins_steady_state():
    # A 200 s run: the given gain's rightmost roots (-0.41 +- 1.36i 1/s) have decayed by e^-66
    # over the last two periods, so the twin's error there is the steady-state sine to rounding.
    # The sampled loop's formula is that steady state exactly (measured: 1e-13 relative); 1e-9
    # leaves the rounding of a 20,000-sample run room. The delay equation (continuous loop) lacks
    # the hold's half sample, w Ts / 2 = 1.6e-3 rad of phase on every line (measured: 3e-4
    # relative), within the 1 %.
    p = rigid_move()
    tau = [0.05]
    run = simulate(p, at=tau, scenario="tracking", duration=200.0)
    omega = 2 * np.pi * 0.05
    measured = steady_amplitudes(run.t, run.error, omega)[0]
    for loop, tol in (("sampled", 1e-9), ("continuous", 1e-2)):
        m = tracking_model(p, p.K, tau, 200.0, loop=loop)
        amp = np.abs(m.phasors()[0])
        np.testing.assert_allclose(amp, measured, rtol=tol)
        assert m.measures()["peak"]["x2"] == pytest.approx(amp[1], rel=1e-12)
    # the error is the loop's business: the reference's own size is 0.5 m
    assert 0.05 < measured[1] < 0.5


def test_window_measures_match_the_twins_metrics_for_two_frequencies():
    # Two references at 0.05 and 0.1 Hz: the window's mean square holds the cross terms of the
    # two sines over the twin's 35 s window (1.75 and 3.5 periods: no whole periods). The twin's
    # RMS adds the start-up transient where the window opens (5 s: the rightmost roots have
    # decayed by e^-2; measured 2e-4 to 1e-3 of the RMS per state), within the re-check's stated
    # agreement RECHECK_TOL. Without the cross terms (a plain sum of |E_w|^2 / 2) the RMS would
    # be off by 1.6 % to 5.4 % (measured), so the comparison below sees them.
    p = rigid_move(TWO_SINES)
    tau = [0.05]
    run = simulate(p, at=tau, scenario="tracking", duration=40.0)
    m = tracking_model(p, p.K, tau, 40.0)
    assert m.window == pytest.approx(run.tracking.window)
    got = m.measures()
    for name in ("x1", "x2"):
        assert got["rms"][name] == pytest.approx(run.tracking.rms[name], rel=RECHECK_TOL)
    E = m.phasors()
    plain = np.sqrt(0.5 * (np.abs(E) ** 2).sum(axis=0))
    off = [abs(plain[i] / run.tracking.rms[n] - 1) for i, n in enumerate(m.names)]
    assert max(off) > 2 * max(abs(got["rms"][n] / run.tracking.rms[n] - 1) for n in m.names)
    # and the long-run steady state, per frequency, to the sampled loop's exactness
    long = simulate(p, at=tau, scenario="tracking", duration=400.0)
    fitted = steady_amplitudes(long.t, long.error, m.omegas, periods=4)
    np.testing.assert_allclose(np.abs(E), fitted, rtol=1e-9)


def test_model_inverting_feedforward_leaves_the_holds_residual_only():
    # The DC servo's reference is a trajectory of the plant: the delay equation tracks it without
    # error (F = 0) and the sampled loop leaves only the mid-sample feed-forward's residual, tiny
    # and still matched by the twin's steady state (noise and quantisation switched off).
    p = load_problem("problems/dc_servo.toml")
    p = replace(
        p, simulation={k: v for k, v in p.simulation.items() if k not in ("quantisation", "noise")}
    )
    tau = [0.002]
    run = simulate(p, at=tau, scenario="tracking", duration=12.0)
    measured = steady_amplitudes(run.t, run.error, 2 * np.pi * 0.5, periods=4)[0]
    sampled = np.abs(tracking_model(p, p.K, tau, 12.0).phasors()[0])
    assert sampled[0] < 1e-4 * 0.5  # the reference's amplitude is 0.5 rad
    np.testing.assert_allclose(sampled, measured, rtol=1e-3)
    cont = np.abs(tracking_model(p, p.K, tau, 12.0, loop="continuous").phasors()[0])
    assert cont.max() < 1e-8 * 0.5


@pytest.mark.parametrize("what", ["rms", "peak"])
@pytest.mark.parametrize("loop", ["sampled", "continuous"])
def test_gradient_matches_finite_differences(what, loop):
    # Central differences with h = 1e-5 (1 + |k|): truncation O(h^2) ~ 1e-10 relative,
    # cancellation ~ 1e-16 / h ~ 1e-11; 1e-6 relative is far above both.
    p = rigid_move(TWO_SINES)
    K = np.array([[2.4, -1.2, 3.0, 0.5]])
    m = tracking_model(p, K, [0.08], 40.0, ENTRIES, loop)
    k = m.k0
    for name in ("x1", "x2"):
        g = m.gradient(what, name, k)
        fd = np.empty_like(g)
        for e in range(len(k)):
            h = 1e-5 * (1 + abs(k[e]))
            up, dn = k.copy(), k.copy()
            up[e] += h
            dn[e] -= h
            fd[e] = (m.value(what, name, up) - m.value(what, name, dn)) / (2 * h)
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
        # the model is affine in the entries: at another gain it is the model built there
        k2 = k + np.array([0.3, -0.2, 0.1, 0.4])
        K2 = K.copy()
        K2[0] = k2
        m2 = tracking_model(p, K2, [0.08], 40.0, ENTRIES, loop)
        assert m.value(what, name, k2) == pytest.approx(m2.value(what, name), rel=1e-12)


def test_where_bounds_cannot_be_imposed_they_say_why():
    cart = load_problem("problems/paper_abscissa.toml")
    opts, why = tracking_options(cart, {"tracking_rms": {"x": 0.011}}, 6.0)
    assert opts is None and "cart-pendulum" in why
    opts, why = tracking_options(rigid_move(), {"tracking_peak": {"x2": 0.1}}, 40.0)
    assert why == "" and opts["bounds"] == {"peak.x2": 0.1}
    # a twin error far beyond the frequency response's (sensor noise, quantisation) is not
    # tightened for: the re-check calls it unexplained
    gap = twin_gap({"rms": {"x2": 1e-6}}, {"rms": {"x2": 1e-3}}, {("rms", "x2"): 5e-4})
    assert gap["violated"] == ["rms.x2"] and gap["unexplained"] == ["rms.x2"]
    ok = twin_gap({"rms": {"x2": 4.9e-4}}, {"rms": {"x2": 5.01e-4}}, {("rms", "x2"): 5e-4})
    assert ok["violated"] == ["rms.x2"] and not ok["unexplained"]
    assert 5.01e-4 / 4.9e-4 < EXPLAINED_RATIO


@pytest.mark.slow
def test_a_tighter_tracking_bound_is_met_by_a_slower_certified_design():
    # The must-show. The unconstrained abscissa optimum (4 starts) is measured on the
    # twin; a bound 30 % below its RMS error on x2 is imposed; the result meets it on the twin,
    # is slower (its certified Re s_dom larger: the bound binds), and both designs are feasible
    # with certified rightmost roots.
    p = rigid_move()
    spec = parse_design(p)
    free = design(p, spec=spec)
    assert free.status.value == "ok"
    fb = free.best
    assert fb.roots["certified"]
    twin_free = fb.performance["tracking"]["rms"]["x2"]
    bound = 0.7 * twin_free
    tight = design(p, spec=replace(spec, constraints={"tracking_rms": {"x2": bound}}))
    assert tight.status.value == "ok", [c.reason for c in tight.candidates]
    tb = tight.best
    assert tb.status.value == "feasible" and tb.roots["certified"]
    twin_tight = tb.performance["tracking"]["rms"]["x2"]
    assert twin_tight <= bound
    # slower by more than the certified roots' accuracy (1e-9) and the descents' stopping
    # tolerance: the constraint binds
    assert tb.scheduled_re_sdom > fb.scheduled_re_sdom + 1e-3
    rec = next(c for c in tb.constraints if c["name"] == "tracking_rms.x2")
    assert rec["imposed"] is True and rec["holds"] is True
    prov = tb.provenance["tracking"]
    assert prov["imposed"] and prov["rounds"]
    last = prov["rounds"][-1]
    assert last["violated"] == [] and last["twin"][0]["rms.x2"] == pytest.approx(twin_tight)
    # the frequency response the NLP imposed agrees with the twin within the stated tolerance
    fr = last["frequency_response"][0]["rms.x2"]
    assert abs(twin_tight / fr - 1) <= RECHECK_TOL
    assert fr <= last["imposed"]["rms.x2"] * (1 + 1e-6)


def test_the_filter_before_the_twin_skips_a_gain_the_frequency_response_rules_out():
    # The area and alpha searches grade every candidate; a tracking bound the frequency response
    # already misses by more than RECHECK_TOL is not run on the twin (its twin error differs from
    # the frequency response's by the transient's share only, ~1e-3 here). Cross-check: the
    # twin, run anyway, misses the bound too; a bound the gain meets runs the twin as before.
    p = rigid_move()
    spec = parse_design(p)
    fr = tracking_model(p, p.K, [0.05], 40.0).measures()["rms"]["x2"]
    twin = simulate(p, at=[0.05], scenario="tracking", duration=40.0).tracking.rms["x2"]
    for bound, filtered in ((0.9 * fr, True), (1.1 * fr, False)):
        s = replace(spec, constraints={"tracking_rms": {"x2": bound}}).grading_settings()
        g = grade(p, p.K, s, "K0", at=[0.05])
        tr = g.performance["tracking"]
        assert (tr["status"] == "filtered") is filtered
        rec = next(c for c in g.constraints if c["name"] == "tracking_rms.x2")
        if filtered:
            assert g.status.value == "infeasible" and rec["value"] is None
            assert "frequency response" in g.reason and twin > bound
            assert tr["frequency_response"]["rms"]["x2"] == pytest.approx(fr)
        else:
            assert rec["holds"] is True and tr["rms"]["x2"] == pytest.approx(twin)
