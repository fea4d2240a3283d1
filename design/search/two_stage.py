"""Feasible ascent of the stable-pocket area: the second stage of the two-stage structured search.

The two-stage search (``[design.search] method = "two_stage"``,
:func:`design.search.area.structured_search`) runs a derivative-free global stage
(differential evolution at a reduced grade budget) and then, from its best few feasible gains,
the ascent below. The ascent keeps every iterate feasible:

1. the exact area gradient (:func:`design.search.area_ascent.area_and_gradient`, one map) in
   coordinates scaled to the unit box, projected onto the box (Rosen's gradient projection)
   and onto the tangent space of the constraints found binding before (their normals are
   estimated by forward differences of the grades, one batch of n grades);
2. a cheap scan of the area along that ray with maps only (steps t_max 2^-k), which sets the
   longest useful step;
3. a parallel bisection of the feasibility along the ray: ``workers`` points per round, graded
   in one batch through the executor (so both workers are busy); the best feasible point of
   higher area becomes the next iterate and the first infeasible one names the constraint that
   stops the step.

The ascent stops when the projected gradient vanishes (an area optimum, on a bound or on a
constraint), when a step along the tangent of the binding constraints is blocked at once
(the constraint's curvature wins), or when its grade budget is spent; the reason is reported.

References
----------
J. B. Rosen, "The gradient projection method for nonlinear programming, part I: linear
constraints", J. SIAM 8(1), 1960 (projection onto the active constraints' tangent space).
G. Zoutendijk, "Methods of Feasible Directions", Elsevier, 1960 (feasible-direction ascent).
"""

from __future__ import annotations

import numpy as np

from ctcr.errors import ConsistencyError, InputError
from ctcr.sensitivity import gain_derivatives
from ctcr.stability_map import stability_map

from design.grading.results import Candidate
from design.search.area_ascent import active_bounds, area_and_gradient, unit_box
from design.search.structure import with_entries

__all__ = ["constraint_measures", "constrained_ascent"]

# An area gain counts as progress above this (s^2): two orders above the exact area's accuracy
# at the default curve resolution (~1e-8 s^2, ctcr.area_gradient Notes), far below any design
# difference that matters.
_AREA_TOL = 1e-6
# Forward-difference step for the constraint normals, in box widths: the tracking RMS on the
# twin is smooth only between jumps of the scheduled point, so the step is large enough to
# average over the schedule's lattice (48 points per box side in the grade) rather than tiny.
_FD_STEP = 0.02
# Projected gradient below this (s^2 per box width) is an area optimum: the gradient's own
# accuracy is ~1e-8 per box width, and 1e-5 is a negligible area change per unit step.
_PGTOL = 1e-5


def constraint_measures(g: Candidate, constraints: dict) -> dict:
    """Normalised constraint values of a grade: ``(value - bound) / |bound|``, > 0 violated.

    Covers the bounds a grade reports with a number (the ceiling on Re s_dom at the scheduled
    point, the tracking bounds per state on the twin, settling time, H-infinity norm). A
    constraint that could not be evaluated (no schedulable point, the twin diverged) has value
    ``None``: it has no gradient to slide along.
    """
    out = {}
    if "max_re_sdom" in constraints:
        out["max_re_sdom"] = _ratio(g.scheduled_re_sdom, constraints["max_re_sdom"])
    perf = g.performance or {}
    for key, what in (("tracking_rms", "rms"), ("tracking_peak", "peak")):
        for name, bound in (constraints.get(key) or {}).items():
            val = (((perf.get("tracking") or {}).get(what)) or {}).get(name)
            out[f"{key}.{name}"] = _ratio(val, bound)
    if "settling_time" in constraints:
        out["settling_time"] = _ratio(
            (perf.get("impulse") or {}).get("settling_time_s"), constraints["settling_time"]
        )
    if "hinf" in constraints:
        out["hinf"] = _ratio((perf.get("hinf") or {}).get("value"), constraints["hinf"])
    return out


def _ratio(value, bound):
    if value is None:
        return None
    return float((value - bound) / (abs(bound) if bound != 0 else 1.0))


def _area(problem, K) -> float:
    """The exact stable area at gain K (0 where the map's self-check fails: never a step)."""
    try:
        return float(stability_map(problem.with_gain(K, 1.0).system, problem.box_list).stable_area)
    except ConsistencyError:
        return 0.0


def _names(g) -> list:
    """The constraint names a grade violates (the text before the colon of each violation)."""
    out = [v.split(":")[0] for v in g.violations]
    if not g.schedulable and not out:
        out.append("schedulable")
    return out


def project_step(d, u, normals, tol=1e-12):
    """Gradient projection: ``d`` without its components out of the unit box at active bounds
    and along the normals it would increase (Rosen 1960); repeated until the active set holds."""
    d = np.array(d, float)
    for _ in range(len(d) + len(normals) + 1):
        free = ~(((u <= tol) & (d < 0)) | ((u >= 1 - tol) & (d > 0)))
        d[~free] = 0.0
        act = [c * free for c in normals if c @ d > 0]
        if act:
            C = np.array(act)
            d = d - C.T @ np.linalg.lstsq(C @ C.T, C @ d, rcond=None)[0]
        still_out = ((u <= tol) & (d < -tol)) | ((u >= 1 - tol) & (d > tol))
        if not still_out.any() and all(c @ d <= 1e-12 * np.linalg.norm(c) for c in normals):
            break
    return d


def _ray_max(u, d):
    """Largest t with u + t d inside the unit box."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d > 0, (1 - u) / d, np.where(d < 0, -u / d, np.inf))
    return float(np.min(t))


def constrained_ascent(
    problem,
    K,
    entries,
    bounds,
    grade0,
    grade_batch,
    constraints,
    *,
    budget: int,
    workers: int = 2,
    scan: int = 5,
    rounds: int = 2,
    trust: float = 0.5,
    label: str = "ascent",
) -> dict:
    """Feasible ascent of the stable area from the feasible grade ``grade0``.

    Parameters
    ----------
    problem, K, entries, bounds
        The problem, the gain whose other entries are kept, the free entries and their
        (lo, hi).
    grade0 : dict
        A feasible grade (the start); its ``K`` holds the start entries.
    grade_batch : callable
        ``grade_batch(list of K, list of labels) -> list of grades`` (executor-backed).
    constraints : dict
        The design constraints (for :func:`constraint_measures`).
    budget : int
        Most full grades this ascent may spend.
    workers : int
        Points per bisection round (graded in one batch).
    scan : int
        Maps along each ray (steps t_max 2^-k, k < scan).
    rounds : int
        Bisection rounds per step.
    trust : float
        Longest step, in box widths (the area gradient is a local model).

    Returns
    -------
    dict
        ``best`` (the last feasible iterate's grade), ``grades`` (all graded here),
        ``iterations`` (per step: area, step length, what blocked it), ``stopped_by``,
        ``active_bounds`` at the end, ``evaluations`` (grades) and ``map_evaluations``.
    """
    if not grade0.feasible:
        raise InputError("design.search", grade0.label, "the ascent needs a feasible start")
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise InputError("design.search.budget", budget, "must be a whole number >= 0")
    params = gain_derivatives(problem.plant_B, problem.lines, problem.line_kind, entries)
    lo, span = unit_box(bounds)
    to_x = lambda u: lo + np.clip(u, 0, 1) * span  # noqa: E731
    K0 = np.asarray(grade0.K, float)
    cur = grade0
    u = np.clip((np.array([K0[i, j] for i, j in entries]) - lo) / span, 0, 1)
    area = float(cur.stable_area or 0.0)
    grades, iters, normals = [], [], {}
    used = maps = 0
    stopped = None
    blocked_before = False

    def run(us, tag):
        nonlocal used
        Ks = [with_entries(K, entries, to_x(v)) for v in us]
        gs = grade_batch(Ks, [f"{label} {tag} {q}" for q in range(len(us))])
        used += len(gs)
        grades.extend(gs)
        return gs

    while True:
        if used >= budget:
            stopped = "grade budget"
            break
        a_map, g, info = area_and_gradient(
            problem, with_entries(K, entries, to_x(u)), entries, params
        )
        maps += 1
        d = project_step(np.asarray(g, float) * span, u, list(normals.values()))
        if np.linalg.norm(d) < _PGTOL:
            stopped = _optimum_reason(u, normals, entries)
            break
        d = d / np.linalg.norm(d)
        tmax = min(_ray_max(u, d), trust)
        # 2. cheap area scan along the ray (maps only): the longest step still gaining area
        ts = [tmax * 2.0**-k for k in range(scan)]
        areas = []
        for t in ts:
            areas.append(_area(problem, with_entries(K, entries, to_x(u + t * d))))
            maps += 1
        k = int(np.argmax(areas))
        if areas[k] <= area + _AREA_TOL:
            stopped = (
                "area optimum along the projected gradient (no gain at steps down to "
                f"{ts[-1]:.3g} box widths)"
            )
            break
        t_hi, t_lo = ts[k], 0.0
        # 3. parallel bisection of feasibility on (t_lo, t_hi]
        best_t, best_g, bad_g, first = None, None, None, True
        for _ in range(rounds):
            n = min(workers, budget - used)
            if n <= 0:
                break
            pts = (
                [t_lo + (t_hi - t_lo) * (q + 1) / n for q in range(n)]
                if first
                else [t_lo + (t_hi - t_lo) * (q + 1) / (n + 1) for q in range(n)]
            )
            first = False
            gs = run([u + t * d for t in pts], f"step {len(iters)}")
            for t, gg in zip(pts, gs):
                if (
                    gg.feasible
                    and (gg.stable_area or 0.0) > area + _AREA_TOL
                    and (best_g is None or gg.stable_area > best_g.stable_area)
                ):
                    best_t, best_g = t, gg
            feas = [t for t, gg in zip(pts, gs) if gg.feasible]
            if gs[-1].feasible and pts[-1] == t_hi:
                bad_g = None  # the longest step is feasible: not blocked
                break
            t_lo = max([t_lo] + feas)
            above = [(t, gg) for t, gg in zip(pts, gs) if not gg.feasible and t > t_lo]
            if above:
                t_hi, bad_g = above[0]
            if t_hi - t_lo <= 0.05 * t_hi:
                break  # bracketed closely enough
        blocked = None if bad_g is None else _names(bad_g)
        iters.append(
            {
                "area": area if best_g is None else float(best_g.stable_area),
                "step": best_t,
                "ray_length": ts[k],
                "blocked_by": blocked,
                "normals": sorted(normals),
            }
        )
        if best_g is not None:
            u = u + best_t * d
            cur, area = best_g, float(best_g.stable_area)
        if blocked is None:
            blocked_before = False
            continue
        if best_g is None and blocked_before:
            stopped = "constraint " + ", ".join(blocked) + " (tangent step blocked)"
            break
        blocked_before = best_g is None
        # 4. normals of the binding constraints by forward differences (one batch of n)
        meas0 = constraint_measures(cur, constraints)
        names = [c for c in blocked if meas0.get(c) is not None]
        if not names:
            stopped = "constraint " + ", ".join(blocked) + " (no measure to slide along)"
            break
        if budget - used < len(d):
            stopped = "constraint " + ", ".join(blocked) + " (grade budget: no normal)"
            break
        steps = [(_FD_STEP if u[q] + _FD_STEP <= 1 else -_FD_STEP) for q in range(len(d))]
        gs = run([u + steps[q] * np.eye(len(d))[q] for q in range(len(d))], "normal")
        for c in names:
            vals = [constraint_measures(gg, constraints).get(c) for gg in gs]
            if any(v is None for v in vals):
                continue
            normals[c] = np.array([(v - meas0[c]) / s for v, s in zip(vals, steps)])
        for gg, q in zip(gs, range(len(d))):  # a difference point may itself be better
            if gg.feasible and (gg.stable_area or 0.0) > area + _AREA_TOL:
                u = u + steps[q] * np.eye(len(d))[q]
                cur, area = gg, float(gg.stable_area)
    active = active_bounds(u)
    return {
        "best": cur,
        "area": area,
        "x": [float(v) for v in to_x(u)],
        "grades": grades,
        "iterations": iters,
        "stopped_by": stopped,
        "active_bounds": active,
        "on_bound": any(active),
        "evaluations": used,
        "map_evaluations": maps,
    }


def _optimum_reason(u, normals, entries):
    at = [f"K[{i}, {j}] {b}" for (i, j), b in zip(entries, active_bounds(u)) if b]
    parts = []
    if normals:
        parts.append("constraint " + ", ".join(sorted(normals)))
    if at:
        parts.append("bound " + ", ".join(at))
    return "area optimum" + (" on " + " and ".join(parts) if parts else " (projected gradient 0)")
