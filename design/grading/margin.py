"""The delay margin of a gain at an operating point, for grading and for the searches.

The mathematics is :func:`ctcr.margin.delay_margin` (the half-width of the largest stable
max-norm box of the delay plane about the point, clipped at delay 0, exact from the CTCR
curves, with its gradient). This module supplies what the design layer needs around it: the
reach of the look-up (the whole analysis box seen from the point), the gradient in the free
entries of K (the closed-loop matrices are affine in K: their derivatives are exact unit
perturbations), and the margin as a constraint of a descent (:class:`MarginTerms`: the
linearised pieces the epigraph NLP holds, the exact value a step is accepted on, the l1 penalty
of a floor that is missed).
"""

from __future__ import annotations

import numpy as np

from ctcr.errors import ConsistencyError, InputError
from ctcr.margin import DelayMargin, delay_margin

__all__ = [
    "MARGIN_PRICE",
    "MarginTerms",
    "check_margin_problem",
    "default_reach",
    "gain_margin",
    "gain_params",
]

#: Crossing points up to this much (relative) beyond the nearest are linearised too: a step
#: inside the trust region can bring a second-nearest crossing point nearer than the first.
KEEP = 0.25
#: The price of a missed margin floor, per unit of its relative shortfall, in units of
#: 1 + |alpha| (as the tracking bounds' TRACKING_PRICE in design.search.epigraph: a shortfall of
#: 1 % costs 0.1 (1 + |alpha|), far above any trade-off slope, so the penalty is exact).
MARGIN_PRICE = 10.0
#: A floor counts as met when the exact margin is at most this (relative) below it: IPOPT's
#: constraint tolerance on the linearised floor is 1e-10, the margin is polished to ~1e-12.
FEASIBLE_TOL = 1e-8


def check_margin_problem(problem, field: str) -> None:
    """InputError naming ``field`` unless the delay margin applies to ``problem`` (one or two
    delays: the CTCR map is exact for those)."""
    m = len(problem.box[0])
    if m not in (1, 2):
        raise InputError(
            field, m, f"the delay margin is exact for one or two delays only; the problem has {m}"
        )


def default_reach(problem, tau) -> float:
    """How far from ``tau`` crossing points are looked for: far enough that the whole analysis
    box lies within reach (max-norm), so a margin up to the box's size is exact."""
    lo, hi = (np.asarray(b, float) for b in problem.box)
    t = np.asarray(tau, float)
    return float(max(np.max(hi - t), np.max(t - lo), 1e-3))


def gain_params(problem, K, entries) -> list:
    """d(A0, A_k)/dk_e of the closed loop for each free entry: exact unit perturbations (the
    closed-loop matrices are affine in K)."""
    K = np.asarray(K, float)
    base = problem.with_gain(K, 1.0).system
    out = []
    for i, j in entries:
        E = np.zeros_like(K)
        E[i, j] = 1.0
        s = problem.with_gain(K + E, 1.0).system
        out.append((s.A0 - base.A0, [a - b for a, b in zip(s.A, base.A)]))
    return out


def gain_margin(problem, K, tau, entries=(), reach=None, keep: float = 0.0) -> DelayMargin:
    """The delay margin of gain ``K`` at ``tau``, with its gradient in ``entries`` when given
    (crossing points within ``keep`` (relative) of the nearest are kept as pieces too)."""
    system = problem.with_gain(np.asarray(K, float), 1.0).system
    R = default_reach(problem, tau) if reach is None else reach
    params = gain_params(problem, K, entries) if entries else ()
    return delay_margin(system, tau, reach=R, params=params, tie=keep)


class MarginTerms:
    """The delay margin in a descent at ``points``: either a floor (``floor`` seconds at every
    point) or the objective (``maximise``: the smallest margin over the points).

    Each round the NLP holds the linearised pieces ``r_c + g_c . (k - k0)`` of every point
    (:meth:`pieces`); a step is accepted on the exact margin (:meth:`value`)."""

    def __init__(self, problem, entries, points, floor=None, maximise=False, reach=None):
        self.problem, self.entries = problem, tuple(entries)
        self.points = [tuple(float(x) for x in t) for t in points]
        self.floor = None if floor is None else float(floor)
        self.maximise = bool(maximise)
        self.reach = [default_reach(problem, t) if reach is None else reach for t in self.points]
        self._memo: dict = {}

    def margins(self, K) -> list:
        key = np.asarray(K, float).tobytes()
        if key not in self._memo:
            if len(self._memo) > 8:
                self._memo.clear()
            self._memo[key] = [
                gain_margin(self.problem, K, t, self.entries, R, KEEP)
                for t, R in zip(self.points, self.reach)
            ]
        return self._memo[key]

    def value(self, K) -> float:
        """The smallest exact margin over the points (s); 0 for a gain whose exact map cannot
        be traced (a trial step there claims no margin: it is not taken for one)."""
        try:
            return min(m.value for m in self.margins(K))
        except ConsistencyError:
            return 0.0

    def shortfall(self, K) -> float:
        """Relative shortfall of the floor, max(0, 1 - r / floor - FEASIBLE_TOL) (0 without a
        floor)."""
        if self.floor is None:
            return 0.0
        return max(0.0, 1.0 - self.value(K) / self.floor - FEASIBLE_TOL)

    def feasible(self, K) -> bool:
        return self.shortfall(K) == 0.0

    def pieces(self, K) -> list:
        """(r_c, g_c) of every crossing point kept, at every point; a capped or unstable
        point gives its value with a zero gradient (the margin does not move locally)."""
        out = []
        try:
            ms = self.margins(K)
        except ConsistencyError:  # no exact map of this gain: no margin, no direction
            return [(0.0, np.zeros(len(self.entries)))]
        for m in ms:
            ps = [p for p in m.pieces if p.gradient is not None and np.all(np.isfinite(p.gradient))]
            if not ps:
                out.append((m.value, np.zeros(len(self.entries))))
            out += [(p.distance, np.asarray(p.gradient, float)) for p in ps]
        return out
