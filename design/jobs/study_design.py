"""Report pieces of a study (:mod:`design.jobs.study`): the design section and the paper's rows.

:func:`design_section` turns the result of :func:`design.engine.run_design` (a
:class:`~design.grading.results.DesignResult`) into the report's design section, plain data
(candidates ranked, the chosen one marked, an alpha-scan figure for an alpha search).
:func:`reproduction_rows` gives, for the paper's own problems only, one row per claim of the
paper about that case's named points; agreement is decided by the stated rule in each row, never
by copying the paper's numbers.
"""

from __future__ import annotations

import numpy as np

from design.grading.results import DesignResult

__all__ = ["PAPER_CLAIMS", "design_section", "reproduction_rows"]

SHOWN = 12  # candidates listed in the table; all are in result.json

# The seed paper's claims about named points, per case (DOMAIN section 5, P4 as printed first):
# (point, verdict the paper gives, Re s_dom the paper prints or None, where it says so).
PAPER_CLAIMS = {
    "case_i": [
        ("P1", "stable", None, "Figs. 3, 5"),
        ("P2", "stable", -0.38, "section V"),
        ("Q", "unstable", None, "section IV"),
    ],
    "case_ii": [
        ("P1", "stable", None, "Figs. 4, 6"),
        ("P3", "stable", -1.02, "section V"),
        ("P4", "stable", -0.8, "section V"),
        ("P5", "stable", None, "section V"),
        ("P6", "unstable", None, "section IV"),
        ("P7", "stable", None, "section IV"),
        ("Q", "stable", None, "section IV"),
    ],
}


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


def design_section(problem, r: DesignResult, fig_dir, figures) -> dict:
    """The report's design section of one ``run_design`` result (plain data for the report)."""
    from design.search.spec import parse_design

    entries = parse_design(problem).entries
    unit = {"s": "stable length (s)", "s^2": "stable area (s^2)"}
    ranked = sorted(r.candidates, key=lambda g: (not g.feasible, -g.score))
    best_key = r.best.key if r.best is not None else None
    rows = []
    for g in ranked[:SHOWN]:
        rows.append(candidate_row(g, entries, g.key == best_key))
    measure = unit.get(
        ranked[0].measure_unit if ranked else None, "stable measure (none: no exact map)"
    )
    notes = [
        (
            f"The table lists the {min(SHOWN, len(ranked))} best of {len(ranked)} graded "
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
    out = {
        "method": f"{r.search['kind']} search over the gain; every candidate mapped "
        f"(CTCR for one or two delays), scheduled from the inherent delays and "
        f"graded by its rightmost root.",
        "candidates": rows,
        "chosen": next((x["name"] for x in rows if x["chosen"]), None),
        "chosen_key": best_key,  # the chosen design's "key" in all_candidates
        "notes": notes,
        "all_candidates": [g.to_dict() for g in r.candidates],
    }
    al = [g for g in r.candidates if g.alpha is not None and g.stable_area is not None]
    if len(al) >= 2:
        from reports.figures import alpha_scan_figure

        alpha_scan_figure(
            [g.alpha for g in al],
            [max(g.stable_area, 1e-300) for g in al],
            [g.pockets for g in al],
            [g.feasible for g in al],
            fig_dir / "design_alpha_scan.png",
            chosen=r.best.alpha if r.best else None,
            title=f"Alpha search, {problem.title}",
            measure=measure,
        )
        figures["design_alpha_scan.png"] = fig_dir / "design_alpha_scan.png"
        out["figures"] = [
            {
                "file": "design_alpha_scan.png",
                "caption": f"{measure} and region count along the alpha search",
            }
        ]
    return out


def _paper_case(problem):
    from problems.load import load_problem

    for key in PAPER_CLAIMS:
        if load_problem(key).sha256 == problem.sha256:
            return key
    return None


def reproduction_rows(problem, case) -> list:
    """The paper's claims about this case's named points; [] for any other problem."""
    key = _paper_case(problem)
    if key is None:
        return []
    verdicts = case["map"]["points"]
    roots = case["dominant"]["points"]
    rows = []
    for point, says, re_paper, where in PAPER_CLAIMS[key]:
        if point not in verdicts:
            continue
        got = verdicts[point]
        re = roots.get(point, {}).get("real")
        row = {
            "claim": f"{point} is {says}" + (f", Re s_dom = {re_paper}" if re_paper else ""),
            "point": point,
            "case": "problem",
            "tau": got["tau"],
            "paper": f"{says}"
            + (f", Re s_dom = {re_paper} 1/s" if re_paper else "")
            + f" ({where})",
            "computed": f"{got['verdict']} ({got['unstable_roots']} unstable roots)"
            + (f", Re s_dom = {re:.3f} 1/s" if re is not None else ""),
        }
        agree = got["verdict"] == says
        if re_paper is not None:
            digits = 2 if abs(re_paper * 10 - round(re_paper * 10)) > 1e-9 else 1
            agree = agree and re is not None and round(re, digits) == re_paper
            row["note"] = f"agree = same verdict and Re s_dom equal at {digits} decimal(s)"
        else:
            row["note"] = "agree = same verdict"
        row["agree"] = bool(agree)
        rows.append(row)
    return rows
