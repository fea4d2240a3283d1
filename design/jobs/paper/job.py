"""The main job: the paper's cart-pendulum analysed and designed end to end.

The stages are here in the order they run; the reproduction rules that read their results
are in :mod:`.reproduction`, the claims are data in :mod:`.claims`, the readings and the
trade-off have their own modules.

Stages (each adds plain data to one result dictionary, which the report presents):

1. the exact CTCR maps of case I and case II (the paper's Figs. 3 and 4);
2. the dominant-root maps (Figs. 7 and 8) and the certified rightmost roots at the paper's points;
3. delay scheduling for case II (from the inherent delays, from P5 and from P6) and case I;
4. the digital twin: tracking at P1 for both gains (Figs. 5, 6), impulse at P3, P4 (Fig. 9);
5. the design layer: the alpha search on the paper's K and the structured search (problem files
   ``problems/paper_alpha.toml``, ``problems/paper_structured.toml``); schedule the delays or
   re-tune the gain (case II from P5 and from P6) and the speed-against-tracking front at P5
   (:mod:`.tradeoff`);
6. the reproduction table: one row per claim of the paper (docs/theory.md, section 5), agreement
   decided by stated rules (:mod:`.reproduction`), never by copying the paper's numbers.
"""

from __future__ import annotations

import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ctcr.dominant import dominant_map
from problems.load import HERE as PROBLEMS, load_problem

from design.jobs.stages import dominant_points
from design.jobs.stages import schedule_entry as _schedule_entry
from design.jobs.stages import shown_path as _shown_path
from design.jobs.stages import stage as _stage
from design.jobs.paper.cases import case_map, case_schedules
from design.jobs.paper.reproduction import reproduction_rows
from design.jobs.paper.sections import design_section, summary

__all__ = ["run_paper"]

GRID = 200  # dominant-root map resolution per axis (the paper's Figs. 7 and 8)


def _problem_section(p) -> dict:
    from problems.cart_pendulum import PARAMETER_MEANINGS as meaning
    from problems.cart_pendulum import PARAMETER_UNITS as units
    from problems.cart_pendulum import STATE_UNITS

    pars = {
        k: {"value": v, "unit": units.get(k, ""), "meaning": meaning.get(k, "")}
        for k, v in (p.parameters.to_dict().items() if p.parameters else [])
    }
    return {
        "title": "Fully actuated cart-pendulum (seed paper, section II)",
        "description": p.description,
        "source": _shown_path(p.source),
        "sha256": p.sha256,
        "model": p.model or "",
        "parameters": pars,
        "state_names": [f"{s} ({u})" for s, u in zip(p.state_names, STATE_UNITS)],
        "input_names": list(p.input_names),
        "A": p.plant_A.tolist(),
        "B": p.plant_B.tolist(),
        "lines": {
            "kind": p.line_kind,
            "names": list(p.system.names),
            "groups": [list(g) for g in p.lines],
        },
        "box": p.box_list,
        "inherent": list(p.inherent),
        "sample_period": p.sample_period,
        "points": {k: list(v) for k, v in p.points.items()},
    }


def _dominant_section(prob, m, t0, grid):
    t1 = np.linspace(prob.box[0][0], prob.box[1][0], grid)
    t2 = np.linspace(prob.box[0][1], prob.box[1][1], grid)
    dm = dominant_map(prob.system, t1, t2, stability=m)
    pts = dominant_points(prob.system, prob.points)
    # The fastest grid point reachable from the inherent delays (tau >= inherent).
    inh = np.array(prob.inherent)
    mask = (
        (t1[:, None] >= inh[0]) & (t2[None, :] >= inh[1]) & (dm.unstable_roots == 0) & ~dm.boundary
    )
    re = np.where(mask, dm.real, np.inf)
    i, j = np.unravel_index(np.argmin(re), re.shape)
    best = {
        "tau": [float(t1[i]), float(t2[j])],
        "real": float(dm.real[i, j]),
        "imag": float(dm.imag[i, j]),
    }
    stats = dict(dm.stats)
    data = {
        "method": f"Chebyshev collocation of the infinitesimal generator with Newton "
        f"polishing and argument-principle certification, warm-started over a "
        f"{grid} x {grid} grid and checked against the CTCR counts "
        f"({stats.get('full', 0)} full computations)",
        "points": pts,
        "best": best,
        "seconds": time.perf_counter() - t0,
    }
    return dm, data


def run_paper(
    out: Path, progress=print, workers=None, store=None, grid: int = GRID, quick: bool = False
) -> tuple:
    """Run the main job into ``out``; return (result dict, {figure name: path}).

    ``grid`` is the dominant-map resolution; ``quick`` shrinks the design searches (4 alpha
    values, a budget of 4 structured candidates, 2 re-tuning starts) for smoke tests of the
    whole pipeline.
    """
    from design.search.spec import parse_design, with_search_settings
    from design.execution.pool import CandidateStore, Executor
    from design.engine import run_design
    from design.jobs.paper.section_v import section_v
    from reports.figures import (
        alpha_scan_figure,
        dominant_map_figure,
        schedule_figure,
        stability_map_figure,
    )
    from reports.sim_figures import section_v_figures

    out = Path(out)
    fig_dir = out / ".figures-tmp"
    fig_dir.mkdir(parents=True, exist_ok=True)
    figures: dict = {}
    timings: dict = {}
    case_i, case_ii = load_problem("case_i"), load_problem("case_ii")
    result = {
        "title": "Delay-scheduling design report: the seed paper's cart-pendulum",
        "problem": _problem_section(case_i),
        "cases": {},
    }
    maps = []
    with _stage(progress, timings, "CTCR maps"):
        for key, prob, fig in (
            ("case_i", case_i, "fig3_map_case_i.png"),
            ("case_ii", case_ii, "fig4_map_case_ii.png"),
        ):
            m, d = case_map(prob)
            maps.append(m)
            stability_map_figure(m, fig_dir / fig, title=prob.title, points=prob.points)
            figures[fig] = fig_dir / fig
            result["cases"][key] = {
                "title": prob.title,
                "alpha": prob.alpha,
                "K": prob.K.tolist(),
                "problem_sha256": prob.sha256,
                "map": d,
                "figures": {
                    "map": {"file": fig, "paper": "Fig. " + ("3" if key == "case_i" else "4")}
                },
            }
            progress(f"  {prob.title}: {len(m.pockets)} pocket(s), area {m.stable_area:.5f} s^2")
    with _stage(progress, timings, "dominant-root maps"):
        for (key, prob, fig, pf), m in zip(
            (
                ("case_i", case_i, "fig7_dominant_case_i.png", "7"),
                ("case_ii", case_ii, "fig8_dominant_case_ii.png", "8"),
            ),
            maps,
        ):
            dm, data = _dominant_section(prob, m, time.perf_counter(), grid)
            dominant_map_figure(
                dm.tau1,
                dm.tau2,
                dm.real.T,
                fig_dir / fig,
                title=f"Re s_dom, {prob.title}",
                points=prob.points,
            )
            figures[fig] = fig_dir / fig
            result["cases"][key]["dominant"] = data
            result["cases"][key]["figures"]["dominant"] = {"file": fig, "paper": f"Fig. {pf}"}
    schedules = {}
    with _stage(progress, timings, "delay scheduling"):
        m1, m2 = maps
        Ts = case_ii.sample_period
        schedules = case_schedules(case_i, case_ii, m1, m2)
        entries = []
        for name, start in (
            ("inherent", case_ii.inherent),
            ("P5", case_ii.points["P5"]),
            ("P6", case_ii.points["P6"]),
        ):
            entries.append(
                _schedule_entry(
                    "case_ii",
                    f"Case II from {name} {[round(t, 4) for t in start]}",
                    schedules[name],
                    m2,
                )
            )
        entries.append(
            _schedule_entry(
                "case_i", "Case I from the inherent delays", schedules["case_i inherent"], m1
            )
        )
        moves = [
            {
                "inherent": list(schedules[n].inherent),
                "scheduled": list(schedules[n].tau),
                "label": n,
                "margin": 2 * Ts,
            }
            for n in ("inherent", "P5", "P6")
            if schedules[n].feasible
        ]
        schedule_figure(
            m2,
            moves,
            fig_dir / "schedule_case_ii.png",
            title="Delay scheduling on the case II map",
            points=case_ii.points,
        )
        figures["schedule_case_ii.png"] = fig_dir / "schedule_case_ii.png"
        entries[0]["figures"] = [
            {
                "file": "schedule_case_ii.png",
                "caption": "Scheduling moves on the case II map (squares: "
                "the +-2-sample jitter margin)",
            }
        ]
        result["schedule"] = entries
    with _stage(progress, timings, "digital twin"):
        runs = section_v(case_i, case_ii)
        paths = section_v_figures(runs, fig_dir)
        for p in paths.values():
            figures[Path(p).name] = Path(p)
        sims = []
        for label, r in runs.tracking.items():
            tm = r.tracking
            sims.append(
                {
                    "kind": "tracking",
                    "title": f"Tracking at P1, {label}",
                    "point": "P1",
                    "case": "case_i" if label == "case I" else "case_ii",
                    "tau": list(r.delays.realised),
                    "figures": (
                        [{"file": Path(paths["tracking"]).name, "paper": "Figs. 5, 6"}]
                        if label == "case I"
                        else []
                    ),
                    "metrics": [
                        {"name": "RMS x error", "value": tm.rms["x"] * 1e3, "unit": "mm"},
                        {"name": "peak x error", "value": tm.peak["x"] * 1e3, "unit": "mm"},
                        {
                            "name": "RMS theta error",
                            "value": float(np.degrees(tm.rms["theta"])),
                            "unit": "deg",
                        },
                        {
                            "name": "peak theta error",
                            "value": float(np.degrees(tm.peak["theta"])),
                            "unit": "deg",
                        },
                    ],
                    "notes": [r.verdict],
                }
            )
        for pt, r in runs.disturbance.items():
            dmet = r.disturbance
            re = result["cases"]["case_ii"]["dominant"]["points"][pt]["real"]
            sims.append(
                {
                    "kind": "disturbance",
                    "title": f"Impulse at {pt}, case II",
                    "point": pt,
                    "case": "case_ii",
                    "tau": list(r.delays.realised),
                    "figures": (
                        [{"file": Path(paths["disturbance"]).name, "paper": "Fig. 9"}]
                        if pt == "P3"
                        else []
                    ),
                    "metrics": [
                        {
                            "name": "decay rate of the error envelope",
                            "value": dmet.decay_rate,
                            "unit": "1/s",
                        },
                        {
                            "name": "-Re s_dom at the point (rightmost root)",
                            "value": -re,
                            "unit": "1/s",
                        },
                        {"name": "settling time", "value": dmet.settling_time, "unit": "s"},
                    ],
                    "notes": [r.verdict],
                }
            )
        result["simulations"] = sims
    with _stage(progress, timings, "design search"):
        store = Path(store) if store else out / ".candidates"
        designs = {}
        with Executor(CandidateStore(store), workers=workers, progress=True) as ex:
            for key in ("paper_alpha", "paper_structured"):
                prob = load_problem(PROBLEMS / f"{key}.toml")
                spec = parse_design(prob)
                if quick:
                    spec = with_search_settings(spec, alpha_grid=4, refine=0, budget=4)
                designs[key] = (prob, run_design(prob, ex, spec))
                b = designs[key][1].best
                progress(
                    f"  {prob.title}: {designs[key][1].search['evaluations']} "
                    f"candidates, best area " + (f"{b.stable_area:.4g} s^2" if b else "none")
                )
        result["design"] = design_section(designs, figures, fig_dir, alpha_scan_figure)
    with _stage(progress, timings, "schedule or re-tune"):
        # Issue 9: for case II from P5 and from P6, scheduling only, re-tuning only and both.
        from design.studies.compare import schedule_or_retune

        cprob = load_problem(PROBLEMS / "paper_abscissa.toml")
        cspec = parse_design(cprob)
        if quick:
            cspec = with_search_settings(cspec, starts=2)
        optima: dict = {}
        sor = schedule_or_retune(
            case_ii,
            cspec,
            [(n, case_ii.points[n]) for n in ("P5", "P6")],
            workers or 1,
            optima=optima,
        )
        sor["method"] = (
            f"Each start point is taken as the rig's own delays. Scheduling only keeps case II's "
            f"gain (0.1 K) and prolongs the delays on the {case_ii.sample_period:g} s sample grid "
            f"into a pocket with a +-{cspec.margin_samples}-sample jitter margin; re-tuning only "
            f"minimises Re s_dom at the point itself over {len(cspec.entries)} entries of K "
            f"({cspec.search.starts} starts, bounds from the gain: {_shown_path(cprob.source)}); the "
            f"joint mode re-tunes, then schedules, then alternates, and picks its fastest "
            f"certified route. Tracking errors are the twin's RMS errors at the delays shown."
        )
        result["schedule_or_retune"] = sor
    with _stage(progress, timings, "Pareto front at P5"):
        from design.jobs.paper.tradeoff import RADII, pareto_stage

        result["pareto"] = pareto_stage(
            cprob, cspec, "P5", optima.get("P5", []), fig_dir, figures, radii=RADII
        )
    with _stage(progress, timings, "reproduction table"):
        result["reproduction"] = reproduction_rows(result, runs, maps, schedules)
    with _stage(progress, timings, "readings and K_T2 what-if"):
        from design.jobs.paper.readings import readings_stage

        readings_stage(case_i, case_ii, result, maps, fig_dir, figures, workers)
    from reports.render import package_versions

    result["provenance"] = {
        "command": "delaysched report --out " + str(out),
        "versions": package_versions(),
        "problems": [
            {"name": p.title, "source": _shown_path(p.source), "sha256": p.sha256}
            for p in (case_i, case_ii, *(v[0] for v in designs.values()))
        ],
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "timings": timings,
    }
    result["summary"] = summary(result, maps, designs)
    if result.get("readings"):
        result["summary"] += " " + result["readings"]["closest"]["text"]
    if quick:
        result["summary"] += " (Quick run: reduced design searches, not the full main job.)"
    return result, figures
