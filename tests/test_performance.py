"""Generic performance constraints (design.grading.performance, spec): tracking bounds named
by state names, settling time after an impulse, the H-infinity norm, for any plant."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ctcr.errors import InputError
from design.grading.performance import evaluate_performance, performance_violations
from design.search.spec import parse_design
from problems.load import load_problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
QCAR = ROOT / "problems" / "quarter_car_sensors.toml"


def test_spec_accepts_generic_keys_by_state_name():
    p = load_problem(QCAR)
    text = QCAR.read_text().replace(
        "tracking_rms = { deflection = 2e-5 }",
        "tracking_rms = { deflection = 2e-5 }\ntracking_peak = { deflection = 1e-4 }\n"
        "settling_time = 0.6\nhinf = 0.01",
    )
    spec = parse_design(parse_problem(text, str(QCAR)))
    assert spec.constraints["tracking_rms"] == {"deflection": 2e-5}
    assert spec.constraints["tracking_peak"] == {"deflection": 1e-4}
    assert spec.constraints["settling_time"] == 0.6 and spec.constraints["hinf"] == 0.01
    assert parse_design(p).constraints["tracking_rms"] == {"deflection": 2e-5}


@pytest.mark.parametrize(
    "line,field",
    [
        ("hinf = -1.0", "design.constraints.hinf"),
        ("tracking_peak = { nope = 1.0 }", "design.constraints.tracking_peak.nope"),
        ("tracking_peak = { tyre = 1.0 }", "design.constraints.tracking_peak.tyre"),  # no reference
    ],
)
def test_bad_constraints_name_the_key(line, field):
    text = QCAR.read_text().replace(
        "tracking_rms = { deflection = 2e-5 }", "tracking_rms = { deflection = 2e-5 }\n" + line
    )
    with pytest.raises(InputError) as exc:
        parse_design(parse_problem(text, str(QCAR)))
    assert exc.value.field == field


def test_evaluate_and_violations_on_the_quarter_car():
    p = load_problem(QCAR)
    cons = {
        "tracking_rms": {"deflection": 2e-5},
        "tracking_peak": {"deflection": 1e-9},
        "settling_time": 0.6,
        "hinf": 1e-3,
    }
    perf = evaluate_performance(p, p.points["A"], cons, duration=1.0)
    json.dumps(perf, allow_nan=False)
    assert perf["tracking"]["rms"]["deflection"] < 2e-5
    assert perf["impulse"]["settling_time_s"] < 0.6
    assert perf["hinf"]["status"] == "finite" and perf["hinf"]["value"] < 1e-3
    v = performance_violations(perf, cons)
    assert len(v) == 1 and v[0].startswith("tracking_peak.deflection")
    # beyond the boundary: the norm is infinite and said so
    bad = evaluate_performance(p, [0.005, 0.025], {"hinf": 1.0}, duration=1.0)
    assert bad["hinf"]["value"] is None
    assert performance_violations(bad, {"hinf": 1.0})[0].startswith("hinf: unstable")


def test_cart_pendulum_generic_keys_map_to_its_twin(case_ii):
    perf = evaluate_performance(
        case_ii, case_ii.points["P1"], {"tracking_rms": {"x": 1.0}}, duration=3.0
    )
    assert set(perf["tracking"]["rms"]) == {"x", "theta"}
    assert performance_violations(perf, {"tracking_rms": {"x": 1.0}}) == []


def test_design_twin_runs_as_long_as_simulate_unless_told():
    """A tracking bound is checked on the run `simulate` makes: the linear twin's design runs
    default to simulation.duration (two-mass-spring: 40 s, transient 5 s; the paper's 6 s would
    score 1 s of a 20 s-period reference), the cart-pendulum's keep the paper's 6 s, and an
    explicit design.twin.duration wins."""
    from design.twin.linear import default_duration

    tms = load_problem(ROOT / "problems" / "two_mass_spring.toml")
    assert parse_design(tms).twin_duration == default_duration(tms) == 40.0
    assert parse_design(load_problem("case_ii")).twin_duration == 6.0
    tank = load_problem(ROOT / "problems" / "quadruple_tank.toml")
    assert parse_design(tank).twin_duration == 600.0 and default_duration(tank) == 800.0
