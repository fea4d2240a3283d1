"""Benchmark: the design layer's throughput on the paper's plant.

Run: .venv/bin/python tests/benchmarks/bench_design.py

Measured side by side in one run, each with a fresh candidate store (nothing cached):
- an alpha scan of 20 candidates on the paper's K (maps, schedules, rightmost roots and twin
  runs included) with two local worker processes; target (issue 5): 10 s or less;
- the structured search's throughput, candidates per second, with one and with two workers on
  the same 8 candidates (Sobol points in the problem file's bounds), and the speed-up.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from design.grading.grader import grade_all
from design.cli import limit_blas_threads  # noqa: E402
from design.execution.pool import CandidateStore, Executor  # noqa: E402
from design.grading.grader import candidate_key  # noqa: E402
from design.search.area import alpha_search  # noqa: E402
from design.search.spec import parse_design  # noqa: E402
from problems.load import load_problem  # noqa: E402


def main():
    limit_blas_threads()
    prob = load_problem(ROOT / "problems" / "paper_alpha.toml")
    spec = dataclasses.replace(parse_design(prob), alpha_grid=20, refine=0)
    with tempfile.TemporaryDirectory() as d, Executor(CandidateStore(d), workers=2) as ex:
        grade_all(ex, [], [])
        t0 = time.perf_counter()
        r = alpha_search(prob, prob.K0, spec, ex)
        t_alpha = time.perf_counter() - t0
    b = r["best"]
    print(
        f"alpha scan, 20 candidates, 2 workers: {t_alpha:.2f} s "
        f"({20 / t_alpha:.2f} candidates/s); best alpha {b['alpha']:.4g}, "
        f"{b['pockets']} pockets, area {b['stable_area']:.5f} s^2"
    )
    sprob = load_problem(ROOT / "problems" / "paper_structured.toml")
    sspec = parse_design(sprob)
    from scipy.stats import qmc

    lo, hi = np.array(sspec.search.bounds).T
    xs = qmc.scale(qmc.Sobol(len(lo), seed=3).random(8), lo, hi)
    Ks = []
    for x in xs:
        K = sprob.K.copy()
        for (i, j), v in zip(sspec.search.entries, x):
            K[i, j] = v
        Ks.append(K)
    st = sspec.grading_settings()
    tasks = [(sprob, K, st, "bench") for K in Ks]
    keys = [candidate_key(sprob, K, st) for K in Ks]
    rates = {}
    for w in (1, 2):
        with tempfile.TemporaryDirectory() as d, Executor(CandidateStore(d), workers=w) as ex:
            if w > 1:  # start the pool (and its imports) outside the timing
                grade_all(ex, tasks[:2], ["warm-up-0", "warm-up-1"])
            t0 = time.perf_counter()
            grade_all(ex, tasks, keys)
            rates[w] = len(tasks) / (time.perf_counter() - t0)
        print(f"structured search throughput, {w} worker(s): {rates[w]:.2f} candidates/s")
    print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f} x")
    ok = t_alpha <= 10.0
    print(f"target (alpha scan of 20 in <= 10 s): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
