"""reports: the design report (HTML and PDF) and the figures, from computed results only.

- :class:`~reports.schema.ReportInput` — the report's input as typed sections; its
  ``from_dict`` checks the plain-data result dictionary the pipeline builds, ``to_dict``
  gives it back (:mod:`reports.schema`).
- :func:`~reports.render.write_report` — ``report.html`` and ``report.pdf`` (and the other
  files of the set) into a folder, atomically; :func:`~reports.render.render_html` — the
  HTML text alone. Both take a ``ReportInput`` or the plain dict.
- :class:`~reports.checks.ReportError` — a wrong field or figure, or a failed PDF; the
  message names the field.
- :mod:`reports.fileset` — the report's files (``report.html``, ``report.pdf``, ``result.json``,
  the figures) written as one set with a manifest: the previous set or the new one, never a
  mixture, after an error, an interrupt or a kill.
- :func:`~reports.render.package_versions` — installed versions, for the provenance section.
- The figure functions design uses: :func:`~reports.figures.stability_map_figure`,
  :func:`~reports.figures.dominant_map_figure`, :func:`~reports.figures.dominant_line_figure`,
  :func:`~reports.figures.schedule_figure`, :func:`~reports.figures.alpha_scan_figure`,
  :func:`~reports.sim_figures.tracking_figure`, :func:`~reports.sim_figures.disturbance_figure`,
  :func:`~reports.sim_figures.twin_figure`, :func:`~reports.sim_figures.twin_plot` (what
  :meth:`design.twin.Simulation.plot` draws with) and
  :func:`~reports.sim_figures.section_v_figures`.
  They are imported on first use, so that importing the package for the report alone does not
  import matplotlib. The figures named like their modules are imported from those modules,
  ``from reports.pareto_figure import pareto_figure`` (likewise ``transitions_figure`` and
  ``whatif_figure``): as attributes of the package these names are the modules.

The package computes no number: every number shown is read from its input and only formatted.
"""

from __future__ import annotations

import importlib

from .checks import ReportError
from .render import package_versions, render_html, write_report
from .schema import (
    CaseSection,
    DesignSection,
    ProblemSection,
    ReportInput,
    ReproductionRow,
    ScheduleEntry,
    Simulation,
)

# figure function -> the module that defines it (imported when the name is first used)
_FIGURES = {
    "alpha_scan_figure": "figures",
    "dominant_line_figure": "figures",
    "dominant_map_figure": "figures",
    "schedule_figure": "figures",
    "stability_map_figure": "figures",
    "disturbance_figure": "sim_figures",
    "section_v_figures": "sim_figures",
    "tracking_figure": "sim_figures",
    "twin_figure": "sim_figures",
    "twin_plot": "sim_figures",
}

__all__ = [
    "ReportInput",
    "ProblemSection",
    "DesignSection",
    "CaseSection",
    "ScheduleEntry",
    "Simulation",
    "ReproductionRow",
    "ReportError",
    "write_report",
    "render_html",
    "package_versions",
    *_FIGURES,
]


def __getattr__(name: str):
    if name in _FIGURES:
        value = getattr(importlib.import_module(f".{_FIGURES[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_FIGURES))
