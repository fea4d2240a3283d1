"""The ``abscissa`` design mode: minimise Re s_dom at fixed delays over free entries of K.

(About 540 lines, above the project's usual 400: the search, its descent task and the codec
that checks a stored descent against that task share one record of a descent.)

From several starts (the problem's gain and seeded perturbations of it inside the bounds) the
certified epigraph descent of :mod:`design.search.epigraph` minimises the largest rightmost
root over the chosen delay points (the inherent delays by default). The spectral abscissa is
nonsmooth and nonconvex, so its minimisers are local (Burke, Lewis & Overton 2005) and the
multistart states every start's value and cost, not only the best. The best gain is then
verified by the CTCR map and, on the cart-pendulum, by the twin (:mod:`.verify`).

The free entries and their default box are those of :mod:`design.search.structure`. Every
start's descent runs through the executor (local processes or Dask) and is kept in the
candidate store under its content key, so a killed design resumes from the starts it finished.
The delay points may be any in the box, for any number of delays: the descent needs only the
certified rightmost roots there. The final gain is graded at every point like any candidate
(:func:`design.grading.grader.grade`: the CTCR map where one exists, the verdict and margin
there, its certified roots, the twin, the constraints); it is a design only when it is feasible
at all of them, and the candidate chosen is the binding point's (largest Re s_dom).

Tracking bounds (``[design.constraints] tracking_rms``, ``tracking_peak``) are imposed, not only
reported: every descent holds the steady-state tracking error of the sine reference, exact from
the loop's frequency response at every point (:mod:`design.grading.tracking`), within its bound
inside the NLP (:func:`design.search.epigraph.descend`). The result is then graded on the twin;
where the twin misses a bound (its window holds what is left of the start-up transient), the
bound the descents see is tightened by the twin's ratio and the search re-solved from its gain,
a few rounds at most (:func:`design.grading.tracking.recheck`), every round recorded in the
candidate's provenance (``tracking.rounds``) and the constraint records marked ``imposed``. On a
plant whose twin's error is not the linear loop's response (the cart-pendulum: friction,
quantisation) the bounds stay checks on the twin, and the records say why.

References
----------
J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3), 2005.
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10 (fixed-order stabilisation by spectral-abscissa minimisation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.roots import RootsResult, RootsStatus
from ctcr.system import check_number

from design.execution.store import MAX_ITEMS, BadEntry, Codec, flag, items, matrix, number, text
from design.execution.store import whole as whole_count
from design.grading.grader import content_key, plant_payload
from design.grading.results import DesignStatus
from design.grading.tracking import mark_imposed, recheck, tracking_options
from design.grading.verify import bound_activity
from design.grading.grader import evaluate_gains
from design.search.base import SearchBase, SearchOutcome, register, whole
from design.search.epigraph import descend
from design.search.robust import certify_robust, member_grades, resolve_models
from design.search.structure import (
    DEFAULT_SPREAD,
    GainStructure,
    check_entries,
    normalise_structure,
    with_entries,
)

__all__ = [
    "DESCENTS",
    "Abscissa",
    "best_descent",
    "check_descent",
    "descent_key",
    "descent_task",
    "resolve_points",
    "start_points",
    "tracking_provenance",
]


def start_points(k0, lo, hi, starts: int, seed: int, reach: float = 0.5):
    """The nominal ``k0`` and ``starts - 1`` seeded perturbations, each entry drawn uniformly
    within ``reach`` of the half-width of its bounds around k0, clipped to the bounds."""
    rng = np.random.default_rng(seed)
    half = 0.5 * (np.asarray(hi) - np.asarray(lo))
    pts = [np.clip(k0, lo, hi)]
    for _ in range(starts - 1):
        pts.append(np.clip(k0 + reach * half * rng.uniform(-1, 1, len(k0)), lo, hi))
    return pts


def descent_task(task) -> dict:
    """One start's certified descent as plain data (top level: it runs in a worker);
    ``task = (problem, K, entries, taus, lo, hi, w, k_start, opts)``."""
    problem, K, entries, taus, lo, hi, w, k_start, opts = task
    t0 = time.perf_counter()
    opts = dict(opts)
    plain_models = opts.pop("models", None)  # a robust design's model per member
    models = resolve_models(problem, plain_models) if plain_models else None
    d = descend(
        problem, with_entries(K, entries, k_start), entries, taus, lo, hi, w, models=models, **opts
    )
    return {
        "start": [float(x) for x in k_start],
        "start_value": d.start_value,
        "value": d.value,
        "certified": d.certified,
        "rounds": d.rounds,
        "evaluations": d.evaluations,
        "nlp_solves": d.solves,
        "status": d.status,
        "tracked": d.tracked,
        "tracking": list(d.tracking),
        "tracking_feasible": d.tracking_feasible,
        "seconds": time.perf_counter() - t0,
        "K": d.K.tolist(),
        "roots": list(d.roots),  # RootsResult objects; DESCENTS stores them as plain data
    }


#: The keys a stored descent has (what :func:`descent_task` returns).
DESCENT_KEYS = frozenset(
    "start start_value value certified rounds evaluations nlp_solves status tracked seconds K "
    "roots tracking tracking_feasible".split()
)


def _decode_tracking(t, field: str) -> dict:
    """One point's stored frequency-response tracking measures, ``{"rms": {state: value},
    "peak": {...}}``, checked (:class:`BadEntry` naming the field)."""
    if not isinstance(t, dict) or set(t) - {"rms", "peak"}:
        raise BadEntry(f"{field}: not a tracking measure")
    for what, per in t.items():
        if not isinstance(per, dict) or len(per) > MAX_ITEMS:
            raise BadEntry(f"{field}.{what}: not a table of states")
        for name, v in per.items():
            text(name, f"{field}.{what} key")
            number(v, f"{field}.{what}.{name}", lo=0)
    return t


def _decode_roots(r, field: str) -> RootsResult:
    """One point's stored rightmost roots, checked (:class:`BadEntry` naming the field)."""
    if not isinstance(r, dict):
        raise BadEntry(f"{field}: not an object")
    items(r.get("tau"), field + ".tau", lambda x, n: number(x, n, lo=0))
    zs = items(r.get("roots"), field + ".roots", lambda x, n: items(x, n, number, length=2))
    if not zs:
        raise BadEntry(f"{field}.roots: none")
    if any(z[0] > zs[0][0] for z in zs):
        raise BadEntry(f"{field}.roots: the first root is not the rightmost")
    items(r.get("residuals"), field + ".residuals", lambda x, n: number(x, n, lo=0))
    whole_count(r.get("N"), field + ".N")
    text(r.get("status"), field + ".status", choices=[s.value for s in RootsStatus])
    number(r.get("cut"), field + ".cut")
    whole_count(r.get("counted"), field + ".counted", none=True)
    items(r.get("notes", []), field + ".notes", text)
    return RootsResult.from_dict(r)


def _decode_descent(d: dict) -> dict:
    """A stored descent, checked field by field against what :func:`descent_task` writes:
    exact types, finite numbers, whole counts, bounded lists, each point's roots in order, and
    the value the certified maximum of the points' rightmost real parts. What depends on the
    task (K's shape, its fixed entries, the bounds, the points) is checked by
    :func:`check_descent`."""
    unknown = sorted(set(d) - DESCENT_KEYS)
    if unknown:
        raise BadEntry(f"result: unknown key {unknown[0]!r}")
    for k in ("start", "value", "certified", "K", "roots", "evaluations"):
        if k not in d:
            raise BadEntry(f"result: not a descent, no {k}")
    f = "result."
    items(d["start"], f + "start", number)
    number(d.get("start_value"), f + "start_value", none=True)
    value = number(d["value"], f + "value")
    flag(d["certified"], f + "certified")
    for k in ("rounds", "evaluations", "nlp_solves", "tracked"):
        whole_count(d.get(k, 0), f + k)
    text(d.get("status", ""), f + "status")
    number(d.get("seconds", 0.0), f + "seconds", lo=0)
    matrix(d["K"], f + "K")
    flag(d.get("tracking_feasible", True), f + "tracking_feasible")
    tracking = items(d.get("tracking", []), f + "tracking", _decode_tracking)
    roots = [
        _decode_roots(r, f"{f}roots[{i}]") for i, r in enumerate(items(d["roots"], f + "roots"))
    ]
    if not roots:
        raise BadEntry(f"{f}roots: none")
    top = max(r.dominant.real for r in roots)
    if abs(top - value) > 1e-9 * max(1.0, abs(value)):
        raise BadEntry(f"{f}value: {value}, its points' rightmost roots give {top}")
    if tracking and len(tracking) > len(roots):  # a robust design tracks at its points only
        raise BadEntry(f"{f}tracking: {len(tracking)} points, the roots {len(roots)}")
    out = dict(d)
    out["roots"] = roots
    return out


def check_descent(d: dict, task) -> str | None:
    """Why the stored descent ``d`` cannot be the result of ``task`` (as :func:`descent_task`
    takes it), or None: its K must be the task's gain outside the free entries, its free entries
    within their bounds, its start the task's, and its roots at the task's points."""
    _, K, entries, taus, lo, hi, _, k_start, _ = task
    K = np.asarray(K, float)
    Kd = np.asarray(d["K"], float)
    if Kd.shape != K.shape:
        return f"K is {Kd.shape[0]} x {Kd.shape[1]}, the plant's gain {K.shape[0]} x {K.shape[1]}"
    scale = 1e-12 * max(1.0, float(np.abs(K).max()))
    free = np.zeros(K.shape, bool)
    for i, j in entries:
        free[i, j] = True
    if np.any(np.abs(Kd - K)[~free] > scale):
        return "K differs from the task's gain outside the free entries"
    v = np.array([Kd[i, j] for i, j in entries])
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    # the NLP solver may overstep a bound by its relaxation (IPOPT: 1e-8 of the bound); 1e-6
    # relative leaves room for that and none for a gain from elsewhere
    slack = 1e-6 * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
    if np.any(v < lo - slack) or np.any(v > hi + slack):
        return "free entries of K outside their bounds"
    if not np.allclose(d["start"], np.asarray(k_start, float), rtol=1e-12, atol=scale):
        return "the start is not the task's"
    if len(d["roots"]) != len(taus) or any(
        not np.allclose(r.tau, t, rtol=1e-12, atol=1e-15) for r, t in zip(d["roots"], taus)
    ):
        return "roots at other points than the task's"
    return None


def _encode_descent(d: dict) -> dict:
    return {k: ([r.to_dict() for r in v] if k == "roots" else v) for k, v in d.items()}


#: How descents are kept in the candidate store.
DESCENTS = Codec(encode=_encode_descent, decode=_decode_descent)


def descent_key(problem, task) -> str:
    """Content key of a descent task: the plant, lines, gain, points, box and options."""
    _, K, entries, taus, lo, hi, w, k_start, opts = task
    payload = plant_payload(problem) | {
        "what": "abscissa descent",
        "K": np.asarray(K, float).round(14).tolist(),
        "entries": [list(e) for e in entries],
        "taus": [[float(x) for x in t] for t in taus],
        "lo": np.asarray(lo, float).tolist(),
        "hi": np.asarray(hi, float).tolist(),
        "w": np.asarray(w, float).tolist(),
        "start": np.asarray(k_start, float).round(14).tolist(),
        "opts": opts,
        "version": 2,  # 2: a tracked real root may leave the real axis either way
    }
    return content_key(payload)


def resolve_points(points, problem) -> tuple:
    """((name, tau), ...) of ``points`` (names of ``analysis.points`` or delay vectors) inside
    the analysis box; the inherent delays when ``points`` is empty."""
    if not points:
        if problem.inherent is None:
            raise InputError(
                "design.search.points",
                None,
                "no points given and the problem has no inherent delays",
            )
        return (("inherent", tuple(float(x) for x in problem.inherent)),)
    lo, hi = problem.box
    out = []
    for q, v in enumerate(points):
        f = f"design.search.points[{q}]"
        if isinstance(v, str):
            if v not in problem.points:
                raise InputError(
                    f, v, "unknown point; known: " + (", ".join(sorted(problem.points)) or "none")
                )
            name, tau = v, tuple(float(x) for x in problem.points[v])
        elif isinstance(v, (list, tuple)) and len(v) == len(lo):
            name, tau = f"p{q}", tuple(check_number(x, f, nonneg=True) for x in v)
        else:
            raise InputError(
                f,
                list(v) if isinstance(v, tuple) else v,
                f"must be a point name or {len(lo)} delays",
            )
        if any(t < a - 1e-12 or t > b + 1e-12 for t, a, b in zip(tau, lo, hi)):
            raise InputError(f, list(tau), f"lies outside the analysis box {problem.box_list}")
        out.append((name, tau))
    return tuple(out)


def run_descents(
    ctx,
    st: GainStructure,
    taus,
    starts: int,
    seed: int,
    track: int,
    tracking=None,
    K=None,
    with_tasks: bool = False,
    models=None,
):
    """The multistart descents from the context's gain (or ``K``) through the executor, stored
    under their content keys; the per-start plain data, in start order (with ``with_tasks``: the
    runs, the tasks and the keys). ``tracking``: the tracking bounds every descent imposes
    (:func:`tracking_options`), or None. ``models``: a robust design's model record per point
    of ``taus`` (:meth:`design.search.robust.ModelMember.plain`), or None. A stored descent that
    is not its task's (:func:`check_descent`) is set aside and recomputed."""
    K = np.asarray(ctx.K if K is None else K, float)
    opts = {"track": track}
    if tracking is not None:
        opts["tracking"] = tracking
    if models is not None:
        opts["models"] = list(models)
    tasks = [
        (ctx.problem, K, st.entries, list(taus), st.lo, st.hi, st.w, ks, opts)
        for ks in start_points(st.values(K), st.lo, st.hi, starts, seed)
    ]
    keys = [descent_key(ctx.problem, tk) for tk in tasks]
    runs = ctx.executor.map(descent_task, tasks, keys, codec=DESCENTS, desc="descents")
    store = getattr(ctx.executor, "store", None)
    redo = []
    for i, (r, t, k) in enumerate(zip(runs, tasks, keys)):
        if store is not None and k in store.served:
            why = check_descent(r, t)
            if why is not None:
                store.set_aside(k, why)
                redo.append(i)
    if redo:
        fresh = ctx.executor.map(
            descent_task,
            [tasks[i] for i in redo],
            [keys[i] for i in redo],
            codec=DESCENTS,
            desc="descents",
        )
        for i, r in zip(redo, fresh):
            runs[i] = r
    return (runs, tasks, keys) if with_tasks else runs


#: The agreement asked of a stored descent's value and the certified Re s_dom its gain is graded
#: with (1/s, relative to 1 + |value|): both are certified rightmost roots of the same gain at
#: the same points, polished to about 1e-9 relative; 1e-6 leaves room for their discretisations.
VALUE_AGREE = 1e-6


def recheck_chosen(ctx, runs, tasks, keys, best: int, grade) -> bool:
    """Whether the chosen descent ``runs[best]`` came from the store with a value that is not
    the certified Re s_dom of its gain (the largest of ``grade()``, its grades at the points,
    computed only for a stored descent): then it is set aside with a warning and recomputed in
    ``runs`` (the choice must be made again). Checked only where both are certified."""
    store = getattr(ctx.executor, "store", None)
    b = runs[best]
    if store is None or keys[best] not in store.served or not b["certified"]:
        return False
    graded = grade()
    res = [g.re_sdom for g in graded]
    if any(r is None for r in res) or not all((g.roots or {}).get("certified") for g in graded):
        return False
    top, v = max(res), float(b["value"])
    if abs(top - v) <= VALUE_AGREE * (1.0 + abs(v)):
        return False
    store.set_aside(
        keys[best],
        f"its value {v:.6g} 1/s is not the certified Re s_dom of its gain, {top:.6g} 1/s",
        "stale",
    )
    runs[best] = ctx.executor.map(
        descent_task, [tasks[best]], [keys[best]], codec=DESCENTS, desc="descents"
    )[0]
    return True


def best_descent(runs) -> int:
    """The index of the best descent: the lowest certified value among those that meet their
    tracking bounds (the certified ones, then all, where none does)."""
    ok = [i for i, r in enumerate(runs) if r["certified"] and r.get("tracking_feasible", True)]
    ok = ok or [i for i, r in enumerate(runs) if r["certified"]]
    return min(ok or range(len(runs)), key=lambda i: runs[i]["value"])


def tracking_provenance(options, reason: str, rounds: list) -> dict:
    """What a search did with the tracking bounds, as plain data: imposed or not (and why),
    the loop of the frequency response, and the re-check rounds on the twin."""
    if options is None:
        return {"imposed": False, "reason": reason or "no tracking bound"}
    return {
        "imposed": True,
        "how": "steady-state error from the loop's frequency response, in the NLP "
        "(design.grading.tracking), re-checked on the twin",
        "loop": options["loop"],
        "bounds": dict(options["bounds"]),
        "rounds": rounds,
    }


@register
@dataclass(frozen=True)
class Abscissa(SearchBase):
    """Minimise the largest certified Re s_dom over ``points`` (names of ``analysis.points`` or
    delay vectors; default the inherent delays) over the free ``entries`` of K within
    ``bounds``, from ``starts`` seeded starts; ``track`` roots tracked per point at first."""

    kind = "abscissa"
    entries: tuple = ()
    bounds: tuple = ()
    spread: float = DEFAULT_SPREAD
    points: tuple = ()
    starts: int = 8
    seed: int = 0
    track: int = 4

    def __post_init__(self):
        object.__setattr__(self, "starts", whole(self.starts, "design.search.starts", 1))
        object.__setattr__(self, "seed", whole(self.seed, "design.search.seed"))
        object.__setattr__(self, "track", whole(self.track, "design.search.track", 1))
        pts = self.points
        if pts is None:
            pts = ()
        if not isinstance(pts, (list, tuple)):
            raise InputError(
                "design.search.points", pts, "must list point names of [analysis.points] or delays"
            )
        object.__setattr__(
            self, "points", tuple(p if isinstance(p, str) else tuple(p) for p in pts)
        )
        normalise_structure(self)

    def check(self, problem, spec=None) -> None:
        check_entries(self, problem)
        points = resolve_points(self.points, problem)
        if spec is not None and spec.robust is not None:
            spec.robust.check_points(points)

    def run(self, ctx) -> SearchOutcome:
        t0 = time.perf_counter()
        problem = ctx.problem
        st = GainStructure.resolve(ctx.K, self.entries, self.bounds, self.spread)
        points = resolve_points(self.points, problem)
        rob = ctx.spec.robust
        # a robust design descends on the worst case over its members (design.search.robust)
        members = rob.members(points) if rob is not None else None
        taus = [m.tau for m in members] if rob is not None else [t for _, t in points]
        recs = [rob.models[m.model].plain(problem) for m in members] if rob is not None else None
        topts, why = tracking_options(problem, ctx.spec.constraints, ctx.spec.twin_duration)
        if topts is not None and rob is not None:  # tracking: the printed model at the points
            topts = topts | {"points": [list(t) for _, t in points]}
        every: list = []  # the descents of every round, for the counts
        warm = {"K": None, "starts": self.starts}

        memo: dict = {}  # the last gain graded, so the recheck's grades serve the measure too

        def grade_points(runs, best):
            # every point graded (map, margin, certified roots, twin, constraints)
            Kb = np.array(runs[best]["K"])
            key = (best, Kb.tobytes())
            if key not in memo:
                memo.clear()
                memo[key] = grade_at_points(best, Kb)
            return memo[key]

        def grade_at_points(best, Kb):
            return [
                evaluate_gains(
                    ctx.executor, problem, [Kb], ctx.settings, [f"abscissa, start {best}, {n}"], tau
                )[0]
                for n, tau in points
            ]

        def solve(tracking):
            runs, tasks, keys = run_descents(
                ctx,
                st,
                taus,
                warm["starts"],
                self.seed,
                self.track,
                tracking,
                warm["K"],
                with_tasks=True,
                models=recs,
            )
            while True:  # again when the chosen descent was stored with a value its gain lacks
                best = best_descent(runs)
                if rob is None:
                    redo = lambda: grade_points(runs, best)  # noqa: E731 (only for a stored one)
                else:  # the stored value is the worst member's
                    redo = lambda: member_grades(problem, runs[best]["K"], members, rob)  # noqa: E731
                again = recheck_chosen(ctx, runs, tasks, keys, best, redo)
                if not again:
                    break
            every.extend(runs)
            # a re-solve starts from this round's gain alone (the bounds moved a little)
            warm["K"], warm["starts"] = np.array(runs[best]["K"]), 1
            return (runs, best), runs[best].get("tracking") or []

        def measure(res):
            runs, best = res
            graded = grade_points(runs, best)
            return graded, [(g.performance or {}).get("tracking") for g in graded]

        if topts is None:
            (runs, best), _ = solve(None)
            graded, _ = measure((runs, best))
            rounds = []
        else:
            (runs, best), graded, rounds = recheck(topts, solve, measure)
        graded = [mark_imposed(g, topts, why) for g in graded]
        b = runs[best]
        Kb = np.array(b["K"])
        # the candidate shown is the binding point's, the one whose certified rightmost root
        # is largest
        at = max(range(len(taus)), key=lambda q: b["roots"][q].dominant.real)
        if rob is not None:  # the worst member's operating point
            at = [n for n, _ in points].index(members[at].point)
        cert = certify_robust(problem, Kb, points, rob) if rob is not None else None
        active = bound_activity(st.values(Kb), st.lo, st.hi, st.entries)
        prov = {
            "mode": self.kind,
            "start": best,
            "descent_value": b["value"],
            "descent_certified": b["certified"],
            "rounds": b["rounds"],
            "evaluations": int(sum(r["evaluations"] for r in every)),
            "active_bounds": active,
            "tracking": tracking_provenance(topts, why, rounds),
            **(
                {"robust": {k: cert[k] for k in ("worst", "grid_worst", "certified", "verdict")}}
                if cert is not None
                else {}
            ),
            "points": [
                {"name": n, "tau": list(tau), "status": g.status.value, "re_sdom": g.re_sdom}
                for (n, tau), g in zip(points, graded)
            ],
            "seconds": time.perf_counter() - t0,
        }
        graded = [replace(g, provenance=prov | {"point": n}) for (n, _), g in zip(points, graded)]
        cand = graded[at]
        if b["value"] >= 0:
            status = DesignStatus.NO_STABILISING_GAIN
        elif not all(g.feasible for g in graded):
            status = DesignStatus.unmet(graded)
        elif cert is not None and not cert["certified"]:  # not certified on every member/box
            status = (
                DesignStatus.NO_FEASIBLE_CANDIDATE
                if cert["definite_failure"]
                else DesignStatus.VERIFICATION_FAILED
            )
        else:
            status = DesignStatus.OK
        summary = {
            "kind": self.kind,
            "points": [{"name": n, "tau": list(t)} for n, t in points],
            **st.to_dict(),
            "starts": [{k: v for k, v in r.items() if k != "roots"} for r in runs],
            "best_start": int(best),
            "re_sdom": float(b["value"]),
            "at_points": [float(r.dominant.real) for r in b["roots"]],
            "active_bounds": active,
            "on_bound": bool(active),
            "tracking": tracking_provenance(topts, why, rounds),
            **({"robust": cert} if cert is not None else {}),
            "evaluations": int(sum(r["evaluations"] for r in every)),
            "seconds": time.perf_counter() - t0,
        }
        return SearchOutcome(
            candidates=graded,
            best=cand if status is DesignStatus.OK else None,
            summary=summary,
            evaluations=len(every),
            status=status,
            extra={"runs": runs, "structure": st, "points": points},
        )
