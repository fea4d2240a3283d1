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

The rules read typed values the stages computed (:class:`.reproduction.ClaimNumbers`: the maps'
verdicts, the certified roots, the fastest grid points, the schedules and the twin runs), never
the result dictionary; the report's sections are written from the same values.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from problems.cart_pendulum import PARAMETER_MEANINGS, PARAMETER_UNITS, STATE_UNITS
from problems.load import HERE as PROBLEMS, load_problem
from reports.format import tau_text

from design.engine import run_design
from design.execution.pool import CandidateStore, Executor
from design.jobs.paper.cases import case_map, case_schedules
from design.jobs.paper.readings import readings_stage
from design.jobs.paper.robust import robust_stage
from design.jobs.paper.reproduction import ClaimNumbers, reproduction_rows
from design.jobs.paper.section_v import section_v
from design.jobs.paper.sections import chosen_design, design_section, summary
from design.jobs.recommendation import grade_baseline, recommendation
from design.jobs.paper.tradeoff import MARGIN_POINTS, RADII, margin_front_stage, pareto_stage
from design.jobs.stages import (
    plane_dominant,
    readout_grid,
    point_roots,
    problem_section,
    provenance,
    schedule_entry,
    schedule_move,
    shown_path,
    stage,
)
from design.search.spec import parse_design, with_search_settings
from design.studies.compare import schedule_or_retune

__all__ = ["run_paper"]

GRID = 200  # dominant-root map resolution per axis (the paper's Figs. 7 and 8)


def _problem_section(p) -> dict:
    """The problem section of :func:`design.jobs.stages.problem_section`, with the paper's
    title and the cart-pendulum's parameters and states given their units and meanings."""
    d = problem_section(p)
    d["title"] = "Fully actuated cart-pendulum (seed paper, section II)"
    d["parameters"] = {
        k: {
            "value": v,
            "unit": PARAMETER_UNITS.get(k, ""),
            "meaning": PARAMETER_MEANINGS.get(k, ""),
        }
        for k, v in (p.parameters.to_dict().items() if p.parameters else [])
    }
    d["state_names"] = [f"{s} ({u})" for s, u in zip(p.state_names, STATE_UNITS)]
    return d


def _dominant_section(prob, m, grid) -> tuple:
    """The dominant-root map of a case (Figs. 7, 8), the certified roots at its points and the
    fastest grid point reachable from the inherent delays: (map, {name: PointRoot},
    FastestPoint, report data)."""
    t0 = time.perf_counter()
    dm, best = plane_dominant(prob.system, prob.box[0], prob.box[1], grid, m, prob.inherent)
    roots = point_roots(prob.system, prob.points)
    stats = dict(dm.stats)
    data = {
        "method": f"Chebyshev collocation of the infinitesimal generator with Newton "
        f"polishing and argument-principle certification, warm-started over a "
        f"{grid} x {grid} grid and checked against the CTCR counts "
        f"({stats.get('full', 0)} full computations)",
        "points": {n: r.entry() for n, r in roots.items()},
        **({"best": best.entry()} if best.tau is not None else {}),
        "grid": readout_grid(dm),  # the page's read-out (reports.interactive)
        "seconds": time.perf_counter() - t0,
    }
    return dm, roots, best, data


def run_paper(
    out: Path,
    progress=print,
    workers=None,
    store=None,
    grid: int = GRID,
    quick: bool = False,
    dask: str | None = None,
) -> tuple:
    """Run the main job into ``out``; return (result dict, {figure name: path}).

    The design searches run on ``workers`` local processes, or on the Dask cluster at ``dask``.

    ``grid`` is the dominant-map resolution; ``quick`` shrinks the design searches (4 alpha
    values, one population of 8 structured candidates, 2 re-tuning starts) and the K_T2 scan
    (6 values) for smoke tests of the whole pipeline.
    """
    # reports.figures and reports.sim_figures import matplotlib: loaded when the job draws
    from reports.figures import (
        dominant_map_figure,
        schedule_figure,
        stability_map_figure,
    )  # lazy: matplotlib
    from reports.sim_figures import section_v_figures  # lazy: matplotlib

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
    cases = {"case_i": case_i, "case_ii": case_ii}
    maps, verdicts, roots, fastest = [], {}, {}, {}
    with stage(progress, timings, "CTCR maps"):
        for (key, prob), fig, pf in zip(
            cases.items(), ("fig3_map_case_i.png", "fig4_map_case_ii.png"), ("3", "4")
        ):
            m, verdicts[key], d = case_map(prob)
            maps.append(m)
            stability_map_figure(m, fig_dir / fig, title=prob.title, points=prob.points)
            figures[fig] = fig_dir / fig
            result["cases"][key] = {
                "title": prob.title,
                "alpha": prob.alpha,
                "K": prob.K.tolist(),
                "problem_sha256": prob.sha256,
                "map": d,
                "figures": {"map": {"file": fig, "paper": f"Fig. {pf}"}},
            }
            progress(f"  {prob.title}: {len(m.pockets)} pocket(s), area {m.stable_area:.5f} s^2")
    with stage(progress, timings, "dominant-root maps"):
        for (key, prob), m, fig, pf in zip(
            cases.items(), maps, ("fig7_dominant_case_i.png", "fig8_dominant_case_ii.png"), "78"
        ):
            dm, roots[key], fastest[key], data = _dominant_section(prob, m, grid)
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
    with stage(progress, timings, "delay scheduling"):
        m1, m2 = maps
        schedules = case_schedules(case_i, case_ii, m1, m2)
        starts = {n: case_ii.points[n] for n in ("P5", "P6")}
        starts = {"inherent": case_ii.inherent, **starts}
        entries = [
            schedule_entry(
                "case_ii",
                f"Case II (0.1 K) from "
                f"{'the inherent delays' if name == 'inherent' else name} {tau_text(start, 's')}",
                schedules[name],
            )
            for name, start in starts.items()
        ]
        entries.append(
            schedule_entry(
                "case_i",
                f"Case I (the paper's K) from the inherent delays {tau_text(case_i.inherent, 's')}",
                schedules["case_i inherent"],
            )
        )
        schedule_figure(
            m2,
            [schedule_move(schedules[n], n) for n in starts if schedules[n].feasible],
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
    with stage(progress, timings, "digital twin"):
        runs = section_v(case_i, case_ii)
        paths = section_v_figures(runs, fig_dir)
        for p in paths.values():
            figures[Path(p).name] = Path(p)
        sims = []
        for label, r in runs.tracking.items():
            first = label == "case I"
            sims.append(
                {
                    "kind": "tracking",
                    "title": f"Tracking at P1, {label}",
                    "point": "P1",
                    "case": "case_i" if first else "case_ii",
                    "tau": list(r.delays.realised),
                    "figures": (
                        [{"file": Path(paths["tracking"]).name, "paper": "Figs. 5, 6"}]
                        if first
                        else []
                    ),
                    "metrics": [  # r.tracking: per state, m and rad
                        {"name": "RMS x error", "value": r.tracking.rms["x"] * 1e3, "unit": "mm"},
                        {"name": "peak x error", "value": r.tracking.peak["x"] * 1e3, "unit": "mm"},
                        {
                            "name": "RMS theta error",
                            "value": float(np.degrees(r.tracking.rms["theta"])),
                            "unit": "deg",
                        },
                        {
                            "name": "peak theta error",
                            "value": float(np.degrees(r.tracking.peak["theta"])),
                            "unit": "deg",
                        },
                    ],
                    "notes": [r.verdict],
                }
            )
        for pt, r in runs.disturbance.items():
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
                            "value": r.disturbance.decay_rate,
                            "unit": "1/s",
                        },
                        {
                            "name": "-Re s_dom at the point (rightmost root)",
                            "value": -roots["case_ii"][pt].real,
                            "unit": "1/s",
                        },
                        {
                            "name": "settling time",
                            "value": r.disturbance.settling_time,
                            "unit": "s",
                        },
                    ],
                    "notes": [r.verdict],
                }
            )
        result["simulations"] = sims
    with stage(progress, timings, "design search"):
        store = Path(store) if store else out / ".candidates"
        designs = {}
        with Executor(CandidateStore(store), workers=workers, dask=dask, progress=True) as ex:
            for key in ("paper_alpha", "paper_structured"):
                prob = load_problem(PROBLEMS / f"{key}.toml")
                spec = parse_design(prob)
                if quick:  # one population of the evolution, no ascent: a smoke test
                    spec = with_search_settings(
                        spec, alpha_grid=4, refine=0, budget=8, global_budget=8, method="two_stage"
                    )
                designs[key] = (prob, run_design(prob, ex, spec))
                b = designs[key][1].best
                progress(
                    f"  {prob.title}: {designs[key][1].search['evaluations']} "
                    f"candidates, best area " + (f"{b.stable_area:.4g} s^2" if b else "none")
                )
            # the report leads with the better of the two designs (the design section's
            # choice), against its own problem's given gain at the inherent delays
            key = chosen_design(designs)
            prob, r = designs[key]
            result["recommendation"] = recommendation(
                prob, r, grade_baseline(prob, parse_design(prob), ex)
            ) | {"problem": prob.title}
        result["design"] = design_section(designs, fig_dir, figures)
    with stage(progress, timings, "schedule or re-tune"):
        # Issue 9: for case II from P5 and from P6, scheduling only, re-tuning only and both.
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
            f"({cspec.search.starts} starts, bounds from the gain: "
            f"{shown_path(cprob.source)}); the "
            f"joint mode re-tunes, then schedules, then alternates, and picks its fastest "
            f"certified route. Tracking errors are the twin's RMS errors at the delays shown."
        )
        result["schedule_or_retune"] = sor
    with stage(progress, timings, "robust design at P5"):
        # issue 19: the gain fastest in the worst case over the readings and +-2 samples at P5,
        # beside the nominal optimum (the re-tuned gain above)
        best_p5 = optima.get("P5") or []
        nominal = (f"the nominal optimum ({best_p5[0][0]})", best_p5[0][1]) if best_p5 else None
        with Executor(CandidateStore(store), workers=workers, dask=dask, progress=True) as ex:
            result["robust"] = robust_stage(nominal, ex, quick, progress)
        result.setdefault("methods", []).append(result["robust"]["note"])
    with stage(progress, timings, "Pareto front at P5"):
        result["pareto"] = pareto_stage(
            cprob, cspec, "P5", optima.get("P5", []), fig_dir, figures, radii=RADII
        )
    with stage(progress, timings, "speed against delay margin at P5"):
        result["margin_front"] = margin_front_stage(
            cprob,
            cspec,
            "P5",
            optima.get("P5", []),
            fig_dir,
            figures,
            points=MARGIN_POINTS["quick" if quick else "full"],
        )
    with stage(progress, timings, "reproduction table"):
        numbers = ClaimNumbers(
            verdicts={k: {n: q.verdict for n, q in v.items()} for k, v in verdicts.items()},
            re_sdom={k: {n: r.real for n, r in v.items()} for k, v in roots.items()},
            fastest=fastest,
            maps=tuple(maps),
            schedules=schedules,
            runs=runs,
        )
        rows = reproduction_rows(numbers)
        result["reproduction"] = rows
    with stage(progress, timings, "readings and K_T2 what-if"):
        readings = readings_stage(
            case_i, case_ii, rows, numbers, fig_dir, figures, workers, steps=6 if quick else None
        )
        result["readings"] = readings
    result["provenance"] = provenance(
        "delaysched report --out " + str(out),
        (case_i, case_ii, *(v[0] for v in designs.values())),
        timings,
    )
    result["summary"] = summary(rows, maps, designs)
    if readings:
        result["summary"] += " " + readings["closest"]["text"]
    result["summary"] += " Robust design: " + result["robust"]["text"]
    if quick:
        result["summary"] += " (Quick run: reduced design searches, not the full main job.)"
    return result, figures
