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
from dataclasses import dataclass, replace

import numpy as np
from scipy import optimize

from ctcr.errors import InputError

from design.grading.grader import choose_best, evaluate_gains, tie_break
from design.search.alpha import loss
from design.search.area_ascent import gradient_structured_search
from design.search.refine import refine_gain
from design.search.base import SearchBase, SearchOutcome, register, whole
from design.search.two_stage import constrained_ascent
from design.search.structure import (
    DEFAULT_SPREAD,
    GainStructure,
    check_entries,
    normalise_structure,
    with_entries,
)

__all__ = ["Area", "structured_search"]

METHODS = ("two_stage", "evolution", "gradient")


@register("area")
@dataclass(frozen=True)
class Area(SearchBase):
    """Maximise the stable-pocket area (one delay: the stable intervals' length) over the free
    ``entries`` of K within ``bounds`` (default: the box of :mod:`design.search.structure`), by
    ``method``: ``two_stage`` (evolution at ``global_budget`` grades, then feasible ascents of
    the exact area gradient from the ``ascents`` best distinct gains), ``evolution``
    (differential evolution and Nelder-Mead) or ``gradient`` (multistart ascent from ``starts``
    starts); ``budget`` full grades in all; ``casadi`` refines the best at its scheduled delays.
    Problem files name it ``kind = "structured"`` (or ``"area"``)."""

    kind = "structured"
    entries: tuple = ()
    bounds: tuple = ()
    spread: float = DEFAULT_SPREAD
    method: str = "two_stage"
    budget: int = 48
    seed: int = 0
    casadi: bool = True
    starts: int = 8
    global_budget: int | None = None
    ascents: int = 2

    def __post_init__(self):
        if self.method not in METHODS:
            raise InputError("design.search.method", self.method, "must be " + ", ".join(METHODS))
        if not isinstance(self.casadi, bool):
            raise InputError("design.search.casadi", self.casadi, "must be true or false")
        object.__setattr__(self, "budget", whole(self.budget, "design.search.budget", 1))
        object.__setattr__(self, "seed", whole(self.seed, "design.search.seed"))
        object.__setattr__(self, "starts", whole(self.starts, "design.search.starts", 1))
        object.__setattr__(self, "ascents", whole(self.ascents, "design.search.ascents", 1))
        if self.global_budget is not None:
            object.__setattr__(
                self, "global_budget", whole(self.global_budget, "design.search.global_budget", 1)
            )
        normalise_structure(self)

    def check(self, problem, spec=None) -> None:
        check_entries(self, problem)
        self.needs_exact_map(problem, "the stable area")

    def run(self, ctx) -> SearchOutcome:
        st = GainStructure.resolve(ctx.K, self.entries, self.bounds, self.spread)
        s = replace(self, entries=st.entries, bounds=st.bounds)
        r = structured_search(ctx.problem, ctx.K, s, ctx.spec, ctx.executor)
        cands = [
            replace(g, provenance={"mode": self.kind, **({"ascent": g.ascent} if g.ascent else {})})
            for g in r.pop("candidates")
        ]
        best = r.pop("best")
        best = None if best is None else next(g for g in cands if g.key == best.key)
        return SearchOutcome(
            candidates=cands, best=best, summary=r, evaluations=r.get("evaluations", len(cands))
        )


def structured_search(problem, K, s, spec, executor, refine: bool = True) -> dict:
    """The structured search named by ``s.method``, then the CasADi refinement.

    - ``evolution``: differential evolution over the free entries, Nelder-Mead polish;
    - ``gradient``: the multistart area ascent of :mod:`design.search.area_ascent` (the budget
      is then the number of full grades of its constraint filter);
    - ``two_stage``: differential evolution at a reduced budget (``global_budget``, default half
      the budget), then the feasible area ascent of :mod:`design.search.two_stage` from its
      best ``ascents`` feasible gains with the rest of the budget.

    Every grade goes through ``executor`` (parallel, content-keyed store).
    """
    if s.method == "gradient":
        return _gradient_structured(problem, K, s, spec, executor, refine)
    if s.method == "two_stage":
        return _two_stage_structured(problem, K, s, spec, executor, refine)
    t0 = time.perf_counter()
    entries, bounds = s.entries, s.bounds
    grades = _evolution(problem, K, s, spec, executor, entries, bounds, s.budget, polish=True)
    result = {
        "kind": "structured",
        "method": "evolution",
        "entries": [list(e) for e in entries],
        "bounds": [list(b) for b in bounds],
    }
    return _finish(problem, s, spec, executor, result, grades, entries, bounds, refine, t0)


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


def _evolution(problem, K, s, spec, executor, entries, bounds, budget, polish, min_iter=1):
    """Differential evolution (then Nelder-Mead when ``polish`` and budget >= 8); the grades."""
    settings = spec.grading_settings()
    grades: list = []
    popsize, maxiter = _de_shape(budget, len(entries), min_iter)

    def batch(xs):
        Ks = [with_entries(K, entries, x) for x in xs]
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

    de = optimize.differential_evolution(
        lambda x: batch([x])[0],
        bounds=list(bounds),
        seed=s.seed,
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
        optimize.minimize(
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


def _two_stage_structured(problem, K, s, spec, executor, refine):
    t0 = time.perf_counter()
    settings = spec.grading_settings()
    entries, bounds = s.entries, s.bounds
    g_budget = s.global_budget if s.global_budget is not None else s.budget // 2
    g_budget = max(g_budget, 2 * len(entries))  # one DE population at the least
    grades = _evolution(
        problem, K, s, spec, executor, entries, bounds, g_budget, polish=False, min_iter=0
    )
    stage1 = len(grades)
    first = choose_best(grades, "area")
    seeds = _distinct_best(grades, entries, bounds, s.ascents)
    left = max(0, s.budget - stage1)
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
    return _finish(problem, s, spec, executor, result, grades, entries, bounds, refine, t0)


def _finish(problem, s, spec, executor, result, grades, entries, bounds, refine, t0):
    """CasADi refinement of the best at its scheduled delays, then the choice."""
    settings = spec.grading_settings()
    best_so_far = min(grades, key=loss)
    if refine and s.casadi and best_so_far.schedulable:
        tau = best_so_far.schedule["tau"]
        r = refine_gain(problem, np.array(best_so_far.K), entries, bounds, tau)
        result["casadi"] = r.to_dict() | {"tau": list(tau), "from_key": best_so_far.key}
        if r.K is not None and not np.allclose(r.K, best_so_far.K):
            g = evaluate_gains(executor, problem, [r.K], settings, ["casadi refinement"])[0]
            grades.append(replace(g, casadi=True))
    best = choose_best(grades, spec.choose)
    tie = tie_break(problem, grades, spec.choose)
    if tie:
        result["tie_break"] = tie
    result.update(
        {
            "candidates": grades,
            "best": best,
            "evaluations": len(grades),
            "seconds": time.perf_counter() - t0,
        }
    )
    return result


def _gradient_structured(problem, K, s, spec, executor, refine):
    t0 = time.perf_counter()
    settings = spec.grading_settings()

    def grade_batch(Ks, labels):
        return evaluate_gains(executor, problem, Ks, settings, labels)

    r = gradient_structured_search(
        problem,
        K,
        s.entries,
        s.bounds,
        grade_batch,
        starts=s.starts,
        seed=s.seed,
        grade_budget=s.budget,
    )
    grades = r.pop("candidates")
    return _finish(problem, s, spec, executor, r, grades, s.entries, r["bounds"], refine, t0)
