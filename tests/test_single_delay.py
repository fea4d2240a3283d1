"""One delay: closed forms (Hayes's equation) and the offspring structure of CTCR."""

import numpy as np
import pytest

from ctcr.single import single_delay_map
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem


def test_pure_delay_first_crossing_at_half_pi():
    # x' = -x(t - tau): roots s = i omega need omega = 1 and tau = pi/2 + 2 pi j.
    m = single_delay_map([[0.0]], [[-1.0]], 0.0, 10.0)
    c = m.crossings
    assert c[0].tau == pytest.approx(np.pi / 2, abs=1e-12)
    assert c[0].omega == pytest.approx(1.0, abs=1e-12)
    assert [x.tau for x in c] == pytest.approx([np.pi / 2, np.pi / 2 + 2 * np.pi], abs=1e-12)
    assert all(x.direction == +1 for x in c)
    assert m.stable_intervals == ((0.0, pytest.approx(np.pi / 2, abs=1e-12)),)
    assert [n for _, _, n in m.intervals] == [0, 2, 4]


@pytest.mark.parametrize("a,b", [(-1.0, -2.0), (0.5, -3.0), (-0.2, -0.7), (1.0, -1.5)])
def test_hayes_closed_form(a, b):
    # Hayes (1950): x' = a x + b x(t - tau) with b < -|a| crosses at omega = sqrt(b^2 - a^2),
    # tau_j = (arccos(-a / b) + 2 pi j) / omega, always destabilising.
    omega = np.sqrt(b * b - a * a)
    tau0 = np.arccos(-a / b) / omega
    m = single_delay_map([[a]], [[b]], 0.0, tau0 + 5 * np.pi / omega)
    taus = [c.tau for c in m.crossings]
    assert taus == pytest.approx([tau0 + 2 * np.pi * j / omega for j in range(3)], rel=1e-12)
    assert all(c.omega == pytest.approx(omega, rel=1e-12) for c in m.crossings)
    assert all(c.direction == 1 for c in m.crossings)
    stable_at_zero = a + b < 0
    assert m.unstable_roots_at_origin == (0 if stable_at_zero else 1)
    assert bool(m.stable_intervals) == stable_at_zero


def test_hayes_delay_independent_stable():
    # |b| < -a: no root ever reaches the axis.
    m = single_delay_map([[-2.0]], [[1.0]], 0.0, 50.0)
    assert m.crossings == ()
    assert m.stable_intervals == ((0.0, 50.0),)
    assert any("delay-independent" in r for r in m.remarks)


def test_root_tendency_same_on_every_offspring():
    rng = np.random.default_rng(4)
    for _ in range(5):
        A0 = rng.normal(size=(3, 3)) - 2 * np.eye(3)
        A1 = rng.normal(size=(3, 3)) * 2
        m = single_delay_map(A0, A1, 0.0, 40.0)
        by_omega = {}
        for c in m.crossings:
            by_omega.setdefault(round(c.omega, 9), set()).add(c.direction)
        assert all(len(d) == 1 for d in by_omega.values())


def test_zero_root_for_every_delay_is_reported():
    # The cart integrator with no feedback on position: det(A0 + A1) = 0.
    A0 = np.array([[0.0, 1.0], [0.0, -1.0]])
    A1 = np.array([[0.0, 0.0], [0.0, -0.5]])
    m = single_delay_map(A0, A1, 0.0, 5.0)
    assert any("s = 0" in r for r in m.remarks)
    assert m.stable_intervals == ()


def test_single_delay_system_through_the_map_entry_point():
    sys1 = DelaySystem([[0.0]], ([[-1.0]],))
    m = stability_map(sys1, [[0.0, 3.0]])
    assert m.crossings[0].tau == pytest.approx(np.pi / 2, abs=1e-12)
    assert m.unstable_roots(1.0) == (0, False)
    assert m.unstable_roots(2.0) == (2, False)
    assert m.unstable_roots(np.pi / 2)[1] is True
