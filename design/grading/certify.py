"""Certified rightmost roots of a designed loop, also at nearly tied roots.

The engine :func:`ctcr.roots.rightmost_roots` certifies its roots by an independent
argument-principle count (Michiels & Niculescu 2014, section 1.1). At a nonsmooth minimiser of
the spectral abscissa several roots tie for the rightmost place (Burke, Lewis & Overton 2005);
there the engine's Newton polish can merge or lose members of the cluster and its count then
(rightly) refuses to certify. :func:`augmented_roots` adds the caller's approximations (the
epigraph NLP's roots), polished by a bordered Newton iteration that stays quadratic at simple
roots inside a cluster, and certifies the union by the same count.

The two searches that certify with hints compose these alike, in their own order:
:func:`design.search.epigraph.initial_roots` (engine at its settled size, hints, growth) and
the ``at`` of :func:`design.search.joint._roots_at` (engine at one size, hints, fixed-size retry);
one composition here could serve both.

References
----------
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, sections 1.1 and 2.2; J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3),
2005.
"""

from __future__ import annotations

import numpy as np

from ctcr.collocation import DUPLICATE_TOL, active_terms
from ctcr.collocation import polish_bordered as polish
from ctcr.roots import (
    RESIDUAL_TOL,
    RootsResult,
    RootsStatus,
    count_right_of,
    newton_roots,
    relative_residuals,
    rightmost_roots,
)

__all__ = ["augmented_roots", "certified_abscissa", "null_vector", "polish_bordered"]


def null_vector(D):
    """The right singular vector of the smallest singular value of ``D``."""
    _, _, Vh = np.linalg.svd(D)
    return Vh[-1].conj()


def certified_abscissa(
    problem, K, tau, count: int = 6, N: int | None = None, thorough: bool = True
):
    """Certified rightmost roots of the loop with gain ``K`` at ``tau`` (a RootsResult).

    Tries the discretisation size ``N`` first (one eigenvalue problem; the argument-principle
    count certifies the result whatever N is) with ``count`` and then with fewer and more roots
    (a count that splits a cluster of nearly tied roots cannot be certified). With ``thorough``
    the engine's own growth of N follows when none of those certify (costly near a tie: N may
    run to its cap). The last result is returned uncertified when nothing certifies.
    """
    system = problem.with_gain(K, 1.0).system
    counts = list(dict.fromkeys((count, 4, count + 2, 2)))
    last = None
    tries = [(c, N) for c in counts] if N else []
    if thorough or not N:
        tries += [(count, None), (4, None)]
    for c, n in tries:
        r = rightmost_roots(system, tau, count=c, N=n)
        if r.certified:
            return r
        last = r
    return last


def polish_bordered(system, tau, s0, maxit: int = 30) -> tuple[complex, bool]:
    """The bordered Newton polish of ``s0`` (:func:`ctcr.collocation.polish_bordered`) at the
    delay point ``tau`` of ``system``: quadratic at a simple root inside a cluster of close
    roots. Returns (iterate, converged); only a converged iterate is a root candidate."""
    A0, mats, taus = active_terms(system, tau)
    return polish(A0, mats, taus, s0, maxit)


def augmented_roots(problem, K, tau, found, extra, gaps: int = 3):
    """Certify the rightmost roots from the engine's ``found`` roots plus approximations ``extra``.

    The engine's collocation candidates can all converge onto one member of a pair of nearly
    tied roots (the situation at a nonsmooth minimiser of the abscissa), so its own count then
    fails. Here the caller's approximations (the NLP's roots, already solutions of
    Delta(s) v = 0 to IPOPT's tolerance) are Newton-polished and merged with ``found``; a
    vertical cut is placed in each of the first ``gaps`` gaps below the rightmost roots and the
    argument-principle count right of it (:func:`ctcr.roots.count_right_of`, independent of every
    approximation) must equal the number of roots listed right of it. The first cut that agrees
    certifies the roots to its right (a RootsResult with status ``"certified"``).
    """
    system = problem.with_gain(K, 1.0).system
    A0, mats, taus = active_terms(system, tau)
    cand = np.concatenate([np.asarray(found.roots, complex), np.asarray(extra, complex)])
    s, ok = newton_roots(A0, mats, taus, cand)
    res = np.full(s.size, np.inf)
    if ok.any():
        res[ok] = relative_residuals(A0, mats, taus, s[ok])
    # Newton on det Delta stalls inside a cluster of nearly tied roots (the trace in its step
    # cancels); there the bordered Newton on (Delta(s) v, c^H v - 1), quadratic at every simple
    # root however close its neighbours, polishes the approximation instead.
    bad = ~(ok & (res <= RESIDUAL_TOL))
    if bad.any():
        polished = [polish_bordered(system, tau, z) for z in cand[bad]]
        sb = np.array([z for z, _ in polished], dtype=complex)
        s[bad] = sb
        res[bad] = np.where(
            [c for _, c in polished], relative_residuals(A0, mats, taus, sb), np.inf
        )
    good = res <= RESIDUAL_TOL
    keep = []
    for z in s[good]:
        z = (
            complex(z.real, abs(z.imag))
            if abs(z.imag) > DUPLICATE_TOL * (1 + abs(z))
            else complex(z.real, 0.0)
        )
        if all(abs(z - u) > DUPLICATE_TOL * (1 + abs(z)) for u in keep):
            keep.append(z)
    keep.sort(key=lambda z: (-z.real, -z.imag))
    full = []
    for z in keep:
        full += [z, z.conjugate()] if z.imag else [z]
    for j in range(min(gaps, len(keep) - 1)):
        hi_, lo_ = keep[j].real, keep[j + 1].real
        if hi_ - lo_ <= 1e-6 * (1 + abs(hi_)):  # no room for a cut between tied parts
            continue
        cut = 0.5 * (hi_ + lo_)
        right = [z for z in full if z.real > cut]
        counted = count_right_of(A0, mats, taus, cut, hints=np.array(full))
        if counted == len(right):
            resid = relative_residuals(A0, mats, taus, np.array(right))
            return RootsResult(
                tuple(float(t) for t in tau),
                np.array(right),
                resid,
                found.N,
                RootsStatus.CERTIFIED,
                float(cut),
                int(counted),
                ("certified with the NLP's roots merged in",),
            )
    return found
