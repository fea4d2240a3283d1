"""Grading of one candidate gain: every number the design layer ranks by, computed afresh.

For a gain K the grade holds: the stable regions' count and measure inside the box (two delays:
the CTCR map's pockets and their area in s^2; one delay: the stable intervals and their length in
s; three or more: no exact map, measure None, see :mod:`design.scheduling.regions`), the
unstable-root count at the origin, the verdict and Re s_dom at the inherent delays, the delay
schedule (:mod:`design.scheduling.schedule`) with Re s_dom, margin and distance to the nearest
boundary at
the scheduled point, the tracking error on the digital twin there, and the gain size. It then
says whether the constraints hold and what the objective is. The grade is a
:class:`design.grading.results.Grade`, keyed by the content of its inputs; its plain data
(:meth:`~design.grading.results.Grade.to_dict`) is what the candidate store caches.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace

import numpy as np

from ctcr.errors import ConsistencyError

from design.scheduling.regions import map_regions

from design.execution.pool import Codec
from design.grading.performance import evaluate_performance, performance_violations
from design.grading.results import Grade, GradeStatus

__all__ = ["GRADES", "grade", "grade_all", "grade_task", "candidate_key", "score", "choose_best"]

#: How grades are kept in the candidate store (:class:`design.execution.Codec`).
GRADES = Codec(encode=Grade.to_dict, decode=Grade.from_stored)


def grade_task(task) -> Grade:
    """:func:`grade` of ``task = (problem, K, settings, label)``; top level, so picklable."""
    problem, K, settings, label = task
    return grade(problem, K, settings, label)


def grade_all(executor, tasks: list, keys: list) -> list:
    """The grades of ``tasks`` (each ``(problem, K, settings, label)``) over ``executor``, the
    candidate store consulted first and filled as grades finish."""
    return executor.map(grade_task, tasks, keys, codec=GRADES)


def candidate_key(problem, K, settings: dict) -> str:
    """A content hash of everything the grade depends on."""
    payload = {
        "A": np.round(problem.plant_A, 15).tolist(),
        "B": np.round(problem.plant_B, 15).tolist(),
        "lines": [list(g) for g in problem.lines],
        "kind": problem.line_kind,
        "box": problem.box_list,
        "inherent": list(problem.inherent or ()),
        "Ts": problem.sample_period,
        "simulation": problem.simulation,
        "parameters": problem.parameters.to_dict() if problem.parameters else None,
        "K": np.asarray(K, float).round(14).tolist(),
        "settings": settings,
        "version": 4,  # 4: one performance record, tracking per state
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:24]


def grade(problem, K, settings: dict, label: str = "") -> Grade:
    """The grade of gain ``K`` on ``problem`` (see the module docstring)."""
    from design.scheduling.schedule import schedule_delays

    t0 = time.perf_counter()
    K = np.asarray(K, dtype=float)
    cand = problem.with_gain(K, 1.0)
    system = cand.system
    try:
        R = map_regions(system, problem.box_list)
    except ConsistencyError as exc:
        # One inconclusive candidate must not stop a search or a what-if: it is graded
        # "inconclusive" (never feasible) with the reason, and the sweep goes on.
        return _inconclusive(label, K, system, str(exc), time.perf_counter() - t0)
    poles = np.linalg.eigvals(system.delay_free)
    inherent = problem.inherent or (0.0,) * system.m
    Ts = problem.sample_period or 1e-3
    # A lighter search than the schedule command's (fewer lattice points and descents): the
    # grade ranks candidates; the chosen design is rescheduled in full by the pipeline.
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
    cons = settings["constraints"]
    performance = None
    if sched.feasible:
        performance = evaluate_performance(cand, sched.tau, cons, settings["twin_duration"]) or None
    violations = performance_violations(performance, cons) + _violations(sched.re_sdom, cons)
    g = Grade(
        label=label,
        status=GradeStatus.GRADED,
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
        performance=performance,
        violations=violations,
        feasible=sched.feasible and not violations,
        score=0.0,
        seconds=0.0,
    )
    return replace(g, score=score(g, settings["weights"]), seconds=time.perf_counter() - t0)


def _inconclusive(label, K, system, reason: str, seconds: float) -> Grade:
    """The grade of a gain whose map two independent routes computed differently."""
    why = f"inconclusive: {reason}"
    return Grade(
        label=label,
        status=GradeStatus.INCONCLUSIVE,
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
        feasible=False,
        score=0.0,
        seconds=seconds,
    )


def _violations(scheduled_re_sdom, cons) -> list:
    """The violation of the ceiling on Re s_dom (the twin's measures:
    :func:`design.grading.performance.performance_violations`)."""
    v = []
    if "max_re_sdom" in cons:
        r = scheduled_re_sdom
        if r is None or r > cons["max_re_sdom"]:
            v.append(f"max_re_sdom: {r if r is None else round(r, 5)} > {cons['max_re_sdom']}")
    return v


def score(g: Grade, weights: dict) -> float:
    """The weighted objective (maximised): area, pocket count and schedulability."""
    return float(
        weights.get("area", 1.0) * (g.stable_area or 0.0)
        + weights.get("pockets", 0.0) * g.pockets
        + weights.get("schedulable", 0.0) * (1.0 if g.schedulable else 0.0)
    )


def choose_best(grades: list[Grade], rule: str) -> Grade | None:
    """The best feasible grade by ``rule`` (objective: max score; area; re_sdom: min)."""
    feas = [g for g in grades if g.feasible]
    if not feas:
        return None
    if rule == "re_sdom":
        return min(feas, key=lambda g: g.scheduled_re_sdom)
    if rule == "area":
        return max(feas, key=lambda g: g.stable_area or 0.0)
    return max(feas, key=lambda g: g.score)
