"""The Arnoldi route of the rightmost roots (ctcr.krylov) against the dense route and mpmath."""

from __future__ import annotations

import numpy as np
import pytest

from ctcr.collocation import RESIDUAL_TOL, active_terms, relative_residuals
from ctcr.krylov import ShiftInvert, eigenvalues_right_of, nearest_eigenvalues
from ctcr.roots import RootsStatus, count_budget, rightmost_roots
from ctcr.spectral import generator_matrix
from ctcr.system import DelaySystem


def random_plant(n: int, seed: int) -> DelaySystem:
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
    return DelaySystem(A0, tuple(0.6 * rng.standard_normal((n, n)) / np.sqrt(n) for _ in range(2)))


TAU = np.array([0.4, 1.0])


def test_structured_solve_is_the_dense_solve():
    # the block reduction to one n x n solve is exact algebra: the same x as a dense solve of
    # (G - sigma I) x = b to rounding (G has entries ~ N^2 / tau, so 1e-12 relative)
    A0, mats, taus = active_terms(random_plant(4, 1), TAU)
    N, sigma = 14, 0.3 + 0.7j
    G = generator_matrix(A0, mats, taus, N)
    b = np.random.default_rng(2).standard_normal(G.shape[0]) + 0j
    x = ShiftInvert(A0, mats, taus, N).operator(sigma).matvec(b)
    x_dense = np.linalg.solve(G - sigma * np.eye(G.shape[0]), b)
    assert np.linalg.norm(x - x_dense) <= 1e-12 * np.linalg.norm(x_dense)


def test_nearest_and_right_of_line_match_the_dense_eigenvalues():
    A0, mats, taus = active_terms(random_plant(3, 3), TAU)
    N = 12
    ev = np.linalg.eigvals(generator_matrix(A0, mats, taus, N))
    op = ShiftInvert(A0, mats, taus, N)
    lam, radius = nearest_eigenvalues(op, 0.1, 10)
    # the disc reported is filled: exactly the dense eigenvalues within it, to Arnoldi accuracy
    inside = ev[np.abs(ev - 0.1) < radius * (1 - 1e-9)]
    assert inside.size == 9
    assert all(np.min(np.abs(lam - z)) <= 1e-9 * (1 + abs(z)) for z in inside)
    line = float(np.sort(ev.real)[::-1][5]) - 1e-3
    lam, complete = eigenvalues_right_of(op, line, 2.0, 10)
    right = ev[ev.real > line]
    assert complete
    assert np.sum(lam.real > line) == right.size
    assert all(np.min(np.abs(lam - z)) <= 1e-8 * (1 + abs(z)) for z in right)


@pytest.mark.parametrize("seed", [0, 1])
def test_krylov_route_agrees_with_dense_route(seed):
    # two routes to the candidates, the same Newton polish: the same roots to 1e-10 and the
    # same argument-principle count
    sysm = random_plant(6, seed)
    dense = rightmost_roots(sysm, TAU, 6, method="dense")
    kry = rightmost_roots(sysm, TAU, 6, method="krylov")
    assert dense.status == kry.status == RootsStatus.CERTIFIED
    assert dense.counted == kry.counted == kry.roots.size
    assert kry.roots.size == dense.roots.size
    for z in dense.roots:
        assert np.min(np.abs(kry.roots - z)) <= 1e-10 * (1 + abs(z))


def lqr_plant(n: int) -> DelaySystem:
    """The scaling family of tests/benchmarks/bench_ctcr_scaling.py (seed 0)."""
    import scipy.linalg as sla

    rng = np.random.default_rng(0)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, 2))
    P = sla.solve_continuous_are(A, B, np.eye(n), np.eye(2))
    return DelaySystem.from_feedback(A, B, B.T @ P, lines=[[0], [1]], kind="actuation")


@pytest.mark.slow
def test_stiff_plant_refused_in_one_line():
    # n = 64: gains ~1e8 behind the delays; in double precision the roots are determined to
    # ~1e-6 relative at best (Newton's steps level off there), so the engine refuses with the
    # reason in one line rather than return roots it cannot polish
    r = rightmost_roots(lqr_plant(64), [0.25, 0.25], 6)
    assert r.roots.size == 0 and r.status == RootsStatus.CAP
    why = [x for x in r.notes if x.startswith("refused:")]
    assert len(why) == 1 and "\n" not in why[0] and "level off" in why[0]


@pytest.mark.slow
def test_stiff_plant_answered_with_one_line_reason():
    # the scaling family's n = 32 plant (LQR gains ~1e4 on two delayed inputs): the root bound
    # right of the axis is ~2e4, so the count would need ~1e5 samples of a 32 x 32 determinant,
    # beyond the budget; the rightmost roots are still returned (genuine: Newton-polished,
    # residual below RESIDUAL_TOL) with one line saying why they are not certified, and the
    # rightmost is the dense route's (an independent route to the candidates)
    n = 32
    sysm = lqr_plant(n)
    tau = [0.25, 0.25]
    r = rightmost_roots(sysm, tau, 6)
    assert r.roots.size >= 6
    res = relative_residuals(*active_terms(sysm, np.array(tau)), r.roots)
    assert np.all(res <= RESIDUAL_TOL)
    assert r.status == RootsStatus.CONVERGED
    why = [x for x in r.notes if "not made" in x]
    assert len(why) == 1 and "\n" not in why[0] and f"budget {count_budget(n)}" in why[0]
    d = rightmost_roots(sysm, tau, 2, method="dense", N=16, certify=False)
    assert abs(d.dominant - r.dominant) <= 1e-10 * abs(r.dominant)
    assert r.dominant.real > 4.0  # the complex pair far from the real axis is found


def test_roots_to_13_digits_against_mpmath():
    mp = pytest.importorskip("mpmath")
    sysm = random_plant(3, 5)
    r = rightmost_roots(sysm, TAU, 4, method="krylov")
    A0, mats, taus = active_terms(sysm, TAU)
    mp.mp.dps = 50

    def f(s):
        D = s * mp.eye(3) - mp.matrix(A0.tolist())
        for M, t in zip(mats, taus):
            D -= mp.matrix(np.asarray(M).tolist()) * mp.exp(-s * mp.mpf(float(t)))
        return mp.det(D)

    for z in r.roots:
        z0 = mp.mpc(z.real, z.imag)
        ref = mp.findroot(f, (z0, z0 * (1 + mp.mpf("1e-9")) + mp.mpf("1e-12")))
        assert abs(z0 - ref) / abs(ref) <= 1e-13  # 13 digits (double precision: ~15-16)
