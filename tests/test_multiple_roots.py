"""Non-smooth optima of the spectral abscissa: gains whose rightmost root is double or triple.

Multiplicity-induced dominancy (MID): for a delayed loop whose characteristic quasipolynomial
has as many free gains as it takes, the root of largest multiplicity the gains can make is the
rightmost root, and the gains that make it minimise the spectral abscissa. The closed forms
below are derived here from the conditions f = f' = (f'' =) 0 and checked numerically, the
multiplicity by the argument principle (a count that shares nothing with the design's descent):

* x' = a x + u, u = -k x(t - tau): f(s) = s - a + k e^{-s tau}; f' = 1 - k tau e^{-s tau} = 0
  gives k e^{-s tau} = 1 / tau, so the double root is s* = a - 1/tau at k* = e^{a tau - 1} / tau.
  Below k* the two rightmost roots are real and the larger rises as k falls; above it they are a
  complex pair whose real part rises with k: the abscissa is smallest exactly where they meet.
* x'' + a1 x' + a0 x = b u, u = -k1 x(t - tau) - k2 x'(t - tau): f = P + Q e^{-s tau} with
  P = s^2 + a1 s + a0, Q = alpha + beta s (alpha = b k1, beta = b k2). f = 0 gives
  Q e^{-s tau} = -P; f' = 0 gives beta e^{-s tau} = -(tau P + P'); f'' = 0 then reads
  tau^2 P + 2 tau P' + 2 = 0, whose larger root is
  s0 = -a1/2 - 2/tau + sqrt((a1^2 - 4 a0) tau^2 + 8) / (2 tau), the triple root of
  Boussaada, Niculescu et al. (2020) and Mazanti, Boussaada & Niculescu (2021) (for the double
  integrator s0 = -(2 - sqrt 2) / tau); beta = -(tau P + P') e^{s0 tau}, alpha = -P e^{s0 tau}
  - beta s0.
* The same plant with its two lines on two delays, at tau_p = tau_v = tau: a two-delay system
  with the same quasipolynomial, so the same triple root.

The abscissa search (``kind = "abscissa"``) runs from a problem file in tmp_path from a gain away
from the optimum; its certified rightmost root must be within 1e-3 of the closed form.

References
----------
I. Boussaada, S. Tliba, S.-I. Niculescu, H. U. Unal, T. Vyhlidal, "Further remarks on the effect
of multiple spectral values on the dynamics of time-delay systems. Application to the control of
a mechanical system", Linear Algebra Appl. 542, 2018; I. Boussaada, S.-I. Niculescu, A. El Ati,
R. Perez-Ramos, K. Trabelsi, "Multiplicity-induced-dominancy in parametric second-order delay
differential equations: analysis and application in control design", ESAIM: COCV 26, 2020.
G. Mazanti, I. Boussaada, S.-I. Niculescu, "Multiplicity-induced-dominancy for delay-differential
equations of retarded type", J. Differential Equations 286, 2021.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctcr.argument import count_right_of
from ctcr.roots import rightmost_roots
from design import design
from design.execution import CandidateStore, Executor
from problems.load import load_problem

A, TAU = 1.0, 0.5  # first-order plant x' = x + u, delay 0.5 s: s* = -1, k* = 2 / sqrt(e)


def first_order_optimum(a: float, tau: float) -> tuple[float, float]:
    """(s*, k*) of the double root of s - a + k e^{-s tau}."""
    return a - 1.0 / tau, math.exp(a * tau - 1.0) / tau


def second_order_optimum(a0: float, a1: float, b: float, tau: float):
    """(s0, k1, k2) of the triple root of s^2 + a1 s + a0 + b (k2 s + k1) e^{-s tau}."""
    s0 = -a1 / 2 - 2 / tau + math.sqrt((a1 * a1 - 4 * a0) * tau * tau + 8) / (2 * tau)
    P, dP = s0 * s0 + a1 * s0 + a0, 2 * s0 + a1
    beta = -(tau * P + dP) * math.exp(s0 * tau)
    alpha = -P * math.exp(s0 * tau) - beta * s0
    return s0, alpha / b, beta / b


def _file(tmp_path, name, plant, lines, names, tau, K, entries, bounds):
    """A feedback-form problem file whose [design] runs the abscissa search from K."""
    m = len(names)
    f = tmp_path / f"{name}.toml"
    f.write_text(
        f'title = "{name}"\n[plant]\n{plant}\n[controller]\nK = [{list(K)}]\n'
        f'[delays]\nkind = "measurement"\nlines = {lines}\nnames = {names}\n'
        f"inherent = {[tau] * m}\nsample_period = 0.01\n"
        f"[analysis]\nbox = {[[0.0, 2 * tau]] * m}\n"
        f'[design]\nchoose = "re_sdom"\n[design.search]\nkind = "abscissa"\n'
        f"entries = {entries}\nbounds = {bounds}\nstarts = 1\n".replace("'", '"')
    )
    return load_problem(str(f))


def _first_order(tmp_path, k0):
    return _file(
        tmp_path,
        "first_order",
        f'A = [[{A}]]\nB = [[1.0]]\nstate_names = ["x"]\ninput_names = ["u"]',
        [[0]],
        ["tau"],
        TAU,
        [k0],
        [[0, 0]],
        [[0.5, 3.0]],
    )


def _second_order(tmp_path, a0, a1, b, tau, k0, delays):
    plant = (
        f"A = [[0.0, 1.0], [{-a0}, {-a1}]]\nB = [[0.0], [{b}]]\n"
        'state_names = ["x", "v"]\ninput_names = ["u"]'
    )
    lines, names = ([[0, 1]], ["tau"]) if delays == 1 else ([[0], [1]], ["tau_p", "tau_v"])
    return _file(
        tmp_path,
        f"second_order_{delays}",
        plant,
        lines,
        names,
        tau,
        k0,
        [[0, 0], [0, 1]],
        [[-1.0, 2.0], [-1.0, 2.0]],
    )


def _multiplicity(system, tau, s0, eps):
    """Roots right of s0 - eps and right of s0 + eps, by the argument principle."""
    hints = np.array([complex(s0)])
    left = count_right_of(system.A0, system.A, tau, s0 - eps, hints=hints)
    right = count_right_of(system.A0, system.A, tau, s0 + eps, hints=hints)
    return left, right


def test_first_order_closed_form_is_a_double_rightmost_root(tmp_path):
    """f(s*) = f'(s*) = 0 to rounding, f''(s*) = k* tau^2 e^{-s* tau} != 0 (exactly double), and
    the argument principle counts two roots right of s* - 1e-3 and none right of s* + 1e-3: the
    double root is the rightmost (no other root is within 1e-3 of it: the next are complex at
    Re s < -5). From first principles the abscissa is minimal there: on gains 1 % to 20 % either
    side the certified rightmost root lies right of s* (by more than 1e-6: the abscissa grows
    like sqrt(k* - k) below k*, linearly above)."""
    s, k = first_order_optimum(A, TAU)
    f = s - A + k * math.exp(-s * TAU)
    df = 1 - k * TAU * math.exp(-s * TAU)
    assert abs(f) < 1e-14 and abs(df) < 1e-14 and k * TAU**2 * math.exp(-s * TAU) > 0.1
    p = _first_order(tmp_path, k)
    sys_k = p.with_gain(np.array([[k]]), 1.0).system
    assert _multiplicity(sys_k, [TAU], s, 1e-3) == (2, 0)
    for r in (0.8, 0.95, 0.99, 1.01, 1.05, 1.2):
        other = p.with_gain(np.array([[r * k]]), 1.0).system
        assert rightmost_roots(other, [TAU], count=4).dominant.real > s + 1e-6


@pytest.mark.parametrize("a0,a1", [(0.0, 0.0), (0.5, 1.0)])
def test_second_order_closed_form_is_a_triple_rightmost_root(tmp_path, a0, a1):
    """f = f' = f'' = 0 at s0 (to 1e-12: the closed form's rounding), f''' != 0 (exactly triple),
    three roots right of s0 - 1e-3 and none right of s0 + 1e-3 by the argument principle; and on
    eight gains around the optimum (steps of 2 % of the gains' scale) the certified abscissa is
    right of s0: a local minimum, as MID says."""
    tau, b = 1.0, 1.0
    s0, k1, k2 = second_order_optimum(a0, a1, b, tau)
    e = math.exp(-s0 * tau)
    al, be = b * k1, b * k2
    P, dP = s0 * s0 + a1 * s0 + a0, 2 * s0 + a1
    Q = al + be * s0
    f0 = P + Q * e
    f1 = dP + (be - tau * Q) * e
    f2 = 2 + (-2 * tau * be + tau * tau * Q) * e
    f3 = (3 * tau * tau * be - tau**3 * Q) * e
    assert max(abs(f0), abs(f1), abs(f2)) < 1e-12 and abs(f3) > 1e-3
    p = _second_order(tmp_path, a0, a1, b, tau, (k1, k2), 1)
    system = p.with_gain(np.array([[k1, k2]]), 1.0).system
    assert _multiplicity(system, [tau], s0, 1e-3) == (3, 0)
    h = 0.02 * max(abs(k1), abs(k2))
    for ang in np.arange(8) * np.pi / 4:
        K = np.array([[k1 + h * np.cos(ang), k2 + h * np.sin(ang)]])
        r = rightmost_roots(p.with_gain(K, 1.0).system, [tau], count=6).dominant.real
        assert r > s0 + 1e-6


def _designed(p, tmp_path):
    with Executor(CandidateStore(tmp_path / "store"), workers=1) as ex:
        r = design(p, executor=ex)
    assert r.status == "ok", (r.status, [(c.label, c.reason) for c in r.candidates])
    best = r.best
    assert best.roots["certified"] and list(best.tau) == list(p.inherent)
    return best


@pytest.mark.parametrize("k0", [1.05, 2.5])
def test_abscissa_search_reaches_the_double_root(tmp_path, k0):
    """From below k* (two real roots, the abscissa's steep sqrt side: the descent has to carry a
    real root off the axis as the pair coalesces) and from above (a complex pair): the designed
    gain's certified rightmost root is within 1e-3 of s* (measured 4e-5 from below, 4e-11 from
    above) and the gain within 1e-3 of k* (measured 2e-7)."""
    s, k = first_order_optimum(A, TAU)
    best = _designed(_first_order(tmp_path, k0), tmp_path)
    assert best.scheduled_re_sdom == pytest.approx(s, abs=1e-3)
    assert best.scheduled_re_sdom >= s - 1e-9  # no gain beats the optimum
    assert best.K[0][0] == pytest.approx(k, abs=1e-3)


@pytest.mark.parametrize(
    "a0,a1,delays,k0",
    [
        (0.0, 0.0, 1, (0.2, 0.8)),  # the delayed double integrator
        (0.5, 1.0, 1, (0.0, 0.2)),  # a damped oscillator
        (0.5, 1.0, 2, (0.0, 0.2)),  # the same, each line on its own delay, both at tau
    ],
)
def test_abscissa_search_reaches_the_triple_root(tmp_path, a0, a1, delays, k0):
    """Two gains, one or two delays: the designed gain's certified rightmost root is within 1e-3
    of the triple root s0 (measured 6e-5 for the double integrator, 2e-6 for the oscillator) and
    each gain within 1e-3 of the closed form (measured below 7e-5)."""
    tau, b = 1.0, 1.0
    s0, k1, k2 = second_order_optimum(a0, a1, b, tau)
    best = _designed(_second_order(tmp_path, a0, a1, b, tau, k0, delays), tmp_path)
    assert best.scheduled_re_sdom == pytest.approx(s0, abs=1e-3)
    assert best.scheduled_re_sdom >= s0 - 1e-6
    assert best.K[0] == pytest.approx([k1, k2], abs=1e-3)
