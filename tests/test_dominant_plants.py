"""Dominant-root maps of three plant classes against per-point certified rightmost roots.

The plants (tests/dominant_plants.py): a lightly damped mechanical plant (two masses, actuator
delays), a slow process (quadruple tank, delays of tens of seconds) and a flexible joint with
measurement delays (mostly unstable, the dominant branch switching often). On a small grid of
each box the map must equal :func:`ctcr.roots.rightmost_roots` at random points to 1e-8 (both
are Newton-polished roots of the same det Delta; they agree to ~1e-14 when they are the same
root, and differ by O(1) when the map missed a root), and its sign must match the CTCR count.
"""

from __future__ import annotations

import numpy as np
import pytest

from ctcr.dominant import dominant_map
from ctcr.roots import rightmost_roots
from ctcr.rootsets import certified_batch
from tests.dominant_plants import PLANTS, flexible_joint


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_plant_map_equals_per_point(name):
    system, (h1, h2) = PLANTS[name]()
    t1, t2 = np.linspace(0.0, h1, 30), np.linspace(0.0, h2, 27)
    dm = dominant_map(system, t1, t2)
    rng = np.random.default_rng(5)
    idx = [
        (int(i), int(j)) for i, j in zip(rng.integers(0, t1.size, 30), rng.integers(0, t2.size, 30))
    ]
    idx += [(0, 0), (t1.size - 1, t2.size - 1), (t1.size - 1, 0), (0, t2.size - 1)]
    worst = 0.0
    for i, j in idx:
        r = rightmost_roots(system, (t1[i], t2[j]), 2)
        assert r.certified, (name, i, j)
        err = max(abs(dm.real[i, j] - r.roots[0].real), abs(dm.imag[i, j] - abs(r.roots[0].imag)))
        assert err <= 1e-8, (name, i, j, dm.real[i, j], r.roots[0])
        worst = max(worst, err)
    print(f"{name}: {len(idx)} points, max |map - per-point| = {worst:.1e}")
    ok = ~dm.boundary
    assert np.array_equal(dm.real[ok] > 0, dm.unstable_roots[ok] > 0)
    assert dm.full.sum() < dm.full.size  # continuation held somewhere


def test_flexible_joint_small_delays_certified():
    # regression: at tau = (0.0126, 0) the roots beyond the first four lie near Re s ~ -1e3,
    # where the count right of a cut below 2 * track roots cannot be made; the sweep stopped
    # there with a ConsistencyError. A full computation at every point of a grid through it.
    system, _ = flexible_joint()
    t1 = np.array([0.0, 0.0126, 0.03, 0.06, 0.1])
    t2 = np.array([0.0, 0.05, 0.1])
    dm = dominant_map(system, t1, t2, lattice=1)
    assert dm.full.all()
    for i, a in enumerate(t1):
        for j, b in enumerate(t2):
            r = rightmost_roots(system, (a, b), 2)
            assert abs(dm.real[i, j] - r.roots[0].real) <= 1e-8, (a, b)
    # the certified computation itself: 8 roots asked, the cut kept where the count is made
    ((roots, cut),) = certified_batch(system, [(0.0126, 0.0)], 8, 24, need=[1], keep=4)
    assert roots.size >= 4 and cut < roots[0].real
    assert abs(roots[0] - rightmost_roots(system, (0.0126, 0.0), 2).roots[0]) <= 1e-8


def test_flexible_joint_box_01():
    # the box of the defect on a grid through tau1 = 0.0126 (continuation and lattice)
    system, _ = flexible_joint()
    t = np.linspace(0.0, 0.1, 25)
    t1 = np.sort(np.append(t, 0.0126))
    dm = dominant_map(system, t1, t)
    k = int(np.nonzero(t1 == 0.0126)[0][0])
    r = rightmost_roots(system, (0.0126, 0.0), 2)
    assert abs(dm.real[k, 0] - r.roots[0].real) <= 1e-8
