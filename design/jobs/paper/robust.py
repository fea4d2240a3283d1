"""The paper's question asked robustly: for case II at P5, the gain fastest in the worst case.

The rig's delays are P5 = (0.010, 0.80) s, known to a sample or two, and the paper's parameter
table can be read more than one way (``problems/case_ii.toml``'s ``[readings]``). The nominal
optimum (the re-tuned gain of :func:`design.studies.compare.schedule_or_retune`, fastest with
the printed model at P5 itself) is graded here over the same sets as the robust design of
``problems/paper_robust.toml`` (the printed model and the readings of the parameter table, P5
and the corners of its +-2-sample box), and both gains are

- certified at every member and over the whole box of every model
  (:func:`design.search.robust.certify_robust`);
- graded under ``lines_swapped`` too, a reading of section III (the delay lines the other way
  round) that is outside the design's model set: reported, not designed for;
- run on the twin at P5 under every reading (tracking of eq. (14), its RMS and peak errors).

Nothing here copies a number of the paper or of the issue into a result.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from problems.load import HERE as PROBLEMS, load_problem

from design.engine import run_design
from design.search.abscissa import resolve_points
from design.search.robust import ModelMember, Robust, certify_robust
from design.search.spec import parse_design, with_search_settings
from design.twin import simulate

__all__ = ["OUTSIDE", "QUICK_MODELS", "ROBUST_PROBLEM", "methods_note", "robust_stage", "twin_rows"]

#: The problem file of the robust design.
ROBUST_PROBLEM = PROBLEMS / "paper_robust.toml"

#: Readings graded beside the model set but not designed for.
OUTSIDE = ("lines_swapped",)

#: The models a quick run keeps (the printed model and the first reading).
QUICK_MODELS = 2


def twin_rows(problem, K, tau, models, duration: float) -> list:
    """Tracking on the twin at ``tau`` with gain ``K`` under each model of ``models``
    (:class:`design.search.robust.ModelMember`): one plain row per model (RMS and peak errors
    of x in m and of theta in rad, or the divergence)."""
    rows = []
    for mm in models:
        sim = simulate(mm.problem(problem).with_gain(K, 1.0), at=tau, duration=duration)
        tr = sim.tracking
        rows.append(
            {
                "model": mm.name,
                "status": str(getattr(sim.status, "value", sim.status)),
                "verdict": sim.verdict,
                "rms": dict(tr.rms) if tr is not None else None,
                "peak": dict(tr.peak) if tr is not None else None,
            }
        )
    return rows


def _summary(c) -> dict:
    """The certificate's headline numbers."""
    return {
        "worst": c["worst"],
        "grid_worst": c["grid_worst"],
        "certified": c["certified"],
        "verdict": c["verdict"],
        "boxes": [
            {k: b[k] for k in ("model", "verdict", "distance", "grid_worst", "grid_unstable")}
            for b in c["boxes"]
        ],
    }


def robust_stage(nominal, executor, quick: bool = False, progress=print) -> dict:
    """The robust design at P5 beside the nominal optimum; plain data for ``result["robust"]``.

    Parameters
    ----------
    nominal : tuple or None
        ``(label, K)``: the nominal optimum at P5 (the schedule-or-retune comparison's
        re-tuned gain); None when the comparison found none (then only the robust design is
        shown).
    executor : design.execution.Executor
        Where the robust design's descents and grades run.
    quick : bool
        A smoke test of the whole job: one start, and the model set cut to its first
        :data:`QUICK_MODELS` models (the text says so).
    """
    t0 = time.perf_counter()
    prob = load_problem(ROBUST_PROBLEM)
    spec = parse_design(prob)
    if quick:
        cut = replace(spec.robust, models=spec.robust.models[:QUICK_MODELS])
        spec = replace(with_search_settings(spec, starts=1), robust=cut)
    rob = spec.robust
    points = resolve_points(spec.search.points, prob)
    (_, tau), *_ = points
    res = run_design(prob, executor, spec)
    out_set = Robust(tuple(ModelMember(n, n) for n in OUTSIDE), rob.box, rob.jitter, grid=rob.grid)
    everyone = (*rob.models, *out_set.models)
    gains = {}
    if res.best is not None:
        gains["robust"] = ("the robust optimum", res.best.K)
    if nominal is not None:
        gains["nominal"] = nominal
    rows = {}
    for key, (label, K) in gains.items():
        c = certify_robust(prob, K, points, rob)
        outside = certify_robust(prob, K, points, out_set)
        rows[key] = {
            "label": label,
            "K": [list(map(float, r)) for r in K],
            "model_set": _summary(c),
            "outside": _summary(outside),
            "members": c["members"],
            "twin": twin_rows(prob, K, tau, everyone, spec.twin_duration),
        }
    d = {
        "problem": "problems/" + ROBUST_PROBLEM.name,
        "problem_sha256": prob.sha256,
        "point": [float(t) for t in tau],
        "models": [m.name for m in rob.models],
        "outside": list(OUTSIDE),
        "jitter": dict(rob.jitter),
        "status": res.status.value,
        "search": {
            k: res.search.get(k)
            for k in ("re_sdom", "best_start", "evaluations", "seconds", "active_bounds")
        },
        "starts": [
            {k: s[k] for k in ("start_value", "value", "status", "seconds")}
            for s in res.search.get("starts", [])
        ],
        "gains": rows,
        "quick": quick,
        "seconds": time.perf_counter() - t0,
    }
    d["text"] = _text(d)
    d["note"] = methods_note(d)
    progress("  " + d["text"])
    return d


def methods_note(d) -> dict:
    """The report's note on the robust design (``{"title", "text"}``, a ``methods`` entry):
    the method, then per gain and model the worst member, the box verdict and the tracking
    on the twin at P5."""
    q = d["jitter"].get("samples")
    paras = [
        f"Robust design ({d['problem']}): the abscissa search minimises the largest certified "
        f"Re s_dom over every (model, delay) member, the models ({', '.join(d['models'])}) "
        f"times the delays (P5 {d['point']} s and the corners of its +-{q}-sample box), one "
        f"epigraph constraint per member in the certified descent. The final gain is certified at "
        f"every member (certified rightmost roots) and over the whole box of every model: the "
        f"exact CTCR crossing curves of its loop miss the box and the box's centre is stable, "
        f"cross-checked by certified roots on a grid of the box. "
        f"{', '.join(d['outside'])} is graded beside the set, not designed for.",
        d["text"],
    ]
    for g in d["gains"].values():
        lines = [f"{g['label'][:1].upper()}{g['label'][1:]}:"]
        twin = {r["model"]: r for r in g["twin"]}
        boxes = {b["model"]: b for b in g["model_set"]["boxes"] + g["outside"]["boxes"]}
        worst = {}
        for m in g["members"]:
            worst[m["model"]] = max(worst.get(m["model"], -np.inf), m["re_sdom"])
        worst[d["outside"][0]] = g["outside"]["worst"]["re_sdom"]
        for name, w in worst.items():
            t = twin.get(name, {})
            tr = (
                f"RMS x {t['rms']['x'] * 1e3:.3g} mm, theta {np.degrees(t['rms']['theta']):.3g} deg"
                if t.get("rms")
                else t.get("verdict", "no twin run")
            )
            lines.append(
                f"- {name}: worst Re s_dom {w:.4g} 1/s, box {boxes[name]['verdict']}; twin at "
                f"P5: {tr}"
            )
        paras.append("\n".join(lines))
    return {"title": "Robust design at P5", "text": "\n\n".join(paras)}


def _text(d) -> str:
    """One paragraph: the robust gain's worst case beside the nominal optimum's, certified."""
    g = d["gains"]
    models = ", ".join(d["models"])
    q = d["jitter"].get("samples")
    head = f"Over {models} and P5 +-{q} samples"
    parts = []
    for key in ("robust", "nominal"):
        if key not in g:
            continue
        s = g[key]["model_set"]
        w = s["worst"]
        o = g[key]["outside"]["worst"]
        how = (
            "certified at every member and over every box"
            if s["certified"]
            else "not certified: " + s["verdict"]
        )
        parts.append(
            f"{g[key]['label']} has a worst-case Re s_dom of {w['re_sdom']:.4g} 1/s "
            f"({w['model']}; {how}); under {', '.join(d['outside'])} (not designed for) "
            f"{o['re_sdom']:.4g} 1/s"
        )
    tail = " (Quick run: one start, a reduced model set.)" if d["quick"] else ""
    if not parts:
        return head + ": no robust design was found (" + d["status"] + ")." + tail
    return head + ": " + "; ".join(parts) + "." + tail
