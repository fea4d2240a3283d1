"""The exact sampled loop with its delay buffers (ctcr.sampled): its spectral radius by two
realisations and by the discrete characteristic polynomial, the argument-principle count
against a dense eigen-solve, the shift-invert route against the dense one, the rate's gradient
against finite differences, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctcr.errors import InputError
from ctcr.sampled import SampledLoop, hold_equivalent_roots, sampled_roots, zoh

# a lightly damped oscillator under state feedback, one delayed line and one undelayed
A2 = np.array([[0.0, 1.0], [-2.0, -0.5]])
B2 = np.array([[0.0], [1.0]])
K2 = np.array([[1.0, 0.8]])


def _loop(D: int, Ts: float = 0.01) -> SampledLoop:
    return SampledLoop.from_continuous(A2, B2, Ts, [(0.5 * K2, 0), (0.5 * K2, D)])


@pytest.mark.parametrize("d", [0, 1, 7, 30])
def test_scalar_loop_radius_is_that_of_its_characteristic_polynomial(d):
    """x' = a x + b u, u[k] = -k x[k - d]: the nonzero eigenvalues are the roots of
    z^(d+1) - phi z^d + gamma k (second route: numpy's companion of the polynomial)."""
    a, b, k, Ts = 0.7, 2.0, 1.3, 0.05
    phi, gamma = math.exp(a * Ts), (math.exp(a * Ts) - 1.0) * b / a
    loop = SampledLoop(np.array([[phi]]), np.array([[gamma]]), [(np.array([[k]]), d)], Ts)
    r = sampled_roots(loop)
    poly = np.zeros(d + 2)
    poly[0], poly[1] = 1.0, -phi
    poly[-1] += gamma * k
    ref = np.abs(np.roots(poly)).max()
    assert r.certified
    # both are backward-stable eigen-solves of well-conditioned polynomials: rounding level
    assert abs(r.rho - ref) <= 1e-12 * ref
    assert r.decay_rate == pytest.approx(math.log(ref) / Ts, rel=1e-10)


@pytest.mark.parametrize("D", [0, 3, 25])
def test_buffer_of_inputs_and_buffer_of_states_have_one_spectrum(D):
    """The (x, r_1..r_D) realisation of size n + p D against the (x[k]..x[k-D]) companion of
    size n (1 + D): the same eigenvalues away from zero, and the same largest modulus. (The
    companion's zero eigenvalue is defective, and rounding spreads it to a ring of radius about
    eps^(1/m) for a block of size m; beyond |z| = 0.5 the eigenvalues are simple.)"""
    loop = _loop(D)
    ev = np.linalg.eigvals(loop.matrix(sparse=False))
    ec = np.linalg.eigvals(loop.companion())
    nz = np.sort_complex(ev[np.abs(ev) > 0.5])
    nzc = np.sort_complex(ec[np.abs(ec) > 0.5])
    assert nz.size == nzc.size > 0
    # simple eigenvalues of two small well-scaled matrices: 1e-9 is far above their rounding
    assert np.allclose(nz, nzc, atol=1e-9)
    r = sampled_roots(loop)
    assert r.certified and abs(r.rho - np.abs(ec).max()) < 1e-12


def test_no_delay_is_the_closed_loop_of_the_sampled_plant():
    Ts = 0.02
    loop = SampledLoop.from_continuous(A2, B2, Ts, [(K2, 0)])
    Phi, Gamma = zoh(A2, B2, Ts)
    ref = np.abs(np.linalg.eigvals(Phi - Gamma @ K2)).max()
    assert loop.size == 2
    assert sampled_roots(loop).rho == pytest.approx(ref, rel=1e-13)


def test_count_outside_matches_the_dense_spectrum():
    """The argument-principle count at radii between and beside the moduli, against counting
    the dense eigenvalues (the radii sit mid-gap so that rounding cannot move a count)."""
    loop = _loop(40)
    mods = np.sort(np.abs(np.linalg.eigvals(loop.companion())))[::-1]
    distinct = np.unique(np.round(mods, 10))[::-1]
    for j in (0, 1, 2, 5):
        r = 0.5 * (distinct[j] + distinct[j + 1])
        assert loop.count_outside(r) == int(np.sum(mods > r))
    assert loop.count_outside(1.01 * mods[0]) == 0


def test_shift_invert_route_agrees_with_the_dense_route():
    """A buffer of 300 samples solved both ways (each forced by ``dense_max``): densely, and by
    shift-invert Arnoldi around the hold-equivalent delay equation's roots."""
    loop = _loop(300)
    dense = sampled_roots(loop, dense_max=10**6)
    sparse = sampled_roots(loop, dense_max=0)
    assert dense.method == "dense" and sparse.method == "arpack"
    assert dense.certified and sparse.certified
    assert abs(dense.rho - sparse.rho) <= 1e-12
    # the hold-equivalent guess lies close: within a few percent of the rate
    s = hold_equivalent_roots(loop)
    assert s.real.max() == pytest.approx(dense.decay_rate, rel=0.05)


def test_a_long_buffer_is_certified_by_the_sparse_route():
    """2000 samples of delay: 2002 augmented states (a dense solve would take seconds)."""
    loop = _loop(2000)
    r = sampled_roots(loop)
    assert r.method == "arpack" and r.certified, r.notes
    assert r.counts[0] == 0 and r.counts[1] == int(np.sum(np.abs(r.z) > r.cuts[1]))
    assert r.residuals.max() < 1e-10


def test_rate_gradient_matches_finite_differences():
    """d rate / d H_i from the eigenvector pair against central differences of the certified
    rate (step 1e-6 relative; the rate is smooth at a simple dominant pair: the differences
    agree to ~1e-6 relative)."""
    Ts, D = 0.01, 12
    Ka, Kb = np.array([[0.6, 0.3]]), np.array([[0.5, 0.4]])
    loop = SampledLoop.from_continuous(A2, B2, Ts, [(Ka, 0), (Kb, D)])
    r = sampled_roots(loop)
    grads = loop.rate_gradient(r.dominant)
    h = 1e-6
    for g_idx, (K, other, which) in enumerate([(Ka, Kb, 0), (Kb, Ka, 1)]):
        for b in range(2):
            E = np.zeros_like(K)
            E[0, b] = h

            def rate(Kx):
                terms = [(Kx, 0), (other, D)] if which == 0 else [(other, 0), (Kx, D)]
                loop = SampledLoop.from_continuous(A2, B2, Ts, terms)
                return sampled_roots(loop, certify=False).decay_rate

            fd = (rate(K + E) - rate(K - E)) / (2 * h)
            assert grads[g_idx][0, b] == pytest.approx(fd, rel=1e-4, abs=1e-6)


@pytest.mark.parametrize(
    "args,field",
    [
        ((np.eye(2), np.ones((3, 1)), [(np.ones((1, 2)), 1)], 0.1), "Gamma"),
        ((np.eye(2), np.ones((2, 1)), [(np.ones((1, 3)), 1)], 0.1), "gains[0].K"),
        ((np.eye(2), np.ones((2, 1)), [(np.ones((1, 2)), -1)], 0.1), "gains[0].d"),
        ((np.eye(2), np.ones((2, 1)), [(np.ones((1, 2)), 1.5)], 0.1), "gains[0].d"),
        ((np.eye(2), np.ones((2, 1)), [np.ones((1, 2))], 0.1), "gains[0]"),
        ((np.eye(2), np.ones((2, 1)), [(np.ones((1, 2)), 1)], 0.0), "sample_period"),
    ],
)
def test_bad_input_names_the_field(args, field):
    with pytest.raises(InputError) as exc:
        SampledLoop(*args)
    assert exc.value.field == field


# ------------------------------------------------------------------ the twin's decay fit (item 3)
def test_decay_fit_takes_a_slow_complex_pair_as_a_pair():
    """r = exp(-3 t) cos(2 t + 0.4) + 0.3 exp(-7 t), sampled at 1 ms: under two half-cycles above
    the 1e-4 floor, so the envelope fit has no three peaks and the tail fit would take the
    last stretch as a real root. The pencil fits the pair (and the real root beside it): the rate
    is the pair's 3 1/s to ~1e-8 (noise-free samples of exactly three modes)."""
    from design.twin.linear_metrics import fit_decay
    from design.twin.metrics import envelope_decay

    t = np.arange(0.0, 4.0, 1e-3)
    r = np.exp(-3 * t) * np.cos(2 * t + 0.4) + 0.3 * np.exp(-7 * t)
    assert not envelope_decay(t, r, 0.1, floor=1e-4).ok
    fit = fit_decay(t, r, 0.1, 1e-4)
    assert fit.ok and "pair" in fit.reason
    assert fit.rate == pytest.approx(3.0, rel=1e-6)
    # a real dominant root with a faster pair beside it: the real root's rate
    r2 = np.exp(-2 * t) + 0.5 * np.exp(-4 * t) * np.sin(9 * t)
    fit2 = fit_decay(t, r2, 0.1, 1e-4)
    assert fit2.ok and "real root" in fit2.reason
    assert fit2.rate == pytest.approx(2.0, rel=1e-6)


def test_a_loop_given_without_its_plant_is_solved_densely():
    """Phi and Gamma alone give no delay equation to centre the sparse route on: dense."""
    loop = _loop(260)  # 262 augmented states: beyond DENSE_MAX
    bare = SampledLoop(loop.Phi, loop.Gamma, [(0.5 * K2, 0), (0.5 * K2, 260)], 0.01)
    r = sampled_roots(bare)
    assert r.method == "dense" and r.certified
    # two routes (dense QR of the bare loop, shift-invert Arnoldi of the full one) on a
    # non-normal 262-state companion matrix: they agree to ~1e-11 relative, not to rounding
    assert r.rho == pytest.approx(sampled_roots(loop).rho, rel=1e-10)


def test_case_ii_at_q_long_buffers_and_a_rate_near_zero():
    """Case II at Q: two lines of 200 and 1000 samples (2004 augmented states) and a rate near
    zero (+0.049 1/s): the sparse route certifies it, and it lies within 5 % of the rightmost
    root of the delay equation with the hold's half sample added (which the sampled loop
    follows to O((Ts s)^2); measured 2.4e-5 relative)."""
    from design.grading.sampled import sampled_loop as loop_of
    from problems.load import load_problem

    p = load_problem("case_ii")
    loop, samples = loop_of(p, p.K, p.points["Q"])
    assert samples == (200, 1000) and loop.size == 2004
    r = sampled_roots(loop)
    assert r.method == "arpack" and r.certified, r.notes
    s = hold_equivalent_roots(loop).real.max()
    assert r.decay_rate == pytest.approx(s, rel=0.05)


def test_a_noisy_slow_pair_is_not_fitted_as_a_real_root():
    """The slow pair of the test above with seeded noise of 1 % of its peak, the fit stopped at
    three times the noise: the pencil no longer explains the window to PENCIL_R2 (0.993), the
    envelope would count the noise's sign changes as half-cycles (a rate of 0.1 1/s) and the
    tail fit would take the last half-cycle for a real root; the fit kept is the pencil's
    pair. The noise biases it (measured 3.27 against 3 1/s: noise in the Hankel matrix pulls
    the modes inward), within 15 %."""
    from design.twin.linear_metrics import PENCIL_R2, R2_MIN, fit_decay, pencil_decay

    t = np.arange(0.0, 4.0, 1e-3)
    r = np.exp(-3 * t) * np.cos(2 * t + 0.4) + 0.3 * np.exp(-7 * t)
    r = r + 1e-2 * np.random.default_rng(0).standard_normal(t.size)
    assert R2_MIN <= pencil_decay(t, r, 0.1, 1e-4, 3e-2).r_squared < PENCIL_R2
    fit = fit_decay(t, r, 0.1, 1e-4, abs_floor=3e-2)
    assert fit.ok and fit.reason.endswith("dominant pair")
    assert fit.rate == pytest.approx(3.0, rel=0.15)
