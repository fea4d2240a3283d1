"""Regression: the two counting paths agree on systems where they once did not (issue 11, item 2).

Both systems exited with "counts differ between the two counting paths". The causes, fixed in
:mod:`ctcr.continuation`:

- 3 x 3 dense system: a kernel curve whose frequency passes through zero. The polyline jumped
  from omega = -0.09 to omega = 0.30, so the low-frequency end of the delay-plane curve (tau2 up
  to the box edge at omega ~ 0.15) was missing, and with it the crossing at omega ~ 0.2.
- case II structure with K00 = 2.5: a kernel curve that makes a U-turn inside one cell of the
  sweep grid, next to another branch. The points placed on that chord were projected onto the
  neighbouring branches, so the curve jumped between two branches and a crossing was lost.

The reference count is the argument principle on the imaginary axis (:func:`ctcr.roots.
count_right_of`), which uses no CTCR machinery.
"""

import numpy as np
import pytest

from ctcr.roots import count_right_of, rhp_roots
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem

DENSE3 = DelaySystem(
    [
        [-1.728064892957231, 0.4830632787332158, 2.3914631686265437],
        [-1.0425561828245742, -3.1336897709538776, 1.4773440552691008],
        [0.38921224751180933, -1.0682404446693228, -1.4109396179656164],
    ],
    (
        [
            [-0.44159409188331056, 0.7835776647685894, -1.010604515528127],
            [0.6209786940664384, 2.0111695484445375, -0.7181953827429377],
            [-0.40810524777384555, -2.084800796885199, 2.369900570309136],
        ],
        [
            [0.13427561372370636, 0.9085484150249148, -1.092856950705983],
            [1.108506800684215, -1.4831369894281532, -0.8721981184770234],
            [-0.2971473793973277, 3.5639665979911936, -1.300816847201952],
        ],
    ),
)


@pytest.fixture(scope="module")
def case_ii_k25():
    from problems.load import load_problem

    K = np.array([[2.5, 0.0, 0.1, 0.0], [0.0, 8.5, 0.0, 0.1]])
    return load_problem("case_ii").with_gain(K, 1.0).system


def _agrees_at_random_points(sysm, m, box, seed, count=40):
    rng = np.random.default_rng(seed)
    hi = np.array([b[1] for b in box])
    checked = 0
    for _ in range(count):
        tau = rng.uniform(0.0, hi)
        v = m.query(tau)  # raises if the two paths disagree
        if v.verdict == "boundary":
            continue
        ref = count_right_of(sysm.A0, sysm.A, tau, 0.0)
        if ref is None:
            continue
        assert v.unstable_roots == ref, (tau, v, ref)
        checked += 1
    return checked


def test_dense_3x3_low_frequency_crossing():
    box = [[0.0, 0.3], [0.0, 4.0]]
    m = stability_map(DENSE3, box)
    v = m.query((0.2375, 2.8922))
    r = rhp_roots(DENSE3, (0.2375, 2.8922))
    assert r.certified and r.unstable_count() == 4
    assert v.verdict == "unstable" and v.unstable_roots == 4
    # The low-frequency root (omega ~ 0.2) crosses inside the box: some curve reaches omega < 0.2.
    assert min(float(c.omega.min()) for c in m.curves) < 0.2
    assert _agrees_at_random_points(DENSE3, m, box, 11) >= 30


def test_case_ii_structure_k00_2_5(case_ii_k25):
    box = [[0.0, 0.3], [0.0, 1.5]]
    m = stability_map(case_ii_k25, box)
    v = m.query((0.2715, 0.8280))
    assert v.verdict == "stable" and v.unstable_roots == 0
    assert _agrees_at_random_points(case_ii_k25, m, box, 12) >= 30


def test_chord_through_the_box_with_both_ends_outside_is_kept():
    # A chord across the corner of the box: no vertex inside, but the curve passes through it.
    from ctcr.offspring import inside_runs

    tau = np.array([[-0.5, 0.6], [0.6, -0.5], [2.0, -3.0]])  # passes (0, 0.1) and (0.1, 0)
    runs = inside_runs(tau, np.zeros(2), np.ones(2))
    assert [(s.start, s.stop) for s in runs] == [(0, 3)]
    assert inside_runs(tau + 5.0, np.zeros(2), np.ones(2)) == []


def test_count_right_of_a_squared_determinant():
    # Two copies of x' = -x(t - tau): det Delta = (s + exp(-s tau))^2, every root double. The
    # pairs cross at tau = pi/2 + 2 pi k, so at tau = 14 (just before the third crossing, a
    # double pair close to the axis) 2 pairs x 2 copies = 8 roots are unstable. The phase of the
    # square turns by 2 pi past a double root near the line, which sampling once missed (10).
    I2 = np.eye(2)
    for tau in (2.0, 8.0, 14.0):
        n_cross = int(np.sum(np.pi / 2 + 2 * np.pi * np.arange(4) < tau))
        assert count_right_of(np.zeros((2, 2)), (-I2,), np.array([tau]), 0.0) == 4 * n_cross
    # Two delays, A_k = -k I (was 6): twice the scalar equation's count.
    tau = np.array([4.27734158, 5.08574628])
    full = count_right_of(np.zeros((2, 2)), (-0.7 * I2, -1.3 * I2), tau, 0.0)
    scalar = count_right_of(np.zeros((1, 1)), ([[-0.7]], [[-1.3]]), tau, 0.0)
    assert scalar == 2 and full == 2 * scalar
