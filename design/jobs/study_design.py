"""The design section of a report: candidate rows, the ranking, the alpha-scan figure.

:func:`design_section` turns the result of :func:`design.engine.run_design` (a
:class:`~design.grading.results.DesignResult`) into the study's design section, plain data
(candidates ranked, the chosen one marked, an alpha-scan figure for an alpha search). The
pieces it is built from (:func:`ranked`, :func:`candidate_row`, :func:`alpha_scan`) also build
the main job's design section (:mod:`design.jobs.paper.sections`).
"""

from __future__ import annotations

import numpy as np

from design.grading.results import DesignResult
from design.search.spec import parse_design

__all__ = ["gain_text", "candidate_row", "ranked", "alpha_scan", "design_section"]

SHOWN = 12  # candidates listed in the table; all are in result.json


def gain_text(K, entries) -> str:
    """The free entries of K (or all nonzero ones), e.g. 'K00 = 4.543, K02 = 0.2611'."""
    K = np.asarray(K)
    idx = entries or [tuple(ij) for ij in np.argwhere(K != 0)]
    return ", ".join(f"K{i}{j} = {K[i, j]:.4g}" for i, j in idx)


def candidate_row(g, entries, chosen: bool) -> dict:
    """One row of the report's candidate table for the grade ``g``."""
    if g.alpha is not None:
        name = f"alpha = {g.alpha:.5g}"
    elif g.casadi:
        name = "CasADi refinement: " + gain_text(g.K, entries)
    else:
        name = gain_text(g.K, entries)
    sched = g.schedule
    return {
        "name": name,
        "pockets": g.pockets,
        "stable_area": g.stable_area,
        "best_tau": sched["tau"],
        "best_real": g.scheduled_re_sdom,
        "margin": (
            sched["safe_margin_samples"] * sched["sample_period"] if g.schedulable else None
        ),
        "grade": g.score,
        "status": "feasible" if g.feasible else ("; ".join(g.violations) or "not schedulable"),
        "chosen": chosen,
    }


def ranked(r: DesignResult) -> list:
    """The graded candidates of a search, the feasible ones first, each part by falling
    score."""
    return sorted(r.candidates, key=lambda g: (not g.feasible, -g.score))


def alpha_scan(
    r: DesignResult, fig_dir, figures, title: str, *, measure=None, paper=None, units=None
) -> bool:
    """Draw the alpha-scan figure (``design_alpha_scan.png``) of a search's alpha candidates
    with a stable measure, the chosen alpha and (``paper``) the paper's alpha marked; False,
    and no figure, with fewer than two such candidates. ``measure`` labels the measure's axis
    (the figure's default: stable area, in the square of ``units``' time unit)."""
    al = [g for g in r.candidates if g.alpha is not None and g.stable_area is not None]
    if len(al) < 2:
        return False
    # reports.figures imports matplotlib: loaded when the first figure is drawn
    from reports.figures import alpha_scan_figure  # lazy: matplotlib

    path = fig_dir / "design_alpha_scan.png"
    alpha_scan_figure(
        [g.alpha for g in al],
        [max(g.stable_area, 1e-300) for g in al],  # a log axis
        [g.pockets for g in al],
        [g.feasible for g in al],
        path,
        chosen=r.best.alpha if r.best else None,
        paper=paper,
        title=title,
        units=units,
        **({} if measure is None else {"measure": measure}),
    )
    figures[path.name] = path
    return True


def design_section(problem, r: DesignResult, fig_dir, figures) -> dict:
    """The report's design section of one ``run_design`` result (plain data for the report)."""
    entries = parse_design(problem).entries
    u = problem.units
    unit = {"s": f"stable length ({u.time})", "s^2": f"stable area ({u.area})"}
    order = ranked(r)
    best_key = r.best.key if r.best is not None else None
    rows = [candidate_row(g, entries, g.key == best_key) for g in order[:SHOWN]]
    measure = unit.get(
        order[0].measure_unit if order else None, "stable measure (none: no exact map)"
    )
    notes = [
        (
            f"The table lists the {min(SHOWN, len(order))} best of {len(order)} graded "
            f"candidates; all are in result.json under design.all_candidates."
        ),
        (
            f"Constraints: {r.spec['constraints'] or 'none'}; objective weights "
            f"{r.spec['weights']}; choice rule '{r.spec['choose']}'. The 'stable area' "
            f"column is the {measure}."
        ),
        f"Nominal gain: {r.nominal.get('method', 'given')}.",
    ]
    if r.best is None:
        notes.append("No candidate meets the constraints: nothing is presented as a design.")
    tie = r.search.get("tie_break")
    if r.best is not None and tie and tie.get("chosen_key") == r.best.key:
        notes.append(f"The choice: {tie['text']}.")
    out = {
        "method": f"{r.kind} search over the gain; every candidate mapped "
        f"(CTCR for one or two delays), "
        + (
            "graded at its fixed operating point"
            if r.candidates and all(g.schedule.get("rule") == "fixed" for g in r.candidates)
            else "scheduled from the inherent delays"
        )
        + " and graded by its certified rightmost root.",
        "candidates": rows,
        "chosen": next((x["name"] for x in rows if x["chosen"]), None),
        "chosen_key": best_key,  # the chosen design's "key" in all_candidates
        "notes": notes,
        "all_candidates": [g.to_dict() for g in r.candidates],
    }
    if alpha_scan(r, fig_dir, figures, f"Alpha search, {problem.title}", measure=measure, units=u):
        out["figures"] = [
            {
                "file": "design_alpha_scan.png",
                "caption": f"{measure} and region count along the alpha search",
            }
        ]
    return out
