"""Grading of one candidate gain: every number the design layer ranks by, computed afresh.

(About 610 lines, above the project's usual 400: the grade, its codec for the store and the
checks that a stored grade is its task's read the same fields, so they are kept in one place.)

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

from design.execution.store import (
    MAX_ITEMS,
    BadEntry,
    Codec,
    flag,
    items,
    matrix,
    number,
    plain,
    text,
    whole,
)
from design.grading.margin import gain_margin
from design.grading.performance import evaluate_performance, performance_violations
from design.grading.results import Candidate, CandidateStatus, StatusGroup
from design.grading.sampled import sampled_record
from design.grading.tracking import frequency_filter

__all__ = [
    "GRADES",
    "candidate_key",
    "choose_best",
    "content_key",
    "evaluate_gains",
    "grade",
    "grade_all",
    "grade_task",
    "check_grade",
    "decode_grade",
    "plant_payload",
    "score",
    "tie_break",
    "tied_best",
]

#: The keys a stored grade may have (what :meth:`Candidate.to_dict` writes).
GRADE_KEYS = frozenset(
    (
        "label status reason K gain_norm pockets stable_area measure_unit pocket_areas "
        "unstable_roots_at_origin delay_free_poles remarks schedule inherent_verdict "
        "inherent_re_sdom schedulable scheduled_re_sdom boundary_distance roots performance "
        "constraints violations feasible score seconds provenance key alpha ascent casadi sampled"
    ).split()
)

#: The relative agreement asked of numbers a stored grade holds twice (its area and the sum of
#: its pockets', its gain norm and its K's): the two are computed from the same floats by sums
#: of a few terms, so they agree to rounding (1e-15); 1e-9 leaves room for summation order.
AGREE = 1e-9


def _agree(a: float, b: float, scale: float = 0.0) -> bool:
    return abs(a - b) <= AGREE * max(abs(a), abs(b), scale) + 1e-300


def decode_grade(d: dict) -> Candidate:
    """The candidate of a candidate-store entry ``d``, checked field by field against what
    :func:`grade` writes (:class:`~design.execution.store.BadEntry` naming the first field that
    is not): exact types, finite numbers, whole non-negative counts, bounded lists, the measure's
    unit, and the relations every grade holds (the area is the sum of the pockets', the pocket
    count their number, the norm that of K, the status agrees with the schedule, the violations
    and the roots' certificate, the constraints' verdicts with their values and bounds).
    What depends on the problem (K's shape, the box, the plant's poles, the weights) is checked
    by :func:`check_grade`."""
    if not isinstance(d, dict):
        raise BadEntry(f"result: a {type(d).__name__}, not an object")
    unknown = sorted(set(d) - GRADE_KEYS)
    if unknown:
        raise BadEntry(f"result: unknown key {unknown[0]!r}")
    missing = [k for k in Candidate.STORED_KEYS if k not in d]
    if missing:
        raise BadEntry(f"result: not a candidate, no {', '.join(missing)}")
    f = "result."
    status = text(d["status"], f + "status", choices=[s.value for s in CandidateStatus])
    text(d.get("label", ""), f + "label")
    text(d.get("reason"), f + "reason", none=True)
    K = matrix(d["K"], f + "K")
    norm = number(d.get("gain_norm"), f + "gain_norm", lo=0)
    if not _agree(norm, float(np.linalg.norm(K))):
        raise BadEntry(f"{f}gain_norm: {norm} is not the norm of K ({np.linalg.norm(K)})")
    unit = text(d.get("measure_unit"), f + "measure_unit", none=True, choices=("s", "s^2"))
    pockets = whole(d["pockets"], f + "pockets", hi=MAX_ITEMS)
    area = number(d["stable_area"], f + "stable_area", lo=0, none=True)
    parts = items(
        d.get("pocket_areas", []),
        f + "pocket_areas",
        lambda x, n: number(x, n, lo=0, none=unit is None),
    )
    if unit is not None:
        if area is None or len(parts) != pockets or not _agree(area, sum(parts)):
            raise BadEntry(
                f"{f}stable_area: {area} {unit} is not the sum of {pockets} pockets {parts[:4]}"
            )
    elif area not in (None, 0.0) or any(x is not None for x in parts):
        raise BadEntry(f"{f}stable_area: {area} with no map (no measure unit)")
    unstable = whole(d.get("unstable_roots_at_origin"), f + "unstable_roots_at_origin", none=True)
    poles = items(
        d.get("delay_free_poles", []),
        f + "delay_free_poles",
        lambda x, n: items(x, n, number, length=2),
    )
    if unstable is not None and unstable != sum(1 for re, _ in poles if re > 0):
        raise BadEntry(f"{f}unstable_roots_at_origin: {unstable} disagrees with the poles")
    items(d.get("remarks", []), f + "remarks", text)
    schedule = d["schedule"]
    if not isinstance(schedule, dict):
        raise BadEntry(f"{f}schedule: not an object")
    plain(schedule, f + "schedule")
    items(schedule.get("tau"), f + "schedule.tau", lambda x, n: number(x, n, lo=0), none=True)
    schedulable = flag(d["schedulable"], f + "schedulable")
    if schedule.get("feasible", False) is not schedulable:
        raise BadEntry(f"{f}schedulable: {schedulable} disagrees with schedule.feasible")
    if schedulable and schedule.get("tau") is None:
        raise BadEntry(f"{f}schedule.tau: none for a schedulable candidate")
    text(d.get("inherent_verdict"), f + "inherent_verdict", none=True)
    number(d.get("inherent_re_sdom"), f + "inherent_re_sdom", none=True)
    re_sdom = number(d.get("scheduled_re_sdom"), f + "scheduled_re_sdom", none=True)
    number(d.get("boundary_distance"), f + "boundary_distance", lo=0, none=True)
    roots = d.get("roots")
    if roots is not None:
        if not isinstance(roots, dict):
            raise BadEntry(f"{f}roots: not an object")
        plain(roots, f + "roots")
        certified = flag(roots.get("certified"), f + "roots.certified")
        r = number(roots.get("re_sdom"), f + "roots.re_sdom", none=True)
        whole(roots.get("unstable"), f + "roots.unstable", none=True)
        whole(roots.get("N"), f + "roots.N", none=True)
    else:
        certified, r = None, None
    performance = d.get("performance")
    if performance is not None and not isinstance(performance, dict):
        raise BadEntry(f"{f}performance: not an object")
    plain(performance, f + "performance")
    cons = items(d.get("constraints", []), f + "constraints")
    for i, c in enumerate(cons):
        n = f"{f}constraints[{i}]"
        if not isinstance(c, dict):
            raise BadEntry(f"{n}: not an object")
        text(c.get("name"), n + ".name")
        v = number(c.get("value"), n + ".value", none=True)
        b = number(c.get("bound"), n + ".bound")
        holds = flag(c.get("holds"), n + ".holds", none=True)
        sense = text(c.get("sense"), n + ".sense", choices=("<=", ">="))
        if holds is not (None if v is None else (v <= b if sense == "<=" else v >= b)):
            raise BadEntry(f"{n}.holds: {holds} for {v} {sense} {b}")
        text(c.get("unit"), n + ".unit")
    violations = items(d["violations"], f + "violations", text)
    feasible = status == CandidateStatus.FEASIBLE.value
    if "feasible" in d and flag(d["feasible"], f + "feasible") is not feasible:
        raise BadEntry(f"{f}feasible: {d['feasible']} for status {status}")
    if feasible and (
        not schedulable or violations or re_sdom is None or any(c["holds"] is False for c in cons)
    ):
        raise BadEntry(f"{f}status: feasible, but not schedulable or a constraint fails")
    if feasible and roots is not None and (certified is not True or r != re_sdom):
        raise BadEntry(f"{f}roots: a feasible candidate's roots must be certified at Re s_dom")
    if status == CandidateStatus.INFEASIBLE.value and (not violations or not schedulable):
        raise BadEntry(f"{f}status: infeasible, but schedulable {schedulable}, no violation")
    if status == CandidateStatus.UNSCHEDULABLE.value and schedulable:
        raise BadEntry(f"{f}status: unschedulable, but schedulable")
    unmapped = unit is None and pockets == 0 and not schedulable and bool(violations)
    if status == CandidateStatus.INCONCLUSIVE.value and not unmapped:
        raise BadEntry(f"{f}status: inconclusive, but a map and a schedule")
    if status == CandidateStatus.UNCERTIFIED.value and not (unmapped or certified is False):
        raise BadEntry(f"{f}status: uncertified, but no uncertified roots and a map")
    number(d["score"], f + "score")
    number(d.get("seconds", 0.0), f + "seconds", lo=0)
    prov = d.get("provenance") or {}
    if not isinstance(prov, dict):
        raise BadEntry(f"{f}provenance: not an object")
    plain(prov, f + "provenance")
    text(d.get("key"), f + "key", none=True)
    number(d.get("alpha"), f + "alpha", none=True)
    plain(d.get("ascent"), f + "ascent")
    if d.get("ascent") is not None and not isinstance(d["ascent"], dict):
        raise BadEntry(f"{f}ascent: not an object")
    flag(d.get("casadi", False), f + "casadi")
    _check_sampled(d.get("sampled"), f + "sampled", feasible)
    return Candidate.from_stored(d)


def _check_sampled(s, f: str, feasible: bool) -> None:
    """A stored grade's sampled-loop record (:func:`design.grading.sampled.sampled_record`)."""
    if s is None:
        return
    if not isinstance(s, dict):
        raise BadEntry(f"{f}: not an object")
    plain(s, f)
    loop = text(s.get("loop"), f + ".loop", choices=("sampled", "continuous"))
    rate = number(s.get("decay_rate_per_s"), f + ".decay_rate_per_s", none=True)
    certified = flag(s.get("certified"), f + ".certified", none=True)
    number(s.get("rho"), f + ".rho", lo=0, none=True)
    number(s.get("sample_period_s"), f + ".sample_period_s", lo=0)
    items(s.get("samples", []), f + ".samples", lambda x, n: whole(x, n))
    if loop == "sampled" and (rate is None or certified is not True):
        raise BadEntry(f"{f}.loop: the sampled loop decides without a certified rate")
    if feasible and loop == "sampled" and rate >= 0:
        raise BadEntry(f"{f}.decay_rate_per_s: {rate} for a feasible candidate graded on it")


def check_grade(g: Candidate, problem, K, settings: dict, at=None) -> str | None:
    """Why the stored grade ``g`` cannot be the grade of gain ``K`` on ``problem`` with
    ``settings`` (at ``at``), or None when nothing says so. Checked: K's shape and entries
    (the key rounds K to 14 digits: the stored K must be the task's to that), the measure's
    unit for the number of delays and its size within the box (a stable area cannot exceed the
    box's area, nor a stable length its length), every pocket within the box, the operating
    point inside the box (at the fixed point when one is given), the delay-free poles
    (recomputed: the eigenvalues of the delay-free closed loop) and the score (recomputed from
    the grade's own figures and the weights)."""
    K = np.asarray(K, dtype=float)
    Kg = np.asarray(g.K, dtype=float)
    if Kg.shape != K.shape:
        return f"K is {Kg.shape[0]} x {Kg.shape[1]}, the plant's gain {K.shape[0]} x {K.shape[1]}"
    if not np.allclose(Kg, K, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(K).max()))):
        return "K is not the gain of its key"
    box = problem.box_list
    m = len(box)
    unit = {1: "s", 2: "s^2"}.get(m)
    unverified = g.status.group is StatusGroup.UNVERIFIED and g.measure_unit is None
    if g.measure_unit != unit and not unverified:
        return f"measure unit {g.measure_unit!r} for {m} delays (expected {unit!r})"
    size = float(np.prod([hi - lo for lo, hi in box]))
    cap = size * (1 + AGREE)
    if g.stable_area is not None and g.stable_area > cap:
        return f"stable measure {g.stable_area:.6g} {unit} exceeds the box's {size:.6g}"
    if any(a is not None and a > cap for a in g.pocket_areas):
        return f"a pocket larger than the box ({size:.6g} {unit})"
    tau = g.tau
    if tau is not None:
        if len(tau) != m:
            return f"an operating point of {len(tau)} delays for {m} lines"
        slack = 1e-9 * max(1.0, max(hi for _, hi in box))
        if any(t < lo - slack or t > hi + slack for t, (lo, hi) in zip(tau, box)):
            return f"operating point {list(tau)} s outside the box {box}"
    rule, expected = g.schedule.get("rule"), "scheduled" if at is None else "fixed"
    if rule is not None and rule != expected:
        return f"a {rule} operating point where the task's is {expected}"
    system = problem.with_gain(K, 1.0).system
    poles = np.linalg.eigvals(system.delay_free)
    stored = np.array([complex(re, im) for re, im in g.delay_free_poles])
    if len(stored) != len(poles):
        return f"{len(stored)} delay-free poles for {len(poles)} states"
    tol = 1e-8 * (1.0 + float(np.abs(poles).max()))
    if any(np.abs(stored - z).min() > tol for z in poles):
        return "delay-free poles that are not the closed loop's eigenvalues"
    want = score(g, settings["weights"])
    if not _agree(g.score, want, 1.0):
        return f"score {g.score:.6g}, its figures give {want:.6g}"
    return None


#: How grades are kept in the candidate store (:class:`design.execution.Codec`).
GRADES = Codec(encode=Candidate.to_dict, decode=decode_grade)


def grade_task(task) -> Candidate:
    """:func:`grade` of ``task = (problem, K, settings, label[, at])``; top level, so picklable."""
    problem, K, settings, label, *at = task
    return grade(problem, K, settings, label, at[0] if at else None)


def grade_all(executor, tasks: list, keys: list) -> list:
    """The candidates of ``tasks`` (each ``(problem, K, settings, label[, at])``) over
    ``executor``, the candidate store consulted first and filled as they finish.

    A grade taken from the store is checked against its task (:func:`check_grade`); one that
    fails is set aside with a warning and computed afresh."""
    grades = executor.map(grade_task, tasks, keys, codec=GRADES)
    store = getattr(executor, "store", None)
    if store is None:
        return grades
    redo = []
    for i, (g, t, k) in enumerate(zip(grades, tasks, keys)):
        if k is not None and k in store.served:
            problem, K, settings, _, *at = t
            why = check_grade(g, problem, K, settings, at[0] if at else None)
            if why is not None:
                store.set_aside(k, why)
                redo.append(i)
    if redo:
        fresh = executor.map(
            grade_task, [tasks[i] for i in redo], [keys[i] for i in redo], codec=GRADES
        )
        for i, g in zip(redo, fresh):
            grades[i] = g
    return grades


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
        "version": 6,  # 6: the sampled loop beside the continuous one (design.grading.sampled)
    }
    if not problem.units.seconds:  # a grade's texts name the time unit; seconds keep their keys
        payload["time_unit"] = problem.units.time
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
                R,
                system,
                at,
                inherent,
                Ts,
                margin_samples=settings["margin_samples"],
                time_unit=problem.units.time,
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
                time_unit=problem.units.time,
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
        # the filter before the twin: a tracking error the frequency response already puts
        # beyond its bound is not run (design.grading.tracking)
        early = frequency_filter(twin, sched.tau, cons, settings["twin_duration"])
        performance = (
            evaluate_performance(twin, sched.tau, want, settings["twin_duration"], early) or None
        )
    if sched.feasible and "min_delay_margin" in cons:
        # the delay margin at the operating point, exact from the CTCR curves
        dm = gain_margin(problem, K, sched.tau)
        performance = (performance or {}) | {
            "delay_margin": {"value": dm.value, "capped": dm.capped, "verdict": dm.verdict}
        }
    sampled = None
    if sched.feasible:
        sampled = _sampled(problem, K, sched, settings.get("loop", "auto"))
    rate = sched.re_sdom if sampled is None or sampled["loop"] != "sampled" else None
    if rate is None and sampled is not None:
        rate = sampled["decay_rate_per_s"]
    violations = performance_violations(performance, cons) + _violations(rate, cons)
    violations += margin_violations(performance, cons)
    if sampled is not None and sampled["loop"] == "sampled" and rate >= 0:
        # stable as the delay equation, unstable as the loop that runs (the hold's half sample)
        violations.insert(0, f"sampled loop: unstable, decay rate {rate:.4g} 1/s")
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
        constraints=constraint_records(cons, performance, sched, rate),
        violations=violations,
        score=0.0,
        seconds=0.0,
        sampled=sampled,
    )
    return replace(g, score=score(g, settings["weights"]), seconds=time.perf_counter() - t0)


def _sampled(problem, K, sched, setting: str) -> dict | None:
    """The sampled-loop record at the operating point (None: no sample grid, or not a
    feedback form, so no loop that runs to describe)."""
    if getattr(problem, "form", None) != "feedback" or problem.sample_period is None:
        return None
    return sampled_record(problem, K, sched.tau, sched.re_sdom, setting)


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


def constraint_records(cons: dict, performance, sched, rate: float | None = None) -> list:
    """Every constraint of ``cons`` with its value at the operating point, its bound and
    whether it holds (None: it could not be evaluated, e.g. no operating point or no run). The
    tracking bounds are in the named state's units, the others in 1/s (``max_re_sdom``: the
    grading loop's ``rate``, default the continuous Re s_dom), s (``settling_time``) or the
    H-infinity norm's (that of the plant's input to its states).
    The units are spelt for seconds, the program's own spelling for the problem's time unit
    (grades are stored and compared in it); the recommendation and the JSON the command line
    writes name them in the problem's unit (:meth:`problems.units.Units.unit_of`)."""
    rate = sched.re_sdom if rate is None else rate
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
        rec("max_re_sdom", rate if sched.feasible else None, cons["max_re_sdom"], "1/s")
    if "settling_time" in cons:
        st = (perf.get("impulse") or {}).get("settling_time_s")
        rec("settling_time", st, cons["settling_time"], "s")
    if "hinf" in cons:
        rec("hinf", (perf.get("hinf") or {}).get("value"), cons["hinf"], "")
    if "min_delay_margin" in cons:
        v = (perf.get("delay_margin") or {}).get("value")
        out.append(
            {
                "name": "min_delay_margin",
                "value": v,
                "bound": cons["min_delay_margin"],
                "sense": ">=",
                "holds": None if v is None else bool(v >= cons["min_delay_margin"]),
                "unit": "s",
            }
        )
    return out


def margin_violations(performance, cons) -> list:
    """The violation of the delay-margin floor (``min_delay_margin``), if any."""
    if "min_delay_margin" not in cons:
        return []
    v = ((performance or {}).get("delay_margin") or {}).get("value")
    b = cons["min_delay_margin"]
    if v is None or v < b:
        return [f"min_delay_margin: {v if v is None else round(v, 6)} < {b}"]
    return []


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
    re_sdom: min decay rate at the operating point, :attr:`Candidate.rate`); None when none is
    feasible.

    Where the objective or the area ties (within :data:`TIE_RTOL`; the whole box stable for
    several gains, so that each scores the box), the tie is broken by the most negative
    decay rate (:attr:`~design.grading.results.Candidate.rate`: Re s_dom at the operating
    point, or the sampled loop's rate where it grades): a saturated objective must not hand
    the choice to the first (often the weakest) gain graded. :func:`tie_break` says when it decided.
    """
    feas = [g for g in grades if g.feasible]
    if not feas:
        return None
    if rule == "re_sdom":
        return min(feas, key=lambda g: g.rate)
    return min(tied_best(feas, rule), key=lambda g: g.rate)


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
    best = min(tied, key=lambda g: g.rate)
    by = "the sampled loop's decay rate" if best.loop == "sampled" else "Re s_dom"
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
        "text": f"{why}: chosen by {by} among {len(tied)} tied candidates",
    }
