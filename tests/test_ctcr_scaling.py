"""The low-rank line eigenproblems of the kernel sweep against the Kronecker route and collocation.

The kernel sweep solves, on every line of the torus, for the unimodular z at which C + z A_k has an
imaginary eigenvalue. For rank(A_k) = r < n this is an eigenproblem of size 2 n r
(:mod:`ctcr.pencil`) instead of the 2 n^2 Kronecker pencil; both must give the same points, the
same curves and the same counts, and the counts must match an independent eigenvalue count.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from ctcr.errors import InputError
from ctcr.kernel import trace_kernel
from ctcr.pencil import line_solver, no_crossing_certificate, unimodular_solutions
from ctcr.roots import check_against_ctcr
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem


def lowrank_system(rng, n, ranks):
    A0 = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    mats = tuple(
        rng.standard_normal((n, r)) @ rng.standard_normal((r, n)) / np.sqrt(n) for r in ranks
    )
    return DelaySystem(A0, mats)


def lqr_plant(n, seed):
    """Random plant, 2 inputs, LQR gain, each input on its own actuation delay (rank-one A_k)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, 2))
    P = sla.solve_continuous_are(A, B, np.eye(n), np.eye(2))
    return DelaySystem.from_feedback(A, B, B.T @ P, lines=[[0], [1]], kind="actuation")


@pytest.mark.parametrize("r", [1, 2, 3])
def test_line_solutions_agree(r):
    rng = np.random.default_rng(10 + r)
    n = 5
    A = rng.standard_normal((n, r)) @ rng.standard_normal((r, n))
    z0 = np.exp(-1j * 1.234)
    C1 = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    lam = np.linalg.eigvals(C1 + z0 * A)[0]
    C = C1 - (lam - 0.7j) * np.eye(n)  # C + z0 A has the eigenvalue 0.7 i
    assert line_solver(A).method == "lowrank" and line_solver(A).rank == r
    low = unimodular_solutions(A, C, "lowrank")
    kron = unimodular_solutions(A, C, "kronecker")
    assert np.min(np.abs(low - z0)) < 1e-8

    # Same candidate set, once each route's candidates are reduced to genuine solutions.
    def genuine(zs):
        out = [
            z
            for z in zs
            if np.min(np.abs(np.linalg.eigvals(C + z * A).real)) < 1e-8 * np.linalg.norm(A)
        ]
        return np.sort_complex(np.array(out))

    g_low, g_kron = genuine(low), genuine(kron)
    assert len(g_low) == len(g_kron) > 0
    assert np.allclose(g_low, g_kron, atol=1e-8)


def test_full_rank_keeps_the_kronecker_route():
    rng = np.random.default_rng(3)
    assert line_solver(rng.standard_normal((4, 4))).method == "kronecker"
    with pytest.raises(InputError, match="method"):
        line_solver(np.eye(2), "fast")


@pytest.mark.parametrize("seed", [0, 7, 8])
def test_kernel_and_map_same_as_kronecker(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 6))
    s = lowrank_system(rng, n, (1, int(rng.integers(1, 3))))
    ka = trace_kernel(s.A0, *s.A)
    kb = trace_kernel(s.A0, *s.A, method="kronecker")
    assert len(ka.curves) == len(kb.curves) > 0
    va = np.vstack([np.column_stack([c.nu, c.omega]) for c in ka.curves])
    vb = np.vstack([np.column_stack([c.nu, c.omega]) for c in kb.curves])
    assert va.shape == vb.shape
    # Every vertex of one route is a vertex of the other (phases compared on the torus).
    dphase = np.abs(np.angle(np.exp(1j * (va[:, None, :2] - vb[None, :, :2])))).max(axis=2)
    dist = np.maximum(dphase, np.abs(va[:, None, 2] - vb[None, :, 2]))
    assert dist.min(axis=1).max() < 1e-8 and dist.min(axis=0).max() < 1e-8
    box = [[0.0, 2.0], [0.0, 2.0]]
    ma, mb = stability_map(s, box), stability_map(s, box, kernel_method="kronecker")
    ra = sorted((r.unstable_roots, round(r.area, 9)) for r in ma.regions)
    rb = sorted((r.unstable_roots, round(r.area, 9)) for r in mb.regions)
    assert ra == rb
    assert abs(ma.stable_area - mb.stable_area) <= 1e-9


def test_counts_against_collocation_n10():
    s = lqr_plant(10, seed=2)
    box = [[0.0, 0.5], [0.0, 0.5]]
    m = stability_map(s, box)
    assert len(m.curves) > 0 and len({r.unstable_roots for r in m.regions}) >= 2
    rng = np.random.default_rng(5)
    pts = rng.uniform(0.0, 0.5, (6, 2))
    # One point in every region as well, so that each count of the map is checked.
    pts = np.vstack([pts, [r.point for r in m.regions]])
    verdicts = set()
    for p in pts:
        out = check_against_ctcr(s, p, stability=m)  # raises on any disagreement
        verdicts.add(out["verdict"])
    assert {"stable", "unstable"} <= verdicts


def test_no_crossing_certificate():
    A0 = -3.0 * np.eye(2) + np.array([[0.0, 1.0], [-1.0, 0.0]])
    A1 = np.array([[0.5, 0.2], [0.0, 0.3]])
    A2 = np.array([[0.4, 0.0], [0.1, 0.2]])
    assert no_crossing_certificate(A0, (A1, A2))
    m = stability_map(DelaySystem(A0, (A1, A2)), [[0.0, 5.0], [0.0, 5.0]])
    assert m.curves == () and m.stable_area == pytest.approx(25.0)
    assert any("no kernel" in r for r in m.remarks)
    # x' = -x(t - tau1) - x(t - tau2) does cross: no certificate.
    assert not no_crossing_certificate(np.zeros((1, 1)), (-np.eye(1), -np.eye(1)))
    assert not no_crossing_certificate(A0, (10 * A1, A2))
