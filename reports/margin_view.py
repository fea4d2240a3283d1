"""The report's view of the main job's speed-against-delay-margin front.

Schema of ``result["margin_front"]``::

    {"method": text, "problem": text, "point": text, "tau": tau, "statement": text,
     "points": [{"source": text (required), "floor": number | null, "re_sdom": number,
                 "delay_margin": number (required), "margin_capped": bool,
                 "certified": bool, "K": matrix}] (required),
     "front": [index], "chosen": {"label": text, "re_sdom": number,
                                  "delay_margin": number} | null,
     "seconds": number, "figures": [figure]}

Every check names the offending field (``result.margin_front....``) in a :class:`ReportError`.
"""

from __future__ import annotations

from .checks import ReportError

__all__ = ["margin_front_view"]


def _fail(where, reason):
    raise ReportError(f"{where}: {reason}")


def margin_front_view(sec, figs) -> dict | None:
    """The template's view of ``result["margin_front"]`` (None when absent)."""
    if not sec:
        return None
    w = "result.margin_front"
    if not isinstance(sec, dict):
        _fail(w, "must be a dict")
    pts = sec.get("points")
    if not isinstance(pts, list):
        _fail(f"{w}.points", "is required (a list)")
    for i, c in enumerate(pts):
        if not isinstance(c, dict) or not isinstance(c.get("source"), str):
            _fail(f"{w}.points[{i}].source", "is required (text)")
        m = c.get("delay_margin")
        if isinstance(m, bool) or not isinstance(m, (int, float)):
            _fail(f"{w}.points[{i}].delay_margin", "is required (a number)")
    n = len(pts)
    front = sec.get("front") or []
    if any(isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n for k in front):
        _fail(f"{w}.front", f"must hold indices into the {n} points")
    rows = [
        {**c, "index": i, "on_front": i in front}
        for i, c in sorted(enumerate(pts), key=lambda ic: -ic[1]["delay_margin"])
    ]
    return {
        "method": sec.get("method", ""),
        "problem": sec.get("problem", ""),
        "tau": sec.get("tau"),
        "rows": rows,
        "count": len(front),
        "chosen": sec.get("chosen"),
        "statement": sec.get("statement", ""),
        "seconds": sec.get("seconds"),
        "figures": figs.many(sec.get("figures"), f"{w}.figures", "Speed against delay margin"),
    }
