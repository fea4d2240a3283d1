"""The delay margin (ctcr.margin): exact value against independent routes, its gradient against
central differences, and its bad input."""

import numpy as np
import pytest

from ctcr import DelaySystem, InputError, rightmost_roots
from ctcr.margin import delay_margin
from ctcr.sensitivity import gain_derivatives

A = np.array([[0.0, 1.0], [0.0, 0.0]])  # a double integrator, position and velocity fed back
B = np.array([[0.0], [1.0]])
LINES = [[0], [1]]  # tau1 on the position line, tau2 on the velocity line
ENTRIES = [(0, 0), (0, 1)]


def _system(K):
    return DelaySystem.from_feedback(A, B, np.atleast_2d(K), LINES, "measurement")


def test_one_delay_closed_form():
    """x' = -a x(t - tau) is stable for tau < pi / (2 a): the margin about tau0 is
    pi / (2 a) - tau0 (the box clipped at 0 below), and dr/da = -pi / (2 a^2)."""
    for a, tau0 in [(1.0, 0.5), (2.0, 0.1), (0.7, 2.0)]:
        s = DelaySystem(np.zeros((1, 1)), (np.array([[-a]]),))
        m = delay_margin(s, [tau0], reach=3.0, params=[(np.zeros((1, 1)), [-np.ones((1, 1))])])
        # the crossing delay is polished by Newton to |Re s| <= 1e-12 (1 + |s|)
        assert m.value == pytest.approx(np.pi / (2 * a) - tau0, abs=1e-10)
        assert m.gradient[0] == pytest.approx(-np.pi / (2 * a * a), rel=1e-8)


def test_unstable_point_and_cap():
    s = DelaySystem(np.zeros((1, 1)), (np.array([[-1.0]]),))
    assert delay_margin(s, [2.0], reach=1.0).value == 0.0  # unstable beyond pi / 2
    m = delay_margin(s, [0.1], reach=0.5)  # the crossing at pi / 2 is beyond reach
    assert m.capped and m.value == 0.5 and m.gradient is None


@pytest.mark.parametrize(
    "K, tau0, kind",
    [([1.0, 1.5], (0.1, 0.1), "face"), ([2.0, 1.0], (0.05, 0.2), "corner")],
)
def test_two_delays_against_certified_roots(K, tau0, kind):
    """Independent route: certified rightmost roots (collocation and the argument principle,
    no CTCR) are stable on the boundary and a grid of the box of 0.999 r, and put a root on
    the axis at the nearest crossing point, at distance r."""
    s = _system(K)
    m = delay_margin(s, tau0, reach=2.0)
    assert m.stable and not m.capped and m.pieces[0].kind == kind
    r = m.value
    tau_star = np.array(m.pieces[0].tau)
    assert np.max(np.abs(tau_star - tau0)) == pytest.approx(r, rel=1e-12)
    at = rightmost_roots(s, tau_star, 4)
    assert at.certified and abs(at.dominant.real) < 1e-9  # a root on the axis there
    rr = 0.999 * r
    lo = np.maximum(np.subtract(tau0, rr), 0.0)
    hi = np.add(tau0, rr)
    g1, g2 = np.linspace(lo[0], hi[0], 7), np.linspace(lo[1], hi[1], 7)
    edge = np.linspace(0, 1, 17)
    pts = [(a, b) for a in g1 for b in g2]
    pts += [(lo[0] + t * (hi[0] - lo[0]), y) for t in edge for y in (lo[1], hi[1])]
    pts += [(x, lo[1] + t * (hi[1] - lo[1])) for t in edge for x in (lo[0], hi[0])]
    for p in pts:
        res = rightmost_roots(s, p, 4)
        assert res.certified and res.dominant.real < 0, p
    # just outside along the active faces the root is to the right: the curve is crossed
    sig = np.zeros(2)
    for i, sg in zip(m.pieces[0].active, m.pieces[0].signs):
        sig[i] = sg
    beyond = rightmost_roots(s, tau_star + 1e-3 * r * sig, 4)
    assert beyond.certified and beyond.dominant.real > 0


@pytest.mark.parametrize("K, tau0", [([1.0, 1.5], (0.1, 0.1)), ([2.0, 1.0], (0.05, 0.2))])
def test_gradient_against_central_differences(K, tau0):
    """dr/dK (implicit function at the nearest crossing point) against central differences of
    the exact margin; h = 1e-5 leaves a truncation error ~h^2 r''' ~ 1e-10 and a rounding error
    ~1e-12 / h ~ 1e-7 relative: agreement to 1e-5 relative."""
    params = gain_derivatives(B, LINES, "measurement", ENTRIES)
    m = delay_margin(_system(K), tau0, reach=2.0, params=params)
    h = 1e-5
    for e in range(2):
        v = []
        for sg in (1.0, -1.0):
            Kp = np.array(K, float)
            Kp[e] += sg * h
            v.append(delay_margin(_system(Kp), tau0, reach=2.0).value)
        fd = (v[0] - v[1]) / (2 * h)
        assert m.gradient[e] == pytest.approx(fd, rel=1e-5, abs=1e-8)


def test_bad_input():
    s = _system([1.0, 1.5])
    with pytest.raises(InputError, match="reach"):
        delay_margin(s, (0.1, 0.1), reach=-1.0)
    with pytest.raises(InputError, match="tau0"):
        delay_margin(s, (0.1,), reach=1.0)
    three = DelaySystem(np.zeros((1, 1)), tuple(np.array([[-0.3]]) for _ in range(3)))
    with pytest.raises(InputError, match="one or two delays"):
        delay_margin(three, (0.1, 0.1, 0.1), reach=1.0)
