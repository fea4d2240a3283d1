"""The main job's speed-against-tracking stage: the Pareto front for case II at P5.

Re s_dom at the rig's delays P5 against the twin's RMS cart error, traced by
:func:`design.search.front.pareto_front` from the paper's case II gain (0.1 K, eq. 13) with a
few ball radii (the main job keeps this stage short), plus the re-tuning's multistart optima
that the schedule-or-retune stage already found at P5 (with their certified roots, so they are
not searched again). The chosen design marked on the front is the re-tuned gain of that stage
("retune only" from P5); the bound is the problem's tracking bound on the cart (the paper's
11 mm).
"""

from __future__ import annotations

from pathlib import Path

import time

import numpy as np
from reports.margin_figure import margin_front_figure
from reports.pareto_figure import pareto_figure

from design.grading.margin import gain_margin
from design.jobs.stages import shown_path
from design.search.front import pareto_front
from design.search.margin_front import margin_sweep, non_dominated_pairs
from design.search.structure import GainStructure

__all__ = ["MARGIN_POINTS", "RADII", "margin_front_stage", "pareto_stage"]

#: Sweep points of the main job's speed-against-margin front (the full run, and --quick). The
#: ten-point front at P5 (tests/benchmarks/bench_front.py, with the grading of every point)
#: took 142 s wall and 44 s CPU on the 2 cores shared at a load average of about 11; three
#: points (the speed optimum from the re-tuned gain, the margin optimum, one floor between)
#: took 17 s, which keeps the quick run's cost near 20 s.
MARGIN_POINTS = {"full": 10, "quick": 3}

#: Ball radii of the main job's front, in units of the default bound half-widths. One radius: a
#: step from the paper's gain between it and the re-tuned optima. Measured at P5 (2 cores, load
#: about 5): radii (0.25, 0.5) took 59 s and the 0.5 ball reached -1.7932 1/s, the optimum that
#: two of the multistart starts already give (they are candidates anyway); with one radius the
#: stage took 0.9 s with the machine idle (the main job then took 96 s); the full sweep of
#: :func:`design.search.front.pareto_front` has ten radii (the benchmark runs it).
RADII = (0.25,)


def pareto_stage(
    problem, spec, point: str, optima, fig_dir: Path, figures: dict, radii=RADII
) -> dict:
    """Plain data for ``result["pareto"]``; draws the figure into ``fig_dir``.

    ``problem`` is the abscissa problem file (``problems/paper_abscissa.toml``: case II's gain,
    free entries, tracking bounds), ``spec`` its DesignSpec, ``optima`` the
    ``(label, K, RootsResult)`` list of :func:`design.studies.compare.schedule_or_retune` at
    ``point``, best first.
    """
    bound = (spec.constraints.get("tracking_rms") or {}).get("x")
    tau = problem.points[point]
    res = pareto_front(
        problem,
        problem.K,
        spec.entries,
        tau,
        radii=radii,
        extra=optima,
        bound_x=bound,
        twin_duration=spec.twin_duration,
    )
    d = res.to_dict()
    n_ball = sum(1 for c in d["candidates"] if c["source"] == "ball")
    chosen = next(
        (i for i, c in enumerate(d["candidates"]) if optima and c["source"] == optima[0][0]), None
    )
    d.update(
        {
            "point": point,
            "problem": shown_path(problem.source),
            "radii": list(radii),
            "chosen": chosen,
            "chosen_label": "the re-tuned gain of the schedule-or-retune comparison from "
            f"{point} (retune only)"
            if chosen is not None
            else "",
            "method": (
                f"Computed from {len(d['candidates'])} candidates at {point} "
                f"{[round(t, 4) for t in tau]} s: the paper's case II gain (0.1 K); "
                f"{n_ball} certified epigraph descents of Re s_dom constrained to balls of "
                f"radius {', '.join(f'{r:g}' for r in radii)} (in bound half-widths) around "
                f"it, each from the previous optimum; and the {len(optima or [])} distinct "
                f"multistart optima that re-tuning at {point} found in the schedule-or-retune "
                f"stage. Every candidate is run on the digital twin (tracking, "
                f"{spec.twin_duration:g} s); a candidate whose rightmost roots are not "
                f"certified, or not stable, is left off the front. The front is the "
                f"non-dominated set of (Re s_dom, RMS cart error)."
            ),
            "figures": [
                {
                    "file": "pareto_case_ii_P5.png",
                    "caption": f"Speed against tracking at {point}, case II: Re s_dom against "
                    f"the twin's RMS cart error (dashed: the tracking bound; star: "
                    f"the best Re s_dom within it; ring: the chosen design)",
                }
            ],
        }
    )
    if d["best_meeting"] is not None:
        c = d["candidates"][d["best_meeting"]]
        d["statement"] = (
            f"Within the {bound * 1e3:g} mm bound on the RMS cart error the "
            f"fastest design found at {point} has Re s_dom {c['re_sdom']:.4g} 1/s "
            f"({c['source']}, {c['rms_x_m'] * 1e3:.3g} mm)"
            + (", the chosen design itself" if d["best_meeting"] == chosen else "")
            + "."
        )
    nf = len(d["front"])
    d["statement"] = (
        d.get("statement", "")
        + " "
        + (
            f"The non-dominated set has {nf} points."
            if nf != 1
            else "The non-dominated set has one point: among these candidates one design is "
            "both the fastest and the best tracking, so they show no trade-off between the two."
        )
    ).strip()
    path = fig_dir / "pareto_case_ii_P5.png"
    pareto_figure(d, path, chosen)
    figures[path.name] = path
    return d


def margin_front_stage(
    problem, spec, point: str, optima, fig_dir: Path, figures: dict, points: int = 10
) -> dict:
    """Plain data for ``result["margin_front"]`` (schema in :mod:`reports.margin_view`): the
    epsilon-constraint front of Re s_dom against the delay margin at ``point``
    (:func:`design.search.margin_front.margin_sweep`, started from the re-tuned gain of the
    schedule-or-retune stage, ``optima[0]``, or the problem's gain), with the chosen design (that
    re-tuned gain) on it; draws the figure into ``fig_dir``."""
    t0 = time.perf_counter()
    tau = tuple(problem.points[point])
    K = np.asarray(optima[0][1], float) if optima else problem.K
    st = GainStructure.resolve(problem.K, spec.entries, (), spec.search.spread)
    recs = margin_sweep(problem, K, st, tau, points)
    pts = [{k: v for k, v in r.items() if k != "_roots"} for r in recs]
    ok = [i for i, r in enumerate(pts) if r["certified"] and r["re_sdom"] < 0]
    front = [
        ok[j]
        for j in non_dominated_pairs([(pts[i]["re_sdom"], -pts[i]["delay_margin"]) for i in ok])
    ]
    chosen = None
    if optima:
        label, Kc, roots = optima[0][0], np.asarray(optima[0][1], float), optima[0][2]
        m = gain_margin(problem, Kc, tau)
        chosen = {
            "label": f"{label} (the re-tuned gain from {point})",
            "re_sdom": float(roots.dominant.real),
            "delay_margin": float(m.value),
        }
    fr = sorted(front, key=lambda i: pts[i]["re_sdom"])
    statement = (
        f"{len(front)} certified non-dominated points at {point}: from Re s_dom "
        f"{pts[fr[0]]['re_sdom']:.4g} 1/s with a delay margin of "
        f"{pts[fr[0]]['delay_margin'] * 1e3:.4g} ms to {pts[fr[-1]]['re_sdom']:.4g} 1/s with "
        f"{'at least ' if pts[fr[-1]]['margin_capped'] else ''}"
        f"{pts[fr[-1]]['delay_margin'] * 1e3:.4g} ms."
        if front
        else f"No certified stable point at {point}."
    )
    d = {
        "point": point,
        "tau": list(tau),
        "problem": shown_path(problem.source),
        "points": pts,
        "front": front,
        "chosen": chosen,
        "statement": statement,
        "method": (
            f"The delay margin of a gain at {point} is the half-width of the largest stable "
            f"box of the delay plane centred there (max-norm, clipped at delay 0), exact from "
            f"the CTCR crossing curves (ctcr.margin). The front is traced by the "
            f"epsilon-constraint method: the fastest gain (certified epigraph descent of Re "
            f"s_dom over {len(spec.entries)} entries of K, from the re-tuned gain), the gain of "
            f"largest margin (at most the look-up's reach, the analysis box seen from "
            f"{point}), and between them descents of Re s_dom under floors on the margin, "
            f"each from the previous optimum ({points} points asked). Every point's "
            f"rightmost roots are certified and its margin recomputed exactly."
        ),
        "seconds": time.perf_counter() - t0,
        "figures": [
            {
                "file": "margin_front_case_ii_P5.png",
                "caption": f"Speed against delay margin at {point}, case II: certified Re s_dom "
                "against the exact delay margin (line: non-dominated; ring: the chosen design)",
            }
        ],
    }
    path = fig_dir / "margin_front_case_ii_P5.png"
    margin_front_figure(d, path)
    figures[path.name] = path
    return d
