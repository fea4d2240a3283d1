"""The paper's claims under other readings of its model, scored side by side with the printed one.

(About 440 lines, above the project's usual 400: scoring a reading and building its report
section read the same per-reading numbers, so they stay in one module.)

A reading (the ``[readings]`` table of ``problems/case_i.toml`` and ``case_ii.toml``) changes
some parameters or the delay lines of both cases. :func:`reading_inputs` computes, for the two
problems of a reading, everything the reproduction rules
(:func:`design.jobs.paper.reproduction.reproduction_rows`) read, with the main job's own stage code:

- the exact CTCR maps of both cases and the verdict at every named point (stage 1);
- the certified rightmost roots at the points whose Re s_dom a rule reads (case I: P2; case II:
  P3, P4, P5), each checked against the map's count; no dominant-root map is computed, so
  "the fastest point" is the fastest of these points and of the schedule from the inherent
  delays (the schedule's own search of the reachable pockets);
- the four schedules (stage 3) and the twin runs of section V (stage 4).

:func:`score_reading` applies the rules to them; :func:`readings_section` lays the readings
beside the printed model's rows for the report, counts the agreeing claims of each and names the
reading that comes closest. Nothing here copies a number of the paper into a result.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots

from design.execution.pool import Executor
from design.jobs.paper.cases import case_map, case_schedules
from design.jobs.paper.claims import CLAIMS, PAPER_RE_SDOM
from design.jobs.paper.reproduction import ClaimNumbers, reproduction_rows
from design.jobs.paper.section_v import section_v
from design.jobs.stages import FastestPoint, fastest_reachable
from design.studies.transitions import transitions

__all__ = [
    "ReadingInputs",
    "reading_inputs",
    "score_reading",
    "common_readings",
    "readings_section",
    "readings_stage",
    "readings_task",
    "ROOT_POINTS",
    "WHATIF",
]

#: The named points whose certified Re s_dom a reproduction rule reads, per case.
ROOT_POINTS = {"case_i": ("P2",), "case_ii": ("P3", "P4", "P5")}


@dataclass(frozen=True)
class ReadingInputs:
    """What the reproduction rules read, for one reading: ``numbers`` (the verdicts, the
    certified roots at :data:`ROOT_POINTS`, the fastest of those points, the maps, schedules
    and twin runs) and the ``seconds`` they took."""

    numbers: ClaimNumbers
    seconds: float


def _point_roots(prob, m, names) -> dict:
    """Certified rightmost roots at the named points, in the fields of the main job's
    ``dominant.points`` (so the same rules read them)."""
    out = {}
    for name in names:
        tau = prob.points[name]
        r = rightmost_roots(prob.system, tau, 4)  # as design.jobs.stages.point_roots does
        d = r.dominant
        q = m.query(tau)
        out[name] = {
            "tau": list(tau),
            "real": float(d.real),
            "imag": abs(float(d.imag)),
            "time_constant": 1.0 / abs(float(d.real)) if d.real < 0 else None,  # where stable
            "unstable_roots": int(np.sum(r.roots.real > 0)),
            "ctcr_unstable_roots": q.unstable_roots,
            "agree": (d.real < 0) == (q.verdict == "stable"),
            "certified": bool(r.certified),
            "status": r.status,
        }
    return out


def _best_of_points(prob, pts) -> FastestPoint:
    """The fastest stable point among ``pts`` reachable from the inherent delays."""
    src = "the certified roots at " + ", ".join(pts) + " (no dominant-root map for a reading)"
    col = lambda key: np.array([p[key] for p in pts.values()])  # noqa: E731
    stable = (col("real") < 0) & col("agree").astype(bool)
    return fastest_reachable(col("tau"), col("real"), col("imag"), stable, prob.inherent, src)


def reading_inputs(case_i, case_ii) -> ReadingInputs:
    """Compute what the reproduction rules need for the two problems of a reading.

    Parameters
    ----------
    case_i, case_ii : problems.problem.Problem
        The paper's two gain cases under the reading (e.g. ``load_problem("case_ii")
        .with_reading("hub_constant")``), or as printed.

    Returns
    -------
    ReadingInputs
        Maps, certified roots at :data:`ROOT_POINTS`, schedules and twin runs.
    """

    t0 = time.perf_counter()
    verdicts, re_sdom, fastest = {}, {}, {}
    maps = []
    for key, prob in (("case_i", case_i), ("case_ii", case_ii)):
        m, points, _ = case_map(prob)
        maps.append(m)
        pts = _point_roots(prob, m, ROOT_POINTS[key])
        verdicts[key] = {n: v.verdict for n, v in points.items()}
        re_sdom[key] = {n: p["real"] for n, p in pts.items()}
        fastest[key] = _best_of_points(prob, pts)
    schedules = case_schedules(case_i, case_ii, *maps)
    runs = section_v(case_i, case_ii)
    numbers = ClaimNumbers(verdicts, re_sdom, fastest, tuple(maps), schedules, runs)
    return ReadingInputs(numbers, time.perf_counter() - t0)


def score_reading(case_i, case_ii, name: str = "") -> dict:
    """The reproduction rows of one reading, its agree count and its key numbers (plain data).

    Top level and picklable: the main job maps it over worker processes.
    """
    inp = reading_inputs(case_i, case_ii)
    rows = reproduction_rows(inp.numbers)
    return {
        "name": name,
        "rows": rows,
        "agree": sum(1 for r in rows if r["agree"] is True),
        "total": len(rows),
        "numbers": inp.numbers.table(),
        "seconds": inp.seconds,
    }


def common_readings(case_i, case_ii) -> list:
    """The names of the readings both cases define, in case II's order; the same changes in both.

    Raises
    ------
    ctcr.errors.InputError
        ``readings.NAME`` when the two files give one reading different changes.
    """
    names = [n for n in case_ii.readings if n in case_i.readings]
    for n in names:
        if case_i.readings[n]["changes"] != case_ii.readings[n]["changes"]:
            raise InputError(
                f"readings.{n}",
                case_ii.readings[n]["changes"],
                "differs between case_i and case_ii; a reading is of the model, "
                "the same in both cases",
            )
    return names


def _changes_text(changes: dict) -> str:
    return ", ".join(f"{k} = {v}" for k, v in changes.items()) or "none"


def _distance(numbers: dict) -> float:
    """Sum of |Re s_dom - paper| over the three printed values (1/s): the tie-break."""
    got = numbers["re_sdom"]
    return float(sum(abs(got[f"{case} {pt}"] - v) for (case, pt), v in PAPER_RE_SDOM.items()))


def readings_section(printed_rows, printed_numbers, scored, readings_meta) -> dict:
    """The report's side-by-side table and study of the readings (plain data).

    Parameters
    ----------
    printed_rows : list of dict
        The main job's reproduction rows (model as printed, its own rules and numbers).
    printed_numbers : dict
        The printed model's key numbers, as :meth:`ClaimNumbers.table` gives them.
    scored : list of dict
        :func:`score_reading` of each reading, in display order.
    readings_meta : dict
        name -> {"changes": dict, "why": text} (the problem files' ``[readings]``).

    Returns
    -------
    dict
        ``columns`` (printed model first: key, label, kind, changes, why, agree, total,
        distance, numbers), ``rows`` (one per claim: id, claim, paper, cells in column order),
        ``closest`` (the reading with most agreeing claims, ties broken by the smallest
        ``distance``; text and key), ``method`` and ``notes``.
    """
    cols = [
        {
            "key": "printed",
            "label": "Model as printed (the paper's table)",
            "kind": "printed",
            "changes": "none",
            "why": "The paper's parameter table as "
            "printed, misprints of the equations corrected (docs/theory.md).",
            "agree": sum(1 for r in printed_rows if r["agree"] is True),
            "total": len(printed_rows),
            "numbers": printed_numbers,
            "distance": _distance(printed_numbers),
        }
    ]
    for s in scored:
        meta = readings_meta[s["name"]]
        cols.append(
            {
                "key": s["name"],
                "label": f"Reading '{s['name']}' (not the paper)",
                "kind": "reading",
                "changes": _changes_text(meta["changes"]),
                "why": meta["why"],
                "agree": s["agree"],
                "total": s["total"],
                "numbers": s["numbers"],
                "distance": _distance(s["numbers"]),
                "seconds": s["seconds"],
            }
        )
    by_id = [{r["id"]: r for r in rows} for rows in [printed_rows] + [s["rows"] for s in scored]]
    rows = []
    for c in CLAIMS:
        if not any(c.id in b for b in by_id):
            continue
        first = next(b[c.id] for b in by_id if c.id in b)
        cells = [
            (
                {
                    "computed": b[c.id]["computed"],
                    "agree": b[c.id]["agree"],
                    "note": b[c.id].get("note", ""),
                }
                if c.id in b
                else {"computed": "not scored", "agree": None, "note": ""}
            )
            for b in by_id
        ]
        rows.append({"id": c.id, "claim": first["claim"], "paper": first["paper"], "cells": cells})
    printed_re = ("p2_re", "p3_re", "p4_stable_re")
    matched = [
        cols[j]["label"]
        for j in range(len(cols))
        if all(r["cells"][j]["agree"] is True for r in rows if r["id"] in printed_re)
    ]
    ranked = sorted(cols, key=lambda c: (-c["agree"], c["distance"]))
    best = ranked[0]
    closest = {
        "key": best["key"],
        "label": best["label"],
        "agree": best["agree"],
        "total": best["total"],
        "text": (
            f"{best['label']} comes closest: {best['agree']} of {best['total']} "
            f"claims agree ("
            + "; ".join(f"{c['label']}: {c['agree']}" for c in cols if c is not best)
            + f"). Tie-break: the sum of |Re s_dom - printed value| over P2 "
            f"(case I), P3 and P4 (case II), {best['distance']:.3f} 1/s for it. "
            f"The three printed Re s_dom values are all reproduced by: "
            + (", ".join(matched) if matched else "none of these models")
            + "."
        ),
    }
    return {
        "method": "Each reading's column is computed by the workbench from the two problem "
        "files with the reading's changes applied: the exact CTCR maps of case I "
        "and case II (verdicts at every named point), the certified rightmost "
        "roots at P2 (case I), P3, P4 and P5 (case II), the four delay schedules "
        "and the twin runs of section V, decided by the same rules as the model "
        "as printed. A reading has no 200 x 200 dominant-root map: its fastest "
        "point is the fastest of those certified points and of the schedule from "
        "the inherent delays (the printed model's column adds the map).",
        "columns": cols,
        "rows": rows,
        "closest": closest,
        "notes": [f"{c['label']}: {c['changes']}. {c['why']}" for c in cols[1:]],
    }


#: The plant what-if of the report: the hub motor's constant of case II over the issue's range.
WHATIF = {
    "name": "plant.K_T2",
    "start": 0.015,
    "stop": 0.05,
    "steps": 15,
    "points": ("P3", "P4", "P5"),
}


def _transitions_task(case_ii, steps=None):
    w = WHATIF
    values = np.linspace(w["start"], w["stop"], steps or w["steps"])
    return transitions(case_ii, w["name"], values, points=w["points"])


def _sentences(tr) -> list:
    """What the scan found, in words, every number read from ``tr``."""
    name = tr["name"].removeprefix("plant.")
    lo, hi = tr["values"][0], tr["values"][-1]
    out = []
    for t in tr["transitions"]:
        where = ("inside" if t["inside_range"] else "outside") + f" the range [{lo:g}, {hi:g}]"
        if t["at"] is None:
            val = f"between {t['lo']:.5g} and {t['hi']:.5g}"
        elif t["point"] is not None:
            val = f"at {name} = {t['at']:.5g}"
        else:
            val = f"at {name} = {t['at']:.4g} (bracket [{t['lo']:.5g}, {t['hi']:.5g}])"
        out.append(
            f"{t['what'][0].upper()}{t['what'][1:]} {val}, {where}; grid bracket "
            f"[{t['grid_bracket'][0]:.4g}, {t['grid_bracket'][1]:.4g}], refined by "
            f"{t['method']}, {t['evaluations']} evaluations."
        )
    rows = tr["rows"] + tr["extended"]
    mapped = [r for r in rows if r["status"] == "mapped"]
    for a, b in zip(mapped, mapped[1:]):
        if a["pockets"] != b["pockets"]:
            out.append(
                f"The pocket count goes from {a['pockets']} at {name} = "
                f"{a['value']:.4g} to {b['pockets']} at {b['value']:.4g} (grid "
                f"bracket, not refined)."
            )
    for i, r in enumerate(rows):
        if r["status"] != "mapped":
            nb = [
                q
                for q in (rows[i - 1] if i else None, rows[i + 1] if i + 1 < len(rows) else None)
                if q is not None and q["status"] == "mapped"
            ]
            out.append(
                f"The exact map is inconclusive at {name} = {r['value']:.4g} (its two "
                f"counting paths disagreed: {r['reason']}); neighbouring values have "
                + " and ".join(f"{q['pockets']} pockets ({q['value']:.4g})" for q in nb)
                + ". The value is shown, not scored."
            )
    return out


def readings_task(task):
    """One task of the readings stage (top level: it runs in a worker process).

    ``("reading", case_i, case_ii, name)`` is :func:`score_reading` of the reading's two
    problems; ``("scan", case_ii, steps)`` the K_T2 transitions scan of :data:`WHATIF`
    (``steps`` values, None for its own).
    """
    kind, *args = task
    if kind == "reading":
        return score_reading(*args)
    if kind == "scan":
        return _transitions_task(*args)
    raise ValueError(f"not a readings task: {kind!r}")


def readings_stage(
    case_i,
    case_ii,
    printed_rows,
    printed_numbers,
    fig_dir,
    figures,
    workers=None,
    executor=None,
    steps=None,
) -> dict:
    """The main job's readings stage: score every reading both case files name, scan K_T2.

    Returns the report's readings section (:func:`readings_section` beside the printed model's
    ``printed_rows`` and :class:`ClaimNumbers` ``printed_numbers``, plus ``whatif``: the K_T2
    scan of case II with its transitions, sentences and figure) and draws the figure into
    ``figures``. The readings and the scan are the tasks of one
    :meth:`design.execution.Executor.map`: over ``executor`` when one is given, else over a
    local executor of ``workers`` processes (default the CPU count, at most one per task),
    closed when the stage ends. ``steps`` is the scan's number of K_T2 values (default
    :data:`WHATIF`'s).
    """

    from reports.transitions_figure import transitions_figure  # lazy: matplotlib

    names = common_readings(case_i, case_ii)
    # one map: the scan, then the readings in display order (a pool starts them in this order)
    tasks = [("scan", case_ii, steps)] + [
        ("reading", case_i.with_reading(r), case_ii.with_reading(r), r) for r in names
    ]
    if executor is None:
        n = max(1, min(workers or os.cpu_count() or 1, len(tasks)))
        with Executor(workers=n) as ex:
            tr, *scored = ex.map(readings_task, tasks, desc="readings")
    else:
        tr, *scored = executor.map(readings_task, tasks, desc="readings")
    sec = readings_section(printed_rows, printed_numbers.table(), scored, case_ii.readings)
    fig = "whatif_kt2_case_ii.png"
    marks = {
        f"reading '{r}'": case_ii.readings[r]["changes"]["K_T2"]
        for r in names
        if set(case_ii.readings[r]["changes"]) == {"K_T2"}
    }
    transitions_figure(
        tr, fig_dir / fig, title=f"{case_ii.title}: what if K_T2 changes", marks=marks
    )
    figures[fig] = fig_dir / fig
    sec["whatif"] = {
        "problem": case_ii.title,
        "scan": tr,
        "sentences": _sentences(tr),
        "figures": [
            {
                "file": fig,
                "caption": "Case II as the hub motor's torque "
                "constant K_T2 moves (gain held): stable-pocket areas from the "
                "exact maps and the certified Re s_dom at P3, P4, P5; dashed: "
                "the refined transitions",
            }
        ],
        "method": f"Exact CTCR map and certified rightmost roots at "
        f"{', '.join(tr['points'])} at {len(tr['values'])} values of "
        f"K_T2 from {tr['values'][0]:g} to {tr['values'][-1]:g} N m/A "
        f"(the gain K' = 0.1 K held), extended past the range while the "
        f"upper pocket lasts; every change between two grid values "
        f"refined (a point's crossing by Brent's method on its certified "
        f"Re s_dom, a pocket change by bisection on the map to "
        f"{tr['xtol']:g} N m/A, a tenth of the last printed digit of the "
        f"table's motor constants). The upper pocket is a stable pocket "
        f"apart from the inherent delays' one whose tau2-extent overlaps "
        f"{tr['upper_band'][0]:g}-{tr['upper_band'][1]:g} s (the band of "
        f"the paper's points P5, P7, Q, P4 in it).",
    }
    return sec
