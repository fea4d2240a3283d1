"""Stable regions of the delay space for one, two or more delays, behind one interface.

Scheduling and grading need the same few things of a stability map whatever the number of
delays: how many stable regions ("pockets") there are and how large, whether a delay point with
a jitter margin around it is safely inside one, the verdict at a point, and the distance to the
nearest stability boundary. This module supplies them:

- two delays: :class:`PlaneRegions` around the exact CTCR map (:class:`ctcr.StabilityMap`);
  the pockets are polygons, their measure is the area (s^2);
- one delay: :class:`IntervalRegions` around :class:`ctcr.single.SingleDelayMap`; the pockets
  are the stable intervals, their measure is the length (s);
- three or more delays: :class:`GridRegions`. No exact map is computed (CTCR is implemented for
  one and two delays); points are graded on the sample grid by certified rightmost roots
  (:func:`ctcr.roots.rhp_roots`). The region measure is undefined (``None``), and "safe with
  margin q" means: stable at every grid point of the jitter cube {-q, 0, q}^m around the point
  (corners, edge and face centres), which is exact for whole-sample jitter only at those
  points; the report says so.

The verdict at a point of either exact map is :meth:`ctcr.protocol.DelayMap.query`, which both
map types offer; the pocket geometry (polygons or intervals) is what differs, and that adapter
is here (``design``) rather than in ``ctcr`` so that the CTCR map objects stay untouched by it.
"""

from __future__ import annotations

import itertools

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from ctcr.errors import InputError
from ctcr.point import point_stability
from ctcr.protocol import DelayMap, Verdict
from ctcr.single import SingleDelayMap
from ctcr.stability_map import StabilityMap, check_box, stability_map

from design.execution.store import BadEntry, Codec, text, whole

__all__ = [
    "VERDICTS",
    "GridRegions",
    "IntervalRegions",
    "PlaneRegions",
    "map_regions",
    "point_verdict_task",
    "regions_of",
]


def point_verdict_task(task) -> dict:
    """The verdict at one delay point, ``task = (system, tau)``: plain data ``{"verdict",
    "unstable_roots"}`` (:func:`ctcr.point.point_stability`). Top level, so picklable: it is
    what :meth:`GridRegions.prefetch` maps over an executor's workers."""
    system, tau = task
    r = point_stability(system, [list(tau)])[0]
    return {"verdict": str(Verdict(r["verdict"]).value), "unstable_roots": int(r["unstable_roots"])}


def _decode_verdict(d: dict) -> dict:
    if not isinstance(d, dict) or set(d) != {"verdict", "unstable_roots"}:
        raise ValueError("a point verdict has exactly the fields verdict and unstable_roots")
    out = {
        "verdict": text(d["verdict"], "verdict", choices=[v.value for v in Verdict]),
        "unstable_roots": whole(d["unstable_roots"], "unstable_roots", hi=1 << 20),
    }
    if out["verdict"] == Verdict.STABLE and out["unstable_roots"] != 0:
        raise BadEntry(f"unstable_roots: {out['unstable_roots']} at a point called stable")
    return out


#: How point verdicts are kept in the candidate store (:class:`design.execution.store.Codec`):
#: the verdict one of :class:`ctcr.protocol.Verdict`'s, the count a whole number (0 where the
#: verdict is stable).
VERDICTS = Codec(
    encode=lambda r: {"verdict": str(r["verdict"]), "unstable_roots": int(r["unstable_roots"])},
    decode=_decode_verdict,
)


class _Regions:
    """Common interface (see the module docstring)."""

    m: int
    lo: np.ndarray
    hi: np.ndarray
    measure_unit: str | None = None
    kind = ""

    @property
    def count(self) -> int:
        return len(self.pocket_measures)

    @property
    def measure(self):
        """Total stable measure (area for two delays, length for one, None for more)."""
        if self.measure_unit is None:
            return None
        return float(sum(self.pocket_measures))

    def prefetch(self, pts, half: float, executor=None, key=None) -> None:
        """Compute ahead, in one batch over ``executor``, whatever :meth:`pocket_of` of ``pts``
        with ``half`` will need; nothing to do where the pocket geometry answers (one or two
        delays)."""

    def summary(self) -> dict:
        """Plain data: kind, pocket count, measures and the remarks of the map."""
        return {
            "kind": self.kind,
            "delays": self.m,
            "pockets": self.count,
            "measure": self.measure,
            "measure_unit": self.measure_unit,
            "pocket_measures": list(self.pocket_measures),
            "remarks": list(self.remarks),
        }


class _MapRegions(_Regions):
    """One or two delays: the regions of an exact CTCR map (:class:`ctcr.protocol.DelayMap`)."""

    map: DelayMap

    def verdict(self, tau) -> tuple:
        """(verdict, unstable-root count) at ``tau``: :meth:`ctcr.protocol.DelayMap.query`."""
        v = self.map.query(tau)
        return v.verdict, int(v.unstable_roots)


class PlaneRegions(_MapRegions):
    """Two delays: the pockets of a CTCR :class:`StabilityMap` as shapely polygons."""

    measure_unit = "s^2"
    kind = "plane"

    def __init__(self, m: StabilityMap):
        self.map = m
        self.m = 2
        self.lo, self.hi = np.asarray(m.lo, float), np.asarray(m.hi, float)
        self.polys = [Polygon(p.polygon, list(p.holes)) for p in m.pockets]
        for P in self.polys:
            shapely.prepare(P)
        self.pocket_measures = tuple(float(p.area) for p in m.pockets)
        self.remarks = tuple(m.remarks)

    def bounds(self, i):
        x0, y0, x1, y1 = self.polys[i].bounds
        return np.array([x0, y0]), np.array([x1, y1])

    def fill(self, i) -> float:
        """Fraction of the pocket's bounding box that the pocket covers."""
        lo, hi = self.bounds(i)
        return self.polys[i].area / max(float(np.prod(hi - lo)), 1e-300)

    def pocket_of(self, pts, half: float) -> np.ndarray:
        """Index of the pocket holding the square of half-width ``half`` around each point."""
        pts = np.atleast_2d(np.asarray(pts, float))
        out = np.full(len(pts), -1)
        if len(pts) == 0:
            return out
        geo = (
            shapely.box(pts[:, 0] - half, pts[:, 1] - half, pts[:, 0] + half, pts[:, 1] + half)
            if half > 0
            else shapely.points(pts)
        )
        for i, P in enumerate(self.polys):
            out[(out < 0) & shapely.contains(P, geo)] = i
        return out

    def boundary_distance(self, tau):
        lines = [LineString(c.tau) for c in self.map.curves if len(c.tau) >= 2]
        if not lines:
            return None
        return float(shapely.MultiLineString(lines).distance(Point(tau)))


class IntervalRegions(_MapRegions):
    """One delay: the stable intervals of a :class:`SingleDelayMap` are the pockets."""

    measure_unit = "s"
    kind = "intervals"

    def __init__(self, m: SingleDelayMap):
        self.map = m
        self.m = 1
        self.lo, self.hi = np.array([m.lo]), np.array([m.hi])
        self.intervals = tuple((float(a), float(b)) for a, b in m.stable_intervals)
        self.pocket_measures = tuple(b - a for a, b in self.intervals)
        self.remarks = tuple(m.remarks)

    def bounds(self, i):
        a, b = self.intervals[i]
        return np.array([a]), np.array([b])

    def fill(self, i) -> float:
        return 1.0

    def pocket_of(self, pts, half: float) -> np.ndarray:
        t = np.asarray(pts, float).reshape(-1)
        out = np.full(len(t), -1)
        for i, (a, b) in enumerate(self.intervals):
            # Strictly inside: an interval end is a crossing (a boundary), except the box ends.
            lo_ok = (t - half > a) | ((a == self.lo[0]) & (t - half >= a))
            hi_ok = (t + half < b) | ((b == self.hi[0]) & (t + half <= b))
            out[(out < 0) & lo_ok & hi_ok] = i
        return out

    def boundary_distance(self, tau):
        t = float(np.asarray(tau, float).reshape(-1)[0])
        if not self.map.crossings:
            return None
        return float(min(abs(c.tau - t) for c in self.map.crossings))


class GridRegions(_Regions):
    """Three or more delays: graded point by point on the sample grid by certified roots.

    There is no pocket geometry: the whole box is one search region (``count`` is 1, the
    measure ``None``), and safety is checked at grid points (see the module docstring).
    """

    measure_unit = None
    kind = "grid"

    def __init__(self, system, box):
        self.system = system
        self.m = system.m
        self.lo, self.hi = (np.asarray(a, float) for a in check_box(box, system.m))
        self.pocket_measures = (None,)
        self.remarks = (
            (
                "no exact map for three or more delays: stability graded at points by "
                "certified rightmost roots"
            ),
        )
        self._cache: dict = {}
        self._served: dict = {}  # point -> store key, for verdicts read from a store

    @property
    def count(self) -> int:
        return 1

    def bounds(self, i):
        return self.lo.copy(), self.hi.copy()

    def fill(self, i) -> float:
        return 1.0

    @staticmethod
    def _key(tau) -> tuple:
        return tuple(float(x) for x in np.round(np.asarray(tau, float), 12))

    def verdict(self, tau) -> tuple:
        key = self._key(tau)
        if key not in self._cache:
            r = point_verdict_task((self.system, key))
            self._cache[key] = (Verdict(r["verdict"]), r["unstable_roots"])
        return self._cache[key]

    def _pattern(self, half: float) -> list:
        if half <= 0:
            return [np.zeros(self.m)]
        return [np.array(d) * half for d in itertools.product((0, -1, 1), repeat=self.m)]

    def _inside(self, q) -> bool:
        return not (np.any(q < self.lo - 1e-12) or np.any(q > self.hi + 1e-12))

    def prefetch(self, pts, half: float, executor=None, key=None) -> None:
        """The verdicts at every point of the jitter cubes of ``pts`` (half-width ``half``)
        inside the box that are not known yet, computed in one :meth:`Executor.map
        <design.execution.pool.Executor.map>` over ``executor`` (:func:`point_verdict_task`)
        and kept for :meth:`verdict`; nothing without an executor (each verdict is then
        computed when it is asked for, in this process).

        ``key`` (plain data -> the store's content key) names each verdict in the executor's
        store, ``{"what": "verdict", "tau": [...]}`` being the data; None stores nothing.
        The verdicts are those :meth:`verdict` computes itself, so what :meth:`pocket_of`
        answers does not depend on whether, or where, they were computed ahead.
        """
        if executor is None:
            return
        todo: dict = {}
        for p in np.atleast_2d(np.asarray(pts, float)):
            for d in self._pattern(half):
                q = p + d
                k = self._key(q)
                if self._inside(q) and k not in self._cache:
                    todo.setdefault(k, None)
        if not todo:
            return
        points = list(todo)
        keys = None if key is None else [key({"what": "verdict", "tau": list(k)}) for k in points]
        got = executor.map(
            point_verdict_task,
            [(self.system, k) for k in points],
            keys,
            codec=VERDICTS,
            desc="schedule points graded",
        )
        served = getattr(executor.store, "served", ())
        for i, (k, r) in enumerate(zip(points, got)):
            self._cache[k] = (Verdict(r["verdict"]), int(r["unstable_roots"]))
            if keys is not None and keys[i] in served:
                self._served[k] = keys[i]

    def reverify(self, pts, half: float, executor=None) -> int:
        """Recompute the verdicts of the jitter cubes of ``pts`` that were read from the
        executor's store (never from the store again: an entry may be forged or stale); each
        that disagrees is set aside in the store and corrected here. Returns how many
        disagreed (0: what the store gave for these points is what they are)."""
        todo = []
        for p in np.atleast_2d(np.asarray(pts, float)):
            for d in self._pattern(half):
                k = self._key(p + d)
                if k in self._served and k not in todo:
                    todo.append(k)
        if not todo:
            return 0
        fresh = executor.map(point_verdict_task, [(self.system, k) for k in todo], None)
        wrong = 0
        for k, r in zip(todo, fresh):
            v = (Verdict(r["verdict"]), int(r["unstable_roots"]))
            store_key = self._served.pop(k)
            if v != self._cache[k]:
                wrong += 1
                executor.store.set_aside(
                    store_key,
                    f"verdict {self._cache[k][0].value} with {self._cache[k][1]} unstable "
                    f"root(s) at {list(k)}; recomputed: {v[0].value} with {v[1]}",
                    what="disproved",
                )
                self._cache[k] = v
        return wrong

    def pocket_of(self, pts, half: float) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(pts, float))
        pattern = self._pattern(half)
        out = np.full(len(pts), -1)
        for i, p in enumerate(pts):
            ok = True
            for d in pattern:
                q = p + d
                if not self._inside(q) or self.verdict(q)[0] != "stable":
                    ok = False
                    break
            if ok:
                out[i] = 0
        return out

    def boundary_distance(self, tau):
        return None


def regions_of(m, system=None, box=None):
    """The regions adapter of a CTCR map, or grid regions of ``system`` over ``box``."""
    if isinstance(m, _Regions):
        return m
    if isinstance(m, StabilityMap):
        return PlaneRegions(m)
    if isinstance(m, SingleDelayMap):
        return IntervalRegions(m)
    if m is None and system is not None and box is not None:
        return GridRegions(system, box)
    raise InputError(
        "map",
        m,
        "must be a CTCR map (one or two delays), or None with a system "
        "and a box (three or more delays)",
    )


def map_regions(system, box):
    """The regions of ``system`` over ``box``: the exact map for one or two delays, else a grid."""
    if system.m <= 2:
        return regions_of(stability_map(system, box))
    return GridRegions(system, box)
