"""The batched kernels of the dominant-root sweep (ctcr.batched) against the per-point functions.

:func:`ctcr.batched.newton_certified` must decide convergence and residual acceptance exactly as
:func:`ctcr.collocation.newton_roots` followed by :func:`ctcr.collocation.residual_ok`, and
:func:`ctcr.batched.count_right_of_many` must give the count of
:func:`ctcr.argument.count_right_of` at every point (including its None); the counts are also
checked against an independent route, the certified rightmost roots of
:func:`ctcr.roots.rightmost_roots` right of the line.
"""

from __future__ import annotations

import numpy as np
import pytest

from ctcr.argument import count_right_of, count_samples
from ctcr.batched import count_right_of_many, newton_certified
from ctcr.collocation import newton_roots, residual_ok
from ctcr.roots import rightmost_roots
from ctcr.dominant import dominant_map
from ctcr.errors import InputError
from tests.dominant_plants import two_mass


@pytest.fixture(scope="module")
def plant_points():
    """The two-mass plant, 12 seeded delay points and their certified rightmost roots."""
    system, (h1, h2) = two_mass()
    rng = np.random.default_rng(21)
    taus = np.column_stack([rng.uniform(0.01, h1, 12), rng.uniform(0.01, h2, 12)])
    roots = [rightmost_roots(system, tuple(t), 6) for t in taus]
    assert all(r.certified for r in roots)
    return system, taus, roots


KERNELS = [
    "numpy",
    "lowrank",
    pytest.param("jit", marks=pytest.mark.slow),  # the first compilation takes ~8 s (cached)
]


def _need(kernel):
    if kernel == "jit":
        pytest.importorskip("numba")


@pytest.mark.parametrize("kernel", KERNELS)
def test_newton_certified_equals_newton_then_residual(plant_points, kernel):
    _need(kernel)
    system, taus, roots = plant_points
    rng = np.random.default_rng(3)
    starts, tt = [], []
    for t, r in zip(taus, roots):
        up = r.roots[r.roots.imag >= 0][:3]
        # near starts (converge), one far start per point (diverges or lands elsewhere) and
        # one on an eigenvalue of A0 (where the low-rank quotient is not used)
        eig0 = np.linalg.eigvals(system.A0)
        starts += list(up * (1 + 1e-3 * rng.normal(size=up.size))) + [40.0 + 300j, eig0[0]]
        tt += [t] * (up.size + 2)
    starts, tt = np.array(starts), np.array(tt)
    s1, c1 = newton_roots(system.A0, system.A, tt, starts)
    ok1 = np.zeros(starts.size, bool)
    ok1[c1] = residual_ok(system.A0, system.A, tt[c1], s1[c1])
    s2, c2, ok2 = newton_certified(system.A0, system.A, tt, starts, kernel=kernel)
    np.testing.assert_array_equal(c2, c1)
    np.testing.assert_array_equal(ok2, ok1)
    assert ok2.sum() >= 3 * len(taus)  # every near start is accepted
    # the same iteration on the same arrays, the trace from an inverse (numpy) or a compiled
    # LU (jit) instead of a solve: equal to rounding, ~1e-15 relative at these simple roots
    assert np.all(np.abs(s2[c1] - s1[c1]) <= 1e-13 * (1 + np.abs(s1[c1])))
    # the accepted roots are the certified roots the starts were taken from
    cert = np.concatenate([r.roots for r in roots])
    for z in s2[ok2]:
        assert np.min(np.abs(cert - z)) <= 1e-10 * (1 + abs(z)) or np.min(
            np.abs(cert - np.conj(z))
        ) <= 1e-10 * (1 + abs(z))


def test_count_right_of_many_equals_per_point_counts(plant_points):
    system, taus, roots = plant_points
    sig, hints, expect = [], [], []
    for r in roots:
        re = np.unique(np.round(r.roots.real, 12))[::-1]
        # a line midway between the 2nd and 3rd distinct real parts, inside the certified range
        sigma = 0.5 * (re[1] + re[2])
        assert sigma > r.cut
        sig.append(sigma)
        hints.append(r.roots[r.roots.imag >= 0])
        expect.append(int(np.sum(r.roots.real > sigma)))
    sig = np.array(sig)
    got = count_right_of_many(system.A0, system.A, taus, sig, hints=hints)
    each = [count_right_of(system.A0, system.A, t, s, hints=h) for t, s, h in zip(taus, sig, hints)]
    assert got == each
    # the independent route: the certified rightmost roots right of the line
    assert got == expect
    # without hints, and with a sample limit that refuses some points (None, as per point)
    limit = int(np.median([count_samples(system.A0, system.A, t, s) for t, s in zip(taus, sig)]))
    lim_many = count_right_of_many(system.A0, system.A, taus, sig, max_samples=limit)
    lim_each = [
        count_right_of(system.A0, system.A, t, s, max_samples=limit) for t, s in zip(taus, sig)
    ]
    assert lim_many == lim_each
    assert None in lim_many and any(k is not None for k in lim_many)


@pytest.mark.slow
def test_compiled_kernel_gives_the_same_map(monkeypatch):
    """CTCR_JIT=1 (the compiled Newton kernel in the sweep) gives the numpy kernel's map: the
    same roots to rounding, the same certified points and events."""
    pytest.importorskip("numba")
    system, (h1, h2) = two_mass()
    t1, t2 = np.linspace(0.0, h1, 12), np.linspace(0.0, h2, 10)
    monkeypatch.setenv("CTCR_JIT", "0")
    ref = dominant_map(system, t1, t2)
    monkeypatch.setenv("CTCR_JIT", "1")
    jit = dominant_map(system, t1, t2)
    assert np.max(np.abs(jit.real - ref.real)) <= 1e-12
    assert np.max(np.abs(jit.imag - ref.imag)) <= 1e-12
    np.testing.assert_array_equal(jit.certified, ref.certified)
    assert dict(jit.stats) == dict(ref.stats)


def test_kernel_name_checked():
    system, _ = two_mass()
    with pytest.raises(InputError) as exc:
        newton_certified(system.A0, system.A, [[0.1, 0.2]], [-1.0 + 1j], kernel="fortran")
    assert exc.value.field == "kernel"


def test_lines_crossings_equal_line_by_line(case_ii, map_case_ii):
    """The batched crossings of 60 lines tau2 = p (ctcr.linecross) against line_crossings line by
    line: the same crossings (positions to 1e-10, the Newton polish of each to ~1e-13), the
    same count changes, and the grid counts they give equal to the stability map's own count
    at points between the lines' crossings."""
    from ctcr.counting import line_crossings
    from ctcr.dominant import ctcr_grid_counts
    from ctcr.linecross import lines_crossings

    sysm, stab = case_ii.system, map_case_ii
    t2 = np.linspace(0.0, case_ii.box_list[1][1], 60)
    many = lines_crossings(sysm.A0, sysm.A, stab.segments, 1, t2, sysm.scale())
    assert sum(lc is not None for lc in many) >= 55  # the batch handles the common case
    crossings = 0
    for p, lc in zip(t2, many):
        if lc is None:
            continue
        ref = line_crossings(sysm.A0, sysm.A, stab.segments, 1, float(p), sysm.scale())
        assert lc.converged and ref.converged
        np.testing.assert_allclose(lc.position, ref.position, atol=1e-10, rtol=0)
        np.testing.assert_allclose(lc.ds, ref.ds, atol=1e-9, rtol=1e-9)
        np.testing.assert_array_equal(lc.change, ref.change)
        crossings += lc.position.size
    assert crossings > 20  # the lines cut the stability boundaries many times
    t1 = np.linspace(0.0, case_ii.box_list[0][1], 7)
    counts, bnd = ctcr_grid_counts(stab, t1, t2[::6])
    for i, a in enumerate(t1):
        for j, b in enumerate(t2[::6]):
            v = stab.query((a, b))
            if v.verdict != "boundary" and not bnd[i, j]:
                assert counts[i, j] == v.unstable_roots


def test_lowrank_kernel_on_ten_states():
    """The low-rank step (the default from LOWRANK_STATES states on) against the dense kernel on
    the 10-state mass chain: the same decisions, the same roots to rounding; and where the
    delay matrices have full rank there is no low-rank structure."""
    from ctcr.lowrank import lowrank_structure
    from tests.dominant_plants import mass_chain

    system, (h1, h2) = mass_chain()
    lr = lowrank_structure(system.A0, system.A)
    assert lr is not None and lr.owner.size == 2  # one actuator per delay
    rng = np.random.default_rng(8)
    taus = np.column_stack([rng.uniform(0.05, h1, 4), rng.uniform(0.05, h2, 4)])
    starts, tt = [], []
    for t in taus:
        r = rightmost_roots(system, tuple(t), 8)
        up = r.roots[r.roots.imag >= 0]
        starts += list(up * (1 + 1e-4 * rng.normal(size=up.size)))
        tt += [t] * up.size
    starts, tt = np.array(starts), np.array(tt)
    dense = newton_certified(system.A0, system.A, tt, starts, kernel="numpy")
    low = newton_certified(system.A0, system.A, tt, starts)  # the default at n = 10
    np.testing.assert_array_equal(low[1], dense[1])
    np.testing.assert_array_equal(low[2], dense[2])
    assert low[2].sum() >= 0.9 * starts.size
    ok = dense[2]
    assert np.all(np.abs(low[0][ok] - dense[0][ok]) <= 1e-12 * (1 + np.abs(dense[0][ok])))
    full = [np.eye(3), np.diag([1.0, 2.0, 3.0])]
    assert lowrank_structure(-np.eye(3), full) is None
    with pytest.raises(InputError) as exc:
        newton_certified(-np.eye(3), full, [[0.1, 0.2]], [-1.0 + 0j], kernel="lowrank")
    assert exc.value.field == "kernel"
