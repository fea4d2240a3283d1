"""What-if studies: the grade of the problem's gain as one parameter moves along a range.

The parameter is one entry of the gain in use, ``K[i,j]`` (0-based row and column of
K = alpha K0, the other entries held), the scale ``alpha`` of K' = alpha K0 (the seed paper's
section III, step iii), or a parameter of the plant with the gain held: ``plant.NAME`` (a
physical parameter of a model-based plant, e.g. ``plant.K_T2``) or ``plant.A[i,j]`` /
``plant.B[i,j]`` (an entry of a matrix plant). Two parameters varied together give a grid
(:func:`whatif_grid`), drawn as heat maps. Each value is graded by
:func:`design.grading.grader.grade` through a :class:`design.execution.Executor`, so the
points run in parallel and land in the same content-keyed store as the design sweeps: a what-if
over gains a design already graded recomputes nothing.

The result is a :class:`~design.studies.whatif_results.WhatIfResult`: the parameter, its
values, the problem's own value of it, the gain used at each value and one
:class:`~design.studies.whatif_results.WhatIfRow` of grade summaries per value; its plain data
(``to_dict()``) is what ``delaysched whatif --json`` writes. Errors name this module's own
arguments (``name``, ``values``, ...); the command line names its ``--vary`` flag instead.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields

import numpy as np

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots

from design.grading.grader import candidate_key, grade_all
from design.grading.results import Candidate
from design.search.spec import parse_design
from design.studies.parameters import check_values, current_value, parse_name, parse_vary, variant
from design.studies.whatif_results import WhatIfResult, WhatIfRow, WhatIfStatus

__all__ = [
    "whatif",
    "whatif_grid",
    "parse_name",
    "parse_vary",
    "ROW_KEYS",
    "WhatIfResult",
    "WhatIfRow",
]

#: The keys of each row of :func:`whatif`'s result, in order (the fields of a row).
ROW_KEYS = tuple(f.name for f in fields(WhatIfRow))


def _points(problem, K) -> dict:
    """Certified Re s_dom and the verdict at every named point of the problem, for gain K."""
    system = problem.with_gain(K, 1.0).system
    out = {}
    for name, tau in problem.points.items():
        r = rightmost_roots(system, tau)
        re = float(r.dominant.real)
        out[name] = {
            "tau": list(tau),
            "re_sdom": re,
            "certified": bool(r.certified),
            "verdict": ("stable" if re < 0 else "unstable") if r.certified else "inconclusive",
        }
    return out


def _finite(x):
    """A float for JSON: None when missing or not finite (inf distance when no boundary)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def whatif_row(value, K, g: Candidate, key: str, points=None) -> WhatIfRow:
    """The row of one value: the grade's summary (:data:`ROW_KEYS`) and its row status."""
    tr = (g.performance or {}).get("tracking") or {}
    if g.status.group == "unverified":
        # the map's two counting routes, or the map and the certified roots, disagreed
        status = WhatIfStatus.INCONCLUSIVE
    elif g.feasible:
        status = WhatIfStatus.FEASIBLE
    elif g.schedulable:
        status = WhatIfStatus.INFEASIBLE  # schedulable, but a constraint of [design] fails
    else:
        status = WhatIfStatus.UNSCHEDULABLE  # no safe scheduled point in any pocket
    sched = g.schedule or {}
    return WhatIfRow(
        value=[float(v) for v in value] if isinstance(value, list) else float(value),
        K=np.asarray(K, float).tolist(),
        status=status,
        pockets=int(g.pockets),
        stable_area=None if g.stable_area is None else float(g.stable_area),
        pocket_areas=[None if a is None else float(a) for a in g.pocket_areas],
        schedulable=bool(g.schedulable),
        scheduled_tau=None if sched.get("tau") is None else [float(t) for t in sched["tau"]],
        scheduled_re_sdom=_finite(g.scheduled_re_sdom),
        boundary_distance=_finite(g.boundary_distance),
        inherent_verdict=g.inherent_verdict,
        inherent_re_sdom=_finite(g.inherent_re_sdom),
        tracking_rms={n: _finite(v) for n, v in (tr.get("rms") or {}).items()},
        gain_norm=float(g.gain_norm),
        violations=list(g.violations),
        feasible=bool(g.feasible),
        score=float(g.score),
        key=key,
        points=points or {},
    )


def whatif(problem, name: str, values, executor, settings: dict | None = None) -> WhatIfResult:
    """Candidate the problem's gain at each value of one parameter.

    Parameters
    ----------
    problem : problems.problem.Problem
        A feedback-form problem.
    name : str
        ``"alpha"`` (K' = alpha K0), ``"K[i,j]"``: entry (i, j), 0-based, of the gain in use
        K = alpha K0, the other entries held at their values, or a plant parameter with the
        gain held: ``"plant.NAME"`` (model-based plant) or ``"plant.A[i,j]"``/``"plant.B[i,j]"``.
    values : sequence of float
        The values of the parameter (finite; positive for alpha).
    executor : design.execution.Executor
        Evaluates the grades (in parallel, through its store).
    settings : dict, optional
        Grading settings; default those of the problem's ``[design]`` table
        (:meth:`design.search.spec.DesignSpec.grading_settings`, defaults when there is none).

    Returns
    -------
    WhatIfResult
        The parameter, its values, the problem's own value of it and one :class:`WhatIfRow`
        per value (an inconclusive map gives an ``INCONCLUSIVE`` row and the sweep goes on).

    Raises
    ------
    ctcr.errors.InputError
        On a raw-form problem or a bad name (field ``name``) or a bad value (field
        ``values``).
    """
    kind, entry = parse_name(name, problem, "name")
    name = "".join(name.split())
    values = list(values)
    check_values(name, values, problem, "values")
    values = [float(v) for v in values]
    common = _grade_all(
        problem, [[(kind, entry, v)] for v in values], values, name, executor, settings
    )
    return WhatIfResult(
        **common,
        name=name,
        kind=kind,
        entry=_entry_out(entry),
        current=current_value(problem, kind, entry),
        values=values,
    )


def whatif_grid(
    problem, first: tuple, second: tuple, executor, settings: dict | None = None
) -> WhatIfResult:
    """Candidate the problem's gain on the grid of two parameters (``first``, ``second``).

    Each of ``first`` and ``second`` is ``(name, values)`` as for :func:`whatif`. The rows run
    over the grid with the second parameter fastest; each row's ``value`` is the pair. The
    result has ``names``, ``kinds``, ``entries``, ``current`` (pairs), ``grid`` (the two value
    lists) and ``rows``; the rest as :func:`whatif`. Errors name ``first`` or ``second``.
    """
    (n1, v1), (n2, v2) = first, second
    specs = []
    for arg, (name, values) in (("first", (n1, v1)), ("second", (n2, v2))):
        kind, entry = parse_name(name, problem, arg)
        values = [float(v) for v in values]
        check_values(name, values, problem, arg)
        specs.append(("".join(name.split()), kind, entry, values))
    if specs[0][0] == specs[1][0]:
        raise InputError("second", specs[0][0], "the two parameters must differ")
    (a, ka, ea, va), (b, kb, eb, vb) = specs
    pairs = [(x, y) for x in va for y in vb]
    common = _grade_all(
        problem,
        [[(ka, ea, x), (kb, eb, y)] for x, y in pairs],
        [list(p) for p in pairs],
        f"{a},{b}",
        executor,
        settings,
    )
    return WhatIfResult(
        **common,
        names=[a, b],
        kinds=[ka, kb],
        entries=[_entry_out(ea), _entry_out(eb)],
        current=[current_value(problem, ka, ea), current_value(problem, kb, eb)],
        grid=[va, vb],
    )


def _entry_out(entry):
    if entry is None or isinstance(entry, str):
        return entry
    return list(entry)


def _grade_all(problem, changes, values, name, executor, settings):
    """The fields of a :class:`WhatIfResult` that every study has: one row per change set (the
    variant problem's grade through the executor and the certified roots at its named points),
    the settings used, the grades computed and reused, and the seconds taken."""
    t0 = time.perf_counter()
    computed0, reused0 = executor.computed, executor.reused
    variants = [variant(problem, c) for c in changes]
    settings_used = None
    tasks, keys = [], []
    for (prob, K), v in zip(variants, values):
        st = settings if settings is not None else parse_design(prob).grading_settings()
        settings_used = settings_used or st
        label = f"{name}=" + (
            ",".join(f"{x:.6g}" for x in v) if isinstance(v, list) else f"{v:.6g}"
        )
        tasks.append((prob, K, st, label))
        keys.append(candidate_key(prob, K, st))
    grades = grade_all(executor, tasks, keys)
    rows = [
        whatif_row(v, K, g, k, _points(prob, K))
        for (prob, K), v, g, k in zip(variants, values, grades, keys)
    ]
    return {
        "problem": problem.title,
        "problem_sha256": problem.sha256,
        "settings": settings_used,
        "rows": rows,
        "computed": executor.computed - computed0,
        "reused": executor.reused - reused0,
        "seconds": time.perf_counter() - t0,
    }
