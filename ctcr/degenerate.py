"""Degenerate features of a two-delay map, detected and reported (docs/theory.md, section 3.7).

- Curves that cross: at such a point two roots sit on the imaginary axis at once, at two
  different frequencies. Found by intersecting the curve polylines (shapely's STR tree), keeping
  intersections where the two frequencies differ (where two pieces of one curve join at a lap of
  the torus, the frequency is the same and nothing is degenerate).
- Direction changes along a curve: the crossing direction is the sign of Re(ds/dtau) . n (n the
  curve's normal); where it changes sign between two vertices, the root touches the axis there
  without crossing it (tangential contact), or the curve has a cusp in the delay plane (its
  normal flips). Either way the counts on the two sides are not what a plain crossing gives, so
  the point is reported, located by linear interpolation of that component.

- Coincident curves: where M(nu) has i omega as a multiple eigenvalue all along a kernel curve
  (A_k = -k I, block-diagonal copies of one system), each crossing moves that many roots; the
  multiplicity is measured on the curve (:func:`curve_multiplicity`) and counted.

The zero root for every delay, the absence of any crossing and a delay that does not enter are
reported by :func:`ctcr.stability_map.stability_map` itself.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LineString

from .single import MULTIPLE_TOL
from .tendency import root_tendency
from .torus import m_matrix

__all__ = ["curve_crossings", "curve_multiplicity", "direction_changes"]


def _alongside(curve, idx, other) -> bool:
    """Whether ``other`` runs next to ``curve`` at all of its vertices ``idx``, on the torus.

    Next to: a vertex of ``other`` within its longest chord in phase (mod 2 pi) and frequency of
    each; a curve near the vertex passes within half a chord of one of its vertices.
    """
    if len(other.nu) < 2:
        return False
    reach_nu = float(np.max(np.linalg.norm(np.diff(other.nu, axis=0), axis=1)))
    reach_w = float(np.max(np.abs(np.diff(other.omega))))
    for i in idx:
        dnu = np.angle(np.exp(1j * (other.nu - curve.nu[i])))
        near = (np.linalg.norm(dnu, axis=1) <= reach_nu) & (
            np.abs(other.omega - curve.omega[i]) <= reach_w
        )
        if not near.any():
            return False
    return True


def curve_multiplicity(A0, A, curve, scale, samples: int = 12, others=()) -> int:
    """Number of eigenvalues of M(nu) at i omega all along a kernel curve (1 for a simple curve).

    Counted at up to ``samples`` vertices spread over the curve, within MULTIPLE_TOL * scale of
    i omega (see :data:`ctcr.single.MULTIPLE_TOL`); the minimum is taken, since two different
    curves that meet in the torus raise the count at isolated points only. Of that count, the
    curves of ``others`` (the other traced curves) that run alongside this one all over it are
    branches the tracer resolved as curves of their own: two nearly equal subsystems give two
    curves closer than the tolerance (down to ~1e-9, where the tracer merges them into one),
    each carrying its own root, and counting the neighbour's root on both would count it twice.
    """
    idx = np.unique(np.linspace(0, len(curve.nu) - 1, samples).round().astype(int))
    lam = np.linalg.eigvals(m_matrix(A0, A, curve.nu[idx]))
    d = np.abs(lam - 1j * curve.omega[idx, None])
    k = int(np.min(np.sum(d <= MULTIPLE_TOL * scale, axis=1)))
    if k > 1:
        k -= sum(_alongside(curve, idx, o) for o in others if o is not curve)
    return max(1, k)


def _omega_at(curve, point):
    """Frequency on ``curve`` at the vertex chord nearest to ``point`` (linear interpolation)."""
    t = curve.tau
    a, b = t[:-1], t[1:]
    ab = b - a
    L2 = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    u = np.clip(np.sum((point - a) * ab, axis=1) / L2, 0.0, 1.0)
    d = np.linalg.norm(a + u[:, None] * ab - point, axis=1)
    k = int(np.argmin(d))
    return curve.omega[k] + u[k] * (curve.omega[k + 1] - curve.omega[k])


def curve_crossings(curves, lo, hi, rel: float = 1e-6) -> list:
    """Points inside [lo, hi] where two curves of different frequency cross: [(tau, w1, w2)]."""
    lines = [LineString(c.tau) for c in curves]
    if len(lines) < 2:
        return []
    tree = shapely.STRtree(lines)
    pairs = tree.query(lines, predicate="intersects")
    out = []
    for i, j in zip(*pairs):
        if i >= j:
            continue
        inter = lines[i].intersection(lines[j])
        for g in shapely.get_parts(inter):
            pts = (
                np.asarray(g.coords)
                if g.geom_type == "Point"
                else np.asarray(g.representative_point().coords)
            )
            for p in pts:
                if np.any(p < lo - 1e-12) or np.any(p > hi + 1e-12):
                    continue
                w1, w2 = _omega_at(curves[i], p), _omega_at(curves[j], p)
                if abs(w1 - w2) > rel * max(abs(w1), abs(w2)):
                    out.append((tuple(float(x) for x in p), float(w1), float(w2)))
    out.sort()
    return out


def direction_changes(curves, lo, hi) -> list:
    """Points inside [lo, hi] where a curve's crossing direction changes sign: [(tau, omega)]."""
    out = []
    for c in curves:
        if len(c.tau) < 3 or not np.isnan(getattr(c, "fixed_change", np.nan)):
            continue  # too short, or a straight line decided as a whole
        R = root_tendency(c.tau, c.omega, c.a).real  # (P, 2) Re ds/dtau
        t = np.gradient(c.tau, axis=0)  # tangent at the vertices
        n = np.column_stack([-t[:, 1], t[:, 0]])
        d = np.sum(R * n, axis=1) / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
        scale = np.maximum(np.linalg.norm(R, axis=1), 1e-300)
        s = d / scale
        k = np.nonzero(s[:-1] * s[1:] < 0)[0]
        for i in k:
            u = s[i] / (s[i] - s[i + 1])
            p = c.tau[i] + u * (c.tau[i + 1] - c.tau[i])
            if np.all(p >= lo) and np.all(p <= hi):
                out.append(
                    (
                        tuple(float(x) for x in p),
                        float(c.omega[i] + u * (c.omega[i + 1] - c.omega[i])),
                    )
                )
    out.sort()
    return out
