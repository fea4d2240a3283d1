"""The digital twin (design.twin.cart_pendulum, run through the one entry design.twin.simulate),
its scenarios, and the linear delayed simulation (tests.reference.delay_equation).

Two independent routes meet here: the sampled-data nonlinear twin, and the continuous-time
delay equation e' = A0 e + sum A_k e(t - tau_k) solved by the method of steps, with the
rightmost root of ctcr.roots as the third witness for decay rates.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from tests.reference.delay_equation import pulse_forcing, simulate_delay_system
from design.twin.scenarios import STILL, Impulse, Reference, make_scenario
from design.twin import TwinSettings, realise_delays, settings_from_problem, simulate
from design.twin.cart_pendulum import feedforward
from design.twin.metrics import envelope_decay
from problems.cart_pendulum import nonlinear_dynamics
from tests.conftest import run_cli

TS = 1e-3
# Ideal sensors and no Coulomb friction: what the linear delay equation describes. The
# differentiator's bandwidth is raised to 500 Hz so that its lag (0.3 ms) stays below the
# zero-order hold's half sample, the one sampling effect the comparison accounts for.
LINEAR = TwinSettings(
    friction=False, quantisation=False, differentiator_bandwidth=500.0, transient=0.0
)


def _maxdiff(a, b):
    """Largest deviation of x and theta over the run (m, rad), per signal."""
    return np.abs(a[:, :2] - b[:, :2]).max(axis=0)


# ------------------------------------------------------------------------------ plant, integrator
def test_nonlinear_model_reduces_to_the_linear_one(case_ii):
    """At small excursions without Coulomb friction eqs. (1)-(2) give X' = A X + B I (eq. 6)."""
    f = nonlinear_dynamics(case_ii.parameters, coulomb=False)
    rng = np.random.default_rng(4)
    for _ in range(5):
        X = rng.normal(scale=1e-4, size=4)
        u = rng.normal(scale=0.1, size=2)
        lin = case_ii.plant_A @ X + case_ii.plant_B @ u
        # the neglected terms are O(theta^2) relative: (1e-4)^2 x the largest acceleration
        assert np.allclose(f(*X, *u), lin, rtol=0, atol=1e-6 * np.abs(lin).max())


def test_rk4_between_samples_matches_solve_ivp(case_ii):
    """The twin's fixed-step RK4 against DOP853 (rtol 1e-11) restarted at every sample with the
    same held currents, friction and its tanh regularisation on. RK4's global error scales as
    h^4: measured 1.6e-11 m and 1.4e-10 rad with the default h = 0.25 ms, so the bounds 1e-9 m
    and 1e-8 rad leave two orders of margin; halving the step to 0.125 ms must cut the error
    by about 2^4 (between 8 and 32), which shows the order is four at the default step (at
    0.5 ms the tanh transitions of the friction still make the ratio larger: pre-asymptotic)."""
    p = case_ii
    errs = {}
    for nsub in (4, 8):
        res = simulate(
            p,
            at=p.points["P3"],
            scenario="tracking",
            duration=1.5,
            settings=TwinSettings(substeps=nsub),
        )
        f = nonlinear_dynamics(p.parameters, coulomb=True, velocity_scale=(1e-3, 1e-3))
        y = res.state[0].copy()
        ref = [y.copy()]
        for k in range(res.t.size - 1):
            I1, I2 = res.inputs[k]
            sol = solve_ivp(
                lambda t, z: f(*z, I1, I2), (0.0, TS), y, method="DOP853", rtol=1e-11, atol=1e-14
            )
            y = sol.y[:, -1]
            ref.append(y.copy())
        errs[nsub] = _maxdiff(res.state, np.array(ref))
    assert errs[4][0] < 1e-9 and errs[4][1] < 1e-8, errs
    ratio = errs[4] / errs[8]
    assert np.all((ratio > 8) & (ratio < 32)), ratio


def test_coulomb_regularisation_scale_does_not_matter(case_ii):
    """The tanh velocity scale is a numerical device: ten times smaller (with twice the
    substeps for the steeper slope) changes the tracking errors by under 1 % (both are far
    below the encoders' velocity resolution, 23 um per ms)."""
    p = case_ii
    a = simulate(p, at=p.points["P1"], scenario="tracking", duration=6.0).tracking
    b = simulate(
        p,
        at=p.points["P1"],
        scenario="tracking",
        duration=6.0,
        settings=TwinSettings(friction_velocity_scale=(1e-4, 1e-4), substeps=8),
    ).tracking
    for what in ("rms", "peak"):
        for name in ("x", "theta"):
            assert getattr(b, what)[name] == pytest.approx(getattr(a, what)[name], rel=1e-2), name


def test_feedforward_is_the_printed_inverse_dynamics(case_ii):
    """eq. (7) as printed, with its m l x_d' read as m l x_d'' (docs/theory.md, section 1)."""
    p = case_ii.parameters
    ref = Reference()
    t = np.linspace(0, 3, 301)
    Xd, Id = feedforward(case_ii, ref, t)
    x, th, xd, thd = Xd.T
    xdd = -ref.x_amplitude * ref.x_omega**2 * np.sin(ref.x_omega * t)
    thdd = -ref.theta_amplitude * ref.theta_omega**2 * np.sin(ref.theta_omega * t)
    I1 = (p.r * (p.M + p.m) * xdd + p.r * p.b * xd + p.r * p.m * p.l * thdd) / p.K_T1
    I2 = (4 * p.m * p.l**2 * thdd / 3 + p.m * p.l * xdd + p.m * p.g * p.l * th + p.c * thd) / p.K_T2
    # two routes to the same closed form: agreement to rounding of numbers of size ~3 A
    assert np.allclose(Id[:, 0], I1, atol=1e-12) and np.allclose(Id[:, 1], I2, atol=1e-12)


# ------------------------------------------------------------------------------ delays
def test_delays_are_rounded_to_samples_and_reported(case_ii):
    d = realise_delays(case_ii, [0.0204, 0.0106])
    assert d.samples == (20, 11) and d.inherent_samples == (5, 5) and d.hold_samples == (15, 6)
    assert d.rounded
    assert d.rounding == pytest.approx((0.020 - 0.0204, 0.011 - 0.0106), abs=1e-15)
    exact = realise_delays(case_ii, [0.005, 0.005])
    assert exact.hold_samples == (0, 0) and not exact.rounded


def test_delay_shorter_than_inherent_is_an_input_error(case_ii):
    with pytest.raises(InputError) as exc:
        simulate(case_ii, at=[0.03, 0.004], scenario="tracking", duration=1.0)
    assert exc.value.field == "at"
    assert "tau2" in exc.value.reason and "inherent" in exc.value.reason


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(duration=-1.0), "duration"),
        (dict(scenario="sine"), "scenario"),
        (dict(scenario="impulse", impulse={"amplitude": 0.1, "duration": 1}), "impulse.duration"),
        (dict(scenario="impulse", impulse={"time": 20.0}, duration=5.0), "impulse.time"),
    ],
)
def test_bad_arguments_name_their_field(case_ii, kwargs, field):
    kwargs = dict(dict(scenario="tracking", duration=1.0), **kwargs)
    with pytest.raises(InputError) as exc:
        simulate(case_ii, at=[0.03, 0.07], **kwargs)
    assert exc.value.field == field


def test_simulation_table_is_validated(case_ii):
    bad = replace(case_ii, simulation={"bandwith": 40.0})
    with pytest.raises(InputError) as exc:
        settings_from_problem(bad)
    assert exc.value.field == "simulation.bandwith"
    bad = replace(case_ii, simulation={"differentiator_bandwidth": -5.0})
    with pytest.raises(InputError) as exc:
        settings_from_problem(bad)
    assert exc.value.field == "simulation.differentiator_bandwidth"
    good = replace(
        case_ii, simulation={"duration": 2.5, "quantisation": False, "impulse": {"amplitude": 0.02}}
    )
    res = simulate(good, at=[0.03, 0.07], scenario="impulse")
    assert res.duration == 2.5 and not res.settings.quantisation
    assert res.impulse == Impulse(amplitude=0.02)


# ------------------------------------------------------------------------------ twin vs linear
def _zoh_checked(problem, tau_real, res, history, forcing=None, breaks=()):
    """Compare the twin with the delay equation at the realised delays and at those delays plus
    the zero-order hold's mean lag Ts/2. Returns (twin - DDE(tau), twin - DDE(tau + Ts/2),
    DDE(tau + Ts/2) - DDE(tau)), each the largest deviation of x and of theta."""
    kw = dict(history=history, forcing=forcing, forcing_breaks=breaks, t_eval=res.t)
    lin = simulate_delay_system(problem.system, tau_real, res.duration, **kw)
    lin_zoh = simulate_delay_system(problem.system, np.array(tau_real) + TS / 2, res.duration, **kw)
    return (
        _maxdiff(res.error, lin.e),
        _maxdiff(res.error, lin_zoh.e),
        _maxdiff(lin_zoh.e, lin.e),
        lin,
    )


@pytest.mark.parametrize("case, point, duration", [("case_ii", "P3", 6.0), ("case_i", "P1", 4.0)])
def test_twin_agrees_with_the_linear_delay_equation(case, point, duration, request):
    """Small excursions (1 mm, 0.5 degree initial error, zero references), no Coulomb friction,
    ideal encoders. The twin then differs from e' = A0 e + sum A_k e(t - tau_k) only by
    sampling: the zero-order hold delays every line by Ts/2 on average, the remaining effects
    (the differentiator's 0.3 ms lag on velocities, O(Ts^2) terms, the O(theta^2 / 6) = 4e-5
    nonlinearity) are smaller. So (i) the twin must sit within 25 % of the size of that
    half-sample effect from the delay equation at tau + Ts/2 (a whole sample of error, i.e.
    a wrong buffer length, would give about 200 %), and (ii) within 1.5 times the half-sample
    effect of the delay equation at the realised delays themselves."""
    p = request.getfixturevalue(case)
    X0 = np.array([-1e-3, -math.radians(0.5), 0.0, 0.0])
    res = simulate(
        p,
        at=p.points[point],
        scenario="tracking",
        duration=duration,
        settings=LINEAR,
        reference=STILL,
        initial=X0,
    )
    assert res.status == "completed"
    d_lin, d_zoh, half = _zoh_checked(p, res.delays.realised, res, history=-X0)[:3]
    assert np.all(d_zoh <= 0.25 * half), (d_zoh, half)
    assert np.all(d_lin <= 1.5 * half), (d_lin, half)
    # and the agreement is close in absolute terms: a few percent of the excursion at most
    assert np.all(d_lin <= 0.05 * np.abs(res.error[:, :2]).max(axis=0))


def test_impulse_response_agrees_with_the_forced_delay_equation(case_ii):
    """The impulse through the cart motor enters the error dynamics as -B[:, 0] I_pulse; the
    twin's response (linear settings, zero references) against the forced delay equation at
    P4, with the same half-sample bound as above."""
    p = case_ii
    imp = Impulse(amplitude=0.01, width=0.02, time=0.5)
    res = simulate(
        p,
        at=p.points["P4"],
        scenario=make_scenario("impulse", reference=STILL, impulse=imp),
        duration=8.0,
        settings=LINEAR,
    )
    forcing, breaks = pulse_forcing(
        -p.plant_B[:, 0] * imp.amplitude / p.parameters.K_T1, imp.time, imp.width
    )
    d_lin, d_zoh, half, _ = _zoh_checked(p, res.delays.realised, res, np.zeros(4), forcing, breaks)
    assert np.all(d_zoh <= 0.25 * half), (d_zoh, half)
    assert np.all(d_lin <= 0.05 * np.abs(res.response[:, :2]).max(axis=0))


def test_zero_scheduled_delay_is_the_delay_free_loop_plus_the_inherent_delay(case_i):
    """At tau = inherent (5 ms, 5 ms) the hold buffers are empty and the twin is the
    delay-free closed loop x' = (A - B K) x plus the 5 ms loop delay: it agrees with the delay
    equation at (5 ms, 5 ms) as closely as the half-sample bound says, and the delay-free ODE
    (tau = 0) is at least four times further off (case I, whose gains feel the 5 ms most)."""
    p = case_i
    X0 = np.array([-1e-3, -math.radians(0.5), 0.0, 0.0])
    res = simulate(
        p,
        at=p.inherent,
        scenario="tracking",
        duration=4.0,
        settings=LINEAR,
        reference=STILL,
        initial=X0,
    )
    assert res.delays.hold_samples == (0, 0)
    d_lin, d_zoh, half, _ = _zoh_checked(p, res.delays.realised, res, history=-X0)
    assert np.all(d_zoh <= 0.25 * half), (d_zoh, half)
    free = simulate_delay_system(p.system, [0.0, 0.0], res.duration, history=-X0, t_eval=res.t)
    d_free = _maxdiff(res.error, free.e)
    assert np.all(d_lin <= 0.25 * d_free), (d_lin, d_free)


def test_linear_sim_against_the_exact_single_delay_solution():
    """x' = -x(t - 1), x = 1 on t <= 0: on [0, 1] x = 1 - t, on [1, 2]
    x = 1 - t + (t - 1)^2 / 2 (method of steps by hand); DOP853 at rtol 1e-10 must reach 1e-9."""
    from ctcr.system import DelaySystem

    sys1 = DelaySystem([[0.0]], ([[-1.0]],))
    t = np.linspace(0, 2, 201)
    sol = simulate_delay_system(sys1, [1.0], 2.0, history=[1.0], t_eval=t)
    exact = np.where(t <= 1, 1 - t, 1 - t + (t - 1) ** 2 / 2)
    assert np.abs(sol.e[:, 0] - exact).max() < 1e-9


# ------------------------------------------------------------------------------ metrics
def test_envelope_decay_recovers_a_known_rate():
    t = np.arange(0, 30, 1e-3)
    fit = envelope_decay(t, 0.02 * np.exp(-0.3 * t) * np.sin(5.0 * t + 0.4), 1.0)
    # half-cycle maxima of a sampled damped sine: phase error of the peak is O(sigma/omega),
    # which shifts every peak by the same factor and leaves the slope exact to ~1e-4
    assert fit.ok and fit.rate == pytest.approx(0.3, rel=1e-3) and fit.r_squared > 0.9999
    flat = envelope_decay(t, np.exp(-t), 0.0)
    assert not flat.ok and "half-cycles" in flat.reason


@pytest.mark.parametrize(
    "point, duration, friction", [("P3", 25.0, False), ("P4", 40.0, False), ("P4", 40.0, True)]
)
def test_decay_after_impulse_matches_the_rightmost_root(case_ii, point, duration, friction):
    """Case II, impulse while tracking: the envelope decay rate of the error caused by the
    impulse agrees with -Re s_dominant (ctcr.roots, at the realised delays) within 10 %.
    Encoders are quantised. At P4 the dominant pair (-0.093 +- 3.00i) is close to the next one
    (-0.153 +- 6.37i), hence the 40 s run. With Coulomb friction on, P4 still agrees (+4 %),
    while P3 decays about 13 % slower than its root (0.248 against 0.284 1/s): friction at the
    velocity reversals of the tracking motion is a nonlinearity the linear root does not see,
    so P3 is checked without it."""
    p = case_ii
    res = simulate(
        p,
        at=p.points[point],
        scenario="impulse",
        duration=duration,
        settings=TwinSettings(friction=friction),
    )
    assert res.status == "completed"
    s_dom = rightmost_roots(p.system, res.delays.realised, count=2).dominant
    rate = res.disturbance.decay_rate
    assert rate == pytest.approx(-s_dom.real, rel=0.10), (rate, s_dom)
    assert res.disturbance.settling_time is not None and res.disturbance.settling_time > 0


def test_case_i_tracks_better_than_case_ii_at_P1(case_i, case_ii):
    """The paper's Figs. 5 and 6: the lower gains of case II track worse. Measured with the
    printed parameters: RMS x error 1.0 mm (case I) against 10 mm (case II), RMS theta error
    0.22 against 0.80 degrees. Asserted: case I at least twice as good in both."""
    a = simulate(case_i, at=case_i.points["P1"], scenario="tracking", duration=10.0)
    b = simulate(case_ii, at=case_ii.points["P1"], scenario="tracking", duration=10.0)
    assert a.status == b.status == "completed"
    ta, tb = a.tracking, b.tracking
    print(
        f"P1 RMS errors: case I x {ta.rms['x'] * 1e3:.2f} mm, theta "
        f"{math.degrees(ta.rms['theta']):.3f} deg; case II x {tb.rms['x'] * 1e3:.2f} mm, "
        f"theta {math.degrees(tb.rms['theta']):.3f} deg"
    )
    for what in ("rms", "peak"):
        a_, b_ = getattr(ta, what), getattr(tb, what)
        assert 2 * a_["x"] < b_["x"] and 2 * a_["theta"] < b_["theta"], what
    # and both track: errors far below the 10 cm / 10 degree references
    assert tb.peak["x"] < 0.02 and tb.peak["theta"] < math.radians(3)


def test_unstable_point_is_detected_and_stops(case_ii):
    """P6 of case II (two roots in the right half-plane): the run stops with a verdict at the
    time the pendulum error passes its limit, with finite data up to there."""
    res = simulate(case_ii, at=case_ii.points["P6"], scenario="tracking", duration=30.0)
    assert res.status == "diverged" and res.diverged
    assert res.verdict.startswith("diverged at t = ") and "theta" in res.verdict
    assert 0 < res.diverged_at < 30.0 and res.t[-1] == pytest.approx(res.diverged_at)
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.inputs))
    assert abs(res.error[-1, 1]) > res.settings.limit_theta
    assert res.tracking is None
    assert json.dumps(res.to_dict(), allow_nan=False)


def test_unstable_growth_rate_is_the_rightmost_root(case_ii):
    """Linear settings at P6: before the limit, the error envelope grows at Re s_dominant
    = +0.589 1/s; the fit is checked to 2 % (the sampling's half-sample delay moves the root by
    less than 1 %)."""
    p = case_ii
    X0 = np.array([-1e-4, -1e-3, 0.0, 0.0])
    res = simulate(
        p,
        at=p.points["P6"],
        scenario="tracking",
        duration=40.0,
        settings=LINEAR,
        reference=STILL,
        initial=X0,
    )
    assert res.diverged
    t_end = res.t[np.argmax(np.abs(res.error[:, 1]) > 0.05)]  # still small-angle
    s_dom = rightmost_roots(p.system, res.delays.realised, count=2).dominant
    # from 1 s on, the next pair (Re s = -2.04) has fallen below e^-2.6 of the growing one
    fit = envelope_decay(res.t, res.error[:, 1], 1.0, t_end, floor=1e-6)
    assert fit.ok and fit.n_peaks >= 6
    assert -fit.rate == pytest.approx(s_dom.real, rel=0.02)


# ------------------------------------------------------------------------------ command line
def test_cli_simulate_json_csv_png(tmp_path):
    js, csv, png = tmp_path / "r.json", tmp_path / "r.csv", tmp_path / "r.png"
    code, out, err = run_cli(
        "simulate",
        "case_ii",
        "--at",
        "0.0304,0.07",
        "--scenario",
        "impulse",
        "--duration",
        "6",
        "--json",
        str(js),
        "--csv",
        str(csv),
        "--png",
        str(png),
    )
    assert code == 0, err
    data = json.loads(js.read_text())
    assert data["status"] == "completed" and "completed" in out
    assert data["delays"]["realised_s"] == pytest.approx([0.030, 0.070])
    assert data["delays"]["hold_samples"] == [25, 65] and data["delays"]["rounded"]
    assert data["delays"]["rounding_s"][0] == pytest.approx(-0.0004)
    assert data["twin"] == "cart_pendulum"
    assert data["tracking"]["rms"]["x"] > 0 and data["disturbance"]["peak"]["x"] > 0
    assert data["disturbance"]["decay_rate_per_s"] > 0
    lines = csv.read_text().splitlines()
    assert lines[0].startswith("t_s,x_m,theta_rad") and len(lines) == 6002
    assert png.stat().st_size > 10_000


def test_cli_simulate_tracking_to_stdout():
    code, out, err = run_cli("simulate", "case_i", "--at", "0.02,0.01", "--duration", "3")
    assert code == 0, err
    data = json.loads(out)
    assert data["scenario"] == "tracking" and data["disturbance"] is None
    assert data["delays"]["samples"] == [20, 10]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--at", "0.03,0.07", "--duration", "-2"], "--duration"),
        (["--at", "0.03,0.07", "--scenario", "step"], "--scenario"),
        (["--at", "0.002,0.07"], "--at"),
        (["--at", "0.03"], "--at"),
    ],
)
def test_cli_simulate_bad_input(tmp_path, args, needle):
    js = tmp_path / "out.json"
    code, out, err = run_cli("simulate", "case_ii", *args, "--json", str(js))
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("delaysched: error: " + needle)
    assert not js.exists() and list(tmp_path.iterdir()) == []


def test_section_v_runs_and_figures(case_i, case_ii, tmp_path):
    """The set the main job draws: tracking at P1 (both cases), the impulse at P3 and P4."""
    from design.jobs.paper.section_v import section_v
    from reports.sim_figures import section_v_figures

    runs = section_v(case_i, case_ii, tracking_duration=3.0, impulse_duration=4.0)
    assert set(runs.tracking) == {"case I", "case II"} and set(runs.disturbance) == {"P3", "P4"}
    assert runs.disturbance["P4"].delays.hold_samples == (20, 1055)
    assert json.dumps(runs.to_dict(), allow_nan=False)
    paths = section_v_figures(runs, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths.values())
    with pytest.raises(InputError):
        section_v(case_i, case_ii, impulse_points=("P9",))
