"""Regions of the delay box cut out by the curves, and the stable pockets among them.

The curves (polylines with Newton-polished vertices) and the box boundary are noded with
snap-rounding on a grid far finer than the vertex accuracy and polygonised by GEOS through
shapely; each face gets its unstable-root count at an interior point (:mod:`ctcr.counting`), and
the faces with no unstable root, merged, are the stable pockets.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LineString, box as shapely_box

__all__ = ["faces_of"]


def faces_of(curves, lo, hi):
    """The faces of the arrangement of ``curves`` inside the box, as shapely Polygons."""
    B = shapely_box(lo[0], lo[1], hi[0], hi[1])
    diag = float(np.hypot(*(np.asarray(hi) - np.asarray(lo))))
    grid = 1e-11 * max(diag, 1e-6)
    lines = [LineString(c.tau) for c in curves if len(c.tau) >= 2]
    clipped = shapely.intersection(np.array(lines, dtype=object), B) if lines else []
    geoms = [g for g in clipped if not g.is_empty] + [B.exterior]
    noded = shapely.union_all(geoms, grid_size=grid)
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
    return [f for f in faces if f.area > 0]
