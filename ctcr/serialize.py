"""Plain-data (JSON-ready) views of the map results."""

from __future__ import annotations

import numpy as np

from .tendency import root_tendency

__all__ = ["map_to_dict"]


def _curves_in_box(m):
    out = []
    for c in m.curves:
        inside = np.all((c.tau >= m.lo - 1e-12) & (c.tau <= m.hi + 1e-12), axis=1)
        if not inside.any():
            continue
        idx = np.nonzero(inside)[0]
        ds = root_tendency(c.tau, c.omega, c.a)
        for run in np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1):
            out.append(
                {
                    "points": c.tau[run].tolist(),
                    "omega": c.omega[run].tolist(),
                    "tendency": ds[run].real.tolist(),
                }
            )
    return out


def map_to_dict(m) -> dict:
    """The documented JSON of ``delaysched map``."""
    if m.delays == 1:  # a SingleDelayMap writes its own plain data
        return m.to_dict()
    return {
        "delays": 2,
        "box": [[float(a), float(b)] for a, b in zip(m.lo, m.hi)],
        "unstable_roots_at_origin": m.unstable_roots_at_origin,
        "curves": _curves_in_box(m),
        "pockets": [
            {
                "area": p.area,
                "polygon": p.polygon.tolist(),
                "holes": [h.tolist() for h in p.holes],
                "point": list(p.point),
            }
            for p in m.pockets
        ],
        "stable_area": m.stable_area,
        "regions": [
            {"unstable_roots": r.unstable_roots, "area": r.area, "point": list(r.point)}
            for r in m.regions
        ],
        "kernel_grid": m.kernel_grid,
        "degenerate": {
            "curve_crossings": [
                {"tau": list(t), "omega": [wa, wb]} for t, wa, wb in m.crossing_points
            ],
            "direction_changes": [{"tau": list(t), "omega": w} for t, w in m.direction_changes],
        },
        "remarks": list(m.remarks),
    }
