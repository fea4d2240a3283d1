"""Benchmark: cost of the exact CTCR map against the plant's order.

Run: .venv/bin/python tests/benchmarks/bench_ctcr_scaling.py

Plants: seeded random A (n x n, entries N(0, 1/n)), B (n x 2), the LQR gain K = B^T P (Q = I,
R = I), each input on its own actuation delay, so A_k = -B R_k K has rank one; box [0, 0.5]^2.
Prints, measured side by side in one run:
- the map time for n = 4, 8, 16, 32 with the kernel sweep picked by rank (``"auto"``: line
  eigenproblems of size 2 n rank(A_k)), and for n = 4, 8 with the Kronecker route (size 2 n^2)
  and the ratio; the counts of both routes are compared region by region,
- the growth exponent log(t(2n) / t(n)) / log 2 between consecutive sizes,
- the case II map time, and the time of a map whose box holds no curve.
Targets (issue 11): n = 16 <= 2 s, n = 32 <= 15 s, growth no worse than n^3, case II <= 0.25 s.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: small eigenproblems on a
os.environ.setdefault("OMP_NUM_THREADS", "1")  # shared 2-core machine

import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
import scipy.linalg as sla

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem
from problems.load import load_problem

BOX = [[0.0, 0.5], [0.0, 0.5]]


def lqr_plant(n, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, 2))
    P = sla.solve_continuous_are(A, B, np.eye(n), np.eye(2))
    return DelaySystem.from_feedback(A, B, B.T @ P, lines=[[0], [1]], kind="actuation")


def best_time(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def regions(m):
    return sorted((r.unstable_roots, round(r.area, 9)) for r in m.regions)


def main():
    stability_map(lqr_plant(4), BOX)  # warm-up (imports)
    sizes = (4, 8, 16, 32)
    new, old = {}, {}
    print(
        f"{'n':>3} {'curves':>6} {'regions':>7} {'map (rank route)':>17} "
        f"{'map (Kronecker)':>16} {'ratio':>7} {'growth':>7}"
    )
    for n in sizes:
        sysn = lqr_plant(n)
        reps = 3 if n <= 16 else 1
        new[n], m = best_time(lambda s=sysn: stability_map(s, BOX), reps)
        cells = [f"{n:>3}", f"{len(m.curves):>6}", f"{len(m.regions):>7}", f"{new[n]:>15.3f} s"]
        if n <= 8:
            old[n], mo = best_time(
                lambda s=sysn: stability_map(s, BOX, kernel_method="kronecker"), reps
            )
            same = regions(mo) == regions(m)
            cells += [f"{old[n]:>14.3f} s", f"{old[n] / new[n]:>6.1f}x"]
            if not same:
                cells.append("COUNTS DIFFER")
        else:
            cells += [f"{'-':>16}", f"{'-':>7}"]
        half = n // 2
        if half in new:
            cells.append(f"{np.log(new[n] / new[half]) / np.log(2):>7.2f}")
        print(" ".join(cells))
    prob = load_problem("case_ii")
    stability_map(prob.system, prob.box_list)
    t_ii, _ = best_time(lambda: stability_map(prob.system, prob.box_list), 7)
    print(f"case II map, box {prob.box_list}: {t_ii * 1e3:.1f} ms (best of 7)")
    damped = DelaySystem(
        -3 * np.eye(2) + np.array([[0.0, 1.0], [-1.0, 0.0]]),
        (np.array([[0.5, 0.2], [0.0, 0.3]]), np.array([[0.4, 0.0], [0.1, 0.2]])),
    )
    t_none, mn = best_time(lambda: stability_map(damped, [[0.0, 5.0], [0.0, 5.0]]), 7)
    print(
        f"2 x 2 system with no curve (certified by the frequency bound): {t_none * 1e3:.1f} ms, "
        f"{len(mn.curves)} curves"
    )
    growth = max(np.log(new[b] / new[a]) / np.log(b / a) for a, b in pairwise(sizes))
    ok = new[16] <= 2.0 and new[32] <= 15.0 and growth <= 3.0 and t_ii <= 0.25
    print(
        f"targets (n=16 <= 2 s, n=32 <= 15 s, growth <= n^3, case II <= 0.25 s): "
        f"{'met' if ok else 'NOT met'} (worst growth exponent {growth:.2f})"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
