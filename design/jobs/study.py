"""The study of any problem file: every analysis that applies, as the report's result dictionary.

:func:`run_study` is the generic counterpart of the paper's main job (:mod:`design.jobs.paper.job`).
For one problem it computes, where they apply:

1. the stability map: the exact CTCR map (two delays: pockets; one delay: stable intervals);
   for three or more delays no map exists and the named points are classified by certified
   rightmost roots (:func:`ctcr.point.point_stability`);
2. the rightmost roots: a dominant-root map over the box (two delays, :func:`ctcr.dominant_map`),
   Re s_dom along the delay axis (one delay), and the certified roots at the named points,
   counted against CTCR;
3. delay scheduling from the inherent delays (:func:`design.scheduling.schedule.schedule_delays`,
   with the cost of added delay);
4. the simulation: the cart-pendulum's nonlinear twin at the scheduled point for that plant;
   for other plants it is skipped, and the report says why;
5. the design and its graded candidates when the problem has a ``[design]`` table, and the
   recommendation that leads the report (:mod:`design.jobs.recommendation`: the chosen design
   against the given gain at the inherent delays);
6. for the paper's own problems (case I, case II), the reproduction rows of that case.

Sections that do not apply are absent from the result, with the reason in ``result["skipped"]``.
Figures go to ``out/.figures-tmp``; the caller renders and moves them (as for the main job).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ctcr.point import point_stability
from ctcr.roots import rightmost_roots
from ctcr.serialize import map_to_dict
from reports.format import tau_text

from design.engine import run_design
from design.execution.pool import CandidateStore, Executor
from design.jobs.paper.reproduction import case_rows
from design.jobs.recommendation import grade_baseline, recommendation
from design.jobs.stages import (
    fastest_reachable,
    plane_dominant,
    point_roots,
    problem_section,
    provenance,
    readout_grid,
    schedule_entry,
    schedule_move,
    shown_path,
    stage,
)
from design.jobs.study_design import design_section
from design.jobs.study_twin import simulation_stage
from design.scheduling.regions import map_regions
from design.scheduling.schedule import schedule_delays
from design.search.spec import parse_design, with_search_settings

__all__ = ["GRID", "run_study"]

GRID = 40  # dominant-root map points per axis (a report, not the paper's 200 x 200)


def _map_stage(p, regions, fig_dir, figures) -> tuple:
    """The map section and the verdict at each named point: (section, {name: (verdict,
    unstable-root count)})."""
    # reports.figures imports matplotlib: loaded when the first figure is drawn
    from reports.figures import stability_map_figure  # lazy: matplotlib

    t0 = time.perf_counter()
    if regions.kind == "grid":
        pts = point_stability(p.system, list(p.points.values())) if p.points else []
        rows = dict(zip(p.points, pts))
        d = {
            "delays": p.system.m,
            "box": p.box_list,
            "remarks": list(regions.remarks),
            "points": rows,
            "seconds": time.perf_counter() - t0,
        }
        return d, {n: (r["verdict"], r["unstable_roots"]) for n, r in rows.items()}
    m = regions.map
    d = map_to_dict(m)
    verdicts = {n: regions.verdict(t) for n, t in p.points.items()}
    d["points"] = {
        n: {"tau": list(t), "unstable_roots": verdicts[n][1], "verdict": verdicts[n][0]}
        for n, t in p.points.items()
    }
    d["seconds"] = time.perf_counter() - t0
    stability_map_figure(
        m,
        fig_dir / "map.png",
        title=p.title,
        points=p.points,
        names=p.system.names,
        units=p.units,
    )
    figures["map.png"] = fig_dir / "map.png"
    return d, verdicts


def _dominant_stage(p, regions, grid, fig_dir, figures) -> tuple:
    """The rightmost-roots section and the typed roots at the named points: (section,
    {name: PointRoot})."""
    # reports.figures imports matplotlib: loaded when the first figure is drawn
    from reports.figures import dominant_line_figure, dominant_map_figure  # lazy: matplotlib

    t0 = time.perf_counter()
    roots = point_roots(p.system, p.points) if p.points else {}
    data = {"points": {n: r.entry() for n, r in roots.items()}}
    lo, hi = regions.lo, regions.hi
    inh = p.inherent if p.inherent is not None else lo
    if regions.kind == "plane":
        dm, best = plane_dominant(p.system, lo, hi, grid, regions.map, inh)
        data["grid"] = readout_grid(dm)  # the page's read-out (reports.interactive)
        dominant_map_figure(
            dm.tau1,
            dm.tau2,
            dm.real.T,
            fig_dir / "dominant.png",
            title=f"Re s_dom, {p.title}",
            points=p.points,
            names=p.system.names,
            units=p.units,
        )
        method = (
            f"Chebyshev collocation with Newton polishing and argument-principle "
            f"certification, continued over a {grid} x {grid} grid and checked against "
            f"the CTCR counts ({dict(dm.stats).get('full', 0)} full computations)"
        )
    elif regions.kind == "intervals":
        t = np.linspace(lo[0], hi[0], grid)
        rs = [rightmost_roots(p.system, [x], count=2) for x in t]
        real = np.array([r.dominant.real for r in rs])
        imag = np.array([abs(r.dominant.imag) for r in rs])
        stable = np.array([regions.verdict([x])[0] == "stable" for x in t])
        best = fastest_reachable(t[:, None], real, imag, stable, inh)
        data["grid"] = {  # the grid for the page's read-out (reports.interactive)
            "tau": t.tolist(),
            "real": real.tolist(),
            "unstable_roots": [regions.verdict([x])[1] for x in t],
        }
        dominant_line_figure(
            t,
            real,
            fig_dir / "dominant.png",
            title=f"Re s_dom, {p.title}",
            points=p.points,
            name=p.system.names[0],
            intervals=regions.intervals,
            units=p.units,
        )
        method = (
            f"certified rightmost roots (Chebyshev collocation, Newton polishing, "
            f"argument-principle count) at {grid} delays across the box"
        )
    else:
        data.update(
            {
                "method": "certified rightmost roots at the named points (no map over "
                "the delay space for three or more delays)",
                "seconds": time.perf_counter() - t0,
            }
        )
        return data, roots
    figures["dominant.png"] = fig_dir / "dominant.png"
    if best.tau is not None:
        data["best"] = best.entry()
    data.update({"method": method, "seconds": time.perf_counter() - t0})
    return data, roots


def _schedule_stage(p, regions, spec, fig_dir, figures):
    # reports.figures imports matplotlib: loaded when the first figure is drawn
    from reports.figures import schedule_figure  # lazy: matplotlib

    s = schedule_delays(
        regions,
        p.system,
        p.inherent,
        p.sample_period,
        margin_samples=spec.margin_samples,
        delay_weight=spec.delay_weight,
        coarse=120 if p.system.m <= 2 else 30,
        time_unit=p.units.time,
    )
    e = schedule_entry(
        "problem",
        f"The given gain, from the inherent delays {tau_text(p.inherent, p.units.time)}",
        s,
        p.units,
    )
    if s.feasible:
        e["delay_cost"] = s.delay_weight_rule
        e["rationale"] += (
            f"; objective Re s_dom + w * added delay = {s.objective:.4g} {p.units.rate} "
            f"(w: the cost of added delay in the table)"
        )
        if s.fastest and s.fastest["samples_added"] != list(s.samples_added):
            e["alternatives"] = [
                {
                    "tau": s.fastest["tau"],
                    "real": s.fastest["re_sdom"],
                    "note": "fastest safe point graded; not chosen: its gain in "
                    "Re s_dom does not pay for the added delay",
                }
            ]
        if s.boundary_distance is None:
            e["distance_note"] = s.boundary_note
        if regions.kind == "plane":
            schedule_figure(
                regions.map,
                [schedule_move(s, "scheduled")],
                fig_dir / "schedule.png",
                title=f"Delay scheduling, {p.title}",
                points=p.points,
                names=p.system.names,
                units=p.units,
            )
            figures["schedule.png"] = fig_dir / "schedule.png"
            e["figures"] = [
                {
                    "file": "schedule.png",
                    "caption": "Scheduling move on the map "
                    f"(square: the +-{s.margin_samples}-sample jitter margin)",
                }
            ]
    return s, e


def run_study(
    problem,
    out,
    progress=print,
    workers=None,
    store=None,
    grid: int = GRID,
    quick: bool = False,
    command: str | None = None,
    dask: str | None = None,
) -> tuple:
    """Study ``problem`` into ``out``; return (result dict, {figure name: path}).

    The design search runs on ``workers`` local processes, or on the Dask cluster at ``dask``.

    ``grid`` is the dominant-root map resolution per axis; ``quick`` shrinks the design search
    (smoke tests). See the module docstring for the sections.
    """
    p = problem
    spec = parse_design(p)  # validate before any work
    out = Path(out)
    fig_dir = out / ".figures-tmp"
    fig_dir.mkdir(parents=True, exist_ok=True)
    figures: dict = {}
    timings: dict = {}
    skipped: dict = {}
    case = {"title": p.title, "problem_sha256": p.sha256, "figures": {}}
    if p.K is not None:
        case.update({"K": p.K.tolist(), "alpha": p.alpha})
    result = {
        "title": f"Delay-scheduling design report: {p.title}",
        "problem": problem_section(p),
        "cases": {"problem": case},
    }
    with stage(progress, timings, "stability map"):
        regions = map_regions(p.system, p.box_list)
        case["map"], verdicts = _map_stage(p, regions, fig_dir, figures)
        if "map.png" in figures:
            case["figures"]["map"] = {"file": "map.png"}
        meas = (
            "no exact map"
            if regions.measure is None
            else f"stable {'length' if regions.m == 1 else 'area'} {regions.measure:.4g} "
            f"{p.units.unit_of(regions.measure_unit)}"
        )
        progress(f"  {regions.count} stable region(s), {meas}")
    with stage(progress, timings, "rightmost roots"):
        case["dominant"], roots = _dominant_stage(p, regions, grid, fig_dir, figures)
        if "dominant.png" in figures:
            case["figures"]["dominant"] = {"file": "dominant.png"}
    sched = None
    if p.inherent is not None and p.sample_period is not None:
        with stage(progress, timings, "delay scheduling"):
            sched, entry = _schedule_stage(p, regions, spec, fig_dir, figures)
            result["schedule"] = [entry]
    else:
        skipped["schedule"] = "the problem gives no inherent delays and sample period"
    with stage(progress, timings, "simulation"):
        sims, why = simulation_stage(p, sched, fig_dir, figures)
        if sims:
            result["simulations"] = sims
        else:
            skipped["tracking"] = skipped["disturbance"] = why
    design = None
    if p.design:
        with stage(progress, timings, "design search"):
            design, baseline = _run_design(p, spec, out, store, workers, quick, dask)
            result["recommendation"] = recommendation(p, design, baseline)
            result["design"] = design_section(p, design, fig_dir, figures)
            b = design.best_label
            progress(
                f"  {len(design.candidates)} candidates, best: "
                + ("none feasible" if b is None else b)
            )
    else:
        skipped["design"] = "the problem has no [design] table"
    rows = case_rows(p, verdicts, roots)
    if rows:
        result["reproduction"] = rows
    result["skipped"] = skipped
    result["provenance"] = provenance(
        command or f"delaysched report {shown_path(p.source)} --out {out}", [p], timings
    )
    result["summary"] = _summary(p, regions, sched, design)
    return result, figures


def _run_design(p, spec, out, store, workers, quick, dask=None):
    if quick:
        s = spec.search
        spec = with_search_settings(
            spec,
            alpha_grid=min(getattr(s, "alpha_grid", 3), 3),
            refine=0,
            budget=min(getattr(s, "budget", 4), 4),
            casadi=False,
            starts=min(getattr(s, "starts", 2), 2),
        )
        if spec.kind == "front":  # ``points`` is a front's sweep size (a list elsewhere)
            spec = with_search_settings(spec, points=min(s.points, 3))
    with Executor(
        CandidateStore(Path(store) if store else out / ".candidates"),
        workers=workers,
        dask=dask,
        progress=False,
    ) as ex:
        return run_design(p, ex, spec), grade_baseline(p, spec, ex)


def _summary(p, regions, sched, design) -> str:
    m = p.system.m
    u = p.units
    if regions.kind == "grid":
        s = (
            f"{m} delays: no exact stability map exists for three or more delays, so the "
            f"named points are classified by certified rightmost roots."
        )
    elif regions.kind == "intervals":
        iv = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in regions.intervals) or "none"
        s = (
            f"One delay: stable for {p.system.names[0]} in {iv} {u.time} (stable length "
            f"{regions.measure:.4g} {u.time} of the box)."
        )
    else:
        s = (
            f"Two delays: {regions.count} stable pocket(s) with total area "
            f"{regions.measure:.4g} {u.area} in the box."
        )
    if sched is not None:
        if sched.feasible:
            s += (
                f" Scheduling the given gain from the inherent delays "
                f"{tau_text(sched.inherent, u.time)} reaches {tau_text(sched.tau, u.time)} "
                f"(+{tau_text(sched.samples_added)} samples), Re s_dom = {sched.re_sdom:.4g} "
                f"{u.rate}."
            )
        else:
            s += f" Scheduling: {sched.reason}."
    if design is not None:
        b = design.best_label
        s += (
            " Design: no feasible candidate."
            if b is None
            else f" Design: best candidate {b} of {len(design.candidates)}."
        )
        tie = design.search.get("tie_break")
        if b is not None and tie and tie.get("chosen_key") == design.best.key:
            s += f" The choice: {tie['text']}."
    return s
