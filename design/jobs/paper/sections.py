"""The main job's design section and summary, from the paper's two design searches."""

from __future__ import annotations

from design.search.spec import parse_design

from design.jobs.study_design import alpha_scan, candidate_row, ranked

__all__ = ["chosen_design", "design_section", "summary"]


def chosen_design(designs) -> str:
    """The key of the search whose best candidate the report recommends: the larger score of
    the searches' best feasible candidates (the first search when none has one)."""
    keys = [k for k, (_, r) in designs.items() if r.best is not None]
    if not keys:
        return next(iter(designs))
    return max(keys, key=lambda k: designs[k][1].best.score)


def design_section(designs, fig_dir, figures) -> dict:
    """The report's design section: the best candidates of the paper's two searches, the
    alpha-scan figure and the notes (plain data for the report)."""
    cands = []
    chosen = None
    shown = 10
    pick = chosen_design(designs)
    for key, (prob, r) in designs.items():
        order = ranked(r)
        best_key = None if r.best is None else r.best.key
        keep = order[:shown] + [g for g in order[shown:] if g.casadi or g.key == best_key]
        entries = parse_design(prob).entries
        for g in keep:
            row = candidate_row(g, entries, False)
            cands.append(row)
            if g.key == best_key:
                row["note"] = f"best of the {r.search['kind']} search"
                if key == pick and chosen is None:
                    row["chosen"] = True
                    chosen = row["name"]
    ra = designs["paper_alpha"][1]
    drawn = alpha_scan(ra, fig_dir, figures, "Alpha search on the paper's K", paper=0.1)
    rs = designs["paper_structured"][1]
    total = sum(len(r.candidates) for _, r in designs.values())
    notes = [
        f"The table shows the {shown} best candidates of each search (and the CasADi "
        f"refinement); all {total} graded candidates are in result.json under "
        f"design.all_candidates.",
        f"Constraints (both searches): {ra.spec['constraints']} (RMS tracking errors on "
        f"the twin at the scheduled point in m and rad; Re s_dom in 1/s); objective "
        f"weights {ra.spec['weights']}; choice rule '{ra.spec['choose']}'.",
        f"Alpha search: {ra.search['evaluations']} candidates; best alpha {ra.best.alpha:.5g}"
        if ra.best
        else "Alpha search: no feasible alpha.",
    ]
    if "casadi" in rs.search:
        c = rs.search["casadi"]
        notes.append(
            f"CasADi refinement (IPOPT, roots as variables) at {c['tau']}: Re s_dom "
            f"{c['re_sdom_before']:.4g} -> {c['re_sdom_after']:.4g} 1/s "
            f"({c['status']}, verified by the certified engine: {c['verified']}); "
            f"re-graded as the candidate 'structured: casadi refinement'."
        )
    notes.append(
        "Gains: alpha candidates are alpha K with the paper's K (eq. 12); structured "
        "candidates list the four free entries of K (row, column from 0), the others "
        "being zero as in the paper's block-diagonal K."
    )
    return {
        "method": "Nominal gain as given (the paper's K and 0.1 K), then an alpha search "
        "(grid + bracket refinement) and a structured search over the four "
        "nonzero entries of K (differential evolution + Nelder-Mead + CasADi); "
        "every candidate mapped by CTCR, scheduled, graded by its rightmost root "
        "and simulated on the twin.",
        "candidates": cands,
        "chosen": chosen,
        "notes": notes,
        "all_candidates": {k: [g.to_dict() for g in r.candidates] for k, (_, r) in designs.items()},
        "figures": [
            {
                "file": "design_alpha_scan.png",
                "caption": "Stable area and pocket count along the alpha search",
            }
        ]
        if drawn
        else [],
    }


def summary(rows, maps, designs) -> str:
    """The report's opening paragraph, every number read from the computed results (``rows``:
    the reproduction table's rows): the designs first, then the maps and the reproduction's
    score (the reproduction itself comes after the evidence for the design)."""
    m1, m2 = maps
    agree = sum(1 for r in rows if r["agree"] is True)
    ra = designs["paper_alpha"][1]
    rs = designs["paper_structured"][1]
    parts = []
    if ra.best:
        parts.append(
            f"The alpha search picks alpha = {ra.best.alpha:.4g} "
            f"(area {ra.best.stable_area:.4f} s^2, {ra.best.pockets} pockets)"
        )
    if rs.best:
        parts.append(
            f"the structured search finds a gain with area {rs.best.stable_area:.4f} s^2 under "
            "the same tracking bound"
        )
    s = ("; ".join(parts) + ". ") if parts else "Neither design search found a feasible gain. "
    s = s[0].upper() + s[1:]
    s += (
        f"With the paper's printed model, case I has {len(m1.pockets)} stable pocket "
        f"(area {m1.stable_area:.4f} s^2) and case II has {len(m2.pockets)} "
        f"(area {m2.stable_area:.4f} s^2), as in the paper's Figs. 3 and 4. "
        f"{agree} of {len(rows)} reproduced claims agree; the printed Re s_dom values and some "
        f"point classifications do not come out of the printed model (see the reproduction "
        f"table)."
    )
    return s
