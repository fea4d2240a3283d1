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
5. the design and its graded candidates when the problem has a ``[design]`` table;
6. for the paper's own problems (case I, case II), the reproduction rows of that case.

Sections that do not apply are absent from the result, with the reason in ``result["skipped"]``.
Figures go to ``out/.figures-tmp``; the caller renders and moves them (as for the main job).
"""

from __future__ import annotations

import platform
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ctcr.point import point_stability
from ctcr.roots import rightmost_roots
from ctcr.serialize import map_to_dict

from design.jobs.stages import dominant_points
from design.jobs.stages import schedule_entry as _schedule_entry
from design.jobs.stages import shown_path as _shown_path
from design.jobs.stages import stage as _stage
from design.scheduling.regions import map_regions
from design.jobs.study_twin import simulation_stage

__all__ = ["GRID", "run_study"]

GRID = 40  # dominant-root map points per axis (a report, not the paper's 200 x 200)


def _problem_section(p) -> dict:
    d = {
        "title": p.title,
        "description": p.description,
        "source": _shown_path(p.source),
        "sha256": p.sha256,
        "model": p.model or "",
        "lines": {
            "kind": p.line_kind,
            "names": list(p.system.names),
            "groups": [list(g) for g in p.lines],
        },
        "box": p.box_list,
        "points": {k: list(v) for k, v in p.points.items()},
    }
    if p.form == "feedback":
        d.update(
            {
                "state_names": list(p.state_names),
                "input_names": list(p.input_names),
                "A": p.plant_A.tolist(),
                "B": p.plant_B.tolist(),
            }
        )
    else:
        d["lines"] = {
            "kind": "raw",
            "names": list(p.system.names),
            "groups": [[] for _ in p.system.A],
        }
    if p.parameters is not None:
        d["parameters"] = dict(p.parameters.to_dict())
    if p.inherent is not None:
        d["inherent"] = list(p.inherent)
    if p.sample_period is not None:
        d["sample_period"] = p.sample_period
    return d


def _map_stage(p, regions, fig_dir, figures) -> dict:
    from reports.figures import stability_map_figure

    t0 = time.perf_counter()
    if regions.kind == "grid":
        pts = point_stability(p.system, list(p.points.values())) if p.points else []
        return {
            "delays": p.system.m,
            "box": p.box_list,
            "remarks": list(regions.remarks),
            "points": {n: r for n, r in zip(p.points, pts)},
            "seconds": time.perf_counter() - t0,
        }
    m = regions.map
    d = map_to_dict(m)
    d["points"] = {}
    for n, t in p.points.items():
        verdict, count = regions.verdict(t)
        d["points"][n] = {"tau": list(t), "unstable_roots": count, "verdict": verdict}
    d["seconds"] = time.perf_counter() - t0
    stability_map_figure(
        m, fig_dir / "map.png", title=p.title, points=p.points, names=p.system.names
    )
    figures["map.png"] = fig_dir / "map.png"
    return d


def _roots_rows(p, regions) -> dict:
    return dominant_points(p.system, p.points) if p.points else {}


def _dominant_stage(p, regions, grid, fig_dir, figures) -> dict:
    from reports.figures import dominant_line_figure, dominant_map_figure

    t0 = time.perf_counter()
    data = {"points": _roots_rows(p, regions)}
    lo, hi = regions.lo, regions.hi
    inh = np.asarray(p.inherent if p.inherent is not None else lo, float)
    if regions.kind == "plane":
        from ctcr.dominant import dominant_map

        t1, t2 = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
        dm = dominant_map(p.system, t1, t2, stability=regions.map)
        real, imag = dm.real, dm.imag
        stable = (dm.unstable_roots == 0) & ~dm.boundary
        taus = np.stack(np.meshgrid(t1, t2, indexing="ij"), axis=-1)
        dominant_map_figure(
            t1,
            t2,
            real.T,
            fig_dir / "dominant.png",
            title=f"Re s_dom, {p.title}",
            points=p.points,
            names=p.system.names,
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
        taus = t[:, None]
        dominant_line_figure(
            t,
            real,
            fig_dir / "dominant.png",
            title=f"Re s_dom, {p.title}",
            points=p.points,
            name=p.system.names[0],
            intervals=regions.intervals,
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
        return data
    figures["dominant.png"] = fig_dir / "dominant.png"
    reach = np.all(taus >= inh - 1e-12, axis=-1) & stable
    if reach.any():
        idx = np.unravel_index(np.argmin(np.where(reach, real, np.inf)), real.shape)
        data["best"] = {
            "tau": [float(x) for x in taus[idx]],
            "real": float(real[idx]),
            "imag": float(imag[idx]),
        }
    data.update({"method": method, "seconds": time.perf_counter() - t0})
    return data


def _schedule_stage(p, regions, spec, fig_dir, figures):
    from design.scheduling.schedule import schedule_delays
    from reports.figures import schedule_figure

    s = schedule_delays(
        regions,
        p.system,
        p.inherent,
        p.sample_period,
        margin_samples=spec.margin_samples,
        delay_weight=spec.delay_weight,
        coarse=120 if p.system.m <= 2 else 30,
    )
    e = _schedule_entry(
        "problem", f"From the inherent delays {[round(t, 6) for t in p.inherent]}", s, None
    )
    if s.feasible:
        e["delay_cost"] = s.delay_weight_rule
        e["rationale"] += (
            f"; objective Re s_dom + w * added delay = {s.objective:.4g} 1/s "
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
                [
                    {
                        "inherent": list(s.inherent),
                        "scheduled": list(s.tau),
                        "label": "scheduled",
                        "margin": s.margin_samples * s.sample_period,
                    }
                ],
                fig_dir / "schedule.png",
                title=f"Delay scheduling, {p.title}",
                points=p.points,
                names=p.system.names,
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
) -> tuple:
    """Study ``problem`` into ``out``; return (result dict, {figure name: path}).

    ``grid`` is the dominant-root map resolution per axis; ``quick`` shrinks the design search
    (smoke tests). See the module docstring for the sections.
    """
    from design.jobs.study_design import design_section, reproduction_rows
    from design.search.spec import parse_design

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
        "problem": _problem_section(p),
        "cases": {"problem": case},
    }
    with _stage(progress, timings, "stability map"):
        regions = map_regions(p.system, p.box_list)
        case["map"] = _map_stage(p, regions, fig_dir, figures)
        if "map.png" in figures:
            case["figures"]["map"] = {"file": "map.png"}
        meas = (
            "no exact map"
            if regions.measure is None
            else f"stable {'length' if regions.m == 1 else 'area'} {regions.measure:.4g} "
            f"{regions.measure_unit}"
        )
        progress(f"  {regions.count} stable region(s), {meas}")
    with _stage(progress, timings, "rightmost roots"):
        case["dominant"] = _dominant_stage(p, regions, grid, fig_dir, figures)
        if "dominant.png" in figures:
            case["figures"]["dominant"] = {"file": "dominant.png"}
    sched = None
    if p.inherent is not None and p.sample_period is not None:
        with _stage(progress, timings, "delay scheduling"):
            sched, entry = _schedule_stage(p, regions, spec, fig_dir, figures)
            result["schedule"] = [entry]
    else:
        skipped["schedule"] = "the problem gives no inherent delays and sample period"
    with _stage(progress, timings, "simulation"):
        sims, why = simulation_stage(p, sched, fig_dir, figures)
        if sims:
            result["simulations"] = sims
        else:
            skipped["tracking"] = skipped["disturbance"] = why
    design = None
    if p.design:
        with _stage(progress, timings, "design search"):
            design = _run_design(p, spec, out, store, workers, quick)
            result["design"] = design_section(p, design, fig_dir, figures)
            b = design.best_label
            progress(
                f"  {len(design.candidates)} candidates, best: "
                + ("none feasible" if b is None else b)
            )
    else:
        skipped["design"] = "the problem has no [design] table"
    rows = reproduction_rows(p, case)
    if rows:
        result["reproduction"] = rows
    result["skipped"] = skipped
    from reports.render import package_versions

    result["provenance"] = {
        "command": command or f"delaysched report {_shown_path(p.source)} --out {out}",
        "versions": package_versions(),
        "problems": [{"name": p.title, "source": _shown_path(p.source), "sha256": p.sha256}],
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "timings": timings,
    }
    result["summary"] = _summary(p, regions, case, sched, design)
    return result, figures


def _run_design(p, spec, out, store, workers, quick):
    from design.search.spec import with_search_settings
    from design.execution.pool import CandidateStore, Executor
    from design.engine import run_design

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
    with Executor(
        CandidateStore(Path(store) if store else out / ".candidates"),
        workers=workers,
        progress=False,
    ) as ex:
        return run_design(p, ex, spec)


def _summary(p, regions, case, sched, design) -> str:
    m = p.system.m
    if regions.kind == "grid":
        s = (
            f"{m} delays: no exact stability map exists for three or more delays, so the "
            f"named points are classified by certified rightmost roots."
        )
    elif regions.kind == "intervals":
        iv = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in regions.intervals) or "none"
        s = (
            f"One delay: stable for {p.system.names[0]} in {iv} s (stable length "
            f"{regions.measure:.4g} s of the box)."
        )
    else:
        s = (
            f"Two delays: {regions.count} stable pocket(s) with total area "
            f"{regions.measure:.4g} s^2 in the box."
        )
    if sched is not None:
        if sched.feasible:
            s += (
                f" Scheduling from the inherent delays {list(sched.inherent)} s recommends "
                f"{[round(t, 6) for t in sched.tau]} s (+{list(sched.samples_added)} samples), "
                f"Re s_dom = {sched.re_sdom:.4g} 1/s."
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
    return s
