"""Benchmark: the structured search, today's derivative-free search against the area gradient.

Run: .venv/bin/python tests/benchmarks/bench_structured.py [starts] [per_start_budget]

On the paper's structured problem (problems/paper_structured.toml: case II, free entries K00,
K02, K11, K13, tracking bounds 11 mm and 0.02 rad RMS on the twin, Re s_dom <= -0.05), measured
in one run with a fresh candidate store each and the CasADi refinement off (the searches alone):

1. differential evolution + Nelder-Mead (design.search.method = "evolution") in the file's
   bounds with its budget; the grades it used are the budget of the other two;
2. the two-stage search (method = "two_stage": evolution at half that budget, then the feasible
   area ascent from its 2 best distinct feasible gains), in the file's bounds;
3. the multistart area ascent alone (method = "gradient", default bounds centred on the gain
   in use, 32 starts, the constraint filter after the ascent).

Printed side by side: best feasible stable area, full grades used, maps (with gradient) used,
seconds. Then the multistart study: the feasible ascent from ``starts`` (32 by default) starts
in the default bounds centred on the gain in use (problem.K, k0 +- 2 max(|k0|, 0.1 row max)),
``per_start_budget`` grades each beyond the start: per start the area reached, whether it is
feasible, the constraint or bound that stops it; and the best found.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from design.cli import limit_blas_threads
from design.execution.pool import CandidateStore, Executor
from design.grading.grader import evaluate_gains
from design.search.area import structured_search
from design.search.spec import parse_design, with_search_settings
from design.search.structure import GainStructure
from tests.benchmarks.structured_study import multistart_study
from problems.load import load_problem

TODAY = 0.291  # s^2, the structured search's best before this work (issue 9's table)


def _run(prob, spec):
    with tempfile.TemporaryDirectory() as d, Executor(CandidateStore(d), workers=2) as ex:
        t0 = time.perf_counter()
        r = structured_search(prob, prob.K, spec.search, spec, ex, refine=False)
        return r, time.perf_counter() - t0


def _fmt(a):
    return "none feasible" if a is None else f"{a:.4f} s^2"


def main():
    limit_blas_threads()
    starts = int(sys.argv[1]) if len(sys.argv) > 1 else 32
    per_start = int(sys.argv[2]) if len(sys.argv) > 2 else 6
    prob = load_problem(ROOT / "problems" / "paper_structured.toml")
    spec = with_search_settings(parse_design(prob), method="evolution")
    de, t_de = _run(prob, spec)
    budget = de["evaluations"]
    ts, t_ts = _run(prob, with_search_settings(spec, method="two_stage", budget=budget))
    gr, t_gr = _run(
        prob, with_search_settings(spec, method="gradient", bounds=(), starts=32, budget=budget)
    )
    runs = [("evolution (today)", de, t_de), ("two-stage", ts, t_ts), ("gradient only", gr, t_gr)]
    print(f"equal budget: {budget} full grades (what the evolution used)\n")
    print(f"{'':34s}" + "".join(f"{n:>20s}" for n, _, _ in runs))
    area = [None if r["best"] is None else r["best"].stable_area for _, r, _ in runs]
    print(f"{'best feasible stable area':34s}" + "".join(f"{_fmt(a):>20s}" for a in area))
    print(
        f"{'  vs today 0.291 s^2':34s}"
        + "".join(f"{'-' if a is None else f'{100 * (a / TODAY - 1):+.1f} %':>20s}" for a in area)
    )
    print(
        f"{'full grades (map+schedule+twin)':34s}"
        + "".join(f"{r['evaluations']:>20d}" for _, r, _ in runs)
    )
    print(
        f"{'maps (area, area gradient)':34s}"
        + "".join(f"{r.get('map_evaluations', 0):>20d}" for _, r, _ in runs)
    )
    print(f"{'seconds (2 workers)':34s}" + "".join(f"{t:>20.1f}" for _, _, t in runs))
    for n, r, _ in runs:
        b = r["best"]
        if b is not None:
            tr = ((b["performance"] or {}).get("tracking") or {}).get("rms") or {}
            print(
                f"best K {n}: {[[round(v, 4) for v in row] for row in b['K']]}  rms x "
                f"{1e3 * tr.get('x', float('nan')):.2f} mm, theta "
                f"{tr.get('theta', float('nan')):.4f} rad, Re s_dom "
                f"{b['scheduled_re_sdom']:.3f} at {b['schedule']['tau']}"
            )
    print(f"bounds (evolution, two-stage): {[list(b) for b in spec.search.bounds]}")
    print(
        f"two-stage: global stage {ts['global_evaluations']} grades, best feasible "
        f"{_fmt(ts['global_best_area'])}"
    )
    for a in ts["ascents"]:
        print(
            f"  ascent {a['seed']}: {a['start_area']:.4f} -> {a['area']:.4f} s^2 in "
            f"{a['evaluations']} grades, {a['map_evaluations']} maps; stopped by "
            f"{a['stopped_by']}; on a bound: {a['active_bounds']}"
        )

    bounds = GainStructure.resolve(prob.K, spec.entries).bounds
    settings = spec.grading_settings()
    with tempfile.TemporaryDirectory() as d, Executor(CandidateStore(d), workers=2) as ex:
        t0 = time.perf_counter()
        st = multistart_study(
            prob,
            prob.K,
            spec.entries,
            bounds,
            lambda Ks, labels: evaluate_gains(ex, prob, Ks, settings, labels),
            spec.constraints,
            starts=starts,
            seed=spec.search.seed,
            per_start_budget=per_start,
            workers=ex.workers,
        )
        t_st = time.perf_counter() - t0
    print(
        f"\nmultistart study: {len(st['starts'])} starts in the default bounds "
        f"{[[round(v, 4) for v in b] for b in bounds]}, {per_start} grades per start; "
        f"{st['evaluations']} grades, {st['map_evaluations']} maps, {t_st:.1f} s"
    )
    print(
        f"{'#':>3s} {'start area':>10s} {'start ok':>8s} {'area':>8s} {'feasible':>8s} "
        f"{'grades':>6s} {'maps':>5s}  stopped by"
    )
    for q, s in enumerate(st["starts"]):
        print(
            f"{q:3d} {s['start_area']:10.4f} {str(s['start_feasible']):>8s} {s['area']:8.4f} "
            f"{str(s['feasible']):>8s} {s['grades']:6d} {s['maps']:5d}  {s['stopped_by']}"
            + (f"; bounds {s['active_bounds']}" if any(s.get("active_bounds") or []) else "")
        )
    b = st["best"]
    if b is None:
        print("best found: none feasible")
    else:
        tr = ((b["performance"] or {}).get("tracking") or {}).get("rms") or {}
        print(
            f"best found: {b['stable_area']:.4f} s^2 ({100 * (b['stable_area'] / TODAY - 1):+.1f}"
            f" % vs today), K = {[[round(v, 4) for v in row] for row in b['K']]}, rms x "
            f"{1e3 * tr.get('x', float('nan')):.2f} mm, theta "
            f"{tr.get('theta', float('nan')):.4f} rad"
        )
    stops = {}
    for s in st["starts"]:
        key = s["stopped_by"].split(" (")[0].split(":")[0]
        stops[key] = stops.get(key, 0) + 1
    print("what stops the starts: " + "; ".join(f"{k}: {v}" for k, v in sorted(stops.items())))


if __name__ == "__main__":
    main()
