"""The linear sampled-data twin (design.twin.linear, run through the one entry
design.twin.simulate) on three plants from the literature, against the delay equation, the
certified rightmost roots and the cart-pendulum's eq. (7).

Plants (problems/*.toml, sources in their descriptions): the two-mass-spring benchmark (one
delay on all sensors), the quadruple-tank process (delays on its two pump lines: actuation), a
quarter-car suspension (delays on two groups of sensors: measurement).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pytest
from scipy.signal import cont2discrete

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from tests.reference.delay_equation import pulse_forcing, simulate_delay_system
from design.twin.feedforward import feedforward_plan
from design.twin import simulate
from design.twin.linear import zoh
from design.twin.linear_settings import LinearTwinSettings, SineReference
from design.twin.metrics import RunStatus
from design.twin.simulation import scenario_runs
from problems.load import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ("two_mass_spring", "quadruple_tank", "quarter_car_sensors")


@pytest.fixture(scope="module", params=PLANTS)
def plant(request):
    return load_problem(ROOT / "problems" / f"{request.param}.toml")


def _ideal(problem):
    """The problem's [simulation] metrics settings with ideal sensors (no noise, no quantiser):
    what the delay equation describes."""
    sim = problem.simulation
    return LinearTwinSettings(
        transient=sim.get("transient", 2.0), fit_start=sim.get("fit_start", 1.0)
    )


# ---------------------------------------------------------------------------------- building blocks
def test_zoh_matches_scipy_cont2discrete(plant):
    Ts = plant.sample_period
    Ad, Bd = zoh(plant.plant_A, plant.plant_B, Ts)
    n, p = plant.plant_B.shape
    ref = cont2discrete((plant.plant_A, plant.plant_B, np.eye(n), np.zeros((n, p))), Ts, "zoh")
    assert np.allclose(Ad, ref[0], rtol=1e-12, atol=1e-14)
    assert np.allclose(Bd, ref[1], rtol=1e-12, atol=1e-14)


def test_delay_lines_are_those_of_the_delay_system(plant):
    """Each hold buffer of the twin carries the gain block that ctcr's DelaySystem puts on that
    delay: -B G_line = A_k (measurement lines: columns of K; actuation lines: rows of K)."""
    from design.twin.linear import gain_terms

    d = type("D", (), {"samples": tuple(range(1, plant.system.m + 1))})()
    terms = {n: G for G, n in gain_terms(plant, d)}
    assert np.allclose(sum(terms.values()), plant.K)
    for k, Ak in enumerate(plant.system.A):
        assert np.allclose(-plant.plant_B @ terms[k + 1], Ak)


def test_feedforward_is_eq7_on_the_cart_pendulum(case_ii):
    """The phasor model inversion reproduces the cart-pendulum twin's eq. (7) feed-forward."""
    from design.twin.cart_pendulum import feedforward
    from design.twin.scenarios import Reference

    ref = Reference()
    t = np.linspace(0.0, 5.0, 501)
    Xd_ref, Id_ref = feedforward(case_ii, ref, t)
    sref = SineReference(
        {
            "x": (ref.x_amplitude, ref.x_omega / (2 * math.pi)),
            "theta": (ref.theta_amplitude, ref.theta_omega / (2 * math.pi)),
        }
    )
    ff = feedforward_plan(case_ii.plant_A, case_ii.plant_B, case_ii.state_names, sref)
    assert ff.mode == "model-inverting"
    Xd, Ud = ff.evaluate(t, 4, 2)
    assert np.allclose(Xd, Xd_ref, atol=1e-12)
    assert np.allclose(Ud, Id_ref, rtol=1e-9, atol=1e-9 * np.abs(Id_ref).max())


def test_unreachable_reference_is_feedback_only(plant):
    """Two independent sines on a one-input plant (or on both tank levels plus h3 for the tank)
    are not a trajectory of the plant: the twin says so and tracks by feedback."""
    names = plant.state_names
    targets = {names[0]: (0.01, 0.3), names[1]: (0.01, 0.7), names[2]: (0.01, 1.1)}
    ff = feedforward_plan(plant.plant_A, plant.plant_B, names, SineReference(targets))
    assert ff.mode == "feedback-only" and ff.residual > 1e-6  # tolerance 1e-8
    assert "feedback-only" in ff.note
    assert all(np.all(u == 0) for u in ff.Uh)


def test_model_inverting_tracking_is_exact_up_to_the_hold(plant):
    """Ideal sensors, start on the reference: the error is the hold's alone, O((w Ts)^2) of the
    reference (mid-sample feed-forward), far below the reference amplitude."""
    r = simulate(plant, at=plant.points["A"], scenario="tracking", settings=_ideal(plant))
    assert r.feedforward == "model-inverting" and r.status == "completed"
    amp = max(a for a, _ in r.reference_spec.targets.values())
    for name in r.reference_spec.names:
        assert r.tracking.rms[name] < 1e-4 * amp, r.tracking.rms


# ---------------------------------------------------------------- against the delay equation
def test_twin_follows_the_delay_equation_two_mass_spring():
    """The impulse response of the twin (ideal sensors) against the method-of-steps solution of
    e' = A0 e + A1 e(t - tau) + B d(t) at the realised delay. The hold adds Ts/2 of delay on
    average and the pulse is held over whole samples, so they differ by O(Ts) relative:
    measured 0.6 % of the peak at Ts = 10 ms; the bound is 2 %."""
    p = load_problem(ROOT / "problems" / "two_mass_spring.toml")
    tau = p.points["B"]
    r = simulate(p, at=tau, scenario="impulse", duration=12.0, settings=_ideal(p))
    imp = r.impulse
    f, breaks = pulse_forcing(p.plant_B[:, 0] * imp.amplitude, imp.time, imp.width)
    dde = simulate_delay_system(
        p.system, r.delays.realised, 12.0, forcing=f, forcing_breaks=breaks, t_eval=r.t
    )
    # response = disturbed minus undisturbed error = -(state deviation) = -e of the DDE
    dev = -r.response
    peak = np.abs(dde.e).max()
    assert np.abs(dev - dde.e).max() < 0.02 * peak


@pytest.mark.parametrize("point", ["A", "B"])
def test_impulse_decay_matches_the_dominant_root(plant, point):
    """Decay rate of the twin's impulse response within 5 % of -Re s_dom at the realised delays.

    The twin is sampled: its delays are whole samples (so s_dom is taken at the realised grid
    point, ``delays.realised``) and the hold adds about Ts/2 to every line, which moves Re s_dom
    by |d Re s / d tau| Ts/2: below 0.3 % for these plants (Ts is 1/100 to 1/600 of the dominant
    time constant). The rest is the fit: the subdominant modes are < 5 % of the dominant one
    from ``fit_start`` on (noted in each problem file), and the window spans 9 time constants.
    Measured: 1.0 %, 1.2 % (two-mass-spring), 0.2 %, 0.2 % (tank), 0.2 %, 0.3 % (quarter car)."""
    r = simulate(plant, at=plant.points[point], scenario="impulse", settings=_ideal(plant))
    assert r.status == "completed"
    s = rightmost_roots(plant.system, r.delays.realised).dominant
    rate = r.disturbance.decay_rate
    assert rate is not None
    # simulated long enough: the fit window covers at least 5 dominant time constants
    longest = max((f.window[1] - f.window[0]) for f in r.disturbance.decay.values() if f.ok)
    assert longest * -s.real > 5
    assert abs(rate / -s.real - 1) < 0.05, (rate, s)


# -------------------------------------------------------------------------------- result, settings
def test_result_to_dict_is_json_and_csv_names_columns(plant):
    r = simulate(
        plant, at=plant.points["A"], scenario="impulse", duration=plant.simulation["duration"] / 4
    )
    d = r.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["twin"] == "linear" and d["feedforward"]["mode"] == "model-inverting"
    head = r.csv_text().splitlines()[0].split(",")
    n = len(plant.state_names)
    assert head[0] == "t_s" and head[1 : 1 + n] == list(plant.state_names)
    assert f"response_{plant.state_names[0]}" in head and plant.input_names[0] in head
    assert repr(r).startswith("Simulation(") and "linear" in repr(r)


def test_noise_is_seeded_and_quantiser_rounds():
    p = load_problem(ROOT / "problems" / "quarter_car_sensors.toml")
    a = simulate(p, at=p.points["A"], scenario="tracking", duration=0.3)
    b = simulate(p, at=p.points["A"], scenario="tracking", duration=0.3)
    assert np.array_equal(a.measured, b.measured)
    q = p.simulation["quantisation"]["deflection"]
    counts = a.measured[:, 0] / q
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    s = LinearTwinSettings(noise={"body_velocity": 1e-3}, seed=1)
    c = simulate(p, at=p.points["A"], scenario="tracking", duration=0.3, settings=s)
    assert not np.array_equal(a.measured[:, 2], c.measured[:, 2])


def test_diverged_run_is_a_result():
    """Beyond the stability boundary the run stops with a verdict naming the state."""
    p = load_problem(ROOT / "problems" / "quarter_car_sensors.toml")
    r = simulate(
        p,
        at=[0.005, 0.025],
        scenario="tracking",
        duration=5.0,
        settings=LinearTwinSettings(limits={"deflection": 0.1}),
    )
    assert r.status == "diverged" and "deflection" in r.verdict
    assert r.tracking is None
    json.dumps(r.to_dict(), allow_nan=False)


# ------------------------------------------------------------------------------------ bad input
_TMS = (ROOT / "problems" / "two_mass_spring.toml").read_text()


def test_reference_naming_a_missing_state_is_an_error_at_load():
    text = _TMS.replace("reference = { x2 = [0.5, 0.05] }", "reference = { angle = [0.5, 0.5] }")
    with pytest.raises(InputError) as exc:
        parse_problem(text)
    assert exc.value.field == "simulation.reference.angle"


def test_tracking_bound_without_a_reference_is_an_error_at_load():
    text = _TMS.replace("tracking_rms = { x2 = 1e-4 }", "tracking_rms = { x1 = 1e-4 }")
    with pytest.raises(InputError) as exc:
        parse_problem(text)
    assert exc.value.field == "design.constraints.tracking_rms.x1"
    assert "needs a reference" in exc.value.reason


@pytest.mark.parametrize(
    "old,new,field",
    [
        ('impulse = { input = "force"', 'impulse = { input = "torque"', "simulation.impulse.input"),
        ("noise = { x1 = 0.001", "noise = { x9 = 0.001", "simulation.noise.x9"),
        (
            "reference = { x2 = [0.5, 0.05] }",
            "reference = { x2 = [0.5, 0.0] }",
            "simulation.reference.x2",
        ),
    ],
)
def test_bad_simulation_entries_name_the_key(old, new, field):
    with pytest.raises(InputError) as exc:
        parse_problem(_TMS.replace(old, new))
    assert exc.value.field == field


def test_unknown_simulation_key_names_it():
    # refused when the file loads (problems.schema), before any simulation
    with pytest.raises(InputError) as exc:
        parse_problem(_TMS.replace("seed = 0", "sead = 0"))
    assert exc.value.field == "simulation.sead"


# ------------------------------------------------------------------------------------ command line
@pytest.mark.parametrize("name", PLANTS)
def test_simulate_cli_end_to_end(name, tmp_path):
    from tests.conftest import run_cli

    path = str(ROOT / "problems" / f"{name}.toml")
    p = load_problem(path)
    at = ",".join(str(t) for t in p.points["B"])
    code, out, err = run_cli(
        "simulate",
        path,
        "--at",
        at,
        "--scenario",
        "impulse",
        "--no-quantisation",
        "--no-noise",
        "--json",
        str(tmp_path / "r.json"),
        "--csv",
        str(tmp_path / "r.csv"),
        "--png",
        str(tmp_path / "r.png"),
    )
    assert code == 0, err
    assert "decay" in out and "-Re s_dom" in out
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["twin"] == "linear" and d["status"] == "completed"
    assert abs(d["decay"]["rate_per_s"] / d["decay"]["minus_re_sdom_per_s"] - 1) < 0.05
    assert (tmp_path / "r.png").stat().st_size > 10_000
    head = (tmp_path / "r.csv").read_text().splitlines()[0]
    assert head.startswith("t_s," + ",".join(p.state_names))
    # the file's own sensors (noise, quantiser), tracking, JSON on stdout
    code, out, err = run_cli(
        "simulate", path, "--at", at, "--duration", str(p.simulation["duration"] / 4)
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["scenario"] == "tracking" and set(d["tracking"]["rms"]) == set(p.state_names)


@pytest.mark.parametrize(
    "argv,field",
    [
        (["--at", "0.05,0.1"], "--at"),
        (["--at", "0.01"], "--at"),  # below the inherent 50 ms
        (["--at", "0.2", "--bandwidth", "50"], "--bandwidth"),
        (["--at", "0.2", "--scenario", "impulse", "--impulse-input", "torque"], "impulse.input"),
    ],
)
def test_simulate_cli_bad_input_exit_2(argv, field):
    from tests.conftest import run_cli

    code, out, err = run_cli("simulate", str(ROOT / "problems" / "two_mass_spring.toml"), *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and field in err


def test_simulate_cli_bad_reference_exit_2(tmp_path):
    from tests.conftest import run_cli

    f = tmp_path / "bad.toml"
    f.write_text(
        _TMS.replace("reference = { x2 = [0.5, 0.05] }", "reference = { angle = [0.5, 0.5] }")
    )
    code, _out, err = run_cli("simulate", str(f), "--at", "0.2")
    assert code == 2 and "simulation.reference.angle" in err and err.count("\n") == 1
    f.write_text(_TMS.replace("tracking_rms = { x2 = 1e-4 }", "tracking_rms = { v1 = 1e-4 }"))
    code, _out, err = run_cli("simulate", str(f), "--at", "0.2")
    assert code == 2 and "design.constraints.tracking_rms.v1" in err


def test_a_scenarios_outcome_is_the_disturbed_runs_divergence_where_the_undisturbed_held():
    """design.twin.simulation.scenario_runs, the rule both twins share, on stand-in runs: the
    base's outcome without an impulse; the disturbed run's divergence when only it diverged;
    the base's divergence, said to come without the impulse, when both did; an impulse at or
    after the end of the run refused before anything runs."""

    def runs(base_diverged, hit_diverged):
        def one(imp):
            bad = hit_diverged if imp is not None else base_diverged
            status = RunStatus.DIVERGED if bad else RunStatus.COMPLETED
            return NS(status=status, verdict=f"{status} ({imp is not None})", diverged_at=None)

        return one

    imp = NS(time=1.0)
    base, hit, status, verdict, _ = scenario_runs(runs(False, True), None, 5.0)
    assert hit is base and status == RunStatus.COMPLETED and verdict == "completed (False)"
    _, hit, status, verdict, _ = scenario_runs(runs(False, True), imp, 5.0)
    assert status == RunStatus.DIVERGED and verdict == "diverged (True)" and hit is not base
    _, _, status, verdict, _ = scenario_runs(runs(True, True), imp, 5.0)
    assert status == RunStatus.DIVERGED
    assert verdict == "diverged (False) (already without the impulse)"
    _, _, status, verdict, _ = scenario_runs(runs(False, False), imp, 5.0)
    assert status == RunStatus.COMPLETED and verdict == "completed (False)"
    with pytest.raises(InputError, match="impulse.time.*before the end of the run"):
        scenario_runs(runs(False, False), NS(time=5.0), 5.0)
