"""Grading of one candidate gain: every number the design layer ranks by, computed afresh.

For a gain K the grade holds: the stable regions' count and measure inside the box (two delays:
the CTCR map's pockets and their area in s^2; one delay: the stable intervals and their length in
s; three or more: no exact map, measure None, see :mod:`design.scheduling.regions`), the
unstable-root count at the origin, the verdict and Re s_dom at the inherent delays, the delay
schedule (:mod:`design.scheduling.schedule`) with Re s_dom, margin and distance to the nearest
boundary at
the scheduled point, the tracking error on the digital twin there, and the gain size. It then
says whether the constraints hold and what the objective is. The grade is a
:class:`design.grading.results.Candidate`, keyed by the content of its inputs; its plain data
(:meth:`~design.grading.results.Candidate.to_dict`) is what the candidate store caches.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace

import numpy as np

from ctcr.errors import ConsistencyError

from design.scheduling.regions import map_regions
from design.scheduling.schedule import fixed_point, schedule_delays

from design.execution.store import Codec
from design.grading.performance import evaluate_performance, performance_violations
from design.grading.results import Candidate, CandidateStatus

__all__ = [
    "GRADES",
    "candidate_key",
    "choose_best",
    "content_key",
    "evaluate_gains",
    "grade",
    "grade_all",
    "grade_task",
    "plant_payload",
    "score",
    "tie_break",
    "tied_best",
]

#: How grades are kept in the candidate store (:class:`design.execution.Codec`).
GRADES = Codec(encode=Candidate.to_dict, decode=Candidate.from_stored)


def grade_task(task) -> Candidate:
    """:func:`grade` of ``task = (problem, K, settings, label[, at])``; top level, so picklable."""
    problem, K, settings, label, *at = task
    return grade(problem, K, settings, label, at[0] if at else None)


def grade_all(executor, tasks: list, keys: list) -> list:
    """The candidates of ``tasks`` (each ``(problem, K, settings, label[, at])``) over
    ``executor``, the candidate store consulted first and filled as they finish."""
    return executor.map(grade_task, tasks, keys, codec=GRADES)


def plant_payload(problem) -> dict:
    """The plant and its delay lines as content-key data (what every stored result depends on)."""
    return {
        "A": np.round(problem.plant_A, 15).tolist(),
        "B": np.round(problem.plant_B, 15).tolist(),
        "lines": [list(g) for g in problem.lines],
        "kind": problem.line_kind,
    }


def content_key(payload: dict) -> str:
    """The store's key of plain data ``payload``: a SHA-256 of its sorted JSON, 24 hex digits."""
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:24]


def candidate_key(problem, K, settings: dict, at=None) -> str:
    """A content hash of everything the candidate depends on (``at``: its fixed operating point,
    None when it is scheduled from the inherent delays)."""
    payload = plant_payload(problem) | {
        "box": problem.box_list,
        "inherent": list(problem.inherent or ()),
        "Ts": problem.sample_period,
        "simulation": problem.simulation,
        "parameters": problem.parameters.to_dict() if problem.parameters else None,
        "K": np.asarray(K, float).round(14).tolist(),
        "settings": settings,
        "at": None if at is None else [float(x) for x in at],
        "version": 5,  # 5: candidates (status groups, operating point rule, per-state tracking)
    }
    return content_key(payload)


def evaluate_gains(executor, problem, Ks, settings, labels, at=None) -> list[Candidate]:
    """The candidates of the gains ``Ks`` through ``executor`` (content-keyed: reused if
    stored), labelled ``labels`` and keyed; ``at`` a fixed operating point for all, None to
    schedule each. Every search grades through here."""
    tail = () if at is None else (tuple(at),)
    tasks = [(problem, K, settings, lab, *tail) for K, lab in zip(Ks, labels)]
    keys = [candidate_key(problem, K, settings, at) for K in Ks]
    grades = grade_all(executor, tasks, keys)
    # the label is the search's name for the gain: a stored grade of the same gain may carry
    # another search's (or another member's) label
    return [replace(g, key=k, label=lab) for g, k, lab in zip(grades, keys, labels)]


def grade(problem, K, settings: dict, label: str = "", at=None) -> Candidate:
    """The candidate of gain ``K`` on ``problem`` (see the module docstring).

    ``at`` holds the operating point fixed (a delay per line, s); by default it is scheduled
    from the inherent delays (:func:`design.scheduling.schedule.schedule_delays`). A fixed point
    shorter than a line's inherent delay is run on the twin as that line's own delay.
    """
    t0 = time.perf_counter()
    K = np.asarray(K, dtype=float)
    cand = problem.with_gain(K, 1.0)
    system = cand.system
    try:
        R = map_regions(system, problem.box_list)
    except ConsistencyError as exc:
        # One inconclusive candidate must not stop a search or a what-if: it is graded
        # "inconclusive" (never feasible) with the reason, and the sweep goes on.
        return _unverified(
            CandidateStatus.INCONCLUSIVE, label, K, system, str(exc), time.perf_counter() - t0
        )
    poles = np.linalg.eigvals(system.delay_free)
    inherent = problem.inherent or (0.0,) * system.m
    Ts = problem.sample_period or 1e-3
    try:
        if at is not None:
            sched = fixed_point(
                R, system, at, inherent, Ts, margin_samples=settings["margin_samples"]
            )
        else:
            # A lighter search than the schedule command's (fewer lattice points and descents):
            # the grade ranks candidates; the chosen design is rescheduled in full by the jobs.
            sched = schedule_delays(
                R,
                system,
                inherent,
                Ts,
                margin_samples=settings["margin_samples"],
                coarse=48 if system.m <= 2 else 24,
                starts=2,
                delay_weight=settings.get("delay_weight"),
            )
    except ConsistencyError as exc:
        # the map's verdict and the certified roots at the operating point disagree
        return _unverified(
            CandidateStatus.UNCERTIFIED, label, K, system, str(exc), time.perf_counter() - t0
        )
    cons = settings["constraints"]
    # what is measured: every constraint, and the measures a search asks for without a bound
    want = dict(cons)
    for k, names in (settings.get("measures") or {}).items():
        want[k] = {n: None for n in names} | dict(cons.get(k) or {})
    performance = None
    if sched.feasible:
        twin = cand
        if at is not None and problem.inherent is not None:
            # a fixed point shorter than a line's own delay cannot be reached by hold buffers:
            # the twin runs it as the loop's own delays there (the delays the rig has)
            own = tuple(min(a, b) for a, b in zip(problem.inherent, sched.tau))
            twin = replace(cand, inherent=own) if own != tuple(problem.inherent) else cand
        performance = evaluate_performance(twin, sched.tau, want, settings["twin_duration"]) or None
    violations = performance_violations(performance, cons) + _violations(sched.re_sdom, cons)
    roots = sched.roots
    if not sched.feasible:
        status, reason = CandidateStatus.UNSCHEDULABLE, sched.reason or None
    elif roots is not None and not roots["certified"]:
        status = CandidateStatus.UNCERTIFIED
        reason = f"rightmost roots at the operating point not certified ({roots['status']})"
    elif violations:
        status, reason = CandidateStatus.INFEASIBLE, "; ".join(violations)
    else:
        status, reason = CandidateStatus.FEASIBLE, None
    g = Candidate(
        label=label,
        status=status,
        reason=reason,
        K=K.tolist(),
        gain_norm=float(np.linalg.norm(K)),
        pockets=R.count,
        stable_area=R.measure,
        measure_unit=R.measure_unit,
        pocket_areas=list(R.pocket_measures),
        unstable_roots_at_origin=int(np.sum(poles.real > 0)),
        delay_free_poles=[[float(z.real), float(z.imag)] for z in poles],
        remarks=list(R.remarks),
        schedule=sched.to_dict(),
        inherent_verdict=sched.inherent_verdict,
        inherent_re_sdom=sched.inherent_re_sdom,
        schedulable=sched.feasible,
        scheduled_re_sdom=sched.re_sdom,
        boundary_distance=sched.boundary_distance,
        roots=roots,
        performance=performance,
        constraints=constraint_records(cons, performance, sched),
        violations=violations,
        score=0.0,
        seconds=0.0,
    )
    return replace(g, score=score(g, settings["weights"]), seconds=time.perf_counter() - t0)


def _unverified(status, label, K, system, reason: str, seconds: float) -> Candidate:
    """The candidate of a gain whose map (INCONCLUSIVE) or operating point (UNCERTIFIED) two
    independent routes computed differently: never feasible."""
    why = f"{status.value}: {reason}"
    return Candidate(
        label=label,
        status=status,
        reason=reason,
        K=K.tolist(),
        gain_norm=float(np.linalg.norm(K)),
        pockets=0,
        stable_area=0.0,
        pocket_areas=[],
        unstable_roots_at_origin=None,
        delay_free_poles=[
            [float(z.real), float(z.imag)] for z in np.linalg.eigvals(system.delay_free)
        ],
        remarks=[why],
        schedule={"tau": None, "safe_margin_samples": None, "feasible": False, "reason": why},
        inherent_verdict="inconclusive",
        inherent_re_sdom=None,
        schedulable=False,
        scheduled_re_sdom=None,
        boundary_distance=None,
        violations=[why],
        score=0.0,
        seconds=seconds,
    )


def constraint_records(cons: dict, performance, sched) -> list:
    """Every constraint of ``cons`` with its value at the operating point, its bound and
    whether it holds (None: it could not be evaluated, e.g. no operating point or no run). The
    tracking bounds are in the named state's units, the others in 1/s (``max_re_sdom``), s
    (``settling_time``) or the H-infinity norm's (that of the plant's input to its states)."""
    out = []
    perf = performance or {}

    def rec(name, value, bound, unit):
        holds = None if value is None else bool(value <= bound)
        out.append(
            {
                "name": name,
                "value": value,
                "bound": bound,
                "sense": "<=",
                "holds": holds,
                "unit": unit,
            }
        )

    for key, what in (("tracking_rms", "rms"), ("tracking_peak", "peak")):
        for name, bound in (cons.get(key) or {}).items():
            val = ((perf.get("tracking") or {}).get(what) or {}).get(name)
            rec(f"{key}.{name}", val, bound, "state")
    if "max_re_sdom" in cons:
        rec("max_re_sdom", sched.re_sdom if sched.feasible else None, cons["max_re_sdom"], "1/s")
    if "settling_time" in cons:
        st = (perf.get("impulse") or {}).get("settling_time_s")
        rec("settling_time", st, cons["settling_time"], "s")
    if "hinf" in cons:
        rec("hinf", (perf.get("hinf") or {}).get("value"), cons["hinf"], "")
    return out


def _violations(scheduled_re_sdom, cons) -> list:
    """The violation of the ceiling on Re s_dom (the twin's measures:
    :func:`design.grading.performance.performance_violations`)."""
    v = []
    if "max_re_sdom" in cons:
        r = scheduled_re_sdom
        if r is None or r > cons["max_re_sdom"]:
            v.append(f"max_re_sdom: {r if r is None else round(r, 5)} > {cons['max_re_sdom']}")
    return v


def score(g: Candidate, weights: dict) -> float:
    """The weighted objective (maximised): area, pocket count and schedulability."""
    return float(
        weights.get("area", 1.0) * (g.stable_area or 0.0)
        + weights.get("pockets", 0.0) * g.pockets
        + weights.get("schedulable", 0.0) * (1.0 if g.schedulable else 0.0)
    )


#: Two ranked values (stable measure or weighted objective) tie when they differ by at most this
#: fraction of the larger: far below the difference of two maps whose boundaries differ (the
#: curves are traced to Newton accuracy, about 1e-10 s, and their polygons differ by far more
#: than a millionth), far above the rounding of two equal measures (a whole box is its width
#: times its height, to the last bits).
TIE_RTOL = 1e-6


def _ranked_value(g: Candidate, rule: str) -> float:
    """What ``rule`` maximises: the stable measure (``area``) or the weighted objective."""
    return (g.stable_area or 0.0) if rule == "area" else g.score


def tied_best(grades: list[Candidate], rule: str) -> list[Candidate]:
    """The feasible grades whose ranked value (``rule`` objective or area) ties the largest
    within :data:`TIE_RTOL`, one per content key, in their order; ``[]`` when none is feasible
    or the rule is ``re_sdom`` (which does not saturate)."""
    feas = [g for g in grades if g.feasible]
    if not feas or rule == "re_sdom":
        return []
    top = max(_ranked_value(g, rule) for g in feas)
    tol = TIE_RTOL * max(abs(top), np.finfo(float).tiny)
    out, seen = [], set()
    for g in feas:
        k = g.key if g.key is not None else id(g)
        if _ranked_value(g, rule) >= top - tol and k not in seen:
            seen.add(k)
            out.append(g)
    return out


def choose_best(grades: list[Candidate], rule: str) -> Candidate | None:
    """The best feasible grade by ``rule`` (objective: max score; area: max stable measure;
    re_sdom: min Re s_dom at the operating point); None when none is feasible.

    Where the objective or the area ties (within :data:`TIE_RTOL`; the whole box stable for
    several gains, so that each scores the box), the tie is broken by the most negative
    Re s_dom at the operating point: a saturated objective must not hand the choice to the
    first (often the weakest) gain graded. :func:`tie_break` says when it decided.
    """
    feas = [g for g in grades if g.feasible]
    if not feas:
        return None
    if rule == "re_sdom":
        return min(feas, key=lambda g: g.scheduled_re_sdom)
    return min(tied_best(feas, rule), key=lambda g: g.scheduled_re_sdom)


def tie_break(problem, grades: list[Candidate], rule: str) -> dict | None:
    """How :func:`choose_best` broke a tie among ``grades`` of ``problem`` (plain data), or None
    when no tie decided.

    Returns ``{"rule", "tied", "value", "saturated", "chosen_key", "text"}``: ``tied`` the
    number of distinct candidates that tie, ``value`` their ranked value, ``saturated`` whether
    their stable measure is the whole box's (every delay point of the box stable), ``text`` the
    sentence a person reads (the result's summary, the recommendation).
    """
    tied = tied_best(grades, rule)
    if len(tied) < 2:
        return None
    best = min(tied, key=lambda g: g.scheduled_re_sdom)
    box = np.asarray(problem.box_list, dtype=float)
    whole = float(np.prod(box[:, 1] - box[:, 0])) if len(box) <= 2 else None
    saturated = whole is not None and all(
        g.stable_area is not None and abs(g.stable_area - whole) <= TIE_RTOL * whole for g in tied
    )
    what = "interval length" if len(box) == 1 else "area"
    name = what if rule == "area" else "objective"
    if saturated:
        why = f"the {what} is saturated (the whole box is stable)"
    else:
        why = f"the {name} ties ({_ranked_value(best, rule):.6g} to within {TIE_RTOL:g})"
    return {
        "rule": rule,
        "tied": len(tied),
        "value": _ranked_value(best, rule),
        "saturated": saturated,
        "chosen_key": best.key,
        "text": f"{why}: chosen by Re s_dom among {len(tied)} tied candidates",
    }
