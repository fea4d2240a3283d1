"""Property: the CTCR count of unstable roots equals an independent eigenvalue count.

The independent route is the spectral (Chebyshev collocation) discretisation of the delay
equation's infinitesimal generator (Breda, Maset & Vermiglio 2005), whose rightmost eigenvalues
converge spectrally. A point is used only when two discretisation sizes agree on the count and no
eigenvalue lies within 1e-6 of the imaginary axis (closer than that, a point is on a boundary to
the precision of either method).
"""

import numpy as np
import pytest

from ctcr.spectral import generator_eigenvalues
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem


def spectral_count(sysm, tau):
    counts = []
    for N in (48, 72):
        lam = generator_eigenvalues(sysm.A0, sysm.A, tau, N)
        near = lam[np.abs(lam) < 60 / max(max(tau), 1e-3)]  # well-resolved part of the spectrum
        if np.any(np.abs(near.real) < 1e-6):
            return None
        counts.append(int(np.sum(near.real > 0)))
    return counts[0] if counts[0] == counts[1] else None


def random_system(rng, n, rank_one):
    A0 = rng.normal(size=(n, n))
    A0 -= (np.max(np.linalg.eigvals(A0).real) + rng.uniform(0.2, 1.5)) * np.eye(n)
    mats = []
    for _ in range(2):
        if rank_one:
            Ak = np.outer(rng.normal(size=n), rng.normal(size=n))
        else:
            Ak = rng.normal(size=(n, n))
        mats.append(
            Ak * rng.uniform(0.5, 2.0) / max(np.linalg.norm(Ak, 2), 1e-9) * np.linalg.norm(A0, 2)
        )
    return DelaySystem(A0, tuple(mats))


CASES = [
    (seed, n, rank_one)
    for seed, (n, rank_one) in enumerate(
        [
            (2, False),
            (2, True),
            (3, False),
            (3, True),
            (4, False),
            (4, True),
            (5, True),
            (5, False),
            (6, True),
            (6, False),
            (2, False),
            (3, True),
            (4, False),
            (3, False),
        ]
    )
]


@pytest.mark.parametrize("seed,n,rank_one", CASES)
def test_ctcr_count_matches_spectral_count(seed, n, rank_one):
    rng = np.random.default_rng(1000 + seed)
    sysm = random_system(rng, n, rank_one)
    # A box of a few characteristic times, so that curves cross it.
    T = 3.0 / np.linalg.norm(sysm.A0, 2) * rng.uniform(1.0, 4.0)
    m = stability_map(sysm, [[0.0, T], [0.0, T]])
    assert all(r.unstable_roots >= 0 for r in m.regions)
    checked = 0
    for _ in range(40):
        tau = rng.uniform(0, T, size=2)
        ref = spectral_count(sysm, tau)
        if ref is None:
            continue
        v = m.query(tau)
        if v.verdict == "boundary":
            continue
        assert v.unstable_roots == ref, (tau, v, ref)
        checked += 1
        if checked >= 6:
            break
    assert checked >= 3


def test_region_counts_match_spectral_count_on_case_ii(map_case_ii, case_ii):
    # Every face of the case II map, at its interior point.
    for r in map_case_ii.regions:
        ref = spectral_count(case_ii.system, r.point)
        if ref is not None:
            assert r.unstable_roots == ref, r
