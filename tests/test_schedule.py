"""Delay scheduling on the paper's case II (section IV-V): P6 -> a stable pocket, P5 -> P4's."""

import numpy as np
import pytest

from design.scheduling.regions import regions_of
from design.scheduling.schedule import schedule_delays

TS = 1e-3
MARGIN = 2


@pytest.fixture(scope="module")
def schedules(case_ii, map_case_ii):
    pts = case_ii.points
    return {
        name: schedule_delays(map_case_ii, case_ii.system, pts[name], TS, MARGIN)
        for name in ("P5", "P6", "P2")
    }


def check_safe(m, s):
    """Independent check of the margin: CTCR point queries on the jitter square's edges."""
    tau = np.array(s.tau)
    h = MARGIN * TS
    for t in np.linspace(-h, h, 9):
        for p in ((t, -h), (t, h), (-h, t), (h, t)):
            assert m.query(tau + np.array(p)).verdict == "stable"


def test_p6_is_brought_into_a_stable_pocket(schedules, map_case_ii, case_ii):
    s = schedules["P6"]
    assert s.inherent_verdict == "unstable"
    assert s.feasible
    assert map_case_ii.query(s.tau).verdict == "stable"
    assert np.all(np.array(s.tau) >= np.array(case_ii.points["P6"]) - 1e-15)
    # On the sample grid: whole samples added to the inherent delays.
    np.testing.assert_allclose(
        np.array(s.tau), np.array(case_ii.points["P6"]) + np.array(s.samples_added) * TS, atol=1e-12
    )
    # In the pocket of P7 (the paper's recovery point).
    polys = regions_of(map_case_ii).polys
    from shapely.geometry import Point

    assert polys[s.pocket].contains(Point(case_ii.points["P7"]))
    check_safe(map_case_ii, s)
    assert s.boundary_distance >= MARGIN * TS


def test_p5_is_rescheduled_into_the_pocket_of_p4_and_beats_it(schedules, map_case_ii, case_ii):
    from ctcr.roots import rightmost_roots

    s = schedules["P5"]
    assert s.feasible
    polys = regions_of(map_case_ii).polys
    from shapely.geometry import Point

    assert polys[s.pocket].contains(Point(case_ii.points["P4"]))
    re_p4 = rightmost_roots(case_ii.system, case_ii.points["P4"], count=2).dominant.real
    re_p5 = rightmost_roots(case_ii.system, case_ii.points["P5"], count=2).dominant.real
    assert s.re_sdom < re_p4 < 0 < re_p5  # with the printed model P5 is unstable
    # The reported root is the certified rightmost root at the scheduled point.
    assert s.re_sdom == pytest.approx(
        rightmost_roots(case_ii.system, s.tau, count=2).dominant.real, abs=1e-10
    )
    check_safe(map_case_ii, s)


def test_scheduling_from_a_stable_point_never_worsens_it(schedules):
    s = schedules["P2"]
    assert s.inherent_verdict == "stable"
    assert s.re_sdom <= s.inherent_re_sdom + 1e-12


def test_no_safe_point_is_reported_not_invented(case_i, map_case_i):
    # Case I: from (0.2, 1.0) no prolongation reaches a pocket.
    s = schedule_delays(map_case_i, case_i.system, (0.2, 1.0), TS, MARGIN)
    assert not s.feasible and s.tau is None and "no point" in s.reason
