"""Speed against tracking: the Pareto front of Re s_dom and the twin's RMS cart error.

At a fixed operating point the decay rate and the tracking error pull against each other: the
gain that pushes the rightmost roots furthest left need not track the references best. The front
is traced by constrained searches (the epsilon-constraint idea in its trust-ball form): for a
sweep of radii r,

    min_k  max Re s(k)   s.t.  ||(k - k0) / w|| <= r,   lo <= k <= hi,

solved by the certified epigraph descent of :mod:`.epigraph` with the ball as an extra
constraint, by continuation in r (each solve starts from the previous optimum, which is
feasible for the larger ball). Every solution is run on the twin at the point; the
non-dominated set of (Re s_dom, RMS x) is the front. Extra gains (for instance the multistart
optima of the abscissa mode) may be added as candidates; the best Re s_dom that meets a tracking
bound is stated with the gain that achieves it.

References
----------
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10; J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3), 2005.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from design.search.abscissa import default_bounds
from design.search.epigraph import _start_roots, descend
from design.grading.verify import json_safe

__all__ = ["ParetoResult", "non_dominated", "pareto_front"]


def non_dominated(xy) -> list:
    """Indices of the points not dominated in (x, y), both minimised."""
    xy = np.asarray(xy, float)
    out = []
    for i, (x, y) in enumerate(xy):
        dom = np.any((xy[:, 0] <= x) & (xy[:, 1] <= y) & ((xy[:, 0] < x) | (xy[:, 1] < y)))
        if not dom:
            out.append(i)
    return sorted(out, key=lambda i: xy[i, 0])


@dataclass(frozen=True)
class ParetoResult:
    """Candidates, the non-dominated front and the best Re s_dom meeting the bound."""

    tau: tuple
    candidates: tuple  # dicts: source, radius, K, re_sdom, rms_x_m, rms_theta_rad, ...
    front: tuple  # indices into candidates, by increasing Re s_dom
    bound_x: float | None
    best_meeting: int | None  # index of the best Re s_dom with rms_x <= bound_x
    seconds: float

    def to_dict(self) -> dict:
        nulls: list = []
        out = json_safe(
            {
                "tau": list(self.tau),
                "candidates": list(self.candidates),
                "front": list(self.front),
                "bound_x_m": self.bound_x,
                "best_meeting": self.best_meeting,
                "seconds": self.seconds,
            },
            "",
            nulls,
        )
        out["nulls"] = nulls
        if self.best_meeting is None:
            out["best_meeting_reason"] = "no candidate meets the tracking bound"
        return out


def _twin(problem, K, tau, duration):
    from design.twin import simulate

    r = simulate(problem, K, at=tuple(tau), scenario="tracking", duration=duration)
    if r.tracking is None:
        return {"twin": r.status, "rms_x_m": None, "rms_theta_rad": None}
    return {
        "twin": r.status,
        "rms_x_m": r.tracking.rms["x"],
        "rms_theta_rad": r.tracking.rms["theta"],
    }


def pareto_front(
    problem,
    K,
    entries,
    tau,
    radii=(0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.8),
    *,
    bounds=None,
    spread: float = 2.0,
    extra=(),
    bound_x: float | None = None,
    twin_duration: float = 6.0,
) -> ParetoResult:
    """Trace the front at ``tau`` (see the module docstring).

    Parameters
    ----------
    radii : sequence of float
        Radii of the trust ball in units of the bound half-widths ``w``.
    bounds : list of (lo, hi), optional
        Default: :func:`design.search.abscissa.default_bounds` with ``spread``.
    extra : sequence of tuple
        Further gains to grade and include, ``(label, K)`` or ``(label, K, roots)`` with a
        :class:`ctcr.roots.RootsResult` (they need not satisfy any ball); the roots, when
        given, seed the certification (needed at nearly tied rightmost roots).
    bound_x : float, optional
        The RMS cart-error bound (m) to mark and to meet.
    """
    t0 = time.perf_counter()
    K = np.asarray(K, float)
    entries = tuple(tuple(e) for e in entries)
    if bounds:
        lo, hi = (np.array(v, float) for v in zip(*bounds))
        w = np.maximum(0.5 * (hi - lo), 1e-12)
    else:
        lo, hi, w = default_bounds(K, entries, spread)
    k0 = np.array([K[i, j] for i, j in entries])
    tau = tuple(float(t) for t in tau)
    cands = []
    r0 = _start_roots(problem, K, tau, 8)
    cands.append(
        {
            "source": "start",
            "radius": 0.0,
            "K": K.tolist(),
            "re_sdom": float(r0.dominant.real),
            "certified": bool(r0.certified),
            **_twin(problem, K, tau, twin_duration),
        }
    )
    cur, cur_roots = K, r0
    for rad in sorted(radii):
        d = descend(
            problem,
            cur,
            entries,
            [tau],
            lo,
            hi,
            w,
            ball=(k0, w, float(rad)),
            start_roots=[cur_roots],
        )
        kd = np.array([d.K[i, j] for i, j in entries])
        cands.append(
            {
                "source": "ball",
                "radius": float(rad),
                "K": d.K.tolist(),
                "re_sdom": d.value,
                "certified": d.certified,
                "distance": float(np.linalg.norm((kd - k0) / w)),
                "evaluations": d.evaluations,
                **_twin(problem, d.K, tau, twin_duration),
            }
        )
        cur, cur_roots = d.K, d.roots[0]
    for item in extra:
        label, Ke = item[0], np.asarray(item[1], float)
        hint = item[2] if len(item) > 2 else None
        re = _start_roots(problem, Ke, tau, 8, hint)
        cands.append(
            {
                "source": str(label),
                "radius": None,
                "K": Ke.tolist(),
                "re_sdom": float(re.dominant.real),
                "certified": bool(re.certified),
                **_twin(problem, Ke, tau, twin_duration),
            }
        )
    ok = [
        i
        for i, c in enumerate(cands)
        if c["certified"] and c["rms_x_m"] is not None and c["re_sdom"] < 0
    ]
    front = (
        [ok[j] for j in non_dominated([(cands[i]["re_sdom"], cands[i]["rms_x_m"]) for i in ok])]
        if ok
        else []
    )
    best = None
    if bound_x is not None:
        meet = [i for i in ok if cands[i]["rms_x_m"] <= bound_x]
        best = min(meet, key=lambda i: cands[i]["re_sdom"]) if meet else None
    return ParetoResult(tau, tuple(cands), tuple(front), bound_x, best, time.perf_counter() - t0)
