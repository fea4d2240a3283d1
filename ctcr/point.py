"""Point stability: the unstable-root count and verdict at given delay points.

Two independent routes answer a point query: the exact CTCR map over a box from the origin
(:func:`ctcr.stability_map.stability_map` without its faces, which a count at a point does not
need; one or two delays) and the certified rightmost roots (:func:`ctcr.roots.rhp_roots`; any
number of delays). The map is used where it is cheap (its cost grows with the box measured in
periods of the crossing frequencies, :mod:`ctcr.cost`); far out in the delay plane, or where the
map cannot decide (a degenerate origin, two counting paths that disagree), the roots answer.
A query fails only when neither route can answer.
"""

from __future__ import annotations

import numpy as np

from .balance import balanced_system
from .cost import (
    CostError,
    Limits,
    collocation_size,
    frequency_bound,
    map_cost,
    roots_cap,
    roots_cost,
)
from .errors import ConsistencyError, InputError
from .protocol import DelayMap, Verdict
from .roots import rhp_roots, roots_verdict
from .stability_map import stability_map
from .system import DelaySystem, check_delays

__all__ = ["point_stability", "reach_check", "MAP_CHEAP"]

# The map is preferred while its estimate stays below this many seconds: without faces it costs
# well under a second on the paper's boxes and ~5 s at (100, 100) on case II, while a
# rightmost-root query of a small system costs seconds and grows with the number of unstable
# roots (case II at (20, 20): map 0.3 s, roots 2 s); past ~10 s the roots are tried first.
MAP_CHEAP = 10.0
# Collocation sizes beyond this multiple of the cap are not attempted: N ~ omega tau / 2 is an
# estimate (the relevant roots may be slower than the fastest crossing), so a factor 4 of room is
# left before a point is called out of reach of the roots.
CAP_ROOM = 4.0


class _TooCostly(Exception):
    def __init__(self, cost):
        self.cost = cost


def _by_roots(system: DelaySystem, p) -> dict:
    r = rhp_roots(system, p)
    verdict, n, why = roots_verdict(system, p, r)
    return {
        "tau": p.tolist(),
        "unstable_roots": int(n),
        "verdict": verdict,
        "method": "roots",
        "reason": why,
    }


def _by_map(m: DelayMap, p) -> tuple:
    """(row, "") from the map, or (None, why) when the map left the count undecided."""
    v = m.query(p)
    if v.unstable_roots is None:
        return None, f"the map left the count undecided ({v.reason})"
    return {
        "tau": list(v.tau),
        "unstable_roots": int(v.unstable_roots),
        "verdict": v.verdict,
        "method": "map",
        "reason": v.reason,
    }, ""


def _try_map(system, hi, limits):
    """(map or None, largest crossing frequency or None, why the map was not used)."""
    seen = {}
    pre = map_cost(system, hi, faces=False)
    box = " x ".join(f"[0, {h:.3g}]" for h in hi)
    if not limits.fits(pre):
        return None, None, f"the map over {box} would need {pre.describe()}"

    def check(omegas, box_hi):
        seen["omega"] = max(omegas, default=0.0)
        c = map_cost(system, box_hi, omegas, faces=False)
        if not limits.fits(c):
            raise _TooCostly(c)

    try:
        m = stability_map(system, [[0.0, float(h)] for h in hi], cost_check=check, faces=False)
        return m, seen.get("omega"), ""
    except _TooCostly as exc:
        return None, seen.get("omega"), f"the map over {box} would need {exc.cost.describe()}"
    except ConsistencyError as exc:
        return None, seen.get("omega"), f"the map could not decide ({exc})"


def point_stability(
    system: DelaySystem, points, box_hi=None, *, limits: Limits | None = None, progress=None
) -> list:
    """[{"tau", "unstable_roots", "verdict", "method"}] for each point.

    Parameters
    ----------
    system : DelaySystem
    points : sequence of delay vectors
    box_hi : sequence of float, optional
        For one or two delays the map is built over a box from the origin that holds every point
        and ``box_hi``.
    limits : ctcr.cost.Limits, optional
        Bounds on the work (default: none). The map is used while its estimate stays within
        :data:`MAP_CHEAP` seconds (and the limits); otherwise, or when the map cannot decide,
        the certified rightmost roots answer; if they cannot be certified the map is tried
        within the full limits.
    progress : callable, optional
        Wraps the iteration over the points (e.g. ``tqdm``).

    Returns
    -------
    list of dict
        {"tau", "unstable_roots", "verdict", "method", "reason"}. ``method`` is "map" or
        "roots". The verdict is "unstable" whenever a root is certainly right of the axis,
        whatever sits on it; "boundary" when a root lies on the axis (within BOUNDARY_TOL of
        a crossing on the map; within its backward error for the roots,
        :func:`ctcr.roots.roots_verdict`) and none is certainly right, ``reason`` naming that
        root; "inconclusive" when neither route could certify it (never a guessed verdict).

    Raises
    ------
    CostError
        At once, when a point lies beyond what either route can reach within the limits.
    ConsistencyError
        When the map's counting paths disagree and the roots cannot be certified either.
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    pts = [check_delays(p, system.m, "points") for p in points]
    if not pts:
        raise InputError("points", points, "needs at least one delay point")
    # Both routes and their prices work on the balanced terms (ctcr.balance): the same roots
    # and crossings, with norms (hence frequency bounds and costs) that do not depend on how
    # the states are scaled.
    system = balanced_system(system)
    limits = limits or Limits()
    wrap = progress or (lambda it: it)
    mp, omega, why, hi = None, None, "three or more delays", None
    if system.m <= 2:
        hi = np.max(np.vstack(pts), axis=0)
        if box_hi is not None:
            hi = np.maximum(hi, np.asarray(box_hi, dtype=float))
        hi = np.maximum(hi, 1e-6)
        cheap = Limits(min(MAP_CHEAP, limits.seconds or np.inf), limits.bytes)
        mp, omega, why = _try_map(system, hi, cheap)
    omega = frequency_bound(system) if omega is None else omega
    retry = None
    out = []
    for p in wrap(pts):
        if mp is not None:
            try:
                row, why = _by_map(mp, p)
                if row is not None:
                    out.append(row)
                    continue
            except ConsistencyError as exc:
                why = f"the map could not decide ({exc})"
        _roots_reach(system, p, omega, limits, why)
        r = _by_roots(system, p)
        if r["verdict"] == Verdict.INCONCLUSIVE and system.m <= 2 and mp is None and retry is None:
            retry = _try_map(system, hi, limits)  # once: the map within the full limits
        if r["verdict"] == Verdict.INCONCLUSIVE and retry is not None and retry[0] is not None:
            try:
                row, undecided = _by_map(retry[0], p)
                r, why = (r, undecided) if row is None else (row, why)
            except ConsistencyError as exc:
                why = f"the map could not decide ({exc})"
        if r["verdict"] == Verdict.INCONCLUSIVE and why.startswith("the map could not"):
            raise ConsistencyError(
                f"at tau = {p.tolist()}: {why}, and the rightmost roots could not be certified"
            )
        out.append(r)
    return out


def _roots_reach(system, p, omega, limits, why=""):
    """Refuse at once a point the rightmost roots cannot reach within ``limits``."""
    n = system.A0.shape[0]
    rc = roots_cost(n, calls=1)
    need = collocation_size(omega, float(np.max(p)))
    lead = f"{why}, and " if why else ""
    if need > CAP_ROOM * roots_cap(n):
        raise CostError(
            "points",
            p.tolist(),
            f"{lead}the rightmost roots would need a "
            f"collocation size N ~ {need:.3g} (cap {roots_cap(n)}) for crossing "
            f"frequencies up to {omega:.3g} rad/s; query a point nearer the origin",
            rc,
        )
    if not limits.fits(rc):
        raise CostError(
            "system",
            f"{n} states",
            f"{lead}the rightmost roots would need "
            f"{rc.describe()}, beyond the bounds; fewer states, or larger time and "
            f"memory bounds",
            rc,
        )


def reach_check(system: DelaySystem, points, limits: Limits) -> None:
    """Refuse at once (:class:`CostError`) points the rightmost roots cannot reach in ``limits``.

    The crossing frequencies are bounded by :func:`ctcr.cost.frequency_bound` of the balanced
    system (:func:`ctcr.balance.balanced_system`: the same roots and crossings).
    """
    omega = frequency_bound(balanced_system(system))
    for p in points:
        _roots_reach(system, check_delays(p, system.m, "points"), omega, limits)
