"""ctcr.hinf: the H-infinity norm of delayed closed loops, exactly in the frequency domain.

Checked against a dense frequency sweep (400,001 points up to the proven frequency bound) at two
delay points of each plant of problems/, against python-control's Hamiltonian bisection
(control.norm(..., "inf", method="scipy")) for the delay-free loops, and against closed forms.
"""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

from ctcr.errors import InputError
from ctcr.hinf import hinf_norm, sigma_max
from ctcr.system import DelaySystem
from problems.load import load_problem

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ("two_mass_spring", "quadruple_tank", "quarter_car_sensors")


@pytest.fixture(scope="module", params=PLANTS)
def plant(request):
    return load_problem(ROOT / "problems" / f"{request.param}.toml")


@pytest.mark.parametrize("point", ["A", "B"])
def test_hinf_against_a_dense_sweep(plant, point):
    """No sweep point exceeds the norm (beyond rounding: 1e-12 relative), and the sweep's best
    point is within its own resolution of it: at a grid spacing h around a peak of curvature
    kappa the sweep misses at most kappa h^2 / 8; measured 4e-11 to 3e-9 relative, bound 1e-6."""
    tau = plant.points[point]
    h = hinf_norm(plant.system, plant.plant_B, tau)
    assert h.status == "finite" and h.value > 0
    w = np.linspace(0.0, h.omega_max, 400_001)
    s = sigma_max(plant.system, plant.plant_B, tau, w)
    assert s.max() <= h.value * (1 + 1e-12)
    assert s.max() >= h.value * (1 - 1e-6)
    # beyond omega_max the proven bound holds on a sample of frequencies
    c = np.linalg.norm(plant.system.A0, 2) + sum(np.linalg.norm(A, 2) for A in plant.system.A)
    far = h.omega_max * np.array([1.0, 1.5, 3.0, 10.0])
    assert np.all(
        sigma_max(plant.system, plant.plant_B, tau, far)
        <= np.linalg.norm(plant.plant_B, 2) / (far - c) * (1 + 1e-12)
    )
    json.dumps(h.to_dict(), allow_nan=False)


def test_delay_free_against_python_control(plant):
    """At zero delay G = (sI - (A - BK))^-1 B, a rational matrix: python-control's bisection on
    the Hamiltonian (tol 1e-10) is the independent reference. Its scipy method needs a square
    system, so B is padded with zero columns (which leaves sigma_max unchanged); agreement
    measured 1e-12 relative, bound 1e-8."""
    tau = [0.0] * plant.system.m
    h = hinf_norm(plant.system, plant.plant_B, tau)
    n, p = plant.plant_B.shape
    Bp = np.hstack([plant.plant_B, np.zeros((n, n - p))])
    ref = control.norm(
        control.ss(plant.system.delay_free, Bp, np.eye(n), np.zeros((n, n))),
        "inf",
        tol=1e-10,
        method="scipy",
    )
    assert h.value == pytest.approx(ref, rel=1e-8)


def test_scalar_closed_forms():
    """x' = -a x - b x(t - tau) + w: at tau = 0 ||G|| = 1/(a + b) at omega = 0; with a > b > 0
    the peak of 1/|i w + a + b e^{-i w tau}| is found and is at least the static 1/(a+b)."""
    s = DelaySystem([[-2.0]], [[[-1.0]]])
    h0 = hinf_norm(s, [[1.0]], [0.0])
    assert h0.value == pytest.approx(1 / 3, rel=1e-12) and h0.frequency == pytest.approx(0.0)
    h = hinf_norm(s, [[1.0]], [1.0])
    w = np.linspace(0, h.omega_max, 200_001)
    exact = 1 / np.abs(1j * w + 2 + np.exp(-1j * w))
    assert h.value == pytest.approx(exact.max(), rel=1e-8)


def test_unstable_and_on_axis_say_so():
    s = DelaySystem([[0.5]], [[[-0.1]]])
    h = hinf_norm(s, [[1.0]], [0.1])
    assert h.status == "unstable" and h.value is None and "not in H-infinity" in h.reason
    d = h.to_dict()
    assert d["value"] is None and d["reason"]
    json.dumps(d, allow_nan=False)
    # x' = -x(t - pi/2): roots +-i on the axis
    s2 = DelaySystem([[0.0]], [[[-1.0]]])
    h2 = hinf_norm(s2, [[1.0]], [np.pi / 2])
    assert h2.status == "infinite" and h2.value is None


def test_the_norm_judges_the_axis_as_the_roots_do():
    """The norm's verdict follows the certified roots' axis test (the backward error of the
    nearest axis point), not a fixed band: x' = 0.5 x - (0.5 + 1e-12) x(t - 3) has a root near
    +0.29 beside one within 1e-11 of the axis: unstable, with the roots' own count."""
    from ctcr.roots import rightmost_roots

    s = DelaySystem([[0.5]], [[[-(0.5 + 1e-12)]]])
    r = rightmost_roots(s, [3.0], 4)
    assert r.unstable_count() == 2  # as tests/test_ill_conditioned.py counts them
    h = hinf_norm(s, [[1.0]], [3.0], roots=r)
    assert h.status == "unstable" and h.value is None


def test_bad_input_names_the_field():
    s = DelaySystem([[-1.0]], [[[-0.1]]])
    with pytest.raises(InputError) as exc:
        hinf_norm(s, [[1.0], [2.0]], [0.1])
    assert exc.value.field == "B_in"
    with pytest.raises(InputError) as exc:
        hinf_norm(s, [[1.0]], [-0.1])
    assert exc.value.field == "tau"


# --- an output matrix and a feedthrough: z = C x + D w ---------------------------------------


def _sweep_and_refine(system, B, tau, C, D, w_max):
    """The independent reference: sigma_max on 0 and 20,000 log-spaced frequencies up to w_max,
    every local maximum then refined by bounded Brent iteration between its neighbours."""
    from scipy.optimize import minimize_scalar

    w = np.concatenate([[0.0], np.geomspace(1e-4, w_max, 20_000)])
    s = sigma_max(system, B, tau, w, C=C, D=D)
    best = s.max()
    for j in np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1:
        r = minimize_scalar(
            lambda x: -sigma_max(system, B, tau, [x], C=C, D=D)[0],
            bounds=(w[j - 1], w[j + 1]),
            method="bounded",
            options={"xatol": 1e-12 * max(1.0, w[j + 1])},
        )
        best = max(best, -r.fun)
    return best, s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_output_and_feedthrough_against_a_dense_sweep(seed):
    """A random output C (2 x n) and feedthrough D (2 x p) on the two-mass-spring plant (lightly
    damped: sharp peaks) at its point A: the norm agrees with a 20,000-point log sweep refined at
    every local maximum to 1e-6 relative (measured below 1e-12: both end in a Brent refinement of
    the same peak), no sweep point exceeds the proven upper bound, and the enclosure
    [value, upper] is within the requested rtol."""
    p = load_problem(ROOT / "problems" / "two_mass_spring.toml")
    rng = np.random.default_rng(seed)
    n, m = p.plant_B.shape
    C = rng.normal(size=(2, n))
    D = 0.3 * rng.normal(size=(2, m))
    tau = p.points["A"]
    h = hinf_norm(p.system, p.plant_B, tau, C=C, D=D)
    assert h.status == "finite"
    ref, s = _sweep_and_refine(p.system, p.plant_B, tau, C, D, 2 * h.omega_max)
    assert h.value == pytest.approx(ref, rel=1e-6)
    assert s.max() <= h.upper * (1 + 1e-12)
    assert h.value <= h.upper <= h.value * (1 + 1e-7) * (1 + 1e-12)
    # the end points: the static gain and the limit sigma_max(D) are lower bounds of the norm
    assert h.value >= np.linalg.norm(D, 2) and h.value >= s[0]
    json.dumps(h.to_dict(), allow_nan=False)


def test_feedthrough_closed_forms():
    """G(s) = d + 1 / (s + a): |G(i w)|^2 = d^2 + (2 d a + 1) / (w^2 + a^2), largest at w = 0,
    so ||G|| = d + 1/a. G(s) = d - k / (s + a) with 0 < k < 2 d a: |G|^2 = d^2 + (k^2 - 2 d a k)
    / (w^2 + a^2) < d^2 at every frequency, so the norm is d, the limit as w -> infinity (not
    attained). Both to 1e-12 relative (a refined peak at w = 0; the limit is sigma_max(D))."""
    a, d = 2.0, 0.5
    s = DelaySystem([[-a]], [[[0.0]]])
    h = hinf_norm(s, [[1.0]], [0.3], C=[[1.0]], D=[[d]])
    assert h.value == pytest.approx(d + 1 / a, rel=1e-12) and h.frequency == pytest.approx(0.0)
    k = d * a  # inside (0, 2 d a)
    h2 = hinf_norm(s, [[1.0]], [0.3], C=[[-k]], D=[[d]])
    assert h2.value == pytest.approx(d, rel=1e-12) and np.isinf(h2.frequency)
    rec = h2.to_dict()
    assert rec["at_infinity"] and rec["frequency_rad_s"] is None
    json.dumps(rec, allow_nan=False)


def _random_stable(rng, n, p, m):
    """A seeded random delay system whose delay-free matrix is stable (shifted left by its
    spectral abscissa plus a margin), with input B (n x p)."""
    A0 = rng.normal(size=(n, n))
    Ak = [0.5 * rng.normal(size=(n, n)) for _ in range(m)]
    shift = np.linalg.eigvals(A0 + sum(Ak)).real.max() + rng.uniform(0.2, 1.0)
    return DelaySystem(A0 - shift * np.eye(n), Ak), rng.normal(size=(n, p))


@pytest.mark.parametrize("seed", range(4))
def test_delay_free_output_and_feedthrough_against_python_control(seed):
    """At tau = 0 the loop is the rational G(s) = C (sI - A0 - sum A_k)^-1 B + D: python-control's
    Hamiltonian bisection (tol 1e-10) is the independent reference, for random stable plants
    with q outputs and p inputs; its scipy method wants a square system, so the smaller side is
    padded with zero rows or columns (sigma_max unchanged). Bound 1e-8 relative (bisection
    tolerance 1e-10 plus its eigenvalue-on-the-axis test)."""
    rng = np.random.default_rng(100 + seed)
    n, p, q, m = 4, 2, 3, 2
    system, B = _random_stable(rng, n, p, m)
    C = rng.normal(size=(q, n))
    D = 0.5 * rng.normal(size=(q, p))
    h = hinf_norm(system, B, [0.0] * m, C=C, D=D)
    k = max(p, q)
    Bp = np.hstack([B, np.zeros((n, k - p))])
    Cp = np.vstack([C, np.zeros((k - q, n))])
    Dp = np.zeros((k, k))
    Dp[:q, :p] = D
    ref = control.norm(control.ss(system.delay_free, Bp, Cp, Dp), "inf", tol=1e-10, method="scipy")
    assert h.value == pytest.approx(ref, rel=1e-8)


def test_output_shapes_are_checked():
    s = DelaySystem([[-1.0, 0.0], [0.0, -2.0]], [[[-0.1, 0.0], [0.0, -0.1]]])
    B = [[1.0], [0.0]]
    with pytest.raises(InputError) as exc:
        hinf_norm(s, B, [0.1], C=[[1.0, 0.0, 0.0]])
    assert exc.value.field == "C" and "1 x 3" in str(exc.value) and "q x 2" in str(exc.value)
    with pytest.raises(InputError) as exc:
        hinf_norm(s, B, [0.1], C=[[1.0, 0.0]], D=[[0.0, 1.0]])
    assert exc.value.field == "D" and "1 x 1" in str(exc.value) and "1 x 2" in str(exc.value)
    with pytest.raises(InputError) as exc:
        hinf_norm(s, B, [0.1], D=[[0.0]])  # C = I: D must be 2 x 1
    assert exc.value.field == "D"


# --- the problem file's output of the H-infinity bound ---------------------------------------

TMS = ROOT / "problems" / "two_mass_spring.toml"


def _with_constraints(lines: str):
    from problems.load import parse_problem

    text = TMS.read_text().replace(
        "tracking_rms = { x2 = 1e-4 }", "tracking_rms = { x2 = 1e-4 }\n" + lines
    )
    return parse_problem(text, str(TMS))


def test_problem_output_reaches_the_norm():
    """``hinf_output`` by state names and in full: the design layer's norm is hinf_norm of the
    named input's column of B to z = C x + D w, to rounding (the same computation); the default
    (no output) is the full state, and the output norm of body 2's position is below it
    (a row of the identity picks part of the state: sigma_max cannot grow)."""
    from design.grading.performance import evaluate_performance, problem_hinf
    from design.search.spec import parse_design

    p = _with_constraints('hinf = 100.0\nhinf_output = { states = ["x2"], inputs = ["force"] }')
    spec = parse_design(p)
    out = spec.constraints["hinf_output"]
    assert out == {"inputs": ["force"], "C": [[0.0, 1.0, 0.0, 0.0]], "D": [[0.0]]}
    tau = p.points["A"]
    h = problem_hinf(p, tau, out)
    direct = hinf_norm(p.system, p.plant_B, tau, C=[[0.0, 1.0, 0.0, 0.0]])
    assert h.value == pytest.approx(direct.value, rel=1e-12)
    assert h.value <= problem_hinf(p, tau).value * (1 + 1e-12)
    perf = evaluate_performance(p, tau, spec.constraints, duration=1.0)
    assert perf["hinf"]["value"] == pytest.approx(h.value, rel=1e-12)
    full = _with_constraints("hinf = 100.0\nhinf_output = { C = [[0, 1, 0, 0]], D = [[0.25]] }")
    hd = problem_hinf(full, tau, parse_design(full).constraints["hinf_output"])
    ref = hinf_norm(p.system, p.plant_B, tau, C=[[0.0, 1.0, 0.0, 0.0]], D=[[0.25]])
    assert hd.value == pytest.approx(ref.value, rel=1e-12) and hd.value >= 0.25


@pytest.mark.parametrize(
    "lines,field",
    [
        ('hinf = 1.0\nhinf_output = { states = ["x3"] }', "design.constraints.hinf_output.states"),
        (
            'hinf = 1.0\nhinf_output = { states = ["x2"], inputs = ["torque"] }',
            "design.constraints.hinf_output.inputs",
        ),
        ("hinf = 1.0\nhinf_output = { C = [[1, 0, 0]] }", "design.constraints.hinf_output.C"),
        (
            "hinf = 1.0\nhinf_output = { C = [[1, 0, 0, 0]], D = [[0, 0]] }",
            "design.constraints.hinf_output.D",
        ),
        ('hinf = 1.0\nhinf_output = { state = ["x2"] }', "design.constraints.hinf_output.state"),
        ('hinf_output = { states = ["x2"] }', "design.constraints.hinf_output"),
    ],
)
def test_problem_output_refused_at_load_naming_the_key(lines, field):
    """An output naming a state or an input the plant has not got, of the wrong shape, with an
    unknown key, or without the bound it belongs to: refused when the file loads."""
    with pytest.raises(InputError) as exc:
        _with_constraints(lines)
    assert exc.value.field == field


def test_certification_closes_from_a_coarse_grid():
    """With the starting grid cut to 100 points on the stiff quarter-car (||A0|| ~ 7e3, so the
    spacing is ~140 rad/s against a peak at 96 rad/s: the grid holds little beyond the roots'
    frequencies), the branch and bound alone refines it until the enclosure closes, and ends on
    the norm of the fine grid to 1e-6 relative (measured 2e-16: the same peak, refined)."""
    p = load_problem(ROOT / "problems" / "quarter_car_sensors.toml")
    tau = p.points["B"]
    fine = hinf_norm(p.system, p.plant_B, tau)
    coarse = hinf_norm(p.system, p.plant_B, tau, max_points=100)
    assert coarse.value == pytest.approx(fine.value, rel=1e-6)
    assert coarse.upper <= coarse.value * (1 + 1e-7) * (1 + 1e-12)
