"""The local refinement of a structured gain at its scheduled delays (the area search's last step).

The best gain of an area search is refined at its operating point by the certified epigraph
descent of :mod:`design.search.epigraph` (the same NLP over the tracked rightmost roots and
their null vectors that the abscissa mode solves, with IPOPT through CasADi, every step
confirmed by the certified root engine) inside a trust region of ``trust`` box widths around the
gain. The refined gain is then re-graded like any candidate, with a fresh CTCR map.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from design.search.epigraph import descend
from design.search.structure import GainStructure

__all__ = ["RefineResult", "refine_gain"]


@dataclass(frozen=True)
class RefineResult:
    K: np.ndarray
    re_sdom_before: float
    re_sdom_after: float
    status: str  # the descent's: converged | trust region collapsed | rounds exhausted
    rounds: int
    tracked: int
    verified: bool  # the certified engine confirms the value reached

    def to_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)} | {"K": self.K.tolist()}


def refine_gain(
    problem,
    K0,
    entries,
    bounds,
    tau,
    trust: float = 0.1,
    track: int = 2,
    rounds: int = 8,
) -> RefineResult:
    """Minimise the rightmost root at ``tau`` over the free ``entries`` of K within ``bounds``,
    from ``K0``, in steps of at most ``trust`` box widths (see the module docstring)."""
    st = GainStructure.resolve(K0, entries, bounds)
    # the descent's trust region is in units of the half-widths w: one box width is 2 w
    d = descend(
        problem,
        np.asarray(K0, float),
        st.entries,
        [tuple(float(t) for t in tau)],
        st.lo,
        st.hi,
        st.w,
        track=track,
        trust=2.0 * trust,
        rounds=rounds,
    )
    return RefineResult(
        d.K, d.start_value, d.value, d.status, d.rounds, d.tracked, bool(d.certified)
    )
