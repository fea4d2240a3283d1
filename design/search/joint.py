"""The ``joint`` design mode: the gain and the scheduled delays together.

(About 430 lines, above the project's usual 400: its three routes share the start, the
grading at their ends and the tracking re-check, kept with the routes.)

Three routes from the same start gain K0 and inherent delays tau_0, each ending at an operating
point on the sample grid (tau = tau_0 + k Ts, never shorter than tau_0) that keeps the
whole-sample margin inside a pocket of the exact CTCR map of its gain (Olgac, Ergenc & Sipahi
2005, delay scheduling):

- ``schedule``: keep K0, schedule the delays (the workbench's original answer);
- ``retune``: minimise Re s_dom at tau_0 over the free entries (multistart, :mod:`.abscissa`),
  then schedule that gain;
- ``alternate``: from the retuned gain, re-tune at the scheduled point, map and reschedule,
  until the operating point repeats or stops improving (block coordinate descent on
  (K, tau); every iterate is a complete, verified design).

Every route's end is graded as a candidate at its operating point (the CTCR map, the margin, the
certified roots, the twin and the constraints, :func:`design.grading.grader.grade`); the best
is the feasible one of lowest certified Re s_dom.

Tracking bounds are imposed in every re-tuning, at the point it tunes at, from the loop's
frequency response (as in :mod:`.abscissa`); the best route's gain is then re-checked on the twin
at its scheduled point, and where the twin misses a bound the bounds are tightened by its ratio
and the routes re-run (:func:`design.grading.tracking.recheck`; rounds in the provenance). The
schedule route keeps the start gain, so only the scheduled delays shape its tracking.

References
----------
N. Olgac, A. F. Ergenc, R. Sipahi, J. Vibration and Control 11, 2005 (delay scheduling).
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots

from design.grading.certify import augmented_roots, certified_abscissa, polish_bordered
from design.grading.results import DesignStatus
from design.grading.verify import json_safe
from design.scheduling.regions import map_regions
from design.scheduling.schedule import schedule_delays
from design.grading.tracking import mark_imposed, recheck, tracking_model, tracking_options
from design.search.abscissa import best_descent, run_descents, tracking_provenance
from design.grading.grader import evaluate_gains
from design.search.base import SearchBase, SearchOutcome, register, whole
from design.search.epigraph import descend
from design.search.robust import certify_robust, resolve_models
from design.search.structure import (
    DEFAULT_SPREAD,
    GainStructure,
    check_entries,
    normalise_structure,
)

__all__ = ["Joint", "JointResult", "joint_routes", "schedule_route"]


@dataclass(frozen=True)
class JointResult:
    """All routes with their operating points and the winner (the feasible route of lowest
    certified Re s_dom; "" when none is feasible)."""

    routes: tuple  # dicts: route, K, tau, samples_added, re_sdom, area, ...
    winner: str
    retune: dict  # the multistart re-tuning at the inherent delays: K, re_sdom, starts, ...
    seconds: float
    status: str
    # the per-start descents behind ``retune`` (with their certified roots; not JSON)
    runs: tuple = field(default=(), repr=False)

    def to_dict(self) -> dict:
        nulls: list = []
        out = json_safe(
            {
                "kind": "joint",
                "status": self.status,
                "winner": self.winner,
                "routes": list(self.routes),
                "retune": self.retune,
                "seconds": self.seconds,
            },
            "",
            nulls,
        )
        out["nulls"] = nulls
        return out


def _roots_at(problem, K, hint=None):
    """``tau -> RootsResult``: the engine at a fixed discretisation size, certified by its count,
    with ``hint``'s roots merged in (bordered Newton) where the count disagrees (near ties)."""
    system = problem.with_gain(K, 1.0).system
    # One discretisation size for every point: the one at which the engine's rightmost roots
    # stop moving at the box's far corner (largest delays: the hardest to resolve), as the
    # schedule does; certification is the count's business, so no growth to the cap near ties.
    far = tuple(float(x) for x in problem.box[1])
    N = rightmost_roots(system, far, count=4, certify=False).N or None
    if hint is not None and hint.N and N:
        N = max(N, int(hint.N))

    def at(tau):
        r = rightmost_roots(system, tau, count=8, N=N)
        if not r.certified and hint is not None:
            r = augmented_roots(problem, K, tau, r, hint.roots)
        if not r.certified:
            r = certified_abscissa(problem, K, tau, 8, N, thorough=False)
        return r

    def quick(tau):
        """Re s_dom for the lattice search: uncertified engine roots and the polished hints."""
        r = rightmost_roots(system, tau, count=4, N=N, certify=False)
        best = float(r.dominant.real)
        if hint is not None:
            for z in hint.roots[:8]:
                if z.imag >= 0:
                    zz, converged = polish_bordered(system, tau, z)
                    if converged and np.isfinite(zz) and abs(zz - z) < 1.0:
                        best = max(best, float(zz.real))
        return best

    return at, quick


def schedule_route(problem, K, margin: int, label: str, hint=None, t0=None) -> dict:
    """Map gain ``K``, schedule from the inherent delays, certify the operating point."""
    t0 = time.perf_counter() if t0 is None else t0
    sysK = problem.with_gain(K, 1.0).system
    R = map_regions(sysK, problem.box_list)
    out = {
        "route": label,
        "K": np.asarray(K).tolist(),
        "stable_area": R.measure,
        "pockets": R.count,
        "feasible": False,
        "tau": None,
        "re_sdom": None,
    }
    if R.kind != "grid" and not R.count:
        out["reason"] = "no stable region in the box"
    else:
        at, quick = _roots_at(problem, K, hint)
        got = {}

        def final(tau):
            got["r"] = at(tau)
            return float(got["r"].dominant.real), got["r"]

        s = schedule_delays(
            R,
            sysK,
            problem.inherent,
            problem.sample_period,
            margin_samples=margin,
            sdom=quick,
            final=final,
        )
        out["reason"] = s.reason
        if s.feasible:
            r = got["r"]
            out.update(
                feasible=bool(r.certified),
                tau=list(s.tau),
                samples_added=list(s.samples_added),
                re_sdom=float(r.dominant.real),
                certified=bool(r.certified),
                pocket_area=(
                    R.pocket_measures[s.pocket]
                    if R.measure_unit is not None and s.pocket is not None and s.pocket >= 0
                    else None
                ),
                safe_margin_samples=s.safe_margin_samples,
                boundary_distance=s.boundary_distance,
                graded_points=s.graded_points,
            )
            if not r.certified:
                out["reason"] = "rightmost roots at the scheduled point not certified"
            out["_roots"] = r
    out["seconds"] = time.perf_counter() - t0
    return out


def _members_at(problem, rob, tau, tracking):
    """(delay points, model records, tracking options) of a re-tuning at ``tau``: the point
    alone, or a robust design's members around it (tracking held at ``tau``, printed model)."""
    if rob is None:
        return [tau], None, tracking
    members = rob.members((("point", tau),))
    trk = None if tracking is None else tracking | {"points": [list(tau)]}
    return [m.tau for m in members], [rob.models[m.model].plain(problem) for m in members], trk


def _certify_route(problem, r, rob) -> None:
    """A robust design's route end certified at every member and over every box of its
    operating point (:func:`design.search.robust.certify_robust`); a route that is not is no
    longer feasible, and says why."""
    if not r.get("feasible") or r.get("tau") is None:
        return
    cert = certify_robust(problem, np.array(r["K"]), (("scheduled", tuple(r["tau"])),), rob)
    r["robust"] = {k: cert[k] for k in ("worst", "grid_worst", "certified", "verdict", "boxes")}
    r["worst_re_sdom"] = float(cert["worst"]["re_sdom"])
    if not cert["certified"]:
        r["feasible"] = False
        r["reason"] = "robust design " + cert["verdict"]


def joint_routes(ctx, s, tracking=None) -> JointResult:
    """The three routes from ``ctx.K`` at the problem's inherent delays (module docstring);
    ``s`` the :class:`Joint` settings. The re-tuning's starts run through ``ctx.executor``.
    ``tracking``: tracking bounds every re-tuning imposes at the point it tunes at
    (:func:`design.grading.tracking.tracking_options`), or None."""
    t_all = time.perf_counter()
    problem = ctx.problem
    K = np.asarray(ctx.K, float)
    margin = ctx.spec.margin_samples
    base = schedule_route(problem, K, margin, "schedule")
    if base["pockets"] == 0:
        raise InputError(
            "controller.K",
            K.tolist(),
            "no point of the delay box is stable with "
            "the start gain (its CTCR map has no stable region): nothing to start from",
        )
    inherent = tuple(float(x) for x in problem.inherent)
    st = GainStructure.resolve(K, s.entries, s.bounds, s.spread)
    t1 = time.perf_counter()
    rob = ctx.spec.robust
    # a robust design re-tunes on the worst case over its members around the point
    # (design.search.robust); the schedule moves the delays on the printed model's map, and
    # every route's end is then certified at its members and over its boxes
    taus0, recs0, tracking0 = _members_at(problem, rob, inherent, tracking)
    runs = run_descents(ctx, st, taus0, s.starts, s.seed, s.track, tracking0, models=recs0)
    bi = best_descent(runs)
    Kr, roots_r = np.array(runs[bi]["K"]), runs[bi]["roots"][0]
    if rob is not None and (rob.models[0].reading or rob.models[0].parameters):
        roots_r = None  # the first member is not the printed model: no hint for its map
    retune = {
        "K": Kr.tolist(),
        "re_sdom": float(runs[bi]["value"]),
        "certified": bool(runs[bi]["certified"]),
        "best_start": int(bi),
        "starts": [{k: v for k, v in r.items() if k != "roots"} for r in runs],
        **st.to_dict(),
        "status": "ok" if runs[bi]["value"] < 0 else DesignStatus.NO_STABILISING_GAIN.value,
        "seconds": time.perf_counter() - t1,
    }
    ret = schedule_route(problem, Kr, margin, "retune", hint=roots_r, t0=t1)
    ret["re_sdom_at_inherent"] = retune["re_sdom"]
    routes = [base, ret]
    # Alternate: re-tune at the operating point, reschedule; stop on a repeat or no progress.
    cur, seen, history = ret, {tuple(ret["tau"] or ())}, []
    t2 = time.perf_counter()
    best_alt, last_fail = None, None
    tuned_at = inherent
    for _ in range(s.alternations):
        if not cur["feasible"]:
            break
        if np.allclose(cur["tau"], tuned_at):
            history.append(
                {
                    "stop": "the schedule keeps the point the gain was tuned at: "
                    "re-tuning there again cannot improve it"
                }
            )
            break
        tuned_at = tuple(cur["tau"])
        taus, recs, trk = _members_at(problem, rob, tuned_at, tracking)
        d = descend(
            problem,
            np.array(cur["K"]),
            st.entries,
            taus,
            st.lo,
            st.hi,
            st.w,
            track=s.track,
            start_roots=[cur["_roots"]] if rob is None else None,
            tracking=trk,
            models=resolve_models(problem, recs) if recs else None,
        )
        nxt = schedule_route(
            problem, d.K, margin, "alternate", hint=d.roots[0] if rob is None else None, t0=t2
        )
        history.append(
            {
                "tuned_at": cur["tau"],
                "re_sdom_tuned": d.value,
                "tau": nxt["tau"],
                "re_sdom": nxt["re_sdom"],
            }
        )
        if not nxt["feasible"]:
            last_fail = nxt
            break
        if best_alt is None or nxt["re_sdom"] < best_alt["re_sdom"]:
            best_alt = nxt
        if tuple(nxt["tau"]) in seen or nxt["re_sdom"] > cur["re_sdom"] - 1e-6:
            cur = nxt
            break
        seen.add(tuple(nxt["tau"]))
        cur = nxt
    if best_alt is None and last_fail is not None:
        best_alt = last_fail
    if best_alt is not None:
        routes.append(dict(best_alt, history=history, seconds=time.perf_counter() - t2))
    else:
        routes.append(
            {
                "route": "alternate",
                "feasible": False,
                "tau": None,
                "re_sdom": None,
                "reason": "; ".join(h.get("stop", "") for h in history)
                or "the retuned gain has no schedulable point",
                "history": history,
                "seconds": time.perf_counter() - t2,
            }
        )
    if rob is not None:
        for r in routes:
            _certify_route(problem, r, rob)
    feas = [r for r in routes if r["feasible"]]
    key = "worst_re_sdom" if rob is not None else "re_sdom"
    winner = min(feas, key=lambda r: r[key])["route"] if feas else ""
    for r in routes:
        r.pop("_roots", None)
    return JointResult(
        routes=tuple(routes),
        winner=winner,
        retune=retune,
        seconds=time.perf_counter() - t_all,
        status="ok" if feas else DesignStatus.NO_SCHEDULABLE_DESIGN.value,
        runs=tuple(runs),
    )


def _objective(g) -> float:
    """What the routes' candidates are ranked by: the certified Re s_dom at the operating
    point, or a robust design's worst case over its members there."""
    w = g.provenance.get("worst_re_sdom")
    return g.scheduled_re_sdom if w is None else w


@register
@dataclass(frozen=True)
class Joint(SearchBase):
    """The gain and the scheduled delays together: scheduling only, re-tuning at the inherent
    delays (``starts`` seeded starts over the free ``entries`` within ``bounds``) then
    scheduling, and up to ``alternations`` rounds of re-tuning at the operating point and
    rescheduling. Every route's end is graded as a candidate at its operating point; the best
    is the feasible one of lowest certified Re s_dom."""

    kind = "joint"
    entries: tuple = ()
    bounds: tuple = ()
    spread: float = DEFAULT_SPREAD
    starts: int = 8
    seed: int = 0
    track: int = 4
    alternations: int = 4

    def __post_init__(self):
        object.__setattr__(self, "starts", whole(self.starts, "design.search.starts", 1))
        object.__setattr__(self, "seed", whole(self.seed, "design.search.seed"))
        object.__setattr__(self, "track", whole(self.track, "design.search.track", 1))
        object.__setattr__(
            self, "alternations", whole(self.alternations, "design.search.alternations", 1)
        )
        normalise_structure(self)

    def check(self, problem, spec=None) -> None:
        check_entries(self, problem)
        if problem.inherent is None or problem.sample_period is None:
            raise InputError(
                "delays.inherent", problem.inherent, "a joint design needs inherent delays"
            )
        if spec is not None and spec.robust is not None:
            spec.robust.check_points((("inherent", tuple(problem.inherent)),))

    def run(self, ctx) -> SearchOutcome:
        t0 = time.perf_counter()
        problem = ctx.problem
        topts, why = tracking_options(problem, ctx.spec.constraints, ctx.spec.twin_duration)

        def solve(tracking):
            res = joint_routes(ctx, self, tracking)
            cands = self._grade_routes(ctx, res)
            feas = [g for g in cands if g.feasible]
            best = min(feas, key=_objective) if feas else None
            # the gain the re-check follows: the best route, else the fastest graded one
            # (the one whose twin the tightening is to bring within the bounds)
            tuned = [g for g in cands if g.provenance["route"] != "schedule"]
            pick = best or min(
                tuned or cands or [None],
                key=lambda g: g.scheduled_re_sdom if g and g.scheduled_re_sdom is not None else 0,
            )
            predicted = []
            if tracking is not None and pick is not None and pick.schedule.get("tau"):
                model = tracking_model(
                    problem, pick.K, pick.schedule["tau"], tracking["duration"], (), "sampled"
                )
                predicted = [model.measures()]
            return (res, cands, best, pick), predicted

        def measure(out):
            _, _, _, pick = out
            return None, [] if pick is None else [(pick.performance or {}).get("tracking")]

        if topts is None:
            (res, cands, best, _), _ = solve(None)
            rounds = []
        else:
            (res, cands, best, _), _, rounds = recheck(topts, solve, measure)
        prov_t = tracking_provenance(topts, why, rounds)
        kept = "the schedule route keeps the start gain: only its delays are chosen"
        cands = [
            mark_imposed(replace(g, provenance=g.provenance | {"tracking": prov_t}), topts, why)
            if g.provenance["route"] != "schedule"
            else mark_imposed(g, None, why or kept)
            for g in cands
        ]
        feas = [g for g in cands if g.feasible]
        best = min(feas, key=_objective) if feas else None
        if not cands:
            status = DesignStatus.NO_SCHEDULABLE_DESIGN
        elif best is None:
            status = DesignStatus.unmet(cands)
        else:
            status = DesignStatus.OK
        summary = res.to_dict() | {
            "winner": "" if best is None else best.provenance["route"],
            "tracking": prov_t,
            "evaluations": len(res.runs) + len(cands),
            "seconds": time.perf_counter() - t0,
        }
        return SearchOutcome(
            candidates=cands,
            best=best,
            summary=summary,
            evaluations=len(res.runs) + len(cands),
            status=status,
            extra={"joint": res},
        )

    def _grade_routes(self, ctx, res) -> list:
        """Every route's end graded as a candidate at its operating point."""
        cands = []
        for r in res.routes:
            if not r.get("feasible") or r.get("tau") is None:
                continue
            g = evaluate_gains(
                ctx.executor,
                ctx.problem,
                [np.array(r["K"])],
                ctx.settings,
                [f"joint, route {r['route']}"],
                r["tau"],
            )[0]
            cands.append(
                replace(
                    g,
                    provenance={
                        "mode": self.kind,
                        "route": r["route"],
                        "samples_added": r.get("samples_added"),
                        "route_re_sdom": r.get("re_sdom"),
                        **(
                            {"worst_re_sdom": r["worst_re_sdom"], "robust": r["robust"]}
                            if "robust" in r
                            else {}
                        ),
                    },
                )
            )
        return cands
