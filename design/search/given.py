"""The ``given`` search: no search at all, the gain in use graded as it is.

The problem's gain (alpha K, or the nominal design's) is mapped, scheduled from the inherent
delays and graded like any candidate; it is the baseline every other search is measured
against. Problem files name it ``kind = "given"`` (or ``"none"``, the default).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from design.grading.grader import choose_best
from design.grading.grader import evaluate_gains
from design.search.base import SearchBase, SearchOutcome, register

__all__ = ["Given"]


@register("none")
@dataclass(frozen=True)
class Given(SearchBase):
    """Candidate the gain in use, scheduled from the inherent delays; no settings."""

    kind = "given"

    def run(self, ctx) -> SearchOutcome:
        t0 = time.perf_counter()
        g = evaluate_gains(ctx.executor, ctx.problem, [ctx.K], ctx.settings, [ctx.nominal.method])[
            0
        ]
        g = replace(g, provenance={"mode": self.kind, "nominal": ctx.nominal.method})
        return SearchOutcome(
            candidates=[g],
            best=choose_best([g], ctx.spec.choose),
            summary={"kind": "none", "evaluations": 1, "seconds": time.perf_counter() - t0},
            evaluations=1,
        )
