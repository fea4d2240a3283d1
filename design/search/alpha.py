"""The ``alpha`` search: the seed paper's scaling of the gain, K' = alpha K, done precisely.

A grid over [alpha_min, alpha_max] (graded in parallel through the executor), then the bracket
around the best grid point is shrunk by thirds, two interior points per round, as the paper does
by hand (section III, step iii). What is best follows the design's choice rule: the weighted
objective (the stable area by default), the area alone, or the rightmost root at the operating
point (``choose = "re_sdom"``, the only rule defined for three or more delays, where there is no
exact map and so no area). Where the area or the objective ties (the whole box stable for several
alphas), the most negative Re s_dom decides (:func:`design.grading.grader.choose_best`), and the
summary's ``tie_break`` says so. Infeasible candidates rank below every feasible one by the
number of violated constraints.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number

from design.grading.grader import choose_best, evaluate_gains, tie_break
from design.grading.results import Candidate
from design.search.base import SearchBase, SearchOutcome, register, whole

__all__ = ["Alpha", "loss"]


def loss(g: Candidate, rule: str = "objective") -> float:
    """Minimised by the searches: the choice rule's value when feasible (-score, -area, or
    Re s_dom), else 1 + the number of violations (+1 when not schedulable): every feasible value
    is below every infeasible one, since a feasible operating point has Re s_dom < 0."""
    if g.feasible:
        if rule == "re_sdom":
            return float(g.scheduled_re_sdom)
        if rule == "area":
            return -(g.stable_area or 0.0)
        return -g.score
    return 1.0 + len(g.violations) + (0 if g.schedulable else 1)


def _lead(grades: list, rule: str) -> Candidate:
    """The grade leading so far: the choice rule's best feasible one (ties broken by Re s_dom),
    else the least infeasible (smallest :func:`loss`, the first of equals)."""
    best = choose_best(grades, rule)
    return best if best is not None else min(grades, key=lambda g: loss(g, rule))


@register
@dataclass(frozen=True)
class Alpha(SearchBase):
    """K' = alpha K over ``alpha_range`` (0 < min <= max <= 1): ``alpha_grid`` grid points, then
    ``refine`` rounds of bracket shrinking around the best."""

    kind = "alpha"
    alpha_range: tuple = (0.02, 1.0)
    alpha_grid: int = 20
    refine: int = 6

    def __post_init__(self):
        ar = self.alpha_range
        f = "design.search.alpha_range"
        if not isinstance(ar, (list, tuple)) or len(ar) != 2:
            raise InputError(f, ar, "must be [min, max]")
        a0, a1 = (check_number(a, f, positive=True) for a in ar)
        if a0 > a1:
            raise InputError(f, list(ar), "min is above max")
        if a1 > 1:
            raise InputError(f, list(ar), "alpha must lie in (0, 1]")
        object.__setattr__(self, "alpha_range", (a0, a1))
        object.__setattr__(
            self, "alpha_grid", whole(self.alpha_grid, "design.search.alpha_grid", 2)
        )
        object.__setattr__(self, "refine", whole(self.refine, "design.search.refine", 0))

    def check(self, problem, spec=None) -> None:
        rule = "objective" if spec is None else spec.choose
        if problem.system.m > 2 and rule != "re_sdom":
            self.needs_exact_map(problem, f"the choice rule '{rule}' (the stable area)")

    def run(self, ctx) -> SearchOutcome:
        t0 = time.perf_counter()
        problem, spec, ex = ctx.problem, ctx.spec, ctx.executor
        # alpha is read as in the problem file, K' = alpha K0, when the nominal is the given
        # gain; a designed nominal gain is scaled itself
        K = problem.K0 if ctx.nominal.method == "given" else ctx.K
        settings = ctx.settings
        rule = spec.choose

        def batch(alphas, digits):
            gs = evaluate_gains(
                ex,
                problem,
                [a * K for a in alphas],
                settings,
                [f"alpha={a:.{digits}g}" for a in alphas],
            )
            return [replace(g, alpha=float(a)) for g, a in zip(gs, alphas)]

        a0, a1 = self.alpha_range
        grid = np.linspace(a0, a1, self.alpha_grid)
        grades = batch(grid, 4)
        # the bracket is centred on the grade the choice rule leads with (its tie-break on
        # Re s_dom included: a saturated area must not pull the refinement to alpha_min)
        lead = _lead(grades, rule)
        i = next(k for k, g in enumerate(grades) if g is lead)
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        best_a = grid[i]
        for _ in range(self.refine):
            if hi - lo <= 1e-4 * max(1.0, hi):
                break
            pts = [lo + (hi - lo) / 3, lo + 2 * (hi - lo) / 3]
            grades += batch(pts, 5)
            best_a = _lead(grades, rule).alpha
            # Keep the third that holds the best point seen (the objective is not unimodal).
            if best_a <= pts[0]:
                hi = pts[1]
            elif best_a >= pts[1]:
                lo = pts[0]
            else:
                lo, hi = pts
        grades = [replace(g, provenance={"mode": self.kind, "alpha": g.alpha}) for g in grades]
        best = choose_best(grades, rule)
        tie = tie_break(problem, grades, rule)
        return SearchOutcome(
            candidates=grades,
            best=best,
            summary={
                "kind": self.kind,
                "best_alpha": None if best is None else best.alpha,
                "evaluations": len(grades),
                "seconds": time.perf_counter() - t0,
                **({"tie_break": tie} if tie else {}),
            },
            evaluations=len(grades),
        )
