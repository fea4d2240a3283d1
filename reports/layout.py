"""The order of the report's sections: the evidence for the recommendation, then an appendix.

A report that reproduces a paper (its input has reproduction rows, variants or readings) puts
that reproduction in an appendix at the end, "Appendix A: reproduction of the paper": the
claims table and its readings, and every section whose figures are all analogues of the
paper's figures (a figure reference with a ``paper`` field: the maps, the dominant-root maps
and the twin runs of the paper's section V). The sections that carry the recommendation (the
problem, the design, the delay scheduling, the schedule-or-retune answer and the speed
against tracking) and the methods and provenance stay in the main body, in the order of
:data:`reports.view.SECTIONS`. Main sections are numbered 1, 2, ...; appendix sections A.1,
A.2, ...

:func:`figure_order` lists the view's figures in the order the template prints them, so that
:meth:`reports.embed.FigureFiles.renumber` can number them as they appear.
"""

from __future__ import annotations

from .embed import Figure

__all__ = ["APPENDIX_HEADING", "SECTION_KEYS", "arrange", "figure_order"]

APPENDIX_HEADING = "Appendix A: reproduction of the paper"

#: The view's entries each section is drawn from (for :func:`figure_order`).
SECTION_KEYS = {
    "problem": ("problem",),
    "design": ("design",),
    "maps": ("maps",),
    "dominant": ("dominant",),
    "schedule": ("schedule",),
    "retune": ("retune",),
    "pareto": ("pareto",),
    "margin_front": ("margin_front",),
    "tracking": ("tracking",),
    "disturbance": ("disturbance",),
    "reproduction": ("reproduction", "variants", "readings"),
    "methods": (),
    "provenance": (),
}


def _figures(x) -> list[Figure]:
    """The figures inside the view entry ``x``, depth first in its own order."""
    if isinstance(x, Figure):
        return [x]
    if isinstance(x, dict):
        return [f for y in x.values() for f in _figures(y)]
    if isinstance(x, (list, tuple)):
        return [f for y in x for f in _figures(y)]
    return []


def _reproduces_paper(v: dict, sid: str) -> bool:
    """A section whose figures are all analogues of the paper's figures (at least one)."""
    figs = [f for k in SECTION_KEYS.get(sid, ()) for f in _figures(v.get(k))]
    return bool(figs) and all(f.paper for f in figs)


def arrange(v: dict, sections: list[dict]) -> tuple[list[dict], dict | None]:
    """The ``sections`` of the view ``v`` (``[{"id", "heading"}]`` in :data:`SECTIONS`
    order) in the report's order, numbered, each marked ``appendix`` True or False; and the
    appendix (``{"heading", "first", "text"}``, None when there is none)."""
    has_repro = any(s["id"] == "reproduction" for s in sections)
    appendix = (
        [s for s in sections if s["id"] == "reproduction" or _reproduces_paper(v, s["id"])]
        if has_repro
        else []
    )
    inside = {s["id"] for s in appendix}
    # the provenance (command, files, stage times) is back matter: after the appendix
    back = [s for s in sections if s["id"] == "provenance"] if appendix else []
    main = [s for s in sections if s["id"] not in inside and s not in back]
    for n, s in enumerate(main, 1):
        s.update(number=str(n), appendix=False)
    for n, s in enumerate(appendix, 1):
        s.update(number=f"A.{n}", appendix=True)
    for s in back:
        s.update(number="", appendix=False)
    if not appendix:
        return main, None
    moved = [s["heading"].lower() for s in appendix if s["id"] != "reproduction"]
    text = (
        "The reproduction of the paper: "
        + (", ".join(moved) + " (the analogues of the paper's figures), and " if moved else "")
        + "the paper's claims against what this workbench computes."
    )
    return main + appendix + back, {
        "heading": APPENDIX_HEADING,
        "first": appendix[0]["id"],
        "text": text,
    }


def figure_order(v: dict, sections: list[dict]) -> list[Figure]:
    """The figures of the view in the order the template prints them (section by section)."""
    return [f for s in sections for k in SECTION_KEYS.get(s["id"], ()) for f in _figures(v.get(k))]
