"""Benchmark: the linear twin, 10 s of simulated time at 1 kHz (10,001 samples) for n = 2, 4, 10.

Run: .venv/bin/python tests/benchmarks/bench_linear_twin.py

The plants are chains of n/2 unit masses joined by unit springs, a force on the first mass, full
state feedback by LQR (python-control), two groups of measurement lines (positions, velocities)
with 5 and 8 ms of delay, a reference on the last mass. Printed side by side in one run, per n:
the wall time of one tracking run (ideal sensors; with noise and quantisation on every state)
and of one impulse run (two runs: disturbed and undisturbed), best and median of repeats, and
the ratio of simulated to wall time. Target (issue 10): 10 s simulated in 1 s or less for up to
10 states, i.e. a real-time ratio of at least 10 for a tracking run.
"""

from __future__ import annotations

import statistics
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import control
import numpy as np

from design.twin import simulate
from design.twin.linear_settings import LinearTwinSettings
from problems.load import parse_problem

SIMULATED = 10.0


def _mat(M) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in M) + "]"


def chain(n: int):
    """A chain of n/2 unit masses and unit springs (n states), as a problem file's text."""
    m = n // 2
    L = np.zeros((m, m))
    for i in range(m - 1):
        L[i, i] += 1
        L[i + 1, i + 1] += 1
        L[i, i + 1] -= 1
        L[i + 1, i] -= 1
    L[0, 0] += 1  # first mass tied to the wall
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-L, -0.05 * np.eye(m)]])
    B = np.zeros((n, 1))
    B[m, 0] = 1.0
    K, _, _ = control.lqr(A, B, np.eye(n), 1.0)
    names = [f"p{i + 1}" for i in range(m)] + [f"v{i + 1}" for i in range(m)]
    return f"""
title = "chain of {m} masses"
[plant]
A = {_mat(A)}
B = {_mat(B)}
state_names = {names!r}
[controller]
K = {_mat(K)}
[delays]
kind = "measurement"
lines = [{list(range(m))}, {list(range(m, n))}]
inherent = [0.005, 0.008]
sample_period = 0.001
[analysis]
box = [[0.0, 0.1], [0.0, 0.1]]
[simulation]
reference = {{ p{m} = [0.1, 0.2] }}
"""


def timed(fn, repeats=5):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main():
    print(f"linear twin, {SIMULATED:g} s simulated at 1 kHz ({int(SIMULATED * 1000) + 1} samples)")
    print(f"{'n':>3} {'run':<28} {'best s':>8} {'median s':>9} {'sim/wall':>9}")
    for n in (2, 4, 10):
        p = parse_problem(chain(n))
        tau = [0.005, 0.008]
        names = p.state_names
        noisy = LinearTwinSettings(
            noise=dict.fromkeys(names, 1e-4), quantisation=dict.fromkeys(names, 1e-5)
        )
        runs = [
            ("tracking, ideal sensors", ("tracking", None)),
            ("tracking, noise + quantiser", ("tracking", noisy)),
            ("impulse (two runs), ideal", ("impulse", None)),
        ]
        for label, (scen, settings) in runs:
            run = partial(simulate, p, at=tau, scenario=scen, duration=SIMULATED, settings=settings)
            best, med = timed(run)
            print(f"{n:>3} {label:<28} {best:8.3f} {med:9.3f} {SIMULATED / med:9.1f}")
    print("target: a tracking run of 10 s in <= 1 s (sim/wall >= 10) for n <= 10")


if __name__ == "__main__":
    main()
