"""Benchmark: the abscissa and joint design modes and the Pareto front on the paper's plant.

Run: .venv/bin/python tests/benchmarks/bench_synthesis.py

Measured side by side in one run (issue 9):
- ``abscissa`` at P5 = (0.010, 0.80) over K00, K02, K11, K13 from the problem's default bounds,
  8 starts, with 2 worker processes and with 1 (the wall time includes the process pool's start
  and the verification: CTCR map, certified roots, twin); per start the value reached, the
  evaluations of the certified roots and the time; target: <= -1.79 in <= 5 s on 2 cores;
- the previous tool: one call of refine_gain (wide hand-set bounds, trust 0.05, 60 rounds,
  3 roots) from case II's gain at P5, timed in the same run; the peer's figure (TDS-CONTROL's
  method: -1.444 in 55 s, one start) is quoted from the issue, not measured here;
- ``joint`` from P6 = (0.030, 0.50): every route with its operating point and Re s_dom;
- the Pareto front at P5 (Re s_dom against RMS cart error on the twin) with the 11 mm bound,
  the multistart optima added as candidates, and the best Re s_dom meeting the bound.

The cores serve other jobs too: the wall times printed depend on the load, printed with them.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from design.cli import limit_blas_threads
from design.engine import design
from design.execution.pool import Executor
from design.nominal.result import NominalDesign
from design.search.base import SearchContext
from design.search.front import pareto_front
from design.search.refine import refine_gain
from design.search.spec import parse_design
from problems.load import load_problem

ENTRIES = ((0, 0), (0, 2), (1, 1), (1, 3))


def _fmt(k):
    return "(" + ", ".join(f"{x:.4g}" for x in k) + ")"


def bench_abscissa(prob, spec):
    rows = {}
    for workers in (2, 1):
        t0 = time.perf_counter()
        with Executor(workers=workers) as ex:
            ctx = SearchContext(
                problem=prob,
                K=prob.K,
                spec=spec,
                nominal=NominalDesign("given", prob.K, np.linalg.eigvals(prob.system.delay_free)),
                executor=ex,
            )
            out = spec.search.run(ctx)
        rows[workers] = (time.perf_counter() - t0, out)
    print(
        "abscissa at P5, default bounds, 8 starts (load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    print(f"  {'workers':>8} {'wall s':>8} {'best':>10} {'evals':>6}  status")
    for w, (t, o) in rows.items():
        s = o.summary
        print(f"  {w:>8} {t:8.2f} {s['re_sdom']:10.5f} {s['evaluations']:6d}  {o.status.value}")
    t, o = rows[2]
    s = o.summary
    print(f"  {'start':>5} {'from':>9} {'reached':>10} {'evals':>6} {'s':>6}  status")
    for i, st in enumerate(s["starts"]):
        print(
            f"  {i:>5} {st['start_value']:9.4f} {st['value']:10.5f} {st['evaluations']:6d} "
            f"{st['seconds']:6.2f}  {st['status']}"
        )
    best = o.candidates[0]
    K = np.array(best.K)
    kb = [K[i, j] for i, j in s["entries"]]
    print(
        f"  best (start {s['best_start']}) K entries {_fmt(kb)}, on a bound: {s['on_bound']} "
        f"{s['active_bounds']}"
    )
    print(f"  bounds (default, from K0): {[tuple(round(x, 4) for x in b) for b in s['bounds']]}")
    tw = ((best.performance or {}).get("tracking") or {}).get("rms") or {}
    print(
        f"  graded at P5: {best.status.value} (roots certified {best.roots['certified']}, "
        f"{best.pockets} pocket(s), twin RMS x {1e3 * tw.get('x', np.nan):.2f} mm, "
        f"theta {tw.get('theta', np.nan):.4f} rad)"
    )
    return t, o


def bench_refine(prob):
    bounds = [(-10, 20), (-2, 2), (-10, 30), (-2, 2)]
    t0 = time.perf_counter()
    r = refine_gain(prob, prob.K, ENTRIES, bounds, (0.010, 0.80), trust=0.05, rounds=60, track=3)
    t = time.perf_counter() - t0
    print("side by side at P5 (Re s_dom reached, wall s, starts):")
    print(
        f"  refine_gain, hand-set wide bounds, 1 start : {r.re_sdom_after:9.5f} {t:7.2f}  1"
        f"  (verified: {r.verified})"
    )
    return t


def bench_joint(prob):
    t0 = time.perf_counter()
    with Executor(workers=2) as ex:
        r = design(prob, executor=ex)
    t = time.perf_counter() - t0
    s = r.search
    print(
        f"joint from P6 = {prob.inherent} ({t:.1f} s, 2 workers): winner {s['winner']}, {r.status}"
    )
    print(f"  {'route':>10} {'tau':>16} {'samples':>10} {'Re s_dom':>10} {'area':>8}  note")
    for x in s["routes"]:
        tau = "-" if x.get("tau") is None else _fmt(x["tau"])
        sa = "-" if x.get("samples_added") is None else str(tuple(x["samples_added"]))
        re = "-" if x.get("re_sdom") is None else f"{x['re_sdom']:.4f}"
        ar = "-" if x.get("stable_area") is None else f"{x['stable_area']:.4f}"
        print(f"  {x['route']:>10} {tau:>16} {sa:>10} {re:>10} {ar:>8}  {x.get('reason', '')}")
    b = r.best
    if b is not None:
        print(
            f"  best graded at its point: {b.status.value}, margin "
            f"{b.schedule['safe_margin_samples']} samples, twin RMS x "
            f"{1e3 * b.performance['tracking']['rms']['x']:.2f} mm"
        )


def bench_pareto(prob, out):
    seen, extra = [], []
    for i, s in enumerate(out.extra["runs"]):
        if s["certified"] and not any(abs(s["value"] - v) < 1e-4 for v in seen):
            seen.append(s["value"])
            extra.append((f"multistart optimum {i}", np.array(s["K"]), s["roots"][0]))
    t0 = time.perf_counter()
    res = pareto_front(prob, prob.K, ENTRIES, (0.010, 0.80), extra=extra, bound_x=0.011)
    t = time.perf_counter() - t0
    d = res.to_dict()
    print(f"Pareto front at P5 ({t:.1f} s): Re s_dom against RMS cart error, bound 11 mm")
    print(
        f"  {'#':>3} {'source':>22} {'radius':>7} {'Re s_dom':>10} {'RMS x mm':>9} "
        f"{'RMS th rad':>10}  front"
    )
    for i, c in enumerate(d["candidates"]):
        rad = "-" if c["radius"] is None else f"{c['radius']:.2f}"
        x = "-" if c["rms_x_m"] is None else f"{1e3 * c['rms_x_m']:.2f}"
        th = "-" if c["rms_theta_rad"] is None else f"{c['rms_theta_rad']:.4f}"
        print(
            f"  {i:>3} {c['source']:>22} {rad:>7} {c['re_sdom']:10.4f} {x:>9} {th:>10}  "
            f"{'*' if i in d['front'] else ''}"
            f"{'' if c['certified'] else ' (roots not certified: left out)'}"
        )
    b = d["best_meeting"]
    if b is None:
        print("  no candidate meets the 11 mm bound")
    else:
        c = d["candidates"][b]
        print(
            f"  best Re s_dom meeting 11 mm: {c['re_sdom']:.4f} ({c['source']}, "
            f"{1e3 * c['rms_x_m']:.2f} mm)"
        )


def main():
    limit_blas_threads()
    prob = load_problem(ROOT / "problems" / "paper_abscissa.toml")
    spec = parse_design(prob)
    t, out = bench_abscissa(prob, spec)
    bench_refine(prob)
    print(
        f"  abscissa mode, default bounds, 8 starts  : {out.summary['re_sdom']:9.5f} {t:7.2f}  8"
        "  (2 workers)"
    )
    print("  peer (TDS-CONTROL's method), from issue 9 : -1.44400   55.00  1  (quoted)")
    bench_joint(load_problem(ROOT / "problems" / "paper_joint.toml"))
    bench_pareto(prob, out)


if __name__ == "__main__":
    main()
