"""Verdicts on badly scaled and non-normal plants (issue 22, item 0).

Every verdict here is checked against a count that does not use the map: the characteristic
function of a triangular plant factors into scalar equations whose roots and crossings are
known in closed form (Hayes: s + a + b e^{-s tau} has crossings only for |b| > a, at
omega = sqrt(b^2 - a^2)), and the argument principle (:func:`ctcr.argument.count_right_of`)
counts the roots right of a vertical line from det Delta alone.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from ctcr import DelaySystem, point_stability, rightmost_roots, stability_map
from ctcr.argument import count_right_of
from ctcr.balance import backward_tol, balance_terms, zero_root_error
from ctcr.roots import RootsResult, check_against_ctcr, rhp_roots, roots_verdict
from design import Given, design
from design.jobs.stages import point_roots
from problems.load import load_problem

from tests.conftest import run_cli

COUPLINGS = [1e4, 1e6, 1e8, 1e10, 1e12]


def factor_count(a: float, b: float, tau: float, sigma: float = 0.0) -> int:
    """Roots of s + a + b e^{-s tau} right of Re s = sigma, by the argument principle."""
    k = count_right_of(np.array([[-a]]), (np.array([[-b]]),), np.array([tau]), sigma)
    assert k is not None
    return k


def hayes_crossing(a: float, b: float) -> tuple:
    """(tau*, omega) of the first crossing of s + a + b e^{-s tau} = 0 (|b| > a)."""
    w = np.sqrt(b * b - a * a)
    return float(np.arccos(-a / b) / w), float(w)


def triangular(c: float, lower: float = 0.0) -> DelaySystem:
    """A0 = [[-1, c], [lower, -2]], A1 = -0.1 I: factors s + 1 + 0.1 e^{-s tau}, s + 2 + ..."""
    return DelaySystem(np.array([[-1.0, c], [lower, -2.0]]), (-0.1 * np.eye(2),))


@pytest.mark.parametrize("c", COUPLINGS)
def test_triangular_coupling_is_stable_for_every_delay(c):
    """Both factors have |b| = 0.1 below a: no crossing, no root right of the axis at any delay.

    The map must say so (no zero root: det(A0 + A1) = 2.31), and so must the point verdicts of
    both routes; the roots of the plant are those of the two scalar factors.
    """
    sysm = triangular(c)
    m = stability_map(sysm, [[0.0, 10.0]])
    assert m.zero_root is False and not any("s = 0" in r for r in m.remarks)
    assert m.crossings == () and m.unstable_roots_at_origin == 0
    assert m.stable_intervals == ((0.0, 10.0),)
    taus = [0.0, 0.3, 1.0, 3.0, 7.5, 10.0]
    for t in taus:
        v = m.query(t)
        assert (v.verdict, v.unstable_roots) == ("stable", 0)
        assert factor_count(1.0, 0.1, t) + factor_count(2.0, 0.1, t) == 0
    rows = point_stability(sysm, [[t] for t in taus])
    assert [r["verdict"] for r in rows] == ["stable"] * len(taus)
    for t in (0.3, 3.0):
        r = rhp_roots(sysm, [t])
        assert roots_verdict(sysm, [t], r)[:2] == ("stable", 0)
        # The roots are those of the factors: each rightmost pair polished to ~1e-12 relative,
        # compared at 1e-8 (DUPLICATE_TOL: two roots closer than that are one root).
        f1 = rightmost_roots(DelaySystem([[-1.0]], ([[-0.1]],)), [t], 4).roots
        f2 = rightmost_roots(DelaySystem([[-2.0]], ([[-0.1]],)), [t], 4).roots
        want = np.concatenate([f1, f2])
        want = want[np.argsort(-want.real)][:2]
        assert np.allclose(r.roots[:2], want, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("c", COUPLINGS)
def test_triangular_coupling_in_the_delayed_matrix_and_two_delays(c):
    """A non-normal delayed term and a second delay: s + 1 + 0.1 e^{-s tau1} + 0.05 e^{-s tau2}
    and s + 2 + ... are stable for every delay pair (1 > 0.15): no curve, the whole box stable."""
    A1 = np.array([[-0.1, c], [0.0, -0.1]])
    A2 = np.array([[-0.05, -c], [0.0, -0.05]])
    sysm = DelaySystem(np.array([[-1.0, c], [0.0, -2.0]]), (A1, A2))
    m = stability_map(sysm, [[0.0, 2.0], [0.0, 2.0]])
    assert m.zero_root is False and m.curves == ()
    # (the faces are noded with shapely; their union carries ~1e-11 of rounding: 1e-9)
    assert m.stable_area == pytest.approx(4.0, rel=1e-9)
    for p in ((0.5, 1.5), (2.0, 0.1), (1.0, 1.0)):
        assert m.query(p).verdict == "stable"
        r = rhp_roots(sysm, list(p))
        assert r.certified and roots_verdict(sysm, list(p), r)[:2] == ("stable", 0)


@pytest.mark.parametrize("c", [1e4, 1e8, 1e12])
@pytest.mark.parametrize("lower", [0.0, 1e-30])
def test_triangular_coupling_with_crossings_matches_the_factors(c, lower):
    """A0 = [[-1, c], [lower, -3]], A1 = diag(-2, -0.1): the first factor s + 1 + 2 e^{-s tau}
    crosses at the closed-form Hayes delays, the second never. (lower = 1e-30 makes the pattern
    irreducible, balanced by gebal: det changes by 1e-22, nothing a map can see.)"""
    A0 = np.array([[-1.0, c], [lower, -3.0]])
    sysm = DelaySystem(A0, (np.diag([-2.0, -0.1]),))
    tau_star, w = hayes_crossing(1.0, 2.0)
    hi = 3.7 * tau_star
    m = stability_map(sysm, [[0.0, hi]])
    assert m.zero_root is False
    # Offspring at tau* + 2 pi j / omega (polished by Newton to ~1e-12; 1e-9 relative).
    expect = [tau_star + 2 * np.pi * j / w for j in range(4) if tau_star + 2 * np.pi * j / w <= hi]
    assert [x.tau for x in m.crossings] == pytest.approx(expect, rel=1e-9)
    assert all(x.omega == pytest.approx(w, rel=1e-9) for x in m.crossings)
    for a, b, n in m.intervals:
        t = 0.5 * (a + b)
        assert n == factor_count(1.0, 2.0, t) + factor_count(3.0, 0.1, t), t
        assert m.query(t).unstable_roots == n


def test_balanced_and_unbalanced_copies_give_the_same_single_delay_map():
    """T^-1 A T with T = diag(1, 1e5, 1e-5): the same characteristic function, entries spread
    over 1e10. Crossings (polished to ~1e-12) agree to 1e-9 relative, counts exactly, the
    rightmost roots to 1e-8 relative (DUPLICATE_TOL)."""
    rng = np.random.default_rng(3)
    A0 = rng.normal(size=(3, 3)) - 2 * np.eye(3)
    A1 = rng.normal(size=(3, 3)) * 1.5
    T = np.diag([1.0, 1e5, 1e-5])
    Ti = np.diag(1.0 / np.diag(T))
    plain = DelaySystem(A0, (A1,))
    scaled = DelaySystem(Ti @ A0 @ T, (Ti @ A1 @ T,))
    mp, ms = stability_map(plain, [[0.0, 6.0]]), stability_map(scaled, [[0.0, 6.0]])
    assert ms.remarks == mp.remarks and ms.zero_root is mp.zero_root is False
    assert len(ms.crossings) == len(mp.crossings) > 2
    assert [c.tau for c in ms.crossings] == pytest.approx([c.tau for c in mp.crossings], rel=1e-9)
    assert [n for *_, n in ms.intervals] == [n for *_, n in mp.intervals]
    for a, b, n in mp.intervals:
        t = 0.5 * (a + b)
        assert ms.query(t).verdict == mp.query(t).verdict
        k = count_right_of(A0, (A1,), np.array([t]), 0.0)
        assert k == n
    for t in (0.5, 2.0, 5.0):
        rp, rs = rightmost_roots(plain, [t]), rightmost_roots(scaled, [t])
        assert rp.certified and rs.certified
        assert np.allclose(rs.roots, rp.roots, rtol=1e-8, atol=1e-10)
        vp = roots_verdict(plain, [t], rhp_roots(plain, [t]))
        vs = roots_verdict(scaled, [t], rhp_roots(scaled, [t]))
        assert vp[:2] == vs[:2]


def test_balanced_and_unbalanced_copies_give_the_same_two_delay_map():
    """The same for two delays: without the scaling the unbalanced copy could not even be traced
    (odd cells at the finest grid). Counts at sample points agree with each other and with the
    argument principle; the stable areas agree to the chord error of the drawn polygons."""
    rng = np.random.default_rng(3)
    A0 = rng.normal(size=(3, 3)) - 2 * np.eye(3)
    A1 = rng.normal(size=(3, 3)) * 1.5
    A2 = rng.normal(size=(3, 3)) * 0.8
    T = np.diag([1.0, 1e3, 1e-3])
    Ti = np.diag(1.0 / np.diag(T))
    plain = DelaySystem(A0, (A1, A2))
    scaled = DelaySystem(Ti @ A0 @ T, (Ti @ A1 @ T, Ti @ A2 @ T))
    box = [[0.0, 2.0], [0.0, 2.0]]
    mp, ms = stability_map(plain, box), stability_map(scaled, box)
    assert len(ms.curves) == len(mp.curves)
    assert ms.stable_area == pytest.approx(mp.stable_area, rel=1e-6, abs=1e-9)
    for p in ((0.2, 0.3), (1.0, 0.5), (1.7, 1.9), (0.05, 1.2)):
        vp, vs = mp.query(p), ms.query(p)
        assert (vp.verdict, vp.unstable_roots) == (vs.verdict, vs.unstable_roots)
        assert vp.unstable_roots == count_right_of(A0, (A1, A2), np.array(p), 0.0)


def test_near_axis_root_does_not_hide_an_unstable_one():
    """x' = 0.5 x - (0.5 + 1e-12) x(t - tau) at tau = 3: real roots near +0.2914 and +2e-12.

    det(A0 + A1) = -1e-12 is far above rounding for terms of size 1 (backward error 1e-12 vs
    16 eps): no zero root for every delay. The verdict is "unstable" on the map, on the roots
    and on the command line; the two real roots are found by bracketing the scalar equation
    and the argument principle counts exactly two roots right of Re s = -1e-3.
    """
    a0, a1 = 0.5, -(0.5 + 1e-12)
    sysm = DelaySystem([[a0]], ([[a1]],))
    assert zero_root_error(sysm.A0, sysm.A) > 100 * backward_tol(1)

    def f(s):
        return s - a0 - a1 * np.exp(-3.0 * s)

    big, small = brentq(f, 0.1, 0.5, xtol=1e-15), brentq(f, 1e-13, 1e-10, xtol=1e-25)
    assert big == pytest.approx(0.2914, abs=1e-4) and 0 < small < 1e-11
    assert count_right_of(sysm.A0, sysm.A, np.array([3.0]), -1e-3) == 2

    m = stability_map(sysm, [[0.0, 5.0]])
    assert m.zero_root is False
    v = m.query(3.0)
    assert (v.verdict, v.unstable_roots) == ("unstable", 2)
    (row,) = point_stability(sysm, [[3.0]])
    assert (row["verdict"], row["unstable_roots"]) == ("unstable", 2)
    r = rhp_roots(sysm, [3.0])
    verdict, n, _ = roots_verdict(sysm, [3.0], r)
    assert (verdict, n) == ("unstable", 2)
    assert np.sort(r.roots.real[r.roots.real > 0]) == pytest.approx([small, big], rel=1e-6)
    # The cross-check of the two routes compares the counts: no root is on the axis here.
    out = check_against_ctcr(sysm, [3.0], stability=m)
    assert (out["verdict"], out["ctcr"], out["roots"]) == ("unstable", 2, 2)


def test_root_on_the_axis_beside_a_root_certainly_right_is_unstable():
    """Hayes s + 1 + 2 e^{-s tau} at its second crossing tau* + 2 pi / omega: one pair on the
    axis, one pair certainly right (counted by the argument principle just below, where the
    crossing pair is still left). "unstable", naming the root on the axis; at the first
    crossing nothing is right: "boundary", naming it."""
    sysm = DelaySystem([[-1.0]], ([[-2.0]],))
    tau_star, w = hayes_crossing(1.0, 2.0)
    second = tau_star + 2 * np.pi / w
    m = stability_map(sysm, [[0.0, 1.2 * second]])
    assert factor_count(1.0, 2.0, second * (1 - 1e-6)) == 2
    v = m.query(second)
    assert (v.verdict, v.unstable_roots) == ("unstable", 2)
    assert f"{w:.6g}" in v.reason and "on the axis" in v.reason
    first = m.query(tau_star)
    assert first.verdict == "boundary" and f"{w:.6g}" in first.reason
    # The roots route decides the same from the roots alone.
    for t, want in ((second, "unstable"), (tau_star, "boundary")):
        got, _, why = roots_verdict(sysm, [t], rhp_roots(sysm, [t]))
        assert got == want and f"{w:.6g}" in why


def test_a_genuine_zero_root_is_still_found_in_a_badly_scaled_copy():
    """The cart integrator with no position feedback (det(A0 + A1) = 0 exactly) stays a zero
    root for every delay when its states are rescaled by 1e6; a sum that is singular only to
    1e-9 relative is not one (backward error far above rounding)."""
    A0 = np.array([[0.0, 1.0], [0.0, -1.0]])
    A1 = np.array([[0.0, 0.0], [0.0, -0.5]])
    T = np.diag([1e6, 1e-6])
    Ti = np.diag(1.0 / np.diag(T))
    for a0, a1 in ((A0, A1), (Ti @ A0 @ T, Ti @ A1 @ T)):
        m = stability_map(DelaySystem(a0, (a1,)), [[0.0, 5.0]])
        assert m.zero_root is True and m.stable_intervals == ()
        v = m.query(1.0)
        assert v.verdict == "boundary" and "s = 0" in v.reason
    near = A0.copy()
    near[1, 0] = -1e-9  # det(A0 + A1) = 1e-9 with terms of size ~1.5
    assert zero_root_error(near, (A1,)) > 1e3 * backward_tol(2)
    assert stability_map(DelaySystem(near, (A1,)), [[0.0, 5.0]]).zero_root is False


def test_balancing_is_exact_and_shrinks_the_coupling():
    """Powers of two only: D^-1 A D reproduces A entry by entry when scaled back; the 1e12
    coupling of a triangular plant ends at the size of its diagonal blocks."""
    A0 = np.array([[-1.0, 1e12, 3.0], [0.0, -2.0, 0.0], [0.5, 7.0, -4.0]])
    A1 = np.array([[-0.1, 0.0, 0.0], [0.0, -0.1, 0.0], [0.0, 0.0, -0.3]])
    B0, (B1,), e = balance_terms(A0, (A1,))
    assert np.max(np.abs(B0)) <= 8.0
    np.testing.assert_array_equal(np.ldexp(B0, e[:, None] - e[None, :]), A0)
    np.testing.assert_array_equal(np.ldexp(B1, e[:, None] - e[None, :]), A1)
    lam = np.sort_complex(np.linalg.eigvals(B0 + B1))
    # The eigenvalues of the (exactly similar) balanced sum; the plain one is triangular by
    # blocks: -2.1 and the eigenvalues of the 2 x 2 block of states 0 and 2.
    block = (A0 + A1)[np.ix_([0, 2], [0, 2])]
    want = np.sort_complex(np.concatenate([[-2.1], np.linalg.eigvals(block)]))
    assert np.allclose(lam, want, rtol=1e-12)


def test_cli_map_and_stability_on_the_ill_conditioned_cases(tmp_path):
    """``delaysched map`` and ``delaysched stability`` on problem files of both cases."""
    tri = tmp_path / "tri.toml"
    tri.write_text(
        "[system]\nA0 = [[-1.0, 1e8], [0.0, -2.0]]\nA = [ [[-0.1, 0.0], [0.0, -0.1]] ]\n"
        "[analysis]\nbox = [[0.0, 10.0]]\n"
    )
    code, out, err = run_cli("map", str(tri))
    assert code == 0, err
    d = json.loads(out)
    assert d["stable_intervals"] == [[0.0, 10.0]] and d["crossings"] == []
    assert not any("s = 0" in r for r in d["remarks"])
    code, out, err = run_cli(
        "stability", str(tri), "--at", "0", "--at", "3", "--at", "10", "--json"
    )
    assert code == 0, err
    pts = json.loads(out)["points"]
    assert [p["verdict"] for p in pts] == ["stable"] * 3
    scal = tmp_path / "scalar.toml"
    scal.write_text(
        "[system]\nA0 = [[0.5]]\nA = [ [[-0.500000000001]] ]\n[analysis]\nbox = [[0.0, 5.0]]\n"
    )
    code, out, err = run_cli("stability", str(scal), "--at", "3", "--json")
    assert code == 0, err
    (p,) = json.loads(out)["points"]
    assert (p["verdict"], p["unstable_roots"]) == ("unstable", 2)
    assert factor_count(-0.5, 0.500000000001, 3.0, -1e-3) == 2


@pytest.mark.parametrize("c", [1e8, 1e12])
def test_three_delays_on_a_strong_coupling_answered_by_the_roots(c):
    """Three delays (no map: the rightmost roots answer). Unbalanced, the frequency bound of
    the coupling (~c rad/s) put every point out of reach of the roots; balanced, the points are
    answered, and the counts are those of the two factors by the argument principle."""
    A0 = np.array([[-1.0, c], [0.0, -3.0]])
    A1 = np.diag([-2.0, -0.1])
    A2 = np.array([[-0.01, c], [0.0, -0.01]])
    A3 = -0.01 * np.eye(2)
    sysm = DelaySystem(A0, (A1, A2, A3))
    pts = [[0.5, 1.0, 1.0], [2.0, 1.0, 3.0]]
    rows = point_stability(sysm, pts)
    for p, row in zip(pts, rows):
        taus = np.array(p)
        f1 = count_right_of(np.array([[-1.0]]), ([[-2.0]], [[-0.01]], [[-0.01]]), taus, 0.0)
        f2 = count_right_of(np.array([[-3.0]]), ([[-0.1]], [[-0.01]], [[-0.01]]), taus, 0.0)
        assert row["method"] == "roots"
        assert row["unstable_roots"] == f1 + f2
        assert row["verdict"] == ("stable" if f1 + f2 == 0 else "unstable")
    assert [r["verdict"] for r in rows] == ["stable", "unstable"]


def test_two_delay_boundary_names_the_root_on_the_axis():
    """x' = -x - x(t - tau1) - x(t - tau2) on the diagonal tau1 = tau2 = t is Hayes
    s + 1 + 2 e^{-s t}: its crossing (tau*, tau*) is "boundary", naming the root i sqrt(3);
    the argument principle counts 0 roots right of the axis just below it and 2 just above."""
    sysm = DelaySystem([[-1.0]], ([[-1.0]], [[-1.0]]))
    tau_star, w = hayes_crossing(1.0, 2.0)
    m = stability_map(sysm, [[0.0, 1.5], [0.0, 1.5]])
    v = m.query((tau_star, tau_star))
    assert v.verdict == "boundary" and f"{w:.6g}" in v.reason
    for f, n in ((1 - 1e-6, 0), (1 + 1e-6, 2)):
        t = tau_star * f
        assert count_right_of(sysm.A0, sysm.A, np.array([t, t]), 0.0) == n
        assert (m.query((t, t)).verdict, m.query((t, t)).unstable_roots) == (
            "stable" if n == 0 else "unstable",
            n,
        )


# The edge case x' = 0.5 x - (0.5 + 1e-12) x(t - tau) at tau = 3 as a problem file: one state,
# the gain on one delayed feedback line (A1 = -B K), or split over three actuation lines at
# one delay each (A_k = -K/3 each: the same characteristic function at tau = (3, 3, 3)).
EDGE_PROBLEM = """title = "one state at the edge"
description = "x' = 0.5 x - (0.5 + 1e-12) x(t - tau): roots at +2e-12 and +0.29"

[plant]
A = [[0.5]]
B = [{b}]
state_names = ["x"]
input_names = [{inputs}]

[controller]
K = {k}

[delays]
kind = "{kind}"
lines = {lines}
names = [{names}]
inherent = [{inherent}]
sample_period = 0.01

[analysis]
box = [{box}]

[simulation]
duration = 1.0

[design]
search = {{ kind = "none" }}
"""


def edge_problem(tmp_path, delays: int) -> Path:
    k = 0.5 + 1e-12
    if delays == 1:
        fields = dict(
            b="[1.0]",
            inputs='"u"',
            k=f"[[{k!r}]]",
            kind="measurement",
            lines="[[0]]",
            names='"tau"',
            inherent="3.0",
            box="[0.0, 5.0]",
        )
    else:
        fields = dict(
            b="[1.0, 1.0, 1.0]",
            inputs='"u1", "u2", "u3"',
            k="[" + ", ".join([f"[{k / 3!r}]"] * 3) + "]",
            kind="actuation",
            lines="[[0], [1], [2]]",
            names='"t1", "t2", "t3"',
            inherent="3.0, 3.0, 3.0",
            box=", ".join(["[0.0, 5.0]"] * 3),
        )
    path = tmp_path / f"edge{delays}.toml"
    path.write_text(EDGE_PROBLEM.format(**fields))
    return path


def test_rightmost_roots_methods_follow_the_backward_error_rule():
    """RootsResult.unstable_count / on_axis judge by the characteristic function, as
    roots_verdict does: the root 2e-12 right of the axis is certainly right (its axis point
    s = 0 has backward error 1e-12 against 16 eps), so two roots are unstable and none is on
    the axis, where the relative band AXIS_TOL = 1e-9 called the small root "on the axis" and
    counted one. At a Hayes crossing the pair on the axis is on it (backward error at
    rounding); at the second crossing it does not hide the pair certainly right. Each count is
    checked by the argument principle (just left of the axis, or of the crossing delay) and
    survives the result's plain data."""
    sysm = DelaySystem([[0.5]], ([[-(0.5 + 1e-12)]],))
    r = rhp_roots(sysm, [3.0])
    assert r.certified and r.cut < 0
    assert (r.unstable_count(), r.on_axis()) == (2, False)
    assert r.unstable_count() == count_right_of(sysm.A0, sysm.A, np.array([3.0]), -1e-3)
    assert roots_verdict(sysm, [3.0], r)[:2] == ("unstable", 2)
    back = RootsResult.from_dict(json.loads(json.dumps(r.to_dict())))
    assert (back.unstable_count(), back.on_axis()) == (2, False)

    hayes = DelaySystem([[-1.0]], ([[-2.0]],))
    tau_star, w = hayes_crossing(1.0, 2.0)
    first, second = tau_star, tau_star + 2 * np.pi / w
    r1, r2 = rhp_roots(hayes, [first]), rhp_roots(hayes, [second])
    assert (r1.unstable_count(), r1.on_axis()) == (0, True)
    assert (r2.unstable_count(), r2.on_axis()) == (2, True)
    # just before each crossing delay the crossing pair is still left: 0 and 2 roots right
    assert factor_count(1.0, 2.0, first * (1 - 1e-6)) == 0
    assert factor_count(1.0, 2.0, second * (1 - 1e-6)) == 2
    on = [z for z, near in zip(r2.roots, r2.axis_near) if near]
    assert np.abs(np.abs(np.imag(on)) - w) == pytest.approx([0, 0], abs=1e-9)


def test_the_design_layer_grades_the_edge_case_unstable(tmp_path):
    """The edge case graded through the design layer from a problem file: one delay (the exact
    map's verdict) and three equal delays (certified roots at the point, no map), "unstable"
    both; the study's per-point root count for three delays (design.jobs.stages.point_roots,
    from RootsResult.unstable_count) is the argument principle's 2, not 1 with a "boundary"."""
    for delays in (1, 3):
        problem = load_problem(edge_problem(tmp_path, delays))
        A_sum = problem.system.A0 + sum(problem.system.A)
        assert A_sum[0, 0] == pytest.approx(-1e-12, rel=1e-3)
        res = design(problem, Given())
        (cand,) = res.candidates
        assert cand.inherent_verdict == "unstable", (delays, cand.reason)
        assert cand.status == "unschedulable" and res.best is None
    system = problem.system
    tau = np.array([3.0, 3.0, 3.0])
    want = count_right_of(system.A0, system.A, tau, -1e-3)
    assert want == 2
    (pr,) = point_roots(system, {"edge": tau.tolist()}).values()
    assert pr.ctcr_unstable_roots == want and pr.unstable_roots == want
    assert pr.real == pytest.approx(0.2914, abs=1e-4) and pr.agree
