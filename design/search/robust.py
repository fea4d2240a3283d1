"""Robust design: a set of models and a box of delays, the worst case over both, certified.

``[design] robust = { readings = ["printed", "hub_constant"], jitter_samples = 2 }`` asks the
abscissa search (:mod:`design.search.abscissa`; the joint search's re-tunings alike,
:mod:`design.search.joint`) for the gain whose rightmost root is leftmost in the worst case over

- the **model set**: named readings of the plant (the problem's ``[readings]``; ``"printed"`` is
  the model as the file gives it; ``readings = "all"`` every reading and the printed model), and
  the vertices and centre of a box of plant parameters, each vertex applied to the printed
  model: named parameters of a model-based plant (``params = { c = [0.0011, 0.0088] }``) or
  entries of the matrices of a matrix plant (``params = { "A[1][0]" = [0.8, 1.2] }``);
- the **delay set** around each operating point: the point itself and the vertices of the
  jitter box (``jitter_samples = q``: +-q sample periods on every delay; or ``jitter_box =
  [[lo, hi], ...]`` offsets in seconds, one pair per delay), with ``midpoints = true`` the
  midpoints of the box's edges too.

Each (model, delay) pair is a *member*; the epigraph descent (:func:`design.search.epigraph
.descend`) holds one constraint ``Re s_i(K; model, tau) <= t`` per member's tracked roots, so
its certified-descent machinery is unchanged and the design's objective value is the worst
member's certified Re s_dom.

Sample points alone do not show that the whole box is safe. :func:`certify_robust` therefore
checks the final gain twice for every model and operating point:

- at every member, the certified rightmost roots (:func:`ctcr.roots.rightmost_roots`: an
  argument-principle count confirms that no root was missed);
- over the whole jitter box, the exact CTCR crossing curves of the model's loop
  (:func:`ctcr.stability_map.stability_map` over the box: every curve of the delay plane on
  which a root sits on the imaginary axis, with vertices exact to Newton accuracy). The box
  lies in one stable pocket when no curve meets it and its centre is stable: the roots move
  continuously with the delays and can only become unstable across such a curve. A curve is
  a polyline between exact vertices; the arc between two vertices a chord ``L`` apart lies
  within ``sqrt(3) L / 2`` of the chord when it is at most ``2 L`` long, so a chord counts as
  clear of the box only when it is farther than ``L`` from it. A vertex inside the box is a
  crossing (the verdict "crossed"); a chord closer than ``L`` (or one that cuts the box between
  two vertices outside it) is re-traced at a finer resolution, and if it stays close the
  verdict is "undecided", never "inside".

A grid of certified root counts over each box (``grid`` points per delay) is laid beside the
map's verdict: the grid's worst Re s_dom is reported, and a grid point that is unstable inside
a box the map calls safe makes the whole certificate fail. A gain is robustly certified only
when every member's roots are certified and stable and every box is "inside".
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

import numpy as np
import shapely

from ctcr.errors import ConsistencyError, InputError
from ctcr.protocol import Verdict
from ctcr.roots import rightmost_roots
from ctcr.single import SingleDelayMap
from ctcr.stability_map import stability_map
from ctcr.system import check_number
from problems.schema import DESIGN_KEYS

from design.search.base import whole

__all__ = [
    "ROBUST_KEYS",
    "ROBUST_SEARCHES",
    "Member",
    "MemberGrade",
    "ModelMember",
    "Robust",
    "box_verdict",
    "certify_robust",
    "member_grades",
    "parse_robust",
    "resolve_models",
]

#: The keys of ``[design] robust = { ... }`` (one schema for the problem file: problems.schema).
ROBUST_KEYS = DESIGN_KEYS["robust"]

#: The searches that minimise the worst case over a robust design's members.
ROBUST_SEARCHES = ("abscissa", "joint")

#: A matrix entry of a plant-parameter box: ``A[i][j]`` or ``B[i][j]``.
_ENTRY = re.compile(r"^([AB])\[(\d+)\]\[(\d+)\]$")

#: The most parameters a box may span (its vertices are 2^p members of the model set).
MAX_PARAMS = 4

#: Chord resolution of the crossing curves of the box check, and its finer retry (chords per
#: box size: :func:`ctcr.stability_map.stability_map`'s ``resolution``).
BOX_RESOLUTION = (400, 3200)


@dataclass(frozen=True)
class ModelMember:
    """One model of the set: the printed plant under ``reading`` (None: as printed) with the
    physical ``parameters`` overridden (a vertex or the centre of a parameter box)."""

    name: str
    reading: str | None = None
    parameters: tuple = ()  # ((name, value), ...)

    def plain(self, problem=None) -> dict:
        """Plain data; with ``problem`` the reading's changes too (so that a stored descent's
        content key changes when the reading does)."""
        out = {"name": self.name, "reading": self.reading, "parameters": dict(self.parameters)}
        if problem is not None and self.reading:
            out["changes"] = problem.readings[self.reading]["changes"]
        return out

    def problem(self, base):
        """This model of ``base`` (the printed problem, which carries the readings): named
        parameters through :meth:`~problems.problem.Problem.with_plant`, entries ``A[i][j]``
        and ``B[i][j]`` of a matrix plant set in copies of its matrices."""
        p = base.with_reading(self.reading) if self.reading else base
        named = {k: v for k, v in self.parameters if _ENTRY.match(k) is None}
        if named:
            p = p.with_plant(parameters=named)
        entries = [(_ENTRY.match(k), v) for k, v in self.parameters if _ENTRY.match(k)]
        if entries:
            mats = {"A": np.array(p.plant_A, float), "B": np.array(p.plant_B, float)}
            for m, v in entries:
                mats[m.group(1)][int(m.group(2)), int(m.group(3))] = v
            p = p.with_plant(A=mats["A"], B=mats["B"])
        return p


@dataclass(frozen=True)
class Member:
    """A (model, delay) member: the index of its model, its operating point and delays."""

    model: int
    point: str
    tau: tuple


@dataclass(frozen=True)
class Robust:
    """A validated robust design (built by :func:`parse_robust`): the model set, the jitter
    box as offsets from each operating point (one ``(lo, hi)`` pair per delay, s), whether the
    box's edge midpoints are members, and the grid of the final check."""

    models: tuple
    box: tuple
    jitter: dict
    midpoints: bool = False
    grid: int = 5

    @property
    def offsets(self) -> tuple:
        """The delay offsets of the delay set: zero (the operating point) first, then the box's
        vertices, then (``midpoints``) its edge midpoints; duplicates dropped."""
        lo = np.array([a for a, _ in self.box])
        hi = np.array([b for _, b in self.box])
        out = [np.zeros(len(self.box))]
        out += [np.array(v) for v in itertools.product(*self.box)]
        if self.midpoints:
            mid = 0.5 * (lo + hi)
            for k in range(len(self.box)):
                others = [self.box[j] if j != k else (mid[k],) for j in range(len(self.box))]
                out += [np.array(v) for v in itertools.product(*others)]
        seen, uniq = set(), []
        for v in out:
            key = tuple(np.round(v, 15))
            if key not in seen:
                seen.add(key)
                uniq.append(tuple(float(x) for x in v))
        return tuple(uniq)

    @property
    def has_box(self) -> bool:
        return any(b > a for a, b in self.box)

    def members(self, points) -> tuple:
        """Every (model, delay) member for the operating points ``((name, tau), ...)``."""
        return tuple(
            Member(i, name, tuple(float(t + o) for t, o in zip(tau, off)))
            for name, tau in points
            for i in range(len(self.models))
            for off in self.offsets
        )

    def check_points(self, points) -> None:
        """Refuse a jitter box that reaches negative delays at one of ``points``."""
        for name, tau in points:
            low = [t + a for t, (a, _) in zip(tau, self.box)]
            if min(low) < 0:
                raise InputError(
                    "design.robust.jitter_box"
                    if "box" in self.jitter
                    else "design.robust.jitter_samples",
                    self.jitter.get("box", self.jitter.get("samples")),
                    f"reaches negative delays at the operating point {name} {list(tau)}",
                )

    def to_dict(self) -> dict:
        return {
            "models": [m.plain() for m in self.models],
            "jitter": dict(self.jitter),
            "box": [list(p) for p in self.box],
            "midpoints": self.midpoints,
            "grid": self.grid,
        }


def _reading_names(value, problem) -> list:
    known = ["printed", *problem.readings]
    if value == "all":
        return known
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise InputError(
            "design.robust.readings", value, 'must be a list of reading names or "all"'
        )
    out = []
    for i, r in enumerate(value):
        if r not in known:
            raise InputError(
                f"design.robust.readings[{i}]", r, "unknown reading; known: " + ", ".join(known)
            )
        if r in out:
            raise InputError(f"design.robust.readings[{i}]", r, "named twice")
        out.append(r)
    return out


def _param_members(value, problem) -> list:
    if not isinstance(value, dict):
        raise InputError("design.robust.params", value, "must be a table { NAME = [min, max] }")
    if not value:
        return []
    if problem.form != "feedback":
        raise InputError("design.robust.params", value, "a raw-form problem has no plant")
    model = problem.parameters is not None
    if len(value) > MAX_PARAMS:
        raise InputError(
            "design.robust.params", sorted(value), f"spans at most {MAX_PARAMS} parameters"
        )
    ranges = []
    for k, v in value.items():
        f = f"design.robust.params.{k}"
        if model and k not in problem.parameters.to_dict():
            raise InputError(
                f, v, "unknown parameter; known: " + ", ".join(sorted(problem.parameters.to_dict()))
            )
        m = _ENTRY.match(str(k))
        if not model:
            shape = {"A": problem.plant_A.shape, "B": problem.plant_B.shape}
            if (
                m is None
                or int(m.group(2)) >= shape[m.group(1)][0]
                or int(m.group(3)) >= shape[m.group(1)][1]
            ):
                raise InputError(
                    f,
                    v,
                    "this plant is given by matrices: name an entry A[i][j] (A is "
                    f"{shape['A'][0]} x {shape['A'][1]}) or B[i][j] (B is {shape['B'][0]} x "
                    f"{shape['B'][1]})",
                )
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise InputError(f, v, "must be [min, max]")
        a, b = (check_number(x, f, positive=model) for x in v)
        if a > b:
            raise InputError(f, list(v), "min is above max")
        ranges.append((k, a, b))
    members = []
    for vals in itertools.product(*[(a, b) for _, a, b in ranges]):
        pars = tuple((k, float(x)) for (k, _, _), x in zip(ranges, vals))
        members.append(ModelMember(", ".join(f"{k}={x:g}" for k, x in pars), None, pars))
    centre = tuple((k, 0.5 * (a + b)) for k, a, b in ranges)
    members.append(
        ModelMember("centre (" + ", ".join(f"{k}={x:g}" for k, x in centre) + ")", None, centre)
    )
    return members


def _jitter(table, problem) -> tuple:
    m = problem.system.m
    if "jitter_samples" in table and "jitter_box" in table:
        raise InputError(
            "design.robust.jitter_box",
            table["jitter_box"],
            "give jitter_samples or jitter_box, not both",
        )
    if "jitter_samples" in table:
        q = whole(table["jitter_samples"], "design.robust.jitter_samples")
        ts = problem.sample_period
        if q and not ts:
            raise InputError(
                "design.robust.jitter_samples",
                q,
                "needs delays.sample_period (or give jitter_box in seconds)",
            )
        h = q * (ts or 0.0)
        return tuple((-h, h) for _ in range(m)), {"samples": q, "sample_period": ts}
    if "jitter_box" in table:
        v = table["jitter_box"]
        f = "design.robust.jitter_box"
        if not isinstance(v, (list, tuple)) or len(v) != m:
            raise InputError(
                f, v, f"must be {m} [min, max] offset pair(s) in s, one per delay of {m}"
            )
        box = []
        for i, pr in enumerate(v):
            if not isinstance(pr, (list, tuple)) or len(pr) != 2:
                raise InputError(f"{f}[{i}]", pr, "must be a [min, max] offset pair in s")
            a, b = (check_number(x, f"{f}[{i}]") for x in pr)
            if not a <= 0.0 <= b:
                raise InputError(
                    f"{f}[{i}]", list(pr), "must hold 0 (the operating point): min <= 0 <= max"
                )
            box.append((float(a), float(b)))
        return tuple(box), {"box": [list(p) for p in box]}
    return tuple((0.0, 0.0) for _ in range(m)), {"samples": 0}


def parse_robust(table, problem) -> Robust:
    """The robust design of ``[design] robust = { ... }`` for ``problem``, every key checked
    (an :class:`InputError` names ``design.robust.KEY`` and the value).

    Parameters
    ----------
    table : dict
        ``readings`` (names, ``"printed"`` for the model as given, or ``"all"``), ``params``
        (``{NAME: [min, max]}``), ``jitter_samples`` (whole samples) or ``jitter_box``
        (offset pairs in s, one per delay), ``midpoints`` (bool), ``grid`` (points per delay
        of the final check's grid, >= 2).
    problem : Problem
        The problem whose readings, parameters and delays the names refer to.

    Returns
    -------
    Robust
    """
    if not isinstance(table, dict):
        raise InputError("design.robust", table, "must be a table { readings = [...], ... }")
    for k in table:
        if k not in ROBUST_KEYS:
            raise InputError(
                f"design.robust.{k}",
                table[k],
                "unknown key; allowed: " + ", ".join(sorted(ROBUST_KEYS)),
            )
    params = _param_members(table.get("params", {}), problem)
    names = _reading_names(table.get("readings", [] if params else ["printed"]), problem)
    models = [ModelMember(n, None if n == "printed" else n) for n in names] + params
    if not models:
        raise InputError(
            "design.robust.readings",
            table.get("readings"),
            'the model set is empty: name at least one reading ("printed" for the model as '
            "given) or a params box",
        )
    for i, mm in enumerate(models):
        if mm.reading and mm.problem(problem).system.m != problem.system.m:
            raise InputError(
                f"design.robust.readings[{i}]",
                mm.reading,
                "this reading changes the number of delays",
            )
    box, jitter = _jitter(table, problem)
    if any(b > a for a, b in box) and problem.system.m > 2:
        raise InputError(
            "design.robust.jitter_box" if "box" in jitter else "design.robust.jitter_samples",
            jitter.get("box", jitter.get("samples")),
            f"the box verdict needs the exact CTCR map, which exists for one and two delays "
            f"(this problem has {problem.system.m})",
        )
    midpoints = table.get("midpoints", False)
    if not isinstance(midpoints, bool):
        raise InputError("design.robust.midpoints", midpoints, "must be true or false")
    grid = whole(table.get("grid", 5), "design.robust.grid", 2)
    return Robust(tuple(models), box, jitter, midpoints, grid)


def resolve_models(problem, plain) -> list:
    """The problems of a list of plain model records (:meth:`ModelMember.plain`, one per
    member; equal records share one problem)."""
    cache: dict = {}
    out = []
    for rec in plain:
        key = (rec["reading"], tuple(sorted(rec["parameters"].items())))
        if key not in cache:
            mm = ModelMember(rec["name"], rec["reading"], tuple(sorted(rec["parameters"].items())))
            cache[key] = mm.problem(problem)
        out.append(cache[key])
    return out


@dataclass(frozen=True)
class MemberGrade:
    """A member's certified rightmost root, in the fields a stored descent is checked with
    (:func:`design.search.abscissa.recheck_chosen`)."""

    re_sdom: float | None
    roots: dict


def _clearance(curves, lo, hi) -> tuple:
    """(touching, near, distance) of the polylines ``curves`` to the box ``[lo, hi]``: whether
    an exact vertex of a curve lies in it (a root on the imaginary axis at a delay of the box),
    whether a chord is within its own length of it (the module doc's rule; a chord that cuts
    the box between two vertices outside it is near, not touching: the arc may pass outside),
    and the smallest distance of a chord."""
    geo = shapely.box(*lo, *hi)
    touching, near, dist = False, False, np.inf
    for c in curves:
        pts = np.asarray(c.tau, float)
        if np.any(np.all((pts >= lo) & (pts <= hi), axis=1)):
            touching = True
        if len(pts) < 2:
            continue
        segs = shapely.linestrings(np.stack([pts[:-1], pts[1:]], axis=1))
        d = shapely.distance(segs, geo)
        length = np.linalg.norm(pts[1:] - pts[:-1], axis=1)
        dist = min(dist, float(np.min(d)))
        if np.any(d <= length):
            near = True
    return touching, near, dist


def box_verdict(system, lo, hi) -> dict:
    """Whether the delay box ``[lo, hi]`` of ``system`` lies in one stable pocket, exactly
    (module doc): plain data ``{"verdict", "distance", "unstable_roots", "why"}``, the verdict
    ``inside`` (no crossing curve meets the box and its centre is stable), ``crossed`` (a
    curve meets the box), ``unstable`` (no curve meets it, the centre is unstable: so is every
    point of it) or ``undecided`` (a chord too close to call, or no exact map)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = 0.5 * (lo + hi)
    box = [[float(a), float(b)] for a, b in zip(lo, hi)]
    out = {"box": box, "distance": None, "unstable_roots": None}
    for res in BOX_RESOLUTION:
        try:
            m = stability_map(system, box, resolution=res, faces=False)
        except ConsistencyError as exc:
            return out | {"verdict": "undecided", "why": f"no exact map: {exc}"}
        q = m.query(tuple(centre))
        out["unstable_roots"] = q.unstable_roots
        if isinstance(m, SingleDelayMap):
            inside = [c for c in m.crossings if lo[0] <= c.tau <= hi[0]]
            dists = [min(abs(c.tau - lo[0]), abs(c.tau - hi[0])) for c in m.crossings]
            out["distance"] = float(min(dists)) if dists and not inside else 0.0 if inside else None
            touching, near = bool(inside), False
        else:
            if any("could not be followed" in r for r in m.remarks):
                return out | {"verdict": "undecided", "why": "; ".join(m.remarks)}
            touching, near, dist = _clearance(m.curves, lo, hi)
            out["distance"] = None if not np.isfinite(dist) else dist
        if touching:
            return out | {"verdict": "crossed", "why": "a crossing curve meets the box"}
        if not near:
            break
    else:
        return out | {
            "verdict": "undecided",
            "why": "a chord of a crossing curve passes closer to the box than its length (or "
            f"cuts it between two vertices outside), at resolution {BOX_RESOLUTION[-1]}",
        }
    if q.verdict == Verdict.STABLE:
        return out | {
            "verdict": "inside",
            "why": "no crossing curve meets the box; its centre is stable",
        }
    if q.verdict == Verdict.UNSTABLE:
        return out | {
            "verdict": "unstable",
            "why": f"no crossing curve meets the box; its "
            f"centre has {q.unstable_roots} unstable root(s)",
        }
    return out | {"verdict": "undecided", "why": f"the centre's verdict is {q.verdict}"}


def _roots(system, tau) -> dict:
    r = rightmost_roots(system, tau, 4)
    d = r.dominant
    return {
        "re_sdom": float(d.real),
        "imag": abs(float(d.imag)),
        "certified": bool(r.certified),
        "unstable_roots": int(np.sum(r.roots.real > 0)),
        "status": str(r.status),
    }


def member_grades(problem, K, members, robust) -> list:
    """The certified rightmost root of each member at gain ``K`` (:class:`MemberGrade`)."""
    models = [mm.problem(problem).with_gain(K, 1.0) for mm in robust.models]
    out = []
    for mb in members:
        r = _roots(models[mb.model].system, mb.tau)
        out.append(MemberGrade(r["re_sdom"], {"certified": r["certified"]}))
    return out


def certify_robust(problem, K, points, robust) -> dict:
    """Certify gain ``K`` at every member of ``robust`` and over the whole jitter box of each
    model at each operating point (module doc); plain data.

    Parameters
    ----------
    problem : Problem
        The printed problem (its readings define the model set's readings).
    K : array
        The gain (full matrix).
    points : sequence of tuple
        The operating points, each ``(name, tau)``.
    robust : Robust

    Returns
    -------
    dict
        ``members`` (model, point, tau, certified Re s_dom), ``boxes`` (per model and point:
        the CTCR verdict, the distance of the nearest crossing curve, the grid's worst Re
        s_dom and unstable count), ``worst`` (the worst member), ``grid_worst``, ``certified``
        and a one-line ``verdict``.
    """
    K = np.asarray(K, float)
    models = [mm.problem(problem).with_gain(K, 1.0) for mm in robust.models]
    members = robust.members(points)
    rows = []
    for mb in members:
        r = _roots(models[mb.model].system, mb.tau)
        rows.append(
            {"model": robust.models[mb.model].name, "point": mb.point, "tau": list(mb.tau)} | r
        )
    boxes = []
    for name, tau in points:
        lo = np.array([t + a for t, (a, _) in zip(tau, robust.box)])
        hi = np.array([t + b for t, (_, b) in zip(tau, robust.box)])
        axes = [np.linspace(a, b, robust.grid if b > a else 1) for a, b in zip(lo, hi)]
        for mm, mp in zip(robust.models, models):
            v = (
                box_verdict(mp.system, lo, hi)
                if robust.has_box
                else {
                    "box": [[float(a), float(b)] for a, b in zip(lo, hi)],
                    "verdict": "point",
                    "distance": None,
                    "unstable_roots": None,
                    "why": "no jitter box: the operating point alone",
                }
            )
            grid = [_roots(mp.system, tuple(g)) for g in itertools.product(*axes)]
            gw = max(grid, key=lambda g: g["re_sdom"])
            v |= {
                "model": mm.name,
                "point": name,
                "grid_points": len(grid),
                "grid_worst": gw["re_sdom"],
                "grid_unstable": int(sum(g["unstable_roots"] > 0 for g in grid)),
                "grid_certified": all(g["certified"] for g in grid),
            }
            if v["verdict"] == "inside" and v["grid_unstable"]:
                v["verdict"] = "undecided"
                v["why"] = "the map calls the box stable, the grid's certified roots do not"
            boxes.append(v)
    worst = max(rows, key=lambda r: r["re_sdom"])
    members_ok = all(r["certified"] and r["re_sdom"] < 0 for r in rows)
    boxes_ok = all(b["verdict"] in ("inside", "point") for b in boxes)
    certified = members_ok and boxes_ok
    if certified:
        text = (
            f"certified at all {len(rows)} members and inside one stable pocket over every "
            f"box; worst Re s_dom {worst['re_sdom']:.4g} 1/s ({worst['model']} at "
            f"{worst['point']} {[round(t, 6) for t in worst['tau']]})"
        )
    else:
        bad = [
            f"{b['model']} at {b['point']}: {b['verdict']}"
            for b in boxes
            if b["verdict"] not in ("inside", "point")
        ]
        badm = [
            f"{r['model']} at {r['tau']}" for r in rows if not (r["certified"] and r["re_sdom"] < 0)
        ]
        text = "not certified: " + "; ".join(
            (["boxes " + ", ".join(bad)] if bad else [])
            + (["members uncertified or unstable: " + ", ".join(badm)] if badm else [])
        )
    return {
        "models": [mm.name for mm in robust.models],
        "jitter": dict(robust.jitter),
        "members": rows,
        "boxes": boxes,
        "worst": worst,
        "grid_worst": max(b["grid_worst"] for b in boxes),
        "members_certified": members_ok,
        "boxes_inside": boxes_ok,
        "definite_failure": any(b["verdict"] in ("crossed", "unstable") for b in boxes)
        or any(r["certified"] and r["re_sdom"] >= 0 for r in rows),
        "certified": certified,
        "verdict": text,
    }
