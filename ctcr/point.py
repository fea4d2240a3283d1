"""Point stability: the unstable-root count and verdict at given delay points."""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .stability_map import BOUNDARY_TOL, stability_map
from .system import DelaySystem, check_delays

__all__ = ["point_stability"]


def point_stability(system: DelaySystem, points, box_hi=None) -> list:
    """[{"tau", "unstable_roots", "verdict"}] for each point, exact for one or two delays.

    The CTCR map is built once over a box from the origin that holds every point (and
    ``box_hi`` when given).
    """
    pts = [check_delays(p, system.m, "--at") for p in points]
    if system.m > 2:
        raise InputError("delays", system.m, "exact point stability for more than two delays "
                         "needs the rightmost-root engine")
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
