"""Gradient-based, multistart maximisation of the stable-pocket area over free gain entries.

The stable area of the delay box, A(K), is a piecewise-smooth function of the free entries x of
K: smooth wherever the pocket boundary moves smoothly, with kinks or jumps where a pocket is born
or dies. Its gradient is the boundary flux of the normal speed of the crossing curves
(:func:`ctcr.area_gradient.area_gradient`), exact up to the quadrature on the curves, at the cost
of about one more map. So the area is ascended by L-BFGS-B (bound-constrained quasi-Newton,
Byrd, Lu, Nocedal & Zhu 1995) from several seeded starts, each a cheap sequence of maps.

The constraints of the problem (RMS tracking error on the digital twin at the scheduled point,
a ceiling on Re s_dom there, schedulability) are expensive and not smooth in x: each needs a
full grade (:func:`design.grading.grader.grade`, about 10 s with the twin against 0.3 s for a
map and its gradient). They are applied as a final filter along each ascent path: the path
(iterates of increasing area) is graded at its end, and if the end violates a constraint, the
last feasible iterate is found by bisection over the path (log2 of its length in grades). The
violation at the first infeasible iterate is the constraint that stops the ascent there. Starts
are filtered in order of the area they reached, until the grade budget is spent.

References
----------
R. H. Byrd, P. Lu, J. Nocedal, C. Zhu, "A limited memory algorithm for bound constrained
optimization", SIAM J. Sci. Comput. 16(5), 1995 (L-BFGS-B, scipy.optimize).
J. Sokolowski, J.-P. Zolesio, "Introduction to Shape Optimization", Springer, 1992 (the area's
shape derivative).
N. Olgac, R. Sipahi, IEEE TAC 47(5), 2002 (CTCR, the map that is differentiated).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize

from ctcr.area_gradient import area_gradient
from ctcr.errors import ConsistencyError, InputError
from ctcr.sensitivity import gain_derivatives
from ctcr.stability_map import stability_map

from design.search.structure import GainStructure, with_entries

__all__ = [
    "active_bounds",
    "area_and_gradient",
    "area_ascent",
    "gradient_structured_search",
    "unit_box",
]


def area_and_gradient(problem, K, entries, params=None):
    """(area, gradient, info) of the stable area in the problem's box at gain K.

    The gradient is :func:`ctcr.area_gradient.area_gradient` over the free entries. Where that
    is not defined (the map's consistency check fails on a pocket edge, e.g. at a tangency), a
    forward difference of the exact area with step 1e-6 (1 + |k|) is used instead and said so;
    the step balances the O(h) truncation against the area's own accuracy (~1e-8 s^2 at the
    default curve resolution, ctcr.area_gradient Notes).
    """
    if params is None:
        params = gain_derivatives(problem.plant_B, problem.lines, problem.line_kind, entries)
    try:
        m = stability_map(problem.with_gain(K, 1.0).system, problem.box_list)
    except ConsistencyError as exc:
        # the map's own self-check failed at this gain: no area to trust; the ascent treats the
        # point as area 0 (never on a path) and backtracks
        return 0.0, np.zeros(len(entries)), {"pockets": None, "method": f"map failed ({exc})"}
    area = float(m.stable_area)
    if not m.pockets:
        return area, np.zeros(len(entries)), {"pockets": 0, "method": "no pocket"}
    try:
        g = area_gradient(m, params)
        return (
            area,
            np.asarray(g.gradient, float),
            {
                "pockets": len(m.pockets),
                "method": "boundary flux",
                "sign_mismatches": g.sign_mismatches,
                "area_correction": g.area_correction,
            },
        )
    except ConsistencyError as exc:
        grad = np.zeros(len(entries))
        for q, (i, j) in enumerate(entries):
            h = 1e-6 * (1 + abs(K[i, j]))
            Kh = np.array(K, float)
            Kh[i, j] += h
            grad[q] = (
                stability_map(problem.with_gain(Kh, 1.0).system, problem.box_list).stable_area
                - area
            ) / h
        return area, grad, {"pockets": len(m.pockets), "method": f"forward difference ({exc})"}


def unit_box(bounds) -> tuple:
    """``(lo, span)`` of the box ``bounds`` ((lo, hi) per free entry): the ascents work in
    ``u = (x - lo) / span`` in [0, 1], so one tolerance fits every entry (span 1 where an entry
    is pinned)."""
    lo, hi = np.array(bounds, dtype=float).T
    return lo, np.where(hi > lo, hi - lo, 1.0)


def active_bounds(u, tol: float = 1e-9) -> list:
    """Per unit coordinate ``u``: ``"lower"``, ``"upper"`` or None (the bound it sits on)."""
    return ["lower" if v <= tol else "upper" if v >= 1 - tol else None for v in u]


def area_ascent(problem, K, entries, bounds, x0, *, maxfun: int = 30, pgtol: float = 1e-6):
    """One L-BFGS-B ascent of the stable area from ``x0`` within ``bounds``.

    Works in coordinates scaled to the unit box (so one tolerance fits every entry). ``pgtol``
    is on the projected gradient in those coordinates, in s^2 per box width: 1e-6 is two orders
    above the gradient's own accuracy on the paper's plant (ctcr.area_gradient Notes).

    Returns
    -------
    dict
        ``x`` and ``area`` at the end, the ``path`` of iterates (x, area) in order of increasing
        area, ``evaluations`` (maps with their gradient), the optimiser's message and which
        bounds are active at the end.
    """
    lo, span = unit_box(bounds)
    params = gain_derivatives(problem.plant_B, problem.lines, problem.line_kind, entries)
    seen = []

    def f(u):
        x = lo + np.clip(u, 0, 1) * span
        a, g, info = area_and_gradient(problem, with_entries(K, entries, x), entries, params)
        seen.append((x.copy(), a if info["pockets"] is not None else -np.inf, info["method"]))
        return -a, -g * span

    u0 = (np.asarray(x0, float) - lo) / span
    r = minimize(
        f,
        u0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(0, 1)] * len(lo),
        options={"maxfun": maxfun, "gtol": pgtol, "ftol": 1e-9},
    )
    path, best = [], -np.inf
    for x, a, _ in seen:
        if a == -np.inf:
            continue  # the record of improvements, in order
        if a > best:
            path.append((x, a))
            best = a
    if not path:  # every map failed its check: nothing to ascend
        path = [(np.asarray(x0, float), 0.0)]
    x_end, a_end = path[-1]
    active = active_bounds((x_end - lo) / span)
    return {
        "x": x_end,
        "area": a_end,
        "path": path,
        "evaluations": len(seen),
        "message": str(r.message),
        "active_bounds": active,
        "fallbacks": sum(1 for *_, m in seen if m.startswith("forward")),
        "map_failures": sum(1 for *_, m in seen if m.startswith("map failed")),
    }


def gradient_structured_search(
    problem,
    K,
    entries,
    bounds,
    grade_batch,
    *,
    starts: int = 8,
    seed: int = 0,
    grade_budget: int = 24,
    maxfun: int = 30,
) -> dict:
    """Multistart area ascent, then the constraint filter on the ascent paths.

    Parameters
    ----------
    problem : Problem
        A feedback-form problem with a two-delay box.
    K : (p, n) array
        The nominal gain; the free ``entries`` are replaced, the others kept.
    entries, bounds
        Free entries and their (lo, hi); the default box of :mod:`design.search.structure`
        when ``bounds`` is empty.
    grade_batch : callable
        ``grade_batch(list of K, list of labels) -> list of grades`` (the design layer's
        executor-backed grading, so grades are parallel and cached).
    starts : int
        Number of starts: the nominal (when inside the bounds) and scrambled Sobol points in
        the bounds (seeded).
    grade_budget : int
        Most full grades spent on the filter.

    Returns
    -------
    dict
        ``candidates`` (the grades), ``starts`` (per start: start point, area reached, maps used,
        active bounds, the feasible area after the filter and the constraint that stopped it),
        ``evaluations`` (grades) and ``map_evaluations``.
    """
    from scipy.stats import qmc  # lazy: scipy.stats takes most of a second to import

    t0 = time.perf_counter()
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError("design.search.starts", starts, "must be a whole number >= 1")
    bounds = tuple(bounds) if bounds else GainStructure.resolve(K, entries).bounds
    lo, hi = np.array(bounds, dtype=float).T
    if np.any(lo > hi):
        q = int(np.argmax(lo > hi))
        raise InputError(f"design.search.bounds[{q}]", list(bounds[q]), "min is above max")
    x_nom = np.array([K[i][j] for i, j in entries], dtype=float)
    pts = []
    if np.all((x_nom >= lo) & (x_nom <= hi)):
        pts.append(x_nom)
    nsob = starts - len(pts)
    if nsob > 0:
        m = int(np.ceil(np.log2(max(nsob, 1))))
        pts += list(qmc.scale(qmc.Sobol(len(lo), seed=seed).random_base2(m)[:nsob], lo, hi))
    runs = []
    for q, x0 in enumerate(pts):
        r = area_ascent(problem, K, entries, bounds, x0, maxfun=maxfun)
        r["start"] = x0
        r["index"] = q
        runs.append(r)
    maps = sum(r["evaluations"] for r in runs)
    if all(r["area"] <= 0 for r in runs):
        raise InputError(
            "design.search",
            [list(map(float, r["start"])) for r in runs],
            "no start reaches a stable pocket in the box (area 0 along every "
            "ascent): widen the bounds or give another nominal gain",
        )
    grades, used = [], 0

    def grade_at(run, k):
        nonlocal used
        x, a = run["path"][k]
        g = grade_batch(
            [with_entries(K, entries, x)], [f"ascent {run['index']} step {k}: area {a:.4g}"]
        )[0]
        g = replace(g, ascent={"start": run["index"], "step": k})
        used += 1
        grades.append(g)
        return g

    # Filter: the starts in order of the area they reached; per start, the end of its path,
    # then bisection for the last feasible iterate (feasibility assumed to hold from the start
    # of the path up to some step: what the area ascent trades away grows along it).
    for run in sorted(runs, key=lambda r: -r["area"]):
        run["feasible_area"], run["stopped_by"] = None, None
        if used >= grade_budget or run["area"] <= 0:
            run["stopped_by"] = "not graded (budget)" if run["area"] > 0 else "no pocket"
            continue
        n = len(run["path"])
        g = grade_at(run, n - 1)
        if g.feasible:
            run["feasible_area"] = g.stable_area
            run["stopped_by"] = (
                "bound "
                + ", ".join(
                    f"{e}:{b}" for e, b in zip(map(list, entries), run["active_bounds"]) if b
                )
                if any(run["active_bounds"])
                else f"area optimum ({run['message']})"
            )
            continue
        first_bad, bad_g, good = n - 1, g, None
        lo_k, hi_k = 0, n - 1  # invariant: hi_k infeasible; below lo_k unknown
        while lo_k < hi_k and used < grade_budget:
            mid = (lo_k + hi_k) // 2
            gm = grade_at(run, mid)
            if gm.feasible:
                good, lo_k = gm, mid + 1
            else:
                first_bad, bad_g, hi_k = mid, gm, mid
        run["feasible_area"] = None if good is None else good.stable_area
        reasons = bad_g.violations or (["not schedulable"] if not bad_g.schedulable else [])
        run["stopped_by"] = f"step {first_bad}: " + "; ".join(reasons)
    study = [
        {
            "start": [float(v) for v in r["start"]],
            "area_reached": r["area"],
            "x_reached": [float(v) for v in r["x"]],
            "maps": r["evaluations"],
            "active_bounds": r["active_bounds"],
            "message": r["message"],
            "feasible_area": r.get("feasible_area"),
            "stopped_by": r.get("stopped_by"),
            "gradient_fallbacks": r["fallbacks"],
            "map_failures": r["map_failures"],
        }
        for r in runs
    ]
    return {
        "kind": "structured",
        "method": "gradient",
        "entries": [list(e) for e in entries],
        "bounds": [list(b) for b in bounds],
        "candidates": grades,
        "starts": study,
        "evaluations": used,
        "map_evaluations": maps,
        "seconds": time.perf_counter() - t0,
    }
