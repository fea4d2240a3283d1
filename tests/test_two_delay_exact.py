"""Two delays with exact answers: a scalar equation whose axis and diagonal reduce to Hayes's."""

import numpy as np
import pytest

from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem

# x' = a0 x + a1 x(t - tau1) + a2 x(t - tau2)
A0, A1, A2 = 0.3, -1.0, -0.8


def hayes(a, b):
    """First crossing of x' = a x + b x(t - tau) (b < -|a|): (tau, omega)."""
    w = np.sqrt(b * b - a * a)
    return np.arccos(-a / b) / w, w


@pytest.fixture(scope="module")
def scalar_map():
    return stability_map(DelaySystem([[A0]], ([[A1]], [[A2]])), [[0.0, 8.0], [0.0, 8.0]])


def test_axis_crossings(scalar_map):
    t1, w1 = hayes(A0 + A2, A1)  # tau2 = 0: x' = (a0 + a2) x + a1 x(t - tau1)
    t2, w2 = hayes(A0 + A1, A2)  # tau1 = 0
    ax1, ax2 = scalar_map.axis
    assert ax1.crossings[0].tau == pytest.approx(t1, rel=1e-12)
    assert ax1.crossings[0].omega == pytest.approx(w1, rel=1e-12)
    assert ax2.crossings[0].tau == pytest.approx(t2, rel=1e-12)
    # The curves reach the axes exactly there: just inside stable, just outside unstable.
    for p, q in (
        ((t1 * (1 - 1e-7), 0.0), (t1 * (1 + 1e-7), 0.0)),
        ((0.0, t2 * (1 - 1e-7)), (0.0, t2 * (1 + 1e-7))),
    ):
        assert scalar_map.query(p).verdict == "stable"
        assert scalar_map.query(q).verdict == "unstable"
        assert scalar_map.query(q).unstable_roots == 2


def test_diagonal_crossing(scalar_map):
    # tau1 = tau2 = t: x' = a0 x + (a1 + a2) x(t - tau).
    td, _ = hayes(A0, A1 + A2)
    assert scalar_map.query((td * (1 - 1e-8), td * (1 - 1e-8))).verdict == "stable"
    assert scalar_map.query((td * (1 + 1e-8), td * (1 + 1e-8))).verdict == "unstable"
    # Boundary points are accurate to 1e-9 s: the exact crossing is reported as on the boundary.
    assert scalar_map.query((td, td)).verdict == "boundary"


def test_stable_pocket_contains_origin_and_counts_are_consistent(scalar_map):
    assert scalar_map.unstable_roots_at_origin == 0
    assert len(scalar_map.pockets) >= 1
    assert all(r.unstable_roots >= 0 for r in scalar_map.regions)
    assert all(r.unstable_roots % 2 == 0 for r in scalar_map.regions)
    total = sum(r.area for r in scalar_map.regions)
    assert total == pytest.approx(64.0, rel=1e-9)


def test_delay_that_does_not_enter_is_a_single_delay_map():
    m = stability_map(DelaySystem([[0.0]], ([[-1.0]], [[0.0]])), [[0.0, 3.0], [0.0, 1.0]])
    assert any("does not enter" in r for r in m.remarks)
    assert m.query((1.5, 0.5)).verdict == "stable"
    assert m.query((1.6, 0.5)).verdict == "unstable"
    assert len(m.pockets) == 1
    assert m.pockets[0].area == pytest.approx(np.pi / 2 * 1.0, rel=1e-9)


def test_delay_independent_stability_is_reported():
    m = stability_map(DelaySystem([[-3.0]], ([[1.0]], [[0.5]])), [[0.0, 5.0], [0.0, 5.0]])
    assert m.curves == ()
    assert m.stable_area == pytest.approx(25.0)
    assert any("stable over the whole box" in r for r in m.remarks)
