"""Degenerate cases decided exactly (issue 11, item 1), each against an independent count.

The reference is the argument principle on the imaginary axis (:func:`ctcr.roots.
count_right_of`), which counts roots with their multiplicity and uses no CTCR machinery, and
for the one-delay cases closed forms.
"""

import numpy as np
import pytest

from ctcr.roots import count_right_of, rhp_roots
from ctcr.single import single_delay_map
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem

# x'' + x' + x + x'(t - tau) = 0: at tau = (2k + 1) pi the pair s = +-i touches the axis and
# returns (Re s ~ -c (tau - pi)^2 on both sides).
TOUCH_A0 = np.array([[0.0, 1.0], [-1.0, -1.0]])
TOUCH_A1 = np.array([[0.0, 0.0], [0.0, -1.0]])


def _reference_agrees(sysm, m, points, block=None, copies=1):
    """Points where the map agrees with the reference; ``block`` of which sysm is ``copies``."""
    ref_sys = sysm if block is None else block
    checked = 0
    for tau in points:
        v = m.query(tau)
        if v.verdict in ("boundary", "inconclusive"):
            continue
        ref = count_right_of(ref_sys.A0, ref_sys.A, tau, 0.0)
        if ref is None:
            continue
        assert v.unstable_roots == copies * ref, (tau, v, ref)
        checked += 1
    return checked


def test_tangential_contact_adds_nothing():
    m = single_delay_map(TOUCH_A0, TOUCH_A1, 0.0, 7.0)
    assert m.stable_intervals == (
        (0.0, pytest.approx(np.pi, abs=1e-12)),
        (pytest.approx(np.pi, abs=1e-12), 7.0),
    )
    assert [c for _, _, c in m.intervals] == [0, 0]
    (c,) = m.crossings
    assert c.kind == "tangential" and c.change == 0
    assert c.tau == pytest.approx(np.pi, abs=1e-9)
    assert any("tangential contact" in r for r in m.remarks)
    assert m.unstable_roots(np.pi)[1] is True  # the touch is a boundary point
    for tau in (1.0, np.pi - 1e-3, np.pi + 1e-3, 5.0, 6.9):
        assert m.unstable_roots(tau) == (0, False)
        r = rhp_roots(DelaySystem(TOUCH_A0, (TOUCH_A1,)), [tau])
        assert r.certified and r.unstable_count() == 0


def test_tangential_contact_on_a_straight_curve_of_two_delays():
    # tau2 does not enter: the line tau1 = pi is a touch everywhere; nothing is unstable.
    sysm = DelaySystem(TOUCH_A0, (TOUCH_A1, np.zeros((2, 2))))
    m = stability_map(sysm, [[0.0, 7.0], [0.0, 3.0]])
    assert any("tangential contact" in r for r in m.remarks)
    assert all(r.unstable_roots == 0 for r in m.regions)
    assert m.query((np.pi + 1e-3, 1.0)).verdict == "stable"
    assert m.query((np.pi, 1.0)).verdict == "boundary"


def test_tangential_contact_perturbed_by_a_second_delay():
    # A small second-delay coupling turns the touch into thin loops with sharp folds: points
    # around every fold tip (where lines through the point graze the curve) are checked.
    sysm = DelaySystem(TOUCH_A0, (TOUCH_A1, np.array([[0.0, 0.0], [-0.01, 0.0]])))
    m = stability_map(sysm, [[0.0, 7.0], [0.0, 7.0]])
    pts = []
    for c in m.curves:
        t = np.gradient(c.tau, axis=0)
        for k in range(2):
            for j in np.nonzero(np.sign(t[:-1, k]) != np.sign(t[1:, k]))[0]:
                for d in (1e-2, 1e-3, 1e-5):
                    for ang in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
                        pts.append(
                            np.clip(c.tau[j] + d * np.array([np.cos(ang), np.sin(ang)]), 0.0, 7.0)
                        )
    assert len(pts) >= 48
    assert _reference_agrees(sysm, m, pts) >= 0.8 * len(pts)


def test_double_roots_counted_with_multiplicity_one_delay():
    # A0 = 0, A1 = -I: two copies of x' = -x(t - tau), a double root at i at every crossing.
    m = single_delay_map(np.zeros((2, 2)), -np.eye(2), 0.0, 10.0)
    assert m.unstable_roots(2.0) == (4, False)
    assert m.unstable_roots(8.0) == (8, False)
    assert all(c.multiplicity == 2 and c.change == 4 for c in m.crossings)
    # The certified-roots engine agrees and lists each double root twice.
    sysm = DelaySystem(np.zeros((2, 2)), (-np.eye(2),))
    for tau, n in ((2.0, 4), (8.0, 8)):
        r = rhp_roots(sysm, [tau])
        assert r.certified and r.unstable_count() == n


@pytest.mark.parametrize("k1,k2", [(1.0, 0.5), (0.7, 1.3)])
def test_coincident_curves_two_delays(k1, k2):
    # A1 = -k1 I, A2 = -k2 I: every curve is a double curve. The reference is twice the count
    # of the scalar equation (the argument principle on the squared determinant agrees since
    # count_right_of refines where f'/f varies: tests/test_ctcr_paths.py).
    sysm = DelaySystem(np.zeros((2, 2)), (-k1 * np.eye(2), -k2 * np.eye(2)))
    scalar = DelaySystem([[0.0]], ([[-k1]], [[-k2]]))
    m = stability_map(sysm, [[0.0, 6.0], [0.0, 6.0]])
    assert any("coincident curves" in r for r in m.remarks)
    assert all(r.unstable_roots % 4 == 0 for r in m.regions)
    rng = np.random.default_rng(5)
    pts = rng.uniform(0.0, 6.0, size=(40, 2))
    assert _reference_agrees(sysm, m, pts, scalar, 2) >= 30


def test_block_diagonal_copies_of_a_dense_system():
    rng = np.random.default_rng(8)
    a0 = rng.normal(size=(2, 2)) - 2.0 * np.eye(2)
    a1, a2 = rng.normal(size=(2, 2)) * 1.5, rng.normal(size=(2, 2)) * 1.5
    Z = np.zeros((2, 2))

    def blk(x):
        return np.block([[x, Z], [Z, x]])

    sysm = DelaySystem(blk(a0), (blk(a1), blk(a2)))
    m = stability_map(sysm, [[0.0, 5.0], [0.0, 5.0]])
    pts = rng.uniform(0.0, 5.0, size=(30, 2))
    assert _reference_agrees(sysm, m, pts, DelaySystem(a0, (a1, a2)), 2) >= 20
    assert all(r.unstable_roots % 2 == 0 for r in m.regions)


def test_crossing_curves_counted_on_both_sides():
    # Two curves cross (two roots on the axis at once at different frequencies): the counts in
    # the four quadrants around each crossing point agree with the reference.
    from tests.test_ctcr_paths import DENSE3

    m = stability_map(DENSE3, [[0.0, 0.3], [0.0, 4.0]])
    assert m.crossing_points
    pts = [
        np.array(t) + d * np.array([np.cos(a), np.sin(a)])
        for t, _, _ in m.crossing_points
        for d in (1e-3, 1e-5)
        for a in np.pi / 4 + np.pi / 2 * np.arange(4)
    ]
    pts = [np.clip(p, 0.0, [0.3, 4.0]) for p in pts]
    assert _reference_agrees(DENSE3, m, pts) >= 0.8 * len(pts)


@pytest.mark.parametrize("change", [{"K_T2": 0.04}, {"c": 0.011}], ids=["K_T2=0.04", "hub c x10"])
def test_polyline_doubling_back_counts_one_crossing(case_ii, change):
    """Where continuation leaves a curve's vertices out of order, the polyline crosses a counting
    line three times at one crossing (same point, frequency and branch); it is one crossing.

    Before: the two counting paths disagreed (8 vs 4 roots; 2 vs -2) and the map raised. Now
    every region's count equals the argument principle's at its representative point.
    """
    prob = case_ii.with_plant(parameters=change)
    m = stability_map(prob.system, prob.box_list)
    s = prob.system
    counted = [r for r in m.regions if r.unstable_roots is not None]
    assert len(counted) >= 8 and len(m.pockets) >= 1
    for r in counted:
        assert r.unstable_roots == count_right_of(s.A0, s.A, np.array(r.point), 0.0), r
    pts = [tuple(r.point) for r in counted]
    assert _reference_agrees(s, m, pts) == len(pts)


def _near_copies(eps):
    """Two copies of a dense 2 x 2 block, the second's A0 perturbed by eps (two nearly equal
    subsystems): two kernel curves ~eps apart."""
    rng = np.random.default_rng(8)
    a0 = rng.normal(size=(2, 2)) - 2.0 * np.eye(2)
    a1, a2 = rng.normal(size=(2, 2)) * 1.5, rng.normal(size=(2, 2)) * 1.5
    Z, E = np.zeros((2, 2)), rng.normal(size=(2, 2))
    return DelaySystem(
        np.block([[a0, Z], [Z, a0 + eps * E]]),
        (np.block([[a1, Z], [Z, a1]]), np.block([[a2, Z], [Z, a2]])),
    )


@pytest.mark.parametrize("eps", [1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 1e-1])
def test_nearly_equal_subsystems_mapped_exactly(eps):
    """Before: from 1e-8 to 1e-2 the counting paths disagreed or a count went negative
    (refinement and crossing polish jumped between the two close curves; the two curves were
    both counted with multiplicity 2 below ~1e-5; the axis maps left the two close crossings
    undecided near 1e-4). Now every region's count is the argument principle's."""
    sysm = _near_copies(eps)
    m = stability_map(sysm, [[0.0, 5.0], [0.0, 5.0]])
    assert len(m.regions) >= 19 and len(m.pockets) == 1
    for r in m.regions:
        assert r.unstable_roots is not None, r
        assert r.unstable_roots == count_right_of(sysm.A0, sysm.A, np.array(r.point), 0.0), r


@pytest.mark.parametrize("eps", [1e-9, 3e-9])
def test_untraceable_kernel_is_refused_not_mapped(eps):
    """Two copies of a block, one perturbed by 1e-9 or 3e-9: the kernel curves are that far
    apart, and the tracer merges some of their sweep-line points as duplicates (1e-9) but not
    others, leaving cells with an odd number of points. The map must refuse
    (ConsistencyError), never return counts from the curves it could close (it returned no
    curve and one region, whose count was wrong)."""
    from ctcr.errors import ConsistencyError

    sysm = _near_copies(eps)
    with pytest.raises(ConsistencyError, match="could not be traced completely"):
        stability_map(sysm, [[0.0, 5.0], [0.0, 5.0]])
    # the exact copies (no perturbation) are one curve of multiplicity 2, mapped exactly
    exact = _near_copies(0.0)
    m = stability_map(exact, [[0.0, 5.0], [0.0, 5.0]])
    for r in m.regions:
        assert r.unstable_roots == count_right_of(exact.A0, exact.A, np.array(r.point), 0.0)
