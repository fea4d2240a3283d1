"""Candidate searches: over alpha (K' = alpha K) and over the free entries of a structured K.

Both maximise the weighted objective of :func:`design.grading.grader.score` over feasible
candidates (tracking-error bound on the twin, ceiling on Re s_dom at the scheduled point).
Infeasible candidates rank below every feasible one by the number of violated constraints.

- alpha: a grid over [alpha_min, alpha_max] (evaluated in parallel), then the bracket around the
  best grid point is shrunk by thirds, two interior points per round in parallel, as the paper
  does by hand (section III, step iii), only precisely.
- structured (``method = "evolution"``): scipy's differential evolution (global,
  derivative-free; Storn & Price 1997) over the entries within their bounds, generations
  evaluated in parallel, then a Nelder-Mead refinement of the best; finally the CasADi
  refinement of :mod:`design.search.refine` at the scheduled delays, whose gain is re-graded
  like any other candidate (fresh CTCR map and schedule).
  ``method = "two_stage"`` keeps the evolution only as a global first stage and ascends the exact
  area gradient from its best feasible gains, feasibly (:mod:`design.search.two_stage`);
  ``method = "gradient"`` is the multistart ascent alone (:mod:`design.search.area_ascent`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from design.grading.grader import candidate_key, choose_best, grade_all
from design.grading.results import Grade

__all__ = ["alpha_search", "structured_search", "loss"]


def loss(g: Grade) -> float:
    """Minimised by the searches: -score when feasible, else 1 + number of violations."""
    if g.feasible:
        return -g.score
    return 1.0 + len(g.violations) + (0 if g.schedulable else 1)


def evaluate_gains(executor, problem, Ks, settings, labels) -> list[Grade]:
    """The grades of the gains ``Ks`` through ``executor`` (content-keyed: reused if stored)."""
    tasks = [(problem, K, settings, lab) for K, lab in zip(Ks, labels)]
    keys = [candidate_key(problem, K, settings) for K in Ks]
    grades = grade_all(executor, tasks, keys)
    return [replace(g, key=k) for g, k in zip(grades, keys)]


def alpha_search(problem, K, spec, executor) -> dict:
    """Grid over alpha, then parallel bracket refinement around the best."""
    t0 = time.perf_counter()
    settings = spec.grading_settings()
    a0, a1 = spec.alpha_range
    grid = np.linspace(a0, a1, spec.alpha_grid)
    grades = evaluate_gains(
        executor, problem, [a * K for a in grid], settings, [f"alpha={a:.4g}" for a in grid]
    )
    grades = [replace(g, alpha=float(a)) for g, a in zip(grades, grid)]
    losses = [loss(g) for g in grades]
    i = int(np.argmin(losses))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best_a, best_l = grid[i], losses[i]
    for _ in range(spec.refine):
        if hi - lo <= 1e-4 * max(1.0, hi):
            break
        pts = [lo + (hi - lo) / 3, lo + 2 * (hi - lo) / 3]
        gs = evaluate_gains(
            executor, problem, [a * K for a in pts], settings, [f"alpha={a:.5g}" for a in pts]
        )
        gs = [replace(g, alpha=float(a)) for g, a in zip(gs, pts)]
        grades += gs
        l1, l2 = loss(gs[0]), loss(gs[1])
        for a, lv in zip(pts, (l1, l2)):
            if lv < best_l:
                best_a, best_l = a, lv
        # Keep the third that holds the best point seen (objective is not unimodal in general).
        if best_a <= pts[0]:
            hi = pts[1]
        elif best_a >= pts[1]:
            lo = pts[0]
        else:
            lo, hi = pts
    best = choose_best(grades, spec.choose)
    return {
        "kind": "alpha",
        "candidates": grades,
        "best": best,
        "best_alpha": None if best is None else best.alpha,
        "evaluations": len(grades),
        "seconds": time.perf_counter() - t0,
    }


def _with_entries(K, entries, x):
    K = np.array(K, dtype=float)
    for (i, j), v in zip(entries, x):
        K[i, j] = v
    return K


def structured_search(problem, K, spec, executor, refine: bool = True) -> dict:
    """The structured search named by ``spec.method``, then the CasADi refinement.

    - ``evolution``: differential evolution over the free entries, Nelder-Mead polish;
    - ``gradient``: the multistart area ascent of :mod:`design.search.area_ascent` (the budget
      is then the number of full grades of its constraint filter);
    - ``two_stage``: differential evolution at a reduced budget (``global_budget``, default half
      the budget), then the feasible area ascent of :mod:`design.search.two_stage` from its
      best ``ascents`` feasible gains with the rest of the budget.

    Every grade goes through ``executor`` (parallel, content-keyed store).
    """
    if spec.method == "gradient":
        return _gradient_structured(problem, K, spec, executor, refine)
    if spec.method == "two_stage":
        return _two_stage_structured(problem, K, spec, executor, refine)
    from design.search.area_ascent import default_bounds

    t0 = time.perf_counter()
    entries = spec.entries
    bounds = tuple(spec.bounds) if spec.bounds else default_bounds(K, entries)
    grades = _evolution(problem, K, spec, executor, entries, bounds, spec.budget, polish=True)
    result = {
        "kind": "structured",
        "method": "evolution",
        "entries": [list(e) for e in entries],
        "bounds": [list(b) for b in bounds],
    }
    return _finish(problem, spec, executor, result, grades, entries, bounds, refine, t0)


def _de_shape(budget, dim, min_iter=1):
    """(popsize, maxiter) of the differential evolution for a grade budget: popsize x dim
    members (at least 2 x dim). ``min_iter = 1`` (the evolution method, as before): as many
    generations after the first as the budget holds, at least one. ``min_iter = 0`` (the
    two-stage search's global stage): the whole number of populations nearest the budget, at
    least the initial Sobol population."""
    popsize = max(2, int(np.ceil(min(15, budget / (4 * dim)))))
    if min_iter == 0:
        return popsize, max(0, int(round(budget / (popsize * dim))) - 1)
    maxiter = max(min_iter, budget // (popsize * dim) - 1)
    return popsize, maxiter


def _evolution(problem, K, spec, executor, entries, bounds, budget, polish, min_iter=1):
    """Differential evolution (then Nelder-Mead when ``polish`` and budget >= 8); the grades."""
    from scipy.optimize import differential_evolution, minimize

    settings = spec.grading_settings()
    grades: list = []
    popsize, maxiter = _de_shape(budget, len(entries), min_iter)

    def batch(xs):
        Ks = [_with_entries(K, entries, x) for x in xs]
        gs = evaluate_gains(
            executor,
            problem,
            Ks,
            settings,
            ["K[" + ", ".join(f"{v:.4g}" for v in x) + "]" for x in xs],
        )
        grades.extend(gs)
        return [loss(g) for g in gs]

    def mapper(func, xs):  # differential_evolution's `workers`: map-like callable
        return batch(list(xs))

    de = differential_evolution(
        lambda x: batch([x])[0],
        bounds=list(bounds),
        seed=spec.seed,
        popsize=popsize,
        maxiter=maxiter,
        tol=0,
        polish=False,
        init="sobol",
        updating="deferred",
        workers=mapper,
    )
    # Local refinement: Nelder-Mead from the best point, within the bounds (its evaluations
    # join the candidates; the choice below looks at all of them).
    if polish and budget >= 8:
        minimize(
            lambda x: batch([np.clip(x, *np.array(bounds).T)])[0],
            de.x,
            method="Nelder-Mead",
            bounds=list(bounds),
            options={"maxfev": max(4, budget // 4), "xatol": 1e-3, "fatol": 1e-7},
        )
    return grades


def _distinct_best(grades, entries, bounds, n, sep=0.05):
    """The ``n`` feasible grades of largest area, at least ``sep`` box widths apart (max norm)."""
    lo, hi = np.array(bounds, dtype=float).T
    span = np.where(hi > lo, hi - lo, 1.0)
    feas = sorted((g for g in grades if g.feasible), key=lambda g: -(g.stable_area or 0))
    out, us = [], []
    for g in feas:
        u = (np.array([g.K[i][j] for i, j in entries]) - lo) / span
        if all(np.max(np.abs(u - v)) >= sep for v in us):
            out.append(g)
            us.append(u)
        if len(out) == n:
            break
    return out


def _two_stage_structured(problem, K, spec, executor, refine):
    from design.search.area_ascent import default_bounds
    from design.search.two_stage import constrained_ascent

    t0 = time.perf_counter()
    settings = spec.grading_settings()
    entries = spec.entries
    bounds = tuple(spec.bounds) if spec.bounds else default_bounds(K, entries)
    g_budget = spec.global_budget if spec.global_budget is not None else spec.budget // 2
    g_budget = max(g_budget, 2 * len(entries))  # one DE population at the least
    grades = _evolution(
        problem, K, spec, executor, entries, bounds, g_budget, polish=False, min_iter=0
    )
    stage1 = len(grades)
    first = choose_best(grades, "area")
    seeds = _distinct_best(grades, entries, bounds, spec.ascents)
    left = max(0, spec.budget - stage1)
    ascents, maps = [], 0

    def grade_batch(Ks, labels):
        return evaluate_gains(executor, problem, Ks, settings, labels)

    for q, g0 in enumerate(seeds):
        share = left // (len(seeds) - q)
        r = constrained_ascent(
            problem,
            K,
            entries,
            bounds,
            g0,
            grade_batch,
            spec.constraints,
            budget=share,
            workers=executor.workers,
            label=f"ascent {q}",
        )
        left -= r["evaluations"]
        maps += r["map_evaluations"]
        grades += r.pop("grades")
        best = r.pop("best")
        ascents.append(
            {
                "seed": q,
                "start_area": g0.stable_area,
                "start_x": [float(g0.K[i][j]) for i, j in entries],
                "area": r["area"],
                "x": r["x"],
                "feasible": bool(best.feasible),
                "stopped_by": r["stopped_by"],
                "active_bounds": r["active_bounds"],
                "on_bound": r["on_bound"],
                "iterations": r["iterations"],
                "evaluations": r["evaluations"],
                "map_evaluations": r["map_evaluations"],
            }
        )
    result = {
        "kind": "structured",
        "method": "two_stage",
        "entries": [list(e) for e in entries],
        "bounds": [list(b) for b in bounds],
        "global_evaluations": stage1,
        "global_best_area": None if first is None else first.stable_area,
        "ascents": ascents,
        "map_evaluations": maps,
        "note": (None if seeds else "no feasible gain in the global stage: nothing to ascend from"),
    }
    return _finish(problem, spec, executor, result, grades, entries, bounds, refine, t0)


def _finish(problem, spec, executor, result, grades, entries, bounds, refine, t0):
    """CasADi refinement of the best at its scheduled delays, then the choice."""
    settings = spec.grading_settings()
    best_so_far = min(grades, key=loss)
    if refine and spec.casadi and best_so_far.schedulable:
        from design.search.refine import refine_gain

        tau = best_so_far.schedule["tau"]
        r = refine_gain(problem, np.array(best_so_far.K), entries, bounds, tau)
        result["casadi"] = r.to_dict() | {"tau": list(tau), "from_key": best_so_far.key}
        if r.K is not None and not np.allclose(r.K, best_so_far.K):
            g = evaluate_gains(executor, problem, [r.K], settings, ["casadi refinement"])[0]
            grades.append(replace(g, casadi=True))
    best = choose_best(grades, spec.choose)
    result.update(
        {
            "candidates": grades,
            "best": best,
            "evaluations": len(grades),
            "seconds": time.perf_counter() - t0,
        }
    )
    return result


def _gradient_structured(problem, K, spec, executor, refine):
    from design.search.area_ascent import gradient_structured_search

    t0 = time.perf_counter()
    settings = spec.grading_settings()

    def grade_batch(Ks, labels):
        return evaluate_gains(executor, problem, Ks, settings, labels)

    r = gradient_structured_search(
        problem,
        K,
        spec.entries,
        spec.bounds,
        grade_batch,
        starts=spec.starts,
        seed=spec.seed,
        grade_budget=spec.budget,
    )
    grades = r.pop("candidates")
    return _finish(problem, spec, executor, r, grades, spec.entries, r["bounds"], refine, t0)
