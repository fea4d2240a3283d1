"""The two-stage search's multistart study, used by bench_structured.py only: the feasible
ascent of :mod:`design.search.two_stage` from many starts, and what stops each start.

Test-only code (a study of the method, not a design mode), so it lives with the benchmarks.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from ctcr.errors import InputError
from design.search.area_ascent import area_ascent
from design.search.structure import with_entries
from design.search.two_stage import constrained_ascent


def multistart_study(
    problem,
    K,
    entries,
    bounds,
    grade_batch,
    constraints,
    *,
    starts: int = 32,
    seed: int = 0,
    per_start_budget: int = 6,
    workers: int = 2,
) -> dict:
    """The feasible ascent from many starts: the best found and what stops each start.

    Starts: the nominal entries (when inside ``bounds``) and scrambled Sobol points (seeded),
    all graded in one batch. A feasible start is ascended by :func:`constrained_ascent`. An
    infeasible one is first ascended without constraints (L-BFGS-B on the area, maps only,
    :func:`design.search.area_ascent.area_ascent`) and its path bisected for a feasible
    iterate, ``workers`` grades per round; from that iterate the feasible ascent goes on. Each
    start spends at most ``per_start_budget`` grades beyond its own.

    Returns
    -------
    dict
        ``starts`` (per start: start entries and its verdict, the area reached, feasible or
        not, ``stopped_by``, active bounds, grades and maps used), ``best`` (the best feasible
        grade or None), ``grades``, ``evaluations``, ``map_evaluations``.
    """

    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        raise InputError("design.search.starts", starts, "must be a whole number >= 1")
    lo, hi = np.array(bounds, dtype=float).T
    x_nom = np.array([K[i][j] for i, j in entries], dtype=float)
    pts = [x_nom] if np.all((x_nom >= lo) & (x_nom <= hi)) else []
    n_sob = starts - len(pts)
    if n_sob > 0:
        m = int(np.ceil(np.log2(n_sob)))
        pts += list(qmc.scale(qmc.Sobol(len(lo), seed=seed).random_base2(m)[:n_sob], lo, hi))
    g_start = grade_batch(
        [with_entries(K, entries, x) for x in pts], [f"study start {q}" for q in range(len(pts))]
    )
    grades, rows, maps = list(g_start), [], 0
    for q, (x0, g0) in enumerate(zip(pts, g_start)):
        row = {
            "start": [float(v) for v in x0],
            "start_area": g0.stable_area,
            "start_feasible": bool(g0.feasible),
            "grades": 1,
            "maps": 0,
        }
        used = 0
        if not g0.feasible:
            run = area_ascent(problem, K, entries, bounds, x0, maxfun=15)
            maps += run["evaluations"]
            row["maps"] += run["evaluations"]
            row["unconstrained_area"] = run["area"]
            path = run["path"]
            feas, bad = None, g0
            order = _spread(len(path) - 1)
            while order and used < per_start_budget and feas is None:
                ks, order = order[: min(workers, per_start_budget - used)], order[workers:]
                gs = grade_batch(
                    [with_entries(K, entries, path[k][0]) for k in ks],
                    [f"study {q} path step {k}" for k in ks],
                )
                used += len(gs)
                grades += gs
                for gg in gs:
                    if gg.feasible and (feas is None or gg.stable_area > feas.stable_area):
                        feas = gg
                    elif not gg.feasible:
                        bad = gg
            if feas is None:
                row.update(
                    area=0.0,
                    feasible=False,
                    active_bounds=run["active_bounds"],
                    stopped_by="no feasible iterate on the ascent path: "
                    + "; ".join(bad.violations or ["not schedulable"]),
                )
                row["grades"] += used
                rows.append(row)
                continue
            g0 = feas
        r = constrained_ascent(
            problem,
            K,
            entries,
            bounds,
            g0,
            grade_batch,
            constraints,
            budget=max(0, per_start_budget - used),
            workers=workers,
            label=f"study {q}",
        )
        grades += r["grades"]
        maps += r["map_evaluations"]
        row.update(
            area=r["area"],
            x=r["x"],
            feasible=True,
            stopped_by=r["stopped_by"],
            active_bounds=r["active_bounds"],
            on_bound=r["on_bound"],
        )
        row["grades"] += used + r["evaluations"]
        row["maps"] += r["map_evaluations"]
        rows.append(row)
    feas = [g for g in grades if g.feasible]
    best = max(feas, key=lambda g: g.stable_area or 0.0) if feas else None
    return {
        "starts": rows,
        "best": best,
        "grades": grades,
        "evaluations": len(grades),
        "map_evaluations": maps,
    }


def _spread(n: int) -> list:
    """Path indices 1..n, the end first, then halves, quarters, ... (a bisection's order)."""
    out, seen = [], {0}
    for k in [n] + [int(round(n * f)) for f in (0.5, 0.75, 0.25, 0.875, 0.625, 0.375, 0.125)]:
        if k not in seen and 0 < k <= n:
            seen.add(k)
            out.append(k)
    out += [k for k in range(n, 0, -1) if k not in seen]
    return out
