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
from dataclasses import dataclass, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number

from design.grading.results import DesignStatus
from design.grading.verify import json_safe
from design.search.abscissa import margin_options, resolve_points
from design.grading.grader import evaluate_gains
from design.grading.margin import check_margin_problem
from design.search.base import SearchBase, SearchOutcome, check_objective, register, whole
from design.search.margin_front import margin_sweep, non_dominated_pairs
from design.search.epigraph import descend, initial_roots
from design.search.structure import (
    DEFAULT_SPREAD,
    GainStructure,
    check_entries,
    normalise_structure,
)
from design.grading.tracking import imposable, tracking_setup
from design.twin import simulate

__all__ = ["Front", "ParetoResult", "ball_sweep", "non_dominated", "pareto_front"]

#: What a front trades speed against.
AGAINST = ("tracking", "delay_margin")

#: The trust-ball radii of a front, in units of the box half-widths.
RADII = (0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.8)


def non_dominated(xy) -> list:
    """Indices of the points not dominated in (x, y), both minimised."""
    xy = np.asarray(xy, float)
    out = []
    for i, (x, y) in enumerate(xy):
        dom = np.any((xy[:, 0] <= x) & (xy[:, 1] <= y) & ((xy[:, 0] < x) | (xy[:, 1] < y)))
        if not dom:
            out.append(i)
    return sorted(out, key=lambda i: xy[i, 0])


def front_of(points) -> list:
    """Indices of the non-dominated entries of ``points``, a list of (x, y) or None (left off)."""
    ok = [i for i, p in enumerate(points) if p is not None]
    return [ok[j] for j in non_dominated([points[i] for i in ok])] if ok else []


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
    r = simulate(problem, K, at=tuple(tau), scenario="tracking", duration=duration)
    if r.tracking is None:
        return {"twin": r.status, "rms_x_m": None, "rms_theta_rad": None}
    return {
        "twin": r.status,
        "rms_x_m": r.tracking.rms["x"],
        "rms_theta_rad": r.tracking.rms["theta"],
    }


def _graded(source, radius, K, roots) -> dict:
    """The record of a front candidate graded by its certified ``roots`` alone."""
    return {
        "source": source,
        "radius": radius,
        "K": K.tolist(),
        "re_sdom": float(roots.dominant.real),
        "certified": bool(roots.certified),
    }


def ball_sweep(problem, K, st: GainStructure, tau, radii, margin=None):
    """The certified descents of the trust-ball sweep at ``tau`` (module docstring), by
    continuation in the radius: one plain-data record per radius plus the start, each with its
    certified roots under ``"_roots"``. ``margin``: a delay-margin floor every descent imposes
    (:func:`design.search.abscissa.margin_options`), or None."""
    K = np.asarray(K, float)
    k0 = st.values(K)
    tau = tuple(float(t) for t in tau)
    r0 = initial_roots(problem, K, tau, 8)
    out = [_graded("start", 0.0, K, r0) | {"_roots": r0}]
    cur, cur_roots = K, r0
    for rad in sorted(radii):
        d = descend(
            problem,
            cur,
            st.entries,
            [tau],
            st.lo,
            st.hi,
            st.w,
            ball=(k0, st.w, float(rad)),
            start_roots=[cur_roots],
            margin=margin,
        )
        out.append(
            {
                "source": "ball",
                "radius": float(rad),
                "K": d.K.tolist(),
                "re_sdom": d.value,
                "certified": d.certified,
                "distance": float(np.linalg.norm((st.values(d.K) - k0) / st.w)),
                "evaluations": d.evaluations,
                "_roots": d.roots[0],
            }
        )
        cur, cur_roots = d.K, d.roots[0]
    return out


#: Each floor of the tracking sweep is this fraction of the previous one (ten points span a
#: factor 0.75^9 ~ 0.075 of the speed optimum's error).
TRACKING_RATIO = 0.75


def tracking_sweep(
    problem, K, st: GainStructure, tau, state: str, points: int, duration: float, margin=None
):
    """The epsilon-constraint sweep of speed against tracking at ``tau`` where the tracking
    error can be imposed (:func:`design.grading.tracking.imposable`): the speed optimum, then
    descents of Re s_dom under an RMS bound on ``state``'s steady-state error (exact from the
    loop's frequency response, :mod:`design.grading.tracking`) lowered by
    :data:`TRACKING_RATIO` each time, each started from the previous optimum, until ``points``
    records or a bound that cannot be met. Plain-data records like :func:`ball_sweep`'s (with
    ``bound`` in place of ``radius``), their certified roots under ``"_roots"``; ``margin`` a
    delay-margin floor every descent imposes, or None."""
    tau = tuple(float(t) for t in tau)
    box = (st.entries, [tau], st.lo, st.hi, st.w)
    setup = tracking_setup(problem, tau, duration, "sampled")
    d = descend(problem, K, *box, margin=margin)
    rms = setup.model(d.K, st.entries).measures()["rms"][state]
    out = [
        {
            "source": "speed optimum",
            "radius": None,
            "bound": None,
            "K": d.K.tolist(),
            "re_sdom": d.value,
            "certified": d.certified,
            "rms_response": rms,
            "_roots": d.roots[0],
        }
    ]
    b = rms
    while len(out) < points:
        b *= TRACKING_RATIO
        d = descend(
            problem,
            d.K,
            *box,
            tracking={"bounds": {f"rms.{state}": b}, "duration": duration, "loop": "sampled"},
            start_roots=list(d.roots),
            margin=margin,
        )
        got = setup.model(d.K, st.entries).measures()["rms"][state]
        out.append(
            {
                "source": "tracking bound",
                "radius": None,
                "bound": b,
                "K": d.K.tolist(),
                "re_sdom": d.value,
                "certified": d.certified,
                "rms_response": got,
                "_roots": d.roots[0],
            }
        )
        if not d.tracking_feasible:
            break  # tighter bounds cannot be met from here
    return out


def pareto_front(
    problem,
    K,
    entries,
    tau,
    radii=RADII,
    *,
    bounds=None,
    spread: float = DEFAULT_SPREAD,
    extra=(),
    bound_x: float | None = None,
    twin_duration: float = 6.0,
) -> ParetoResult:
    """Trace the front of the cart-pendulum at ``tau`` against the twin's RMS cart error (the
    paper's speed-against-tracking trade-off; see the module docstring).

    Parameters
    ----------
    radii : sequence of float
        Radii of the trust ball in units of the bound half-widths ``w``.
    bounds : list of (lo, hi), optional
        Default: the box of :mod:`design.search.structure` with ``spread``.
    extra : sequence of tuple
        Further gains to grade and include, ``(label, K)`` or ``(label, K, roots)`` with a
        :class:`ctcr.roots.RootsResult` (they need not satisfy any ball); the roots, when
        given, seed the certification (needed at nearly tied rightmost roots).
    bound_x : float, optional
        The RMS cart-error bound (m) to mark and to meet.
    """
    t0 = time.perf_counter()
    K = np.asarray(K, float)
    st = GainStructure.resolve(K, entries, bounds or (), spread)
    tau = tuple(float(t) for t in tau)
    cands = []
    for c in ball_sweep(problem, K, st, tau, radii):
        c.pop("_roots")
        cands.append(c | _twin(problem, np.array(c["K"]), tau, twin_duration))
    for item in extra:
        label, Ke = item[0], np.asarray(item[1], float)
        hint = item[2] if len(item) > 2 else None
        roots = initial_roots(problem, Ke, tau, 8, hint)
        cands.append(_graded(str(label), None, Ke, roots) | _twin(problem, Ke, tau, twin_duration))
    pts = [
        (c["re_sdom"], c["rms_x_m"])
        if c["certified"] and c["rms_x_m"] is not None and c["re_sdom"] < 0
        else None
        for c in cands
    ]
    front = front_of(pts)
    best = None
    if bound_x is not None:
        meet = [i for i, p in enumerate(pts) if p is not None and p[1] <= bound_x]
        best = min(meet, key=lambda i: cands[i]["re_sdom"]) if meet else None
    return ParetoResult(tau, tuple(cands), tuple(front), bound_x, best, time.perf_counter() - t0)


@register
@dataclass(frozen=True)
class Front(SearchBase):
    """The trade-off of speed (Re s_dom at ``point``) against tracking (the RMS error of
    ``state``) at a fixed operating point. Where the tracking error is the loop's frequency
    response (:func:`design.grading.tracking.imposable`) and no ``radii`` are given, by the
    epsilon-constraint method (:func:`tracking_sweep`: ``points`` descents under RMS bounds
    lowered step by step from the speed optimum's); elsewhere (the cart-pendulum), or with
    ``radii``, by a sweep of trust balls of ``radii`` (default :data:`RADII`, in units of the box
    half-widths) around the start gain over the free ``entries``, each solved by certified
    descent; every solution is graded as a candidate at the point, the non-dominated ones form
    the front, and the best is the fastest feasible one (every constraint met).

    ``point`` is a name of ``analysis.points`` or a delay vector (default the inherent delays);
    ``state`` a state name (default: the first state with a tracking bound, else the first
    state).

    With ``against = "delay_margin"`` the trade-off is speed against the delay margin at the
    point, traced by the epsilon-constraint sweep of :mod:`design.search.margin_front` with
    ``points`` floors (at least ten non-dominated points wherever the trade-off allows); the
    summary's ``front`` then lists the non-dominated candidates themselves. ``objective`` is
    the criterion optimised under the swept bound: ``"abscissa"`` (Re s_dom), the only one a
    front takes."""

    kind = "front"
    entries: tuple = ()
    bounds: tuple = ()
    spread: float = DEFAULT_SPREAD
    point: str | tuple | None = None
    radii: tuple | None = None
    state: str | None = None
    against: str = "tracking"
    points: int = 10
    objective: str = "abscissa"

    def __post_init__(self):
        if self.against not in AGAINST:
            raise InputError(
                "design.search.against", self.against, "must be " + " or ".join(AGAINST)
            )
        object.__setattr__(self, "points", whole(self.points, "design.search.points", 2))
        check_objective(self.objective, ("abscissa",), "front")
        r = self.radii
        if r is not None and (not isinstance(r, (list, tuple)) or not r):
            raise InputError("design.search.radii", r, "must list positive radii")
        if r is not None:
            object.__setattr__(
                self,
                "radii",
                tuple(check_number(x, "design.search.radii", positive=True) for x in r),
            )
        if self.state is not None and not isinstance(self.state, str):
            raise InputError("design.search.state", self.state, "must be a state name")
        if self.point is not None and not isinstance(self.point, str):
            if not isinstance(self.point, (list, tuple)):
                raise InputError(
                    "design.search.point", self.point, "must be a point name or a delay per line"
                )
            object.__setattr__(self, "point", tuple(self.point))
        normalise_structure(self)

    def check(self, problem, spec=None) -> None:
        check_entries(self, problem)
        if self.against == "delay_margin":
            check_margin_problem(problem, "design.search.against")
        resolve_points(() if self.point is None else (self.point,), problem)
        if self.state is not None and self.state not in problem.state_names:
            raise InputError(
                "design.search.state",
                self.state,
                "unknown state; known: " + ", ".join(problem.state_names),
            )

    def tracked_state(self, problem, spec) -> str:
        if self.state is not None:
            return self.state
        for name in spec.constraints.get("tracking_rms") or {}:
            return name
        if "tracking_rms_x" in spec.constraints:
            return "x"
        return problem.state_names[0]

    def run(self, ctx) -> SearchOutcome:
        t0 = time.perf_counter()
        problem, spec = ctx.problem, ctx.spec
        ((name, tau),) = resolve_points(() if self.point is None else (self.point,), problem)
        st = GainStructure.resolve(ctx.K, self.entries, self.bounds, self.spread)
        if self.against == "delay_margin":
            return self._margin_front(ctx, name, tau, st, t0)
        state = self.tracked_state(problem, spec)
        # a delay-margin floor of the constraints is imposed in every descent of the sweep
        mopts = margin_options(problem, "abscissa", spec.constraints)
        if self.radii is None and imposable(problem) == "":
            # the tracking error is the loop's frequency response: an epsilon-constraint sweep
            sweep = tracking_sweep(
                problem, ctx.K, st, tau, state, self.points, spec.twin_duration, mopts
            )
        else:  # the twin's error is not the linear loop's (cart-pendulum): trust balls
            sweep = ball_sweep(problem, ctx.K, st, tau, self.radii or RADII, mopts)
        # the tracking error of ``state`` is measured on every member (a bound is imposed only
        # where the design's constraints set one)
        settings = dict(ctx.settings, measures={"tracking_rms": [state]})
        cands = evaluate_gains(
            ctx.executor,
            problem,
            [np.array(c["K"]) for c in sweep],
            settings,
            [
                f"front, {c['source']}"
                + (f" r={c['radius']:.3g}" if c["radius"] is not None else "")
                + (f" rms <= {c['bound']:.4g}" if c.get("bound") is not None else "")
                for c in sweep
            ],
            tau,
        )
        cands = [
            replace(
                g,
                provenance={
                    "mode": self.kind,
                    "radius": c["radius"],
                    "bound": c.get("bound"),
                    "point": name,
                    "descent_value": c["re_sdom"],
                },
            )
            for g, c in zip(cands, sweep)
        ]
        rms = [_rms_of(g, state) for g in cands]
        front = front_of(
            [
                (g.scheduled_re_sdom, r)
                if g.schedulable
                and g.scheduled_re_sdom is not None
                and r is not None
                and g.status.group != "unverified"
                else None
                for g, r in zip(cands, rms)
            ]
        )
        feas = [g for g in cands if g.feasible]
        best = min(feas, key=lambda g: g.scheduled_re_sdom) if feas else None
        status = DesignStatus.OK
        if best is None:
            status = DesignStatus.NO_FEASIBLE_CANDIDATE
            if not any(g.schedulable for g in cands):
                status = DesignStatus.NO_STABILISING_GAIN
        summary = {
            "kind": self.kind,
            "point": {"name": name, "tau": list(tau)},
            "state": state,
            **st.to_dict(),
            "members": [
                {
                    "label": g.label,
                    "radius": g.provenance["radius"],
                    "re_sdom": g.scheduled_re_sdom,
                    f"rms_{state}": rms[i],
                    "feasible": g.feasible,
                    "on_front": i in front,
                }
                for i, g in enumerate(cands)
            ],
            "front": front,
            "evaluations": len(cands),
            "seconds": time.perf_counter() - t0,
        }
        return SearchOutcome(
            candidates=cands, best=best, summary=summary, evaluations=len(cands), status=status
        )

    def _margin_front(self, ctx, name, tau, st, t0) -> SearchOutcome:
        """Speed against delay margin at ``tau`` (:mod:`design.search.margin_front`): every
        sweep point graded as a candidate at the point; the non-dominated certified ones
        (Re s_dom, -margin) are the front."""
        problem = ctx.problem
        sweep = margin_sweep(problem, ctx.K, st, tau, self.points)
        cands = evaluate_gains(
            ctx.executor,
            problem,
            [np.array(c["K"]) for c in sweep],
            ctx.settings,
            [
                f"front, {c['source']}" + (f" r >= {c['floor']:.4g} s" if c["floor"] else "")
                for c in sweep
            ],
            tau,
        )
        cands = [
            replace(
                g,
                provenance={
                    "mode": self.kind,
                    "against": self.against,
                    "point": name,
                    "floor": c["floor"],
                    "descent_value": c["re_sdom"],
                    "delay_margin": c["delay_margin"],
                    "margin_capped": c["margin_capped"],
                },
            )
            for g, c in zip(cands, sweep)
        ]
        ok = [
            i
            for i, (g, c) in enumerate(zip(cands, sweep))
            if c["certified"]
            and g.schedulable
            and g.scheduled_re_sdom is not None
            and g.status.group != "unverified"
        ]
        nd = non_dominated_pairs(
            [(cands[i].scheduled_re_sdom, -sweep[i]["delay_margin"]) for i in ok]
        )
        front = [ok[j] for j in nd]
        feas = [g for g in cands if g.feasible]
        best = min(feas, key=lambda g: g.scheduled_re_sdom) if feas else None
        status = DesignStatus.OK
        if best is None:
            status = DesignStatus.NO_FEASIBLE_CANDIDATE
            if not any(g.schedulable for g in cands):
                status = DesignStatus.NO_STABILISING_GAIN
        members = [
            {
                "index": i,
                "label": g.label,
                "floor": c["floor"],
                "K": c["K"],
                "re_sdom": g.scheduled_re_sdom,
                "delay_margin": c["delay_margin"],
                "margin_capped": c["margin_capped"],
                "nearest_crossing": c["nearest_crossing"],
                "certified": c["certified"],
                "feasible": g.feasible,
                "on_front": i in front,
            }
            for i, (g, c) in enumerate(zip(cands, sweep))
        ]
        summary = {
            "kind": self.kind,
            "against": self.against,
            "objective": self.objective,
            "point": {"name": name, "tau": list(tau)},
            **st.to_dict(),
            "members": members,
            "front": [members[i] for i in front],
            "method": "epsilon-constraint sweep of the delay-margin floor, Re s_dom minimised "
            "under each by certified descent, warm-started (design.search.margin_front)",
            "evaluations": len(cands),
            "seconds": time.perf_counter() - t0,
        }
        return SearchOutcome(
            candidates=cands, best=best, summary=summary, evaluations=len(cands), status=status
        )


def _rms_of(g, state):
    """The RMS tracking error of ``state`` of candidate ``g`` (None when not run)."""
    tr = (g.performance or {}).get("tracking") or {}
    return (tr.get("rms") or {}).get(state)
