"""The "schedule the delays or re-tune the gain?" and "speed against tracking" sections.

Reads ``result["schedule_or_retune"]`` (built by
:func:`design.studies.compare.schedule_or_retune`) and ``result["pareto"]``
(:meth:`design.search.front.ParetoResult.to_dict` plus the main job's notes) and lays them
out for the template. It computes no number: it only picks fields,
checks their shape (a :class:`reports.checks.ReportError` names the field at fault) and resolves
the figures.

Schema of ``result["schedule_or_retune"]``::

    {"method": text, "answer": text (required: the computed answer), "seconds_meaning": text,
     "entries": [[row, column]] (the free entries of K),
     "tracked": [{"name": state (required), "unit": text}] (the states of tracking_rms),
     "points": [{"start": name (required), "inherent": tau, "winner": text (the joint mode's
                 route), "joint_status": text, "joint_seconds": number, "seconds": number,
                 "rows": [{"route": text (required), "tau": tau | null, "free_entries": [number],
                           "re_sdom": number, "stable_area": number, "pocket_area": number,
                           "pockets": int, "samples_added": [int],
                           "tracking_rms": {state: number | null} | null, "seconds": number,
                           "feasible": bool,
                           "joint_winner": bool, "reason": text}] (required)}] (required)}

Schema of ``result["pareto"]``::

    {"method": text, "problem": text, "tau": tau, "bound_x_m": number,
     "candidates": [{"source": text (required), "radius": number | null, "re_sdom": number,
                     "rms_x_m": number | null, "rms_theta_rad": number | null,
                     "certified": bool}] (required),
     "front": [index], "best_meeting": index | null, "best_meeting_reason": text,
     "chosen": index | null, "chosen_label": text, "statement": text, "seconds": number,
     "figures": [figref]}
"""

from __future__ import annotations

from .checks import ReportError

__all__ = ["pareto_view", "retune_view"]


def _fail(where, reason):
    raise ReportError(f"{where}: {reason}")


def _list(obj, key, where):
    x = obj.get(key)
    if not isinstance(x, list) or not x:
        _fail(f"{where}.{key}", "must be a non-empty list")
    return x


def retune_view(sec, figs) -> dict | None:
    """The template's view of ``result["schedule_or_retune"]`` (None when absent)."""
    if not sec:
        return None
    w = "result.schedule_or_retune"
    if not isinstance(sec, dict):
        _fail(w, "must be a dict")
    if not isinstance(sec.get("answer"), str):
        _fail(f"{w}.answer", "is required (text)")
    points = []
    for i, p in enumerate(_list(sec, "points", w)):
        wp = f"{w}.points[{i}]"
        if not isinstance(p, dict) or "start" not in p:
            _fail(f"{wp}.start", "is required")
        rows = _list(p, "rows", wp)
        for j, r in enumerate(rows):
            if not isinstance(r, dict) or not isinstance(r.get("route"), str):
                _fail(f"{wp}.rows[{j}].route", "is required (text)")
        points.append({**p, "rows": rows})
    entries = sec.get("entries") or []
    tracked = sec.get("tracked") or []
    for i, t in enumerate(tracked):
        if not isinstance(t, dict) or not isinstance(t.get("name"), str):
            _fail(f"{w}.tracked[{i}].name", "is required (text)")
    return {
        "method": sec.get("method", ""),
        "answer": sec["answer"],
        "seconds_meaning": sec.get("seconds_meaning", ""),
        "points": points,
        "entries": [f"K{e[0]}{e[1]}" for e in entries],
        "tracked": [{"name": t["name"], "unit": t.get("unit") or ""} for t in tracked],
        "figures": figs.many(
            sec.get("figures"), f"{w}.figures", "Schedule the delays or re-tune the gain"
        ),
    }


def pareto_view(sec, figs) -> dict | None:
    """The template's view of ``result["pareto"]`` (None when absent)."""
    if not sec:
        return None
    w = "result.pareto"
    if not isinstance(sec, dict):
        _fail(w, "must be a dict")
    cands = _list(sec, "candidates", w)
    for i, c in enumerate(cands):
        if not isinstance(c, dict) or not isinstance(c.get("source"), str):
            _fail(f"{w}.candidates[{i}].source", "is required (text)")
    n = len(cands)
    for key in ("best_meeting", "chosen"):
        k = sec.get(key)
        if k is not None and (not isinstance(k, int) or not 0 <= k < n):
            _fail(f"{w}.{key}", f"must be an index into the {n} candidates, got {k!r}")
    front = sec.get("front") or []
    if any(not isinstance(k, int) or not 0 <= k < n for k in front):
        _fail(f"{w}.front", f"must hold indices into the {n} candidates")
    rows = [
        {
            **c,
            "index": i,
            "on_front": i in front,
            "best": i == sec.get("best_meeting"),
            "chosen": i == sec.get("chosen"),
        }
        for i, c in enumerate(cands)
    ]
    best = cands[sec["best_meeting"]] if sec.get("best_meeting") is not None else None
    return {
        "method": sec.get("method", ""),
        "problem": sec.get("problem", ""),
        "tau": sec.get("tau"),
        "bound_x_m": sec.get("bound_x_m"),
        "rows": rows,
        "best": best,
        "best_reason": sec.get("best_meeting_reason", ""),
        "chosen_label": sec.get("chosen_label", ""),
        "statement": sec.get("statement", ""),
        "seconds": sec.get("seconds"),
        "figures": figs.many(sec.get("figures"), f"{w}.figures", "Speed against tracking"),
    }
