"""Where the stability picture changes as one plant parameter (or gain entry) moves.

A lean companion of :func:`design.studies.whatif.whatif`: at each value of the parameter (the
gain held) it computes the exact CTCR map (pockets, their areas and extents, the verdict at the
named points) and the certified rightmost roots at a few named points; no schedule and no twin
run. It then brackets, on that grid, the values between which

- a named point turns stable or unstable (the sign of its certified Re s_dom), and
- the *upper pocket* changes: a stable pocket apart from the one of the inherent delays whose
  tau2-extent overlaps the band ``upper_band`` (default 1 +- 0.25 s: the seed paper's "pocket
  near tau2 = 1 s" of Fig. 4, the band holding all its named points there, P5 at 0.80 s to P4 at
  1.06 s); its state is "separate" (there is one), "merged" (the inherent delays' pocket itself
  reaches the band) or "absent",

and refines every bracket: a point's crossing by Brent's method on its certified Re s_dom (a
simple rightmost root moves smoothly with the parameter), a pocket change by bisection on the
map's state. When the upper pocket is still there at the end of the range the grid is extended
past it, step by step (at most ``extend`` steps), to find where it goes.

Tolerances: ``xtol`` (default 1e-4 in the parameter's unit) for a bisection, a tenth of the last
digit the seed paper prints its motor constants with (0.045, 0.022 N m/A); 1e-7 for Brent's method,
far below that and far above the roots' Newton tolerance.
"""

from __future__ import annotations

import time

import numpy as np
import shapely
from scipy.optimize import brentq

from ctcr.errors import ConsistencyError, InputError
from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map

from design.studies.parameters import current_value, parse_name, variant

__all__ = ["transitions", "UPPER_BAND"]

#: tau2 band (s) of the seed paper's second pocket of case II, "near tau2 = 1 s" (Fig. 4): it
#: holds the paper's points in that pocket, P5 (0.80 s), P7 and Q (1.00 s), P4 (1.06 s).
UPPER_BAND = (0.75, 1.25)


def _variant(problem, kind, entry, value):
    prob, K = variant(problem, [(kind, entry, float(value))])
    return prob.with_gain(K, 1.0)


def upper_state(m, inherent, band):
    """'separate', 'merged' or 'absent' (see the module docstring) and the upper pocket's area."""
    pt = shapely.Point(*inherent)
    state, area = "absent", 0.0
    for p in m.pockets:
        lo, hi = float(p.polygon[:, 1].min()), float(p.polygon[:, 1].max())
        if hi < band[0] or lo > band[1]:
            continue
        own = shapely.Polygon(p.polygon, [np.asarray(h) for h in p.holes]).covers(pt)
        if own:
            state = "merged" if state == "absent" else state
        else:
            state, area = "separate", area + float(p.area)
    return state, area


def _evaluate(problem, kind, entry, value, points, upper_band) -> dict:
    prob = _variant(problem, kind, entry, value)
    row = {"value": float(value), "status": "mapped"}
    try:
        m = stability_map(prob.system, prob.box_list)
    except ConsistencyError as exc:
        row.update(
            status="inconclusive",
            reason=str(exc),
            pockets=None,
            stable_area=None,
            pocket_areas=[],
            upper=None,
            upper_area=None,
            points={},
        )
        return row

    inh = tuple(prob.inherent)
    own = [
        shapely.Polygon(p.polygon, [np.asarray(h) for h in p.holes]).covers(shapely.Point(*inh))
        for p in m.pockets
    ]
    state, upper_area = upper_state(m, inh, upper_band)
    row.update(
        pockets=len(m.pockets),
        stable_area=float(m.stable_area),
        pocket_areas=[float(p.area) for p in m.pockets],
        inherent_pocket_area=float(sum(p.area for p, o in zip(m.pockets, own) if o)),
        upper=state,
        upper_area=upper_area,
        points={},
    )
    for name in points:
        r = rightmost_roots(prob.system, prob.points[name], 4)
        q = m.query(prob.points[name])
        row["points"][name] = {
            "re_sdom": float(r.dominant.real),
            "certified": bool(r.certified),
            "verdict": q.verdict,
        }
    return row


def transitions(
    problem,
    name: str,
    values,
    points=("P3", "P4", "P5"),
    upper_band=UPPER_BAND,
    xtol: float = 1e-4,
    extend: int = 4,
) -> dict:
    """Scan ``name`` over ``values`` and locate where the named points and the upper pocket change.

    Parameters
    ----------
    problem : problems.problem.Problem
        A feedback-form problem with two delays.
    name : str
        As :func:`design.studies.whatif.whatif` takes it, e.g. ``"plant.K_T2"``.
    values : sequence of float
        The grid, increasing (at least two values).
    points : sequence of str
        Named points whose certified Re s_dom is computed at every value.
    upper_band : (float, float)
        The tau2 band (s) the upper pocket must overlap (:data:`UPPER_BAND`).
    xtol : float
        Bisection tolerance on the parameter (see the module docstring).
    extend : int
        Grid steps past the last value searched for the upper pocket's disappearance.

    Returns
    -------
    dict
        ``name``, ``kind``, ``entry``, ``current`` (the problem's value), ``values``, ``rows``
        (one per value: value, status "mapped" or "inconclusive" (the map's two counting paths
        disagreed; reason), pockets, stable_area, pocket_areas, inherent_pocket_area, upper,
        upper_area, points {name: re_sdom, certified, verdict}), ``extended`` (rows past the
        range), ``transitions`` (what, lo, hi, at, method, evaluations, inside_range),
        ``upper_band``, ``xtol``, ``seconds``.
    """
    kind, entry = parse_name(name, problem)
    values = [float(v) for v in values]
    if len(values) < 2 or any(b <= a for a, b in zip(values, values[1:])):
        raise InputError("values", values, "must be at least two increasing values")
    t0 = time.perf_counter()
    ev = lambda v: _evaluate(problem, kind, entry, v, points, upper_band)  # noqa: E731
    rows = [ev(v) for v in values]
    extended = []
    step = values[-1] - values[-2]
    last = rows[-1]
    while last.get("upper") == "separate" and len(extended) < extend:
        last = ev(values[-1] + step * (len(extended) + 1))
        extended.append(last)
    grid = [r for r in rows + extended if r["status"] == "mapped"]
    found = []
    for a, b in zip(grid, grid[1:]):
        for pt in points:
            ra, rb = a["points"][pt]["re_sdom"], b["points"][pt]["re_sdom"]
            if (ra < 0) == (rb < 0):
                continue
            n = [0]

            def f(v, pt=pt):
                n[0] += 1
                prob = _variant(problem, kind, entry, v)
                r = rightmost_roots(prob.system, prob.points[pt], 4)
                if not r.certified:
                    raise ConsistencyError(f"the roots at {pt} are not certified at {v}")
                return float(r.dominant.real)

            try:
                at = brentq(f, a["value"], b["value"], xtol=1e-7)
                lo = hi = at
                method = "Brent's method on the certified Re s_dom (xtol 1e-7)"
            except ConsistencyError:
                at, lo, hi = None, a["value"], b["value"]
                method = "bracket only: the roots inside it could not be certified"
            found.append(
                {
                    "what": f"{pt} turns {'stable' if rb < 0 else 'unstable'}",
                    "point": pt,
                    "lo": lo,
                    "hi": hi,
                    "at": at,
                    "method": method,
                    "evaluations": n[0],
                    "grid_bracket": [a["value"], b["value"]],
                    "inside_range": values[0] <= (at if at is not None else lo) <= values[-1],
                }
            )
        if a["upper"] != b["upper"]:
            lo, hi, sa, n, method = a["value"], b["value"], a["upper"], 0, None
            while hi - lo > xtol:
                mid = 0.5 * (lo + hi)
                r = ev(mid)
                n += 1
                if r["status"] != "mapped":
                    method = "bisection stopped: a map inside the bracket was inconclusive"
                    break
                lo, hi = (mid, hi) if r["upper"] == sa else (lo, mid)
            found.append(
                {
                    "what": _upper_words(a["upper"], b["upper"]),
                    "point": None,
                    "lo": lo,
                    "hi": hi,
                    "at": 0.5 * (lo + hi) if method is None else None,
                    "method": method
                    or f"bisection on the map's upper-pocket state (xtol {xtol:g})",
                    "evaluations": n,
                    "from": a["upper"],
                    "to": b["upper"],
                    "grid_bracket": [a["value"], b["value"]],
                    "inside_range": values[0] <= lo <= values[-1],
                }
            )
    return {
        "name": "".join(name.split()),
        "kind": kind,
        "entry": entry if isinstance(entry, str) else list(entry or []),
        "current": current_value(problem, kind, entry),
        "values": values,
        "rows": rows,
        "extended": extended,
        "transitions": found,
        "points": list(points),
        "upper_band": list(upper_band),
        "xtol": xtol,
        "seconds": time.perf_counter() - t0,
    }


def _upper_words(a, b) -> str:
    words = {
        ("merged", "separate"): "the upper pocket separates from the inherent delays' pocket",
        ("separate", "merged"): "the upper pocket joins the inherent delays' pocket",
        ("separate", "absent"): "the upper pocket disappears",
        ("absent", "separate"): "the upper pocket appears",
        ("merged", "absent"): "the stable set no longer reaches the upper tau2",
        ("absent", "merged"): "the inherent delays' pocket reaches the upper tau2",
    }
    return words.get((a, b), f"upper pocket: {a} -> {b}")
