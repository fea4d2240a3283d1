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
from design.search.abscissa import abscissa_search
from design.search.joint import joint_search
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
        r = abscissa_search(prob, prob.K, spec, workers)
        rows[workers] = (time.perf_counter() - t0, r)
    print(
        "abscissa at P5, default bounds, 8 starts (load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    print(f"  {'workers':>8} {'wall s':>8} {'best':>10} {'evals':>6}  status")
    for w, (t, r) in rows.items():
        ev = sum(s["evaluations"] for s in r.starts)
        print(f"  {w:>8} {t:8.2f} {r.re_sdom:10.5f} {ev:6d}  {r.status}")
    t, r = rows[2]
    print(f"  {'start':>5} {'from':>9} {'reached':>10} {'evals':>6} {'s':>6}  status")
    for i, s in enumerate(r.starts):
        print(
            f"  {i:>5} {s['start_value']:9.4f} {s['value']:10.5f} {s['evaluations']:6d} "
            f"{s['seconds']:6.2f}  {s['status']}"
        )
    kb = [r.K[i, j] for i, j in r.entries]
    print(
        f"  best (start {r.best_start}) K entries {_fmt(kb)}, on a bound: {r.on_bound} "
        f"{r.active_bounds}"
    )
    print(f"  bounds (default, from K0): {[tuple(round(x, 4) for x in b) for b in r.bounds]}")
    v = r.verification[0]
    tw = (v["twin"] or {}).get("rms") or {}
    print(
        f"  verified: {v['ok']} (roots {v['roots']['status']}, CTCR {v['ctcr']['verdict']}, "
        f"pocket area {v['ctcr']['pocket_area']:.4f} s^2, twin RMS x "
        f"{1e3 * tw.get('x', np.nan):.2f} mm, "
        f"theta {tw.get('theta', np.nan):.4f} rad)"
    )
    return r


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


def bench_joint(prob, spec):
    t0 = time.perf_counter()
    res = joint_search(prob, prob.K, spec, workers=2)
    t = time.perf_counter() - t0
    print(
        f"joint from P6 = {prob.inherent} ({t:.1f} s, 2 workers): winner {res.winner}, {res.status}"
    )
    print(f"  {'route':>10} {'tau':>16} {'samples':>10} {'Re s_dom':>10} {'area':>8}  note")
    for r in res.routes:
        tau = "-" if r.get("tau") is None else _fmt(r["tau"])
        sa = "-" if r.get("samples_added") is None else str(tuple(r["samples_added"]))
        re = "-" if r.get("re_sdom") is None else f"{r['re_sdom']:.4f}"
        ar = "-" if r.get("stable_area") is None else f"{r['stable_area']:.4f}"
        print(f"  {r['route']:>10} {tau:>16} {sa:>10} {re:>10} {ar:>8}  {r.get('reason', '')}")
    v = res.verification
    if v:
        print(
            f"  winner verified: {v['ok']}, margin {v['ctcr']['margin_samples']} samples ok: "
            f"{v['ctcr']['margin_ok']}, twin RMS x {1e3 * v['twin']['rms']['x']:.2f} mm"
        )


def bench_pareto(prob, ab):
    seen, extra = [], []
    for i, s in enumerate(ab.starts):
        if s["certified"] and not any(abs(s["value"] - v) < 1e-4 for v in seen):
            seen.append(s["value"])
            extra.append((f"multistart optimum {i}", np.array(s["K"]), ab.start_roots[i][0]))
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
    ab = bench_abscissa(prob, spec)
    bench_refine(prob)
    print(
        f"  abscissa mode, default bounds, 8 starts  : {ab.re_sdom:9.5f} {ab.seconds:7.2f}  8"
        f"  ({ab.workers} workers)"
    )
    print("  peer (TDS-CONTROL's method), from issue 9 : -1.44400   55.00  1  (quoted)")
    jp = load_problem(ROOT / "problems" / "paper_joint.toml")
    bench_joint(jp, parse_design(jp))
    bench_pareto(prob, ab)


if __name__ == "__main__":
    main()
