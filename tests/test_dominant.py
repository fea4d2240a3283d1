"""Dominant-root map: equal to per-point certified computations; CTCR counts on the grid."""

from __future__ import annotations

import numpy as np
import pytest

from ctcr.dominant import ctcr_grid_counts, dominant_map
from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from ctcr.system import DelaySystem


@pytest.fixture(scope="module")
def small_map(case_ii, map_case_ii):
    t1 = np.linspace(0.0, 0.3, 14)
    t2 = np.linspace(0.0, 1.5, 18)
    return dominant_map(case_ii.system, t1, t2, stability=map_case_ii)


def test_dominant_map_equals_per_point(case_ii, small_map):
    dm = small_map
    rng = np.random.default_rng(11)
    idx = [(int(i), int(j)) for i, j in zip(rng.integers(0, dm.tau1.size, 40),
                                              rng.integers(0, dm.tau2.size, 40))]
    idx += [(0, 0), (dm.tau1.size - 1, dm.tau2.size - 1)]
    for i, j in idx:
        r = rightmost_roots(case_ii.system, (dm.tau1[i], dm.tau2[j]), 2)
        assert r.certified
        assert abs(dm.real[i, j] - r.roots[0].real) <= 1e-8, (i, j)
        assert abs(dm.imag[i, j] - abs(r.roots[0].imag)) <= 1e-8, (i, j)


def test_dominant_map_sign_matches_ctcr(small_map):
    dm = small_map
    ok = ~dm.boundary
    assert np.array_equal((dm.real[ok] > 0), (dm.unstable_roots[ok] > 0))


def test_grid_counts_equal_point_queries(case_ii, map_case_ii):
    t1 = np.array([0.0, 0.02, 0.1, 0.25])
    t2 = np.array([0.0, 0.5, 1.0, 1.4])
    counts, bnd = ctcr_grid_counts(map_case_ii, t1, t2)
    for i, a in enumerate(t1):
        for j, b in enumerate(t2):
            v = map_case_ii.query((a, b))
            if v.verdict != "boundary" and not bnd[i, j]:
                assert counts[i, j] == v.unstable_roots


def test_dominant_map_scalar_closed_form():
    # x' = -a1 x(t - tau1) - a2 x(t - tau2) with tau2 = 0 on the first line: Lambert W there
    from scipy.special import lambertw
    sys_ = DelaySystem([[0.0]], [[[-1.0]], [[-0.2]]])
    t1 = np.linspace(0.0, 1.2, 9)
    t2 = np.linspace(0.0, 0.6, 7)
    dm = dominant_map(sys_, t1, t2)
    for i, a in enumerate(t1[1:], start=1):
        ref = lambertw(-1.0 * a * np.exp(0.2 * a), 0) / a - 0.2   # s + 0.2 + e^{-s a} = 0
        assert abs(dm.real[i, 0] - ref.real) < 1e-10
        assert abs(dm.imag[i, 0] - abs(ref.imag)) < 1e-10


def test_dominant_map_input_errors(case_ii):
    with pytest.raises(InputError, match="tau1"):
        dominant_map(case_ii.system, [0.2, 0.1], [0.0, 1.0])
    with pytest.raises(InputError, match="track"):
        dominant_map(case_ii.system, [0.0, 0.1], [0.0, 1.0], track=0)
    with pytest.raises(InputError, match="two-delay"):
        dominant_map(DelaySystem([[0.0]], [[[-1.0]]]), [0.0, 1.0], [0.0, 1.0])
