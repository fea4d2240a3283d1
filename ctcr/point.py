"""Point stability: the unstable-root count and verdict at given delay points."""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .stability_map import BOUNDARY_TOL, stability_map
from .system import DelaySystem, check_delays

__all__ = ["point_stability"]


def _by_roots(system: DelaySystem, p) -> dict:
    from .roots import rhp_roots
    r = rhp_roots(system, p)
    n = r.unstable_count()
    if r.on_axis():
        verdict = "boundary"
    elif not (r.certified and r.cut < 0):
        verdict = "inconclusive"
    else:
        verdict = "stable" if n == 0 else "unstable"
    return {"tau": p.tolist(), "unstable_roots": int(n), "verdict": verdict}


def point_stability(system: DelaySystem, points, box_hi=None) -> list:
    """[{"tau", "unstable_roots", "verdict"}] for each point, exact for one or two delays.

    The CTCR map is built once over a box from the origin that holds every point (and
    ``box_hi`` when given). For three or more delays the count comes from the certified
    rightmost roots (:func:`ctcr.roots.rhp_roots`): every root right of a cut left of the axis,
    counted by the argument principle. The verdict is "boundary" when a root lies within
    :data:`ctcr.roots.AXIS_TOL` of the axis, and "inconclusive" if the roots could not be
    certified (never a guessed verdict).
    """
    pts = [check_delays(p, system.m, "--at") for p in points]
    if not pts:
        raise InputError("points", points, "needs at least one delay point")
    if system.m > 2:
        return [_by_roots(system, p) for p in pts]
    hi = np.max(np.vstack(pts), axis=0)
    if box_hi is not None:
        hi = np.maximum(hi, np.asarray(box_hi, dtype=float))
    hi = np.maximum(hi, 1e-6)
    box = [[0.0, float(h)] for h in hi]
    m = stability_map(system, box)
    out = []
    for p in pts:
        if system.m == 1:
            n, on = m.unstable_roots(float(p[0]), BOUNDARY_TOL)
            zero = any("s = 0" in r for r in m.remarks)
            verdict = "boundary" if (on or zero) else ("stable" if n == 0 else "unstable")
            out.append({"tau": p.tolist(), "unstable_roots": int(n), "verdict": verdict})
        else:
            v = m.query(p)
            out.append({"tau": list(v.tau), "unstable_roots": int(v.unstable_roots),
                        "verdict": v.verdict})
    return out
