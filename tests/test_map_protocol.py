"""The one- and two-delay maps behind one protocol (:class:`ctcr.DelayMap`).

``SingleDelayMap.query`` is checked against an independent count: the argument principle
(:func:`ctcr.argument.count_right_of`, roots with Re s > 0 counted on the imaginary axis, no use
of the crossings) at delays inside and outside the stable intervals, and against the closed form
of the first crossing of x' = -a x - b x(t - tau) (Hayes 1950).
"""

import dataclasses

import numpy as np
import pytest

from ctcr import DelayMap, DelaySystem, PointVerdict, stability_map
from ctcr.argument import count_right_of
from ctcr.protocol import BOUNDARY_TOL
from ctcr.roots import rightmost_roots
from ctcr.single import SingleDelayMap, single_delay_map
from ctcr.stability_map import StabilityMap

# x' = -a x - b x(t - tau), b > |a|: one crossing frequency omega = sqrt(b^2 - a^2), first
# crossing tau* = arccos(-a / b) / omega, destabilising; stable on [0, tau*) when a + b > 0.
HAYES = [(1.0, 2.0), (-0.5, 3.0), (0.2, 0.7)]
# A damped oscillator with delayed position feedback: stability switches (two stable intervals
# in [0, 30], unstable-root counts 0, 2, 0, 2, 4, ...).
SWITCHING = (np.array([[0.0, 1.0], [-1.0, -0.3]]), np.array([[0.0, 0.0], [-0.5, 0.0]]))


def hayes_star(a, b):
    omega = np.sqrt(b * b - a * a)
    return float(np.arccos(-a / b) / omega), float(omega)


def independent_count(A0, A1, tau):
    """Roots with Re s > 0 at ``tau`` by the argument principle (no CTCR involved)."""
    n = count_right_of(np.asarray(A0, float), [np.asarray(A1, float)], [tau], 0.0)
    assert n is not None, f"argument-principle count failed at tau = {tau}"
    return n


@pytest.fixture(scope="module")
def two_delay_map():
    return stability_map(DelaySystem([[0.3]], ([[-1.0]], [[-0.8]])), [[0.0, 3.0], [0.0, 3.0]])


def test_both_maps_satisfy_the_protocol(two_delay_map):
    one = stability_map(DelaySystem([[-1.0]], ([[-2.0]],)), [[0.0, 5.0]])
    assert isinstance(one, SingleDelayMap) and isinstance(two_delay_map, StabilityMap)
    for m, delays, unit, measure in (
        (one, 1, "s", one.stable_length),
        (two_delay_map, 2, "s^2", two_delay_map.stable_area),
    ):
        assert isinstance(m, DelayMap)
        assert m.delays == delays
        assert m.measure_unit == unit
        assert m.stable_measure == measure > 0
        assert m.unstable_roots_at_origin == 0
        assert m.zero_root is False
        assert isinstance(m.remarks, tuple)
        assert isinstance(m.to_dict(), dict)
        v = m.query([0.1] * delays)
        assert isinstance(v, PointVerdict)
        assert (v.verdict, v.unstable_roots, v.tau) == ("stable", 0, (0.1,) * delays)
    assert not isinstance(object(), DelayMap)


def test_one_delay_json_keys_unchanged():
    m = single_delay_map([[-1.0]], [[-2.0]], 0.0, 5.0)
    d = m.to_dict()
    assert list(d) == [
        "delays",
        "box",
        "unstable_roots_at_origin",
        "crossings",
        "intervals",
        "stable_intervals",
        "stable_length",
        "remarks",
    ]
    assert d["unstable_roots_at_origin"] == 0
    assert d["stable_length"] == m.stable_measure


@pytest.mark.parametrize("a,b", HAYES)
def test_query_boundary_at_the_closed_form_crossing(a, b):
    tau_star, omega = hayes_star(a, b)
    m = single_delay_map([[-a]], [[-b]], 0.0, 3 * tau_star)
    # The crossing is polished by Newton to ~1e-12 relative (test_single_delay asserts 1e-12);
    # a point is on the boundary within BOUNDARY_TOL = 1e-9 * max(1, tau): the closed-form tau*
    # is a boundary point, and 1e-7 relative either side (100 x the tolerance, far above the
    # polish error) is off it, stable below and unstable (one pair) above.
    assert m.crossings[0].tau == pytest.approx(tau_star, rel=1e-12, abs=1e-12)
    assert m.crossings[0].omega == pytest.approx(omega, rel=1e-12)
    assert BOUNDARY_TOL * max(1.0, tau_star) < 1e-7 * tau_star
    v = m.query(tau_star)
    assert v.verdict == "boundary" and v.tau == (tau_star,)
    for t in (tau_star * (1 + 5e-10), tau_star * (1 - 5e-10)):
        assert m.query(t).verdict == "boundary"
    below, above = m.query(tau_star * (1 - 1e-7)), m.query(tau_star * (1 + 1e-7))
    assert (below.verdict, below.unstable_roots) == ("stable", 0)
    assert (above.verdict, above.unstable_roots) == ("unstable", 2)
    # The rightmost roots agree on either side (certified, independent of the map).
    for t, n in ((0.5 * tau_star, 0), (1.5 * tau_star, 2)):
        r = rightmost_roots(DelaySystem([[-a]], ([[-b]],)), [t])
        assert r.certified and r.unstable_count() == n


@pytest.mark.parametrize("system", ["hayes-1", "hayes-2", "switching"])
def test_query_agrees_with_the_argument_principle(system):
    if system == "switching":
        A0, A1 = SWITCHING
        hi = 30.0
    else:
        a, b = HAYES[int(system[-1]) - 1]
        A0, A1 = np.array([[-a]]), np.array([[-b]])
        hi = 3.7 * hayes_star(a, b)[0]  # not a crossing (4 tau* is one for (1, 2))
    m = single_delay_map(A0, A1, 0.0, hi)
    if system == "switching":
        assert len(m.stable_intervals) == 2  # a stable interval after unstable ones
    # Midpoints of every piece between crossings, the box ends, and delays just off each
    # crossing (1e-4 s either side: far off the boundary, near enough to test the side).
    taus = [0.0, hi] + [0.5 * (s + e) for s, e, _ in m.intervals]
    taus += [c.tau + d for c in m.crossings for d in (-1e-4, 1e-4) if 0 <= c.tau + d <= hi]
    seen = set()
    for t in taus:
        v = m.query(t)
        assert v.verdict in ("stable", "unstable"), (t, v)
        assert v.unstable_roots == independent_count(A0, A1, t), t
        assert (v.verdict == "stable") == (v.unstable_roots == 0)
        seen.add(v.verdict)
    assert seen == {"stable", "unstable"}
    # Beyond the box the count is still carried over the offspring of the kernel.
    t = 1.3 * hi + 0.01
    assert m.query(t).unstable_roots == independent_count(A0, A1, t)


def test_query_with_a_root_at_zero_for_every_delay():
    # det(A0 + A1) = 0: the typed flag is set where the remark is written; every delay is a
    # boundary point (as the two-delay map, whose counts carry zero_root into the boundary).
    A0 = np.array([[0.0, 1.0], [0.0, -1.0]])
    A1 = np.array([[0.0, 0.0], [0.0, -0.5]])
    m = single_delay_map(A0, A1, 0.0, 5.0)
    assert m.zero_root is True
    assert any("s = 0" in r for r in m.remarks)
    assert all(m.query(t).verdict == "boundary" for t in (0.0, 1.0, 4.0))
    assert single_delay_map([[-1.0]], [[-2.0]], 0.0, 5.0).zero_root is False


def test_query_inconclusive_past_an_undecided_crossing():
    tau_star, _ = hayes_star(1.0, 2.0)
    m = single_delay_map([[-1.0]], [[-2.0]], 0.0, 5.0)
    k = m.kernel[0]
    undecided = dataclasses.replace(
        m, kernel=(dataclasses.replace(k, change=None, kind="undecided"),)
    )
    assert undecided.query(0.5 * tau_star).verdict == "stable"
    v = undecided.query(1.5 * tau_star)
    assert v.verdict == "inconclusive" and v.unstable_roots is None
    assert "could not be decided" in v.reason and f"tau = {tau_star:.10g}" in v.reason


def test_query_rejects_bad_delays():
    from ctcr.errors import InputError

    m = single_delay_map([[-1.0]], [[-2.0]], 0.0, 5.0)
    for bad in (-1.0, [1.0, 2.0], float("nan")):
        with pytest.raises(InputError):
            m.query(bad)
    assert m.query([0.5]) == m.query(0.5) == m.query(np.array([0.5]))


def _undecided_hayes():
    """The map of x' = -x - 2 x(t - tau) over [0, 5] with its one crossing made undecided."""
    m = single_delay_map([[-1.0]], [[-2.0]], 0.0, 5.0)
    k = m.kernel[0]
    return dataclasses.replace(m, kernel=(dataclasses.replace(k, change=None, kind="undecided"),))


def test_point_stability_falls_back_to_the_roots_when_the_map_cannot_count(monkeypatch):
    """A count the map leaves undecided is answered by the certified roots, never guessed."""
    import ctcr.point as point
    from ctcr.roots import rhp_roots

    system = DelaySystem([[-1.0]], ([[-2.0]],))
    tau_star, _ = hayes_star(1.0, 2.0)
    monkeypatch.setattr(point, "_try_map", lambda *a, **k: (_undecided_hayes(), 2.0, ""))
    below, above = point.point_stability(system, [[0.5 * tau_star], [1.5 * tau_star]])
    assert below["method"] == "map" and below["verdict"] == "stable"
    r = rhp_roots(system, [1.5 * tau_star])
    assert r.certified and r.unstable_count() == 2
    assert above["method"] == "roots" and above["verdict"] == "unstable"
    assert above["unstable_roots"] == 2


def test_check_against_ctcr_with_an_undecided_count_uses_the_roots_alone():
    from ctcr.roots import check_against_ctcr

    system = DelaySystem([[-1.0]], ([[-2.0]],))
    tau_star, _ = hayes_star(1.0, 2.0)
    out = check_against_ctcr(system, [1.5 * tau_star], stability=_undecided_hayes())
    assert out["ctcr"] is None and out["roots"] == 2 and out["verdict"] == "unstable"
    ok = check_against_ctcr(system, [0.5 * tau_star], stability=_undecided_hayes())
    assert ok["ctcr"] == 0 == ok["roots"] and ok["verdict"] == "stable"


def test_no_remark_of_a_degenerate_crossing_far_beyond_the_box():
    """|z(omega)| -> 1 as omega -> 0 here (z -> -1), so floating point meets the unit circle at
    omega ~ 5e-9, tau ~ 7e8 s; that limit point does not shape a map over [0, 30] s."""
    A0, A1 = np.array([[0.0, 1.0], [-1.0, -1.0]]), np.array([[0.0, 0.0], [-1.0, -1.5]])
    m = single_delay_map(A0, A1, 0.0, 30.0)
    assert all(c.tau <= 30.0 for c in m.crossings) and m.remarks == ()
    for a, b, n in m.intervals:
        assert n == independent_count(A0, A1, 0.5 * (a + b))


def test_check_against_ctcr_on_a_crossing_past_an_undecided_one():
    """On the second crossing, above the undecided first: the map says boundary with count None;
    the roots have the first pair certainly right of the axis beside the pair on it, so the
    check says unstable (count None from the map), no exception."""
    from ctcr.roots import check_against_ctcr

    system = DelaySystem([[-1.0]], ([[-2.0]],))
    tau_star, omega = hayes_star(1.0, 2.0)
    second = tau_star + 2 * np.pi / omega
    m = _undecided_hayes()
    v = m.query(second)
    assert v.verdict == "boundary" and v.unstable_roots is None
    out = check_against_ctcr(system, [second], stability=m)
    assert out["ctcr"] is None and out["verdict"] == "unstable" and out["roots"] == 2
