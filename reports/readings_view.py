"""The readings part of the report's reproduction section, as the template shows it.

Reads ``result["readings"]`` (built by :func:`design.jobs.paper.readings.readings_section` and the
main job's readings stage) and lays it out: the side-by-side table of the paper's claims under
the model as printed and under each reading, the count of agreeing claims per column, the study
table of the readings tried and the K_T2 what-if with its figure. It computes no number; it
only picks fields and checks their shape (a :class:`reports.checks.ReportError` names the
field at fault).

Schema of ``result["readings"]``::

    {"method": text, "notes": [text],
     "columns": [{"key": text, "label": text (required), "kind": "printed" | "reading",
                  "changes": text, "why": text, "agree": int (required), "total": int
                  (required), "distance": number,
                  "numbers": {"re_sdom": {"case_i P2": number, ...}, "pockets": {case: int},
                              "stable_area": {case: number}}}],
     "rows": [{"id": text, "claim": text, "paper": text,
               "cells": [{"computed": text, "agree": true | false | null, "note": text}]}],
     "closest": {"key": text, "label": text, "agree": int, "total": int, "text": text},
     "whatif": {"problem": text, "method": text, "sentences": [text], "figures": [figref],
                "scan": the result of design.studies.transitions.transitions}}
"""

from __future__ import annotations

from .checks import ReportError

__all__ = ["readings_view"]


def _fail(where, reason):
    raise ReportError(f"{where}: {reason}")


def readings_view(sec, figs) -> dict | None:
    """The template's view of ``result["readings"]`` (None when absent)."""
    if not sec:
        return None
    w = "result.readings"
    if not isinstance(sec, dict):
        _fail(w, "must be a dict")
    cols = sec.get("columns")
    if not isinstance(cols, list) or not cols:
        _fail(f"{w}.columns", "must be a non-empty list")
    for i, c in enumerate(cols):
        for key in ("label", "agree", "total"):
            if not isinstance(c, dict) or key not in c:
                _fail(f"{w}.columns[{i}].{key}", "is required")
    rows = sec.get("rows") or []
    for i, r in enumerate(rows):
        cells = r.get("cells") if isinstance(r, dict) else None
        if not isinstance(cells, list) or len(cells) != len(cols):
            _fail(f"{w}.rows[{i}].cells", f"must have one cell per column ({len(cols)})")
        for j, c in enumerate(cells):
            if c.get("agree") not in (True, False, None):
                _fail(f"{w}.rows[{i}].cells[{j}].agree", "must be true, false or null")
    study = []
    keys = ("case_i P2", "case_ii P3", "case_ii P4", "case_ii P5")
    for c in cols:
        nums = c.get("numbers") or {}
        re = nums.get("re_sdom") or {}
        study.append(
            {
                "label": c["label"],
                "changes": c.get("changes", ""),
                "why": c.get("why", ""),
                "agree": c["agree"],
                "total": c["total"],
                "re": [re.get(k) for k in keys],
                "pockets_ii": (nums.get("pockets") or {}).get("case_ii"),
                "area_ii": (nums.get("stable_area") or {}).get("case_ii"),
                "distance": c.get("distance"),
                "kind": c.get("kind", "reading"),
            }
        )
    wi = sec.get("whatif")
    whatif = None
    if wi:
        scan = wi.get("scan") or {}
        grid = []
        for r in list(scan.get("rows") or []) + list(scan.get("extended") or []):
            pts = r.get("points") or {}
            grid.append(
                {
                    "value": r.get("value"),
                    "status": r.get("status"),
                    "pockets": r.get("pockets"),
                    "area": r.get("stable_area"),
                    "upper": r.get("upper"),
                    "upper_area": r.get("upper_area"),
                    "re": [(pts.get(p) or {}).get("re_sdom") for p in scan.get("points", [])],
                    "outside": r in (scan.get("extended") or []),
                }
            )
        whatif = {
            "problem": wi.get("problem", ""),
            "method": wi.get("method", ""),
            "sentences": wi.get("sentences") or [],
            "grid": grid,
            "points": scan.get("points") or [],
            "name": scan.get("name", ""),
            "figures": figs.many(
                wi.get("figures"), f"{w}.whatif.figures", "What-if on a plant parameter"
            ),
        }
    return {
        "method": sec.get("method", ""),
        "notes": sec.get("notes") or [],
        "columns": cols,
        "rows": rows,
        "closest": sec.get("closest") or {},
        "study": study,
        "study_keys": ["P2 (case I)", "P3", "P4", "P5"],
        "whatif": whatif,
    }
