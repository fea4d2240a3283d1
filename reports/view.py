"""What the report's template reads: the typed input laid out section by section.

:func:`build_view` picks fields of a :class:`reports.schema.ReportInput`, resolves its figure
references in document order (:class:`reports.embed.FigureFiles`) and says which sections are
present; it computes no number. The newer sections have their builders in their own modules,
:mod:`reports.readings_view`, :mod:`reports.retune_view` and
:mod:`reports.recommendation_view` (the recommendation that opens the report); the methods
text is written from the problem by :mod:`reports.methods_view`, and :mod:`reports.layout`
orders the sections (a paper's reproduction as the appendix) and so the figure numbers.

Where one quantity is shown in two sections it is read from one field: the schedule section's
entry of the recommended design is the recommendation's own point; the dominant-root section
prints the scheduled point of its case from the schedule entry beside the map's fastest grid
point, each labelled for what it is; pockets are numbered from 1 everywhere (a schedule's
``pocket`` field is the index into the map's pockets, from 0).
"""

from __future__ import annotations

from .embed import FigureFiles
from .labels import as_units
from .layout import arrange, figure_order
from .methods_view import methods_view
from .readings_view import readings_view
from .recommendation_view import recommendation_view
from .margin_view import margin_front_view
from .retune_view import pareto_view, retune_view
from .schema import ReportInput

__all__ = ["SECTIONS", "build_view", "recommended_schedule"]

# (id, heading), in the order of the report.
SECTIONS = (
    ("problem", "The problem"),
    ("design", "Design method and graded candidates"),
    ("maps", "Stability maps"),
    ("dominant", "Dominant-root maps"),
    ("schedule", "Delay-scheduling recommendation"),
    ("retune", "Schedule the delays or re-tune the gain?"),
    ("pareto", "Speed against tracking"),
    ("margin_front", "Speed against delay margin"),
    ("tracking", "Tracking"),
    ("disturbance", "Disturbance rejection"),
    ("reproduction", "Reproduction of the paper's claims"),
    ("methods", "Methods and references"),
    ("provenance", "Provenance"),
)


def _problem(v: dict, prob) -> None:
    """The problem section's entries of the view ``v``."""
    v["problem"] = prob.to_dict()
    lines = prob.lines
    groups = lines.groups if lines is not None else []
    kind = lines.kind if lines is not None else "measurement"
    pool = (prob.state_names if kind == "measurement" else prob.input_names) or []
    dnames = (lines.names if lines is not None else None) or [
        f"tau{k + 1}" for k in range(len(groups))
    ]
    v["delay_lines"] = [
        {
            "name": dnames[k],
            "lines": [pool[i] if isinstance(i, int) and 0 <= i < len(pool) else str(i) for i in g],
        }
        for k, g in enumerate(groups)
    ]
    v["line_kind"] = kind
    v["delay_names"] = dnames or [f"tau{k + 1}" for k in range(len(prob.box or []))]
    pars = []
    for name, p in (prob.parameters or {}).items():
        if isinstance(p, dict):
            pars.append(
                {
                    "name": name,
                    "value": p.get("value"),
                    "unit": p.get("unit", ""),
                    "meaning": p.get("meaning", ""),
                }
            )
        else:
            pars.append({"name": name, "value": p, "unit": "", "meaning": ""})
    v["parameters"] = pars


def recommended_schedule(rec: dict | None, problem: dict | None) -> dict | None:
    """The schedule section's entry of the recommended design: the very numbers of the
    recommendation (``rec``, :func:`reports.recommendation_view.recommendation_view`), laid
    out as a schedule entry; None without a recommended design."""
    d = (rec or {}).get("design")
    if not d or d.get("tau") is None:
        return None
    base = rec.get("baseline") or {}
    s_dom = d.get("s_dom")
    inherent = base.get("tau") or (problem or {}).get("inherent")
    return {
        "title": "The recommended design" + (f" ({rec['problem']})" if rec.get("problem") else ""),
        "recommended": True,
        "inherent": inherent,
        "samples": d.get("samples_added"),
        "scheduled": d["tau"],
        "real": d.get("re_sdom"),
        "imag": abs(s_dom[1]) if s_dom and len(s_dom) > 1 else None,
        "time_constant": d.get("time_constant"),
        "margin_samples": d.get("margin_samples"),
        "distance": d.get("delay_margin"),
        "distance_note": d.get("delay_margin_note"),
        "rationale": "The gain and delays of the recommendation (page 1) and of the chosen "
        "candidate of the design section; the entries after it schedule the problem's given "
        "gain.",
        "figures": [],
    }


def _case_schedule(scheds: list, key: str, problem: dict | None) -> dict | None:
    """The schedule entry of the case ``key`` from the problem's inherent delays (the first
    entry of the case when none starts there); None when the case has no feasible one."""
    mine = [s for s in scheds if s.get("case") == key and s.get("scheduled") is not None]
    inherent = (problem or {}).get("inherent")
    same = [s for s in mine if inherent is not None and s.get("inherent") == inherent]
    pick = (same or mine or [None])[0]
    return None if pick is None else {k: x for k, x in pick.items() if k != "figures"}


def _provenance(inp: ReportInput) -> dict:
    """The provenance section, the problems' hashes listed when the input does not list them."""
    prov = inp.provenance.to_dict()
    problems = prov.get("problems")
    if problems is None:
        problems = []
        prob = inp.problem
        if prob and prob.sha256:
            problems.append(
                {
                    "name": prob.title,
                    "source": prob.to_dict().get("source", ""),
                    "sha256": prob.sha256,
                }
            )
        for key, case in (inp.cases or {}).items():
            if case.problem_sha256:
                problems.append({"name": case.title, "source": key, "sha256": case.problem_sha256})
    return {**prov, "problems": problems}


def build_view(inp: ReportInput, figs: FigureFiles) -> dict:
    """What the template shows, section by section; figures resolved in document order.

    ``v["u"]`` holds the unit labels of the problem's time unit (seconds when the problem
    section gives no ``units``: :meth:`problems.units.Units.labels`), ``v["state_units"]`` the
    states' units by name."""
    prob = inp.problem
    units = as_units(prob.units if prob else None)
    v: dict = {
        "title": inp.title,
        "summary": inp.summary,
        "recommendation": recommendation_view(inp.recommendation, units),
        "u": units.labels(),
        "state_units": dict(units.states),
    }
    if prob:
        _problem(v, prob)
    if v.get("title") is None:
        v["title"] = "Design report" + (f": {prob.title}" if prob else "")
    cases = inp.cases or {}
    v["case_names"] = {k: c.title for k, c in cases.items()}

    design = inp.design
    if design and (design.method or design.candidates):
        cands = [c.to_dict() for c in design.candidates or []]
        cols = [
            c
            for c in (
                "method",
                "alpha",
                "K",
                "pockets",
                "stable_area",
                "best_tau",
                "best_real",
                "margin",
                "grade",
                "status",
                "note",
            )
            if any(c in x for x in cands)
        ]
        v["design"] = {
            "method": design.method,
            "candidates": cands,
            "columns": cols,
            "chosen": design.chosen,
            "notes": design.notes or [],
            "figures": figs.many(design.figures, "result.design.figures", "Design search"),
        }

    maps, doms = [], []
    for key, case in cases.items():
        f = case.figures or {}
        if case.map is not None or "map" in f:
            fig = (
                figs.get(
                    f["map"], f"result.cases.{key}.figures.map", f"Stability map, {case.title}"
                )
                if "map" in f
                else None
            )
            maps.append({"key": key, "case": case.to_dict(), "map": case.map or {}, "figure": fig})
    for key, case in cases.items():
        f = case.figures or {}
        if case.dominant is not None or "dominant" in f:
            fig = (
                figs.get(
                    f["dominant"],
                    f"result.cases.{key}.figures.dominant",
                    f"Rightmost root over the delay plane, {case.title}",
                )
                if "dominant" in f
                else None
            )
            doms.append(
                {"key": key, "case": case.to_dict(), "dominant": case.dominant or {}, "figure": fig}
            )
    v["maps"], v["dominant"] = maps, doms

    scheds = [
        {
            **s.to_dict(),
            "figures": figs.many(
                s.figures, f"result.schedule[{i}].figures", "Delay-scheduling recommendation"
            ),
        }
        for i, s in enumerate(inp.schedules)
    ]
    for s in scheds:  # pockets are numbered from 1 in the report, as in the pocket tables
        if isinstance(s.get("pocket"), int):
            s["pocket_number"] = s["pocket"] + 1
    rec_entry = recommended_schedule(v["recommendation"], v.get("problem"))
    if rec_entry is not None:
        scheds = [rec_entry, *scheds]
    v["schedule"] = scheds
    for d in doms:  # the scheduled point of the case, beside the map's fastest grid point
        d["scheduled"] = _case_schedule(scheds, d["key"], v.get("problem"))
    v["retune"] = retune_view(inp.schedule_or_retune, figs)
    v["pareto"] = pareto_view(inp.pareto, figs)
    v["margin_front"] = margin_front_view(inp.margin_front, figs)

    sims = {"tracking": [], "disturbance": []}
    for i, s in enumerate(inp.simulations or []):
        sims[s.kind].append(
            {
                **s.to_dict(),
                "figures": figs.many(s.figures, f"result.simulations[{i}].figures", s.title),
            }
        )
    v["tracking"], v["disturbance"] = sims["tracking"], sims["disturbance"]
    v["reproduction"] = [r.to_dict() for r in inp.reproduction or []]
    v["variants"] = [x.to_dict() for x in inp.reproduction_variants or []]
    v["readings"] = readings_view(inp.readings, figs)
    v["method_topics"] = {
        "design": "design" in v,
        "maps": bool(maps),
        "dominant": bool(doms),
        "schedule": bool(scheds),
        "simulation": bool(sims["tracking"] or sims["disturbance"]),
    }
    if inp.provenance is not None and inp.provenance.to_dict():  # {} counts as absent
        v["provenance"] = _provenance(inp)
    v["methods"], v["references"] = methods_view(v, inp.methods or [])

    present = {
        "problem": "problem" in v,
        "design": "design" in v,
        "maps": bool(maps),
        "dominant": bool(doms),
        "schedule": bool(scheds),
        "retune": bool(v["retune"]),
        "pareto": bool(v["pareto"]),
        "margin_front": bool(v["margin_front"]),
        "tracking": bool(v["tracking"]),
        "disturbance": bool(v["disturbance"]),
        "reproduction": bool(v["reproduction"] or v["variants"] or v["readings"]),
        "methods": bool(v["methods"] or v["references"]),  # nothing to say: no section
        "provenance": "provenance" in v,
    }
    v["sections"], v["appendix"] = arrange(
        v, [{"id": s, "heading": h} for s, h in SECTIONS if present[s]]
    )
    v["numbers"] = {s["id"]: s["number"] for s in v["sections"]}
    figs.renumber(figure_order(v, v["sections"]))
    v["omitted"] = [h for s, h in SECTIONS if not present[s]]
    why = inp.skipped or {}
    v["omitted_why"] = [
        h + (f" ({why[s]})" if why.get(s) else "") for s, h in SECTIONS if not present[s]
    ]
    v["figures"] = figs.used
    return v
