"""The recommendation that opens the report: what to run, against what is run today.

Reads ``result["recommendation"]`` (built by the design layer from the chosen candidate and the
baseline, the given gain at the inherent delays) and lays it out as the template's rows. It
computes no number: it picks fields, checks their shape (a :class:`reports.checks.ReportError`
names the field at fault) and pairs the design's value with the baseline's.

Schema of ``result["recommendation"]``::

    {"headline": text (required), "status": text, "message": text, "search": text,
     "problem": text (the problem the design is of, when the report has several),
     "delay_names": [text], "sample_period": number,
     "design": point | null, "baseline": point | null,
     "constraints": [{"name": text (required), "unit": text, "sense": text,
                      "bound": number (required), "value": number | null,
                      "holds": bool | null, "baseline_value": number | null,
                      "baseline_holds": bool | null}],
     "warnings": [text], "gain_text": text}

    point = {"label": text, "status": text, "feasible": bool, "reason": text | null,
             "K": matrix, "alpha": number | null, "tau": tau | null,
             "samples_added": [int] | null, "re_sdom": number | null,
             "s_dom": [re, im] | null, "time_constant": number | null (only where stable),
             "delay_margin": number | null, "delay_margin_note": text | null,
             "margin_samples": int | null}
"""

from __future__ import annotations

from .checks import check_matrix, fail, need_dict, typed
from .labels import as_units

__all__ = ["recommendation_view"]

#: The rows of the comparison table: (label, field of a point); ``{time}`` and ``{rate}`` are
#: the problem's units (:meth:`problems.units.Units.labels`).
ROWS = (
    ("delays ({time})", "tau"),
    ("samples added per line", "samples_added"),
    ("Re s_dom ({rate})", "re_sdom"),
    ("time constant ({time})", "time_constant"),
    ("delay margin: distance to the nearest boundary ({time})", "delay_margin"),
    ("safe jitter margin (samples)", "margin_samples"),
    ("status", "status"),
)


def _point(d, where):
    if d is None:
        return None
    need_dict(d, where)
    if d.get("K") is not None:
        check_matrix(d["K"], f"{where}.K")
    for key in ("re_sdom", "time_constant", "delay_margin", "alpha"):
        x = d.get(key)
        if x is not None and (isinstance(x, bool) or not isinstance(x, (int, float))):
            fail(f"{where}.{key}", f"must be a number, got {x!r}")
    for key in ("tau", "samples_added"):
        typed(d, key, list, where)
    return d


def recommendation_view(sec, units=None) -> dict | None:
    """The template's view of ``result["recommendation"]`` (None when absent), its row labels
    in the problem's ``units`` (None: seconds)."""
    labels = as_units(units).labels()
    if not sec:
        return None
    w = "result.recommendation"
    need_dict(sec, w)
    typed(sec, "headline", str, w, required=True)
    design = _point(sec.get("design"), f"{w}.design")
    base = _point(sec.get("baseline"), f"{w}.baseline")
    rows = []
    for label, key in ROWS:
        a = None if design is None else design.get(key)
        b = None if base is None else base.get(key)
        if key == "delay_margin":  # no distance: the reason instead
            a = a if a is not None or design is None else design.get("delay_margin_note")
            b = b if b is not None or base is None else base.get("delay_margin_note")
        if a is None and b is None:
            continue
        rows.append({"label": label.format(**labels), "kind": key, "design": a, "baseline": b})
    cons = []
    for i, c in enumerate(typed(sec, "constraints", list, w) or []):
        where = f"{w}.constraints[{i}]"
        need_dict(c, where)
        typed(c, "name", str, where, required=True)
        b = c.get("bound")
        if isinstance(b, bool) or not isinstance(b, (int, float)):
            fail(f"{where}.bound", f"must be a number, got {b!r}")
        cons.append(c)
    warnings = typed(sec, "warnings", list, w) or []
    for i, x in enumerate(warnings):
        if not isinstance(x, str):
            fail(f"{w}.warnings[{i}]", f"must be text, got {type(x).__name__}")
    return {
        "headline": sec["headline"],
        "problem": sec.get("problem"),
        "design": design,
        "baseline": base,
        "baseline_label": None if base is None else base.get("label"),
        "rows": rows,
        "constraints": cons,
        "warnings": warnings,
        "message": sec.get("message"),
    }
