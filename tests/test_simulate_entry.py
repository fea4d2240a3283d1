"""The one entry to the twins (design.twin.simulate) and its one result (Simulation), and the one
constraint vocabulary by state name (tracking_rms = { x = ..., theta = ... } for every plant,
the cart-pendulum's former keys read as aliases by the loader only).

The cross-check of the linear twin is independent of it: the certified rightmost roots of the
delay equation (ctcr.roots) at the twin's realised delays, and at those delays plus the half
sample that the zero-order hold adds on average.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from design.grading.grader import grade
from design.search.spec import parse_design
from design.twin import LinearTwinSettings, Simulation, simulate
from problems.load import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
TMS = ROOT / "problems" / "two_mass_spring.toml"
DC = ROOT / "problems" / "dc_servo.toml"


@pytest.fixture(scope="module")
def runs(case_ii):
    """One run of each twin through the entry: the cart-pendulum tracking at P1, the
    two-mass-spring's impulse at point B (its file's sensors and duration, 40 s)."""
    tms = load_problem(TMS)
    cart = simulate(case_ii, at=case_ii.points["P1"], duration=3.0)
    lin = simulate(tms, at=tms.points["B"], scenario="impulse")
    return case_ii, cart, tms, lin


# ------------------------------------------------------------------------------ one result type
def test_both_twins_return_the_same_type(runs):
    case_ii, cart, tms, lin = runs
    assert type(cart) is type(lin) is Simulation
    assert (cart.twin, cart.scenario) == ("cart_pendulum", "tracking")
    assert (lin.twin, lin.scenario) == ("linear", "impulse")
    for sim, p in ((cart, case_ii), (lin, tms)):
        n, m = len(p.state_names), len(p.input_names)
        assert sim.state_names == p.state_names and sim.input_names == p.input_names
        for arr in (sim.state, sim.measured, sim.reference, sim.error):
            assert arr.shape == (sim.t.size, n)
        assert sim.inputs.shape == (sim.t.size, m)
        # the error is X_d - X, sample by sample, on both twins
        assert np.array_equal(sim.error, sim.reference - sim.state)
        assert sim.status == "completed" and not sim.diverged


def test_unpacks_like_python_control(runs):
    """``t, y = sim`` as python-control's TimeResponseData: y one row per state."""
    _, cart, _, lin = runs
    for sim in (cart, lin):
        t, y = sim
        assert t is sim.t and y.shape == (len(sim.state_names), sim.t.size)
        assert np.array_equal(y.T, sim.state)


def test_metrics_are_per_named_state(runs):
    _, cart, tms, lin = runs
    # the cart-pendulum's references prescribe x and theta (eq. 14): tracking is measured there
    assert cart.tracked == ("x", "theta") and set(cart.metrics) == {"x", "theta"}
    assert cart.metrics["x"]["tracking_rms"] == cart.tracking.rms["x"]
    assert cart.disturbance is None and "settling_s" not in cart.metrics["x"]
    # the linear twin measures every state; the impulse adds settling and the decay rate
    assert set(lin.metrics) == set(tms.state_names)
    for name, m in lin.metrics.items():
        assert m["tracking_rms"] <= m["tracking_peak"]
        assert m["settling_s"] == lin.disturbance.settling[name]
        assert m["decay_rate_per_s"] == lin.disturbance.rate_of(name)
    assert lin.disturbance.decay_rate == min(
        m["decay_rate_per_s"] for m in lin.metrics.values() if m["decay_rate_per_s"] is not None
    )


def test_to_dict_is_json_and_the_repr_is_one_short_line(runs):
    _, cart, _, lin = runs
    for sim in (cart, lin):
        d = json.loads(json.dumps(sim.to_dict(), allow_nan=False))
        assert d["twin"] == sim.twin and d["scenario"] == sim.scenario
        assert d["samples"] == sim.t.size and d["status"] == "completed"
        assert d["tracking"]["rms"] == pytest.approx(sim.tracking.rms)
        assert set(d["metrics"]) == set(sim.metrics)
        r = repr(sim)
        assert r.startswith("Simulation(") and "\n" not in r and len(r) < 200
    assert lin.to_dict()["disturbance"]["decay_rate_per_s"] == lin.disturbance.decay_rate
    assert cart.to_dict()["disturbance"] is None


def test_plot_makes_a_figure_or_draws_into_the_given_axes(runs):
    _, cart, _, lin = runs
    for sim in (cart, lin):
        fig = sim.plot()
        assert isinstance(fig, Figure) and len(fig.axes) == 1
        assert len(fig.axes[0].lines) >= len(sim.tracked or sim.state_names)
        host = Figure()
        ax = host.subplots()
        assert sim.plot(ax=ax) is ax and isinstance(ax, Axes) and ax.lines
    # the impulse scenario draws the response by default, one line per state (plus the marker)
    ax = Figure().subplots()
    lin.plot(ax=ax)
    assert ax.get_ylabel() == "response to the impulse"
    with pytest.raises(ValueError):
        cart.plot(which="response")


def test_csv_names_every_column(runs):
    _, cart, _, lin = runs
    head = cart.csv_text().splitlines()[0].split(",")
    assert head[:5] == ["t_s", "x_m", "theta_rad", "x_dot_m_s", "theta_dot_rad_s"]
    assert "I1_A" in head and "e_theta_rad" in head
    head = lin.csv_text().splitlines()[0].split(",")
    assert head[0] == "t_s" and "response_x2" in head


def test_gain_and_delay_point_defaults(case_ii):
    """K=None is the problem's gain in use; at=None its inherent delays (no hold buffer)."""
    a = simulate(case_ii, duration=1.0)
    b = simulate(case_ii, case_ii.K, at=case_ii.inherent, duration=1.0)
    assert a.delays.hold_samples == (0, 0) and np.array_equal(a.state, b.state)
    c = simulate(case_ii, 0.5 * case_ii.K, duration=1.0)
    assert not np.array_equal(a.inputs, c.inputs)
    with pytest.raises(InputError) as exc:
        simulate(case_ii, at=[0.001, 0.005], duration=1.0)
    assert exc.value.field == "at" and "inherent" in exc.value.reason
    with pytest.raises(InputError) as exc:
        simulate(case_ii, [[1.0, 2.0]], duration=1.0)
    assert exc.value.field == "controller.K"


# ------------------------------------------------------------------ independent cross-check
@pytest.mark.parametrize("path, point", [(TMS, "A"), (TMS, "B"), (DC, "long")])
def test_linear_decay_rate_is_the_rightmost_root_half_a_sample_later(path, point):
    """The decay rate of the linear twin's impulse response (ideal sensors) against -Re s_dom
    of the certified rightmost root (ctcr.roots) at the same realised delays.

    The zero-order hold holds each input for a sample, which delays every feedback line by
    Ts/2 on average: the twin is the delay equation at tau + Ts/2 up to O((Ts |s|)^2), not at
    tau. So the rate must agree with -Re s_dom(tau + Ts/2) within the fit's accuracy (0.2 %
    of |Re s|: one mode dominates after fit_start, measured 0.003 % to 0.04 %) plus a quarter
    of the half-sample shift |Re s(tau + Ts/2) - Re s(tau)|; and it must differ from
    -Re s_dom(tau) by that shift, to a quarter. The shift is 1.0 % and 1.2 % of Re s at the
    two-mass-spring's points (Ts = 10 ms), 3.2 % at the DC servo's unstable point "long" (a
    growing response: a negative decay rate)."""
    p = load_problem(path)
    sim = p.simulation
    ideal = LinearTwinSettings(
        transient=sim.get("transient", 2.0), fit_start=sim.get("fit_start", 1.0)
    )
    r = simulate(p, at=p.points[point], scenario="impulse", settings=ideal)
    assert r.status == "completed"
    tau = np.array(r.delays.realised)
    half = r.delays.sample_period / 2
    at_tau = rightmost_roots(p.system, tau)
    at_hold = rightmost_roots(p.system, tau + half)
    assert at_tau.certified and at_hold.certified
    re0, re1 = at_tau.dominant.real, at_hold.dominant.real
    shift = abs(re1 - re0)
    rate = r.disturbance.decay_rate
    assert rate is not None
    assert abs(rate - (-re1)) <= 2e-3 * abs(re1) + 0.25 * shift, (rate, re0, re1)
    if shift > 10 * 2e-3 * abs(re1):  # the shift stands well above the fit's accuracy
        assert abs(abs(rate - (-re0)) / shift - 1) < 0.25, (rate, re0, re1)


# ------------------------------------------------------------------ one constraint vocabulary
_ALPHA = (ROOT / "problems" / "paper_alpha.toml").read_text()
_NEW = "constraints = { tracking_rms = { x = 0.011, theta = 0.02 }, max_re_sdom = -0.05 }"


def _with_constraints(line: str) -> str:
    assert _NEW in _ALPHA
    return _ALPHA.replace(_NEW, line)


def test_former_cart_keys_give_the_same_violations_as_the_state_tables():
    """tracking_rms_x / tracking_rms_theta read as tracking_rms.x / .theta: the same spec, the
    same grade and the same violations, each naming the state. A bound of 5 mm on x fails for
    case II's gain (0.1 K; about 10 mm RMS at its scheduled point), 0.5 rad on theta holds."""
    former = "tracking_rms_x = 0.005, tracking_rms_theta = 0.5"
    tables = "tracking_rms = { x = 0.005, theta = 0.5 }"
    old = parse_problem(_with_constraints(f"constraints = {{ {former}, max_re_sdom = -0.05 }}"))
    new = parse_problem(_with_constraints(f"constraints = {{ {tables}, max_re_sdom = -0.05 }}"))
    s_old, s_new = parse_design(old), parse_design(new)
    assert s_old.constraints == s_new.constraints
    assert s_old.constraints["tracking_rms"] == {"x": 0.005, "theta": 0.5}
    assert list(s_old.constraints) == ["tracking_rms", "max_re_sdom"]
    K = 0.1 * old.K0
    g_old = grade(old, K, s_old.grading_settings(), "old keys")
    g_new = grade(new, K, s_new.grading_settings(), "new keys")
    assert g_old.schedulable and g_old.violations == g_new.violations
    (v,) = [v for v in g_old.violations if v.startswith("tracking_rms")]
    rms = g_old.performance["tracking"]["rms"]
    assert v == f"tracking_rms.x: {rms['x']:.4g} > 0.005"
    assert rms["theta"] < 0.5 and rms == g_new.performance["tracking"]["rms"]


@pytest.mark.parametrize(
    "line, field",
    [
        # an unknown state in the table
        ("constraints = { tracking_rms = { phi = 0.01 } }", "design.constraints.tracking_rms.phi"),
        (
            "constraints = { tracking_peak = { phi = 0.01 } }",
            "design.constraints.tracking_peak.phi",
        ),
        # an alias and the table bounding the same state
        (
            "constraints = { tracking_rms_x = 0.01, tracking_rms = { x = 0.02 } }",
            "design.constraints.tracking_rms_x",
        ),
        (
            "constraints = { tracking_rms = { x = 0.02 }, tracking_rms_x = 0.01 }",
            "design.constraints.tracking_rms_x",
        ),
    ],
)
def test_bad_tracking_bounds_are_one_line_errors(line, field):
    with pytest.raises(InputError) as exc:
        parse_design(parse_problem(_with_constraints(line)))
    assert exc.value.field == field
    assert "\n" not in str(exc.value) and str(exc.value).startswith(field)


def test_alias_on_a_plant_without_that_state_names_the_alias():
    text = TMS.read_text().replace(
        "tracking_rms = { x2 = 1e-4 }", "tracking_rms = { x2 = 1e-4 }\ntracking_rms_x = 1e-4"
    )
    with pytest.raises(InputError) as exc:
        parse_problem(text)
    assert exc.value.field == "design.constraints.tracking_rms_x"
    assert "no state x" in exc.value.reason
