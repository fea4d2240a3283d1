"""Root sensitivities and the stable-area gradient, against central finite differences.

Root sensitivities. The exact derivative ds/dp = -(w^H dDelta/dp v) / (w^H Delta' v) is compared
with central differences of the same root followed by Newton's method (ctcr.roots.newton_roots)
from the unperturbed one. Error budget: rounding ~ e_s / h, with e_s ~ 1e-15 |s| x condition the
accuracy of a Newton-converged root, against truncation, which grows as the root approaches
another one (the distance to the nearest root bounds the radius in which s(p) is analytic). The
derivatives checked are as small as 1e-4 |s| (a gain entry that hardly moves a root), and roots
with a close neighbour have third derivatives ~1e4 times the usual: with the second-order stencil
no single step served both (h = 1e-5 left a truncation error of 1.1e-6 on one case II root,
h = 1e-6 lost small derivatives to rounding, up to 9e-7). So: the fourth-order central stencil
(-f(2h) + 8 f(h) - 8 f(-h) + f(-2h)) / 12h, with h = 3e-5 relative to the parameter, reduced so
that the root moves by at most 1e-3 of its distance to the nearest other root. Measured: at
h = 1e-4 one case II root (condition 4e4) kept a truncation error of 1.4e-7 (falling as h^4);
at 3e-5 the worst errors over the three studies are 1.2e-9 (case II), 1.5e-10 (two-mass-spring)
and 3.4e-8 (the process, rounding on its smallest derivatives). The required agreement is
1e-6 relative, componentwise.

Area gradient. The stable area of a map is the area of polygons whose vertices are exact but whose
edges are chords of the curves: its error is the area between chords and curves, O(L^2) per unit
length, which the gradient routine reports (``area_correction``) and which the test measures
independently by refining the curves (resolution 200 -> 400 -> 800).
"""

from __future__ import annotations

import numpy as np
import pytest

from ctcr.area_gradient import area_gradient
from ctcr.errors import InputError
from ctcr.roots import newton_roots, rightmost_roots
from ctcr.sensitivity import (
    abscissa_gradient,
    gain_derivatives,
    root_sensitivities,
    root_sensitivity,
)
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem

FREE = [[0, 0], [0, 2], [1, 1], [1, 3]]  # case II's structured entries
REL_TOL = 1e-6  # the required agreement
H_REL = 3e-5  # FD step, relative (see the module docstring)


def _track(system, tau, s0):
    s, ok = newton_roots(system.A0, system.A, np.asarray(tau, float), np.array([s0]))
    assert ok[0], "Newton lost the root under the perturbation"
    assert abs(s[0] - s0) < 1e-3 * (1 + abs(s0)), "Newton jumped to another root"
    return s[0]


def _central(f, h):
    """Fourth-order central difference (f(-2h) - 8 f(-h) + 8 f(h) - f(2h)) / (12 h) at 0."""
    return (f(-2 * h) - 8 * f(-h) + 8 * f(h) - f(2 * h)) / (12 * h)


def _step(x, deriv, gap):
    """H_REL relative to the parameter, but small enough that the root moves by <= 1e-3 gap."""
    return min(H_REL * max(1.0, abs(x)), 1e-3 * gap / abs(deriv))


def _check_root(build, K, entries, tau, s0, sens):
    """Componentwise FD check of ds/dK_ij and ds/dtau_k for one root."""
    errs = []
    for q, (i, j) in enumerate(entries):

        def f(d, i=i, j=j):
            Kd = K.copy()
            Kd[i, j] += d
            return _track(build(Kd), tau, s0)

        fd = _central(f, _step(abs(K[i, j]), sens.d_params[q], sens.gap))
        errs.append(abs(fd - sens.d_params[q]) / abs(sens.d_params[q]))
    system = build(K)
    for k in range(len(tau)):

        def g(d, k=k):
            td = np.array(tau, float)
            td[k] += d
            return _track(system, td, s0)

        fd = _central(g, _step(tau[k], sens.d_tau[k], sens.gap))
        errs.append(abs(fd - sens.d_tau[k]) / abs(sens.d_tau[k]))
    return max(errs)


def _random_study(build, K0, entries, B, lines, kind, box, n_gains, seed, spread=0.5):
    rng = np.random.default_rng(seed)
    params = gain_derivatives(B, lines, kind, entries)
    worst, checked = 0.0, 0
    for _ in range(n_gains):
        K = K0.copy()
        for i, j in entries:
            K[i, j] = K0[i, j] * (1 + spread * rng.uniform(-1, 1)) + 0.05 * rng.normal()
        tau = np.array([rng.uniform(0.1 * b, b) for b in box])
        system = build(K)
        res = rightmost_roots(system, tau, 4)
        sens = root_sensitivities(system, tau, res, params)
        for z in sens:
            if z.root.imag < 0:
                continue  # the conjugate carries the same information
            assert z.simple, z.notes
            worst = max(worst, _check_root(build, K, entries, tau, z.root, z))
            checked += 1
    return worst, checked


def test_case_ii_root_sensitivities(case_ii):
    """20 random gains around case II's, random delays in the paper's box."""
    p = case_ii
    worst, checked = _random_study(
        lambda K: p.with_gain(K, 1.0).system,
        p.K.copy(),
        FREE,
        p.plant_B,
        p.lines,
        p.line_kind,
        [0.3, 1.5],
        20,
        seed=7,
    )
    assert checked >= 20
    assert worst < REL_TOL, worst


def _two_mass_spring():
    """Two unit masses joined by a unit spring, force on mass 1, position of mass 2 measured.

    The benchmark of B. Wie, D. S. Bernstein, "Benchmark problems for robust control design",
    J. Guidance Control Dyn. 15(5), 1992 (m1 = m2 = k = 1), with full-state feedback here.
    """
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-1, 1, 0, 0], [1, -1, 0, 0]], float)
    B = np.array([[0], [0], [1], [0]], float)
    return A, B


def test_two_mass_spring_root_sensitivities():
    """Single input, delay tau1 on the position lines and tau2 on the velocity lines."""
    A, B = _two_mass_spring()
    lines = [[0, 1], [2, 3]]
    K0 = np.array([[1.0, 0.5, 1.5, 1.0]])
    entries = [[0, 0], [0, 1], [0, 2], [0, 3]]

    def build(K):
        return DelaySystem.from_feedback(A, B, K, lines, "measurement")

    worst, checked = _random_study(
        build, K0, entries, B, lines, "measurement", [0.5, 0.5], 20, seed=11
    )
    assert checked >= 20
    assert worst < REL_TOL, worst


def test_process_with_two_actuation_delays():
    """A 3-state, 2-input process, each actuator with its own delay (rows of K)."""
    A = np.array([[-0.5, 1.0, 0.0], [0.0, -1.0, 1.0], [0.2, 0.0, 0.3]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    lines = [[0], [1]]
    K0 = np.array([[1.0, 0.4, 0.0], [0.2, 0.3, 1.5]])
    entries = [[0, 0], [0, 1], [1, 0], [1, 2]]

    def build(K):
        return DelaySystem.from_feedback(A, B, K, lines, "actuation")

    worst, checked = _random_study(
        build, K0, entries, B, lines, "actuation", [1.0, 2.0], 20, seed=13
    )
    assert checked >= 20
    assert worst < REL_TOL, worst


def test_gain_derivatives_are_exact_differences():
    """from_feedback is affine in K: the derivative equals any finite difference exactly."""
    A = np.array([[-0.5, 1.0, 0.0], [0.0, -1.0, 1.0], [0.2, 0.0, 0.3]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    K = np.array([[1.0, 0.4, 0.0], [0.2, 0.3, 1.5]])
    for kind, lines in (("actuation", [[0], [1]]), ("measurement", [[0, 2], [1]])):
        ((d0, dk),) = gain_derivatives(B, lines, kind, [[1, 2]])
        Kp = K.copy()
        Kp[1, 2] += 1.0
        s0 = DelaySystem.from_feedback(A, B, K, lines, kind)
        s1 = DelaySystem.from_feedback(A, B, Kp, lines, kind)
        assert np.allclose(s1.A0 - s0.A0, d0, atol=1e-14, rtol=0)
        for a, b, d in zip(s1.A, s0.A, dk):
            assert np.allclose(a - b, d, atol=1e-14, rtol=0)


def test_multiple_roots_are_flagged():
    """Roots of geometric multiplicity 2 and defective double roots are not simple."""
    tau = [1.0]
    # Delta(s) = (s + 0.5 + exp(-s)) I: every root has two independent null vectors
    copies = DelaySystem(-0.5 * np.eye(2), (-np.eye(2),))
    # Delta(s) = (s + exp(-s)) I - N, N nilpotent: every root is a 2x2 Jordan block
    jordan = DelaySystem(np.array([[0.0, 1.0], [0.0, 0.0]]), (-np.eye(2),))
    for system in (copies, jordan):
        scalar = DelaySystem(system.A0[1:, 1:], (system.A[0][1:, 1:],))
        s = rightmost_roots(scalar, tau, 2).dominant  # a root of the diagonal factor
        r = root_sensitivity(system, tau, s, [(np.eye(2), [np.zeros((2, 2))])], polish=False)
        assert not r.simple
        assert np.all(np.isnan(r.d_params)) and np.all(np.isnan(r.d_tau))
        assert r.notes
    # the same root of the scalar equation is simple
    r = root_sensitivity(scalar, tau, s)
    assert r.simple and r.condition < 1e3


def test_abscissa_gradient_smooth_and_tied(case_ii):
    """A smooth point of case II, and a tie between a real root and a complex pair."""
    p = case_ii
    params = gain_derivatives(p.plant_B, p.lines, p.line_kind, FREE)
    tau = [0.010, 0.800]
    g = abscissa_gradient(p.system, tau, params)
    assert g.smooth and g.certified and len(g.active) == 1
    K = p.K.copy()
    h = H_REL * abs(K[1, 1])
    alpha = []
    for sgn in (1, -1):
        Kp = K.copy()
        Kp[1, 1] += sgn * h
        alpha.append(rightmost_roots(p.with_gain(Kp).system, tau, 4).dominant.real)
    fd = (alpha[0] - alpha[1]) / (2 * h)
    assert abs(fd - g.gradient[2]) <= REL_TOL * abs(g.gradient[2])
    # x1' = -x1(t - 1) (rightmost pair -0.3181 +- 1.3372i) beside x2' = a x2 with a on the tie
    pair = rightmost_roots(DelaySystem([[0.0]], ([[-1.0]],)), [1.0], 2).dominant
    tie = DelaySystem(np.diag([0.0, pair.real]), (np.diag([-1.0, 0.0]),))
    dA = [(np.diag([0.0, 1.0]), [np.zeros((2, 2))])]  # p moves the real root only
    g = abscissa_gradient(tie, [1.0], dA)
    assert not g.smooth and len(g.active) == 2
    assert np.all(np.isnan(g.gradient))
    by_kind = sorted(g.active, key=lambda z: abs(z.root.imag))
    assert by_kind[0].d_params[0] == pytest.approx(1.0, abs=1e-12)
    assert by_kind[1].d_params[0] == pytest.approx(0.0, abs=1e-12)


def test_bad_inputs_name_the_field(case_ii):
    p = case_ii
    with pytest.raises(InputError, match=r"entries\[0\]"):
        gain_derivatives(p.plant_B, p.lines, p.line_kind, [[2, 0]])
    with pytest.raises(InputError, match=r"params\[0\]"):
        root_sensitivity(p.system, [0.01, 0.8], 1j, [(np.eye(4), [np.eye(4)])])
    with pytest.raises(InputError, match="tie_tol"):
        abscissa_gradient(p.system, [0.01, 0.8], tie_tol=-1.0)
    with pytest.raises(InputError, match="smap"):
        area_gradient(p.system, [])


# ------------------------------------------------------------------------------- area gradient
def _area_gains(case_ii):
    K = case_ii.K.copy()
    K2 = K.copy()
    K2[0, 0], K2[0, 2], K2[1, 1], K2[1, 3] = 3.6, 0.12, 8.0, 0.09
    return [K2, K * 1.1]


@pytest.mark.parametrize("which", [0, 1])
def test_area_gradient_against_finite_differences(case_ii, which):
    """d(stable area)/dK against central differences of the polygon area.

    The polygon area's own accuracy is measured at each evaluation as the area between its
    chords and the curves (``area_correction``, ~3e-8 s^2 on case II at resolution 400, 1e-6
    relative; cross-checked below by refinement). A central difference of areas each in error by
    at most E is in error by at most E / h, plus the truncation h^2 |A'''| / 6; so the tolerance
    is (|E+| + |E-|) / (2 h) plus a truncation allowance of 1e-4 relative. With h = 1e-3 relative
    the area term is ~1e-3 of the derivative: that, not the gradient, limits the comparison.
    A second comparison uses the corrected areas (polygon area + correction, exact to ~1e-12):
    there the agreement is limited by truncation only, and must be 1e-4 relative.
    """
    p = case_ii
    params = gain_derivatives(p.plant_B, p.lines, p.line_kind, FREE)
    K = _area_gains(p)[which]
    m = stability_map(p.with_gain(K).system, p.box_list)
    g = area_gradient(m, params)
    assert g.sign_mismatches == 0 and m.stable_area > 0
    for q, (i, j) in enumerate(FREE):
        h = 1e-3 * abs(K[i, j])
        area, exact, err = [], [], []
        for sgn in (1, -1):
            Kp = K.copy()
            Kp[i, j] += sgn * h
            mp = stability_map(p.with_gain(Kp).system, p.box_list)
            gp = area_gradient(mp, ())
            area.append(mp.stable_area)
            exact.append(mp.stable_area + gp.area_correction)
            err.append(abs(gp.area_correction))
        fd = (area[0] - area[1]) / (2 * h)
        fd_exact = (exact[0] - exact[1]) / (2 * h)
        tol = (err[0] + err[1]) / (2 * h) + 1e-4 * abs(g.gradient[q])
        assert abs(fd - g.gradient[q]) <= tol, (q, fd, g.gradient[q], tol)
        assert abs(fd_exact - g.gradient[q]) <= 1e-4 * abs(g.gradient[q]), (
            q,
            fd_exact,
            g.gradient[q],
        )


def test_area_accuracy_by_refinement(case_ii):
    """The polygon area converges like L^2 under refinement; the corrected area does not move.

    Measured on case II: areas 0.032647097 (resolution 200), 0.032647198 (400), 0.032647226
    (800), i.e. errors 1.3e-7, 3.3e-8, 5.6e-9 against the corrected value 0.0326472314066, which
    itself agrees across the three resolutions to 1e-11; the gradient agrees to 1e-8 relative.
    """
    p = case_ii
    params = gain_derivatives(p.plant_B, p.lines, p.line_kind, FREE)
    out = []
    for res in (200, 400, 800):
        m = stability_map(p.system, p.box_list, resolution=res)
        g = area_gradient(m, params)
        out.append(
            (
                m.stable_area,
                m.stable_area + g.area_correction,
                np.array(g.gradient),
                g.area_correction,
            )
        )
    exact = out[-1][1]
    for area, corrected, grad, corr in out:
        assert abs(corrected - exact) <= 1e-10 * exact
        # the correction is the polygon's error (to within 1 %)
        assert abs((exact - area) - corr) <= 1e-2 * abs(corr)
        assert np.allclose(grad, out[-1][2], rtol=1e-6, atol=0)
    errs = [exact - a for a, _, _, _ in out]
    assert 2.5 < errs[0] / errs[1] < 6 and 2.5 < errs[1] / errs[2] < 6  # ~4: second order
