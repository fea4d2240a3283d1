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
    idx = [
        (int(i), int(j))
        for i, j in zip(rng.integers(0, dm.tau1.size, 40), rng.integers(0, dm.tau2.size, 40))
    ]
    idx += [(0, 0), (dm.tau1.size - 1, dm.tau2.size - 1)]
    for i, j in idx:
        r = rightmost_roots(case_ii.system, (dm.tau1[i], dm.tau2[j]), 2)
        assert r.certified
        assert abs(dm.real[i, j] - r.roots[0].real) <= 1e-8, (i, j)
        assert abs(dm.imag[i, j] - abs(r.roots[0].imag)) <= 1e-8, (i, j)


@pytest.fixture(scope="module")
def map_case_i(case_i):
    from ctcr.stability_map import stability_map

    return stability_map(case_i.system, case_i.box_list)


def _check_against_per_point(system, dm, n_points, seed):
    rng = np.random.default_rng(seed)
    idx = [
        (int(i), int(j))
        for i, j in zip(
            rng.integers(0, dm.tau1.size, n_points), rng.integers(0, dm.tau2.size, n_points)
        )
    ]
    idx += [(0, 0), (dm.tau1.size - 1, dm.tau2.size - 1), (0, dm.tau2.size - 1)]
    for i, j in idx:
        r = rightmost_roots(system, (dm.tau1[i], dm.tau2[j]), 2)
        assert r.certified
        assert abs(dm.real[i, j] - r.roots[0].real) <= 1e-8, (i, j)
        assert abs(dm.imag[i, j] - abs(r.roots[0].imag)) <= 1e-8, (i, j)


def test_dominant_map_case_ii_few_hundred_points(case_ii, map_case_ii):
    # the default (fast) scheme on a finer grid: equal to per-point certified computations
    t1 = np.linspace(0.0, 0.3, 60)
    t2 = np.linspace(0.0, 1.5, 60)
    dm = dominant_map(case_ii.system, t1, t2, stability=map_case_ii)
    _check_against_per_point(case_ii.system, dm, 250, 7)
    ok = ~dm.boundary
    assert np.array_equal(dm.real[ok] > 0, dm.unstable_roots[ok] > 0)


def test_dominant_map_case_i(case_i, map_case_i):
    # case I: up to 10 roots in the right half-plane (more than the 8 tracked at some points)
    t1 = np.linspace(0.0, 0.3, 30)
    t2 = np.linspace(0.0, 1.5, 36)
    dm = dominant_map(case_i.system, t1, t2, stability=map_case_i)
    _check_against_per_point(case_i.system, dm, 150, 3)
    ok = ~dm.boundary
    assert np.array_equal(dm.real[ok] > 0, dm.unstable_roots[ok] > 0)


def test_dominant_map_modes_agree(case_ii, map_case_ii):
    # strict (argument-principle recounts) and a full computation everywhere
    t1 = np.linspace(0.0, 0.3, 9)
    t2 = np.linspace(0.0, 1.5, 11)
    fast = dominant_map(case_ii.system, t1, t2, stability=map_case_ii)
    strict = dominant_map(case_ii.system, t1, t2, stability=map_case_ii, strict=True)
    every = dominant_map(case_ii.system, t1, t2, stability=map_case_ii, lattice=1)
    assert every.full.all()
    for other in (strict, every):
        assert np.max(np.abs(other.real - fast.real)) <= 1e-8
        assert np.max(np.abs(other.imag - fast.imag)) <= 1e-8
    assert strict.stat("certificates") > 0
    with pytest.raises(InputError, match="lattice"):
        dominant_map(case_ii.system, t1, t2, stability=map_case_ii, lattice=0)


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
        ref = lambertw(-1.0 * a * np.exp(0.2 * a), 0) / a - 0.2  # s + 0.2 + e^{-s a} = 0
        assert abs(dm.real[i, 0] - ref.real) < 1e-10
        assert abs(dm.imag[i, 0] - abs(ref.imag)) < 1e-10


def test_dominant_map_input_errors(case_ii):
    with pytest.raises(InputError, match="tau1"):
        dominant_map(case_ii.system, [0.2, 0.1], [0.0, 1.0])
    with pytest.raises(InputError, match="track"):
        dominant_map(case_ii.system, [0.0, 0.1], [0.0, 1.0], track=0)
    with pytest.raises(InputError, match="two-delay"):
        dominant_map(DelaySystem([[0.0]], [[[-1.0]]]), [0.0, 1.0], [0.0, 1.0])


def test_background_switch_verifications_give_the_same_map(case_ii, map_case_ii):
    """The switch verifications handed to a background process (design.execution.background)
    give the map made in this process, to the bit: the same functions on the same arrays."""
    import os

    from design.execution.background import background

    t1 = np.linspace(0.0, 0.3, 12)
    t2 = np.linspace(0.0, 1.5, 16)
    here = dominant_map(case_ii.system, t1, t2, stability=map_case_ii)
    sent = []
    with background(True) as submit:
        assert submit is not None
        assert submit(os.getpid).result() != os.getpid()  # it is another process

        def counting(fn, *args):
            sent.append(len(args[1]))
            return submit(fn, *args)

        away = dominant_map(case_ii.system, t1, t2, stability=map_case_ii, submit=counting)
    # every verified switch point went through the submitter
    assert sent and sum(sent) == away.stat("verified_by_count") + away.stat("full_verify")
    np.testing.assert_array_equal(away.real, here.real)
    np.testing.assert_array_equal(away.imag, here.imag)
    np.testing.assert_array_equal(away.certified, here.certified)
    assert dict(away.stats) == dict(here.stats)
    with pytest.raises(InputError) as exc:
        dominant_map(case_ii.system, t1, t2, stability=map_case_ii, submit=3)
    assert exc.value.field == "submit"
