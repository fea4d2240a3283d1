"""Benchmark: the loop that runs against the continuous delay equation and the twin, and the
cost of the sampled loop's certified radius by its two routes.

Run: OMP_NUM_THREADS=1 .venv/bin/python tests/benchmarks/bench_sampled.py

Part 1 prints, for the three plants of tests/test_sampled_loop.py, the continuous Re s_dom at
the realised delays, the sampled loop's decay rate, the twin's measured decay (ideal sensors)
and the two relative gaps. Part 2 prints, for growing buffers of one oscillator loop, the
augmented size, the time of the dense solve and of the shift-invert route (each certified by
the same counts), their ratio, and the two radii's difference.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from ctcr.roots import rightmost_roots  # noqa: E402
from ctcr.sampled import SampledLoop, sampled_roots  # noqa: E402
from design.grading.sampled import sampled_loop  # noqa: E402
from design.twin import realise_delays, simulate  # noqa: E402
from design.twin.linear_settings import LinearTwinSettings  # noqa: E402
from tests.test_sampled_loop import PLANTS  # noqa: E402


def part1() -> None:
    print(
        f"{'plant':8} {'Re s_dom':>10} {'sampled':>10} {'twin':>10} {'gap cont':>9} {'gap samp':>9}"
    )
    for name, (make, at, duration, fit_start) in sorted(PLANTS.items()):
        p = make()
        c = rightmost_roots(p.system, realise_delays(p, at).realised).dominant.real
        loop, _ = sampled_loop(p, p.K, at)
        s = sampled_roots(loop).decay_rate
        settings = LinearTwinSettings(transient=0.1, fit_start=fit_start)
        run = simulate(p, at=at, scenario="impulse", duration=duration, settings=settings)
        tw = run.disturbance.decay_rate
        print(
            f"{name:8} {c:10.4f} {s:10.4f} {-tw:10.4f} {abs(-c / tw - 1):9.2%} "
            f"{abs(-s / tw - 1):9.1e}"
        )


def part2() -> None:
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[1.0, 0.8]])
    print(f"\n{'D':>6} {'size':>6} {'dense s':>9} {'sparse s':>9} {'ratio':>7} {'|d rho|':>9}")
    for D in (100, 300, 600, 1200):
        loop = SampledLoop.from_continuous(A, B, 0.01, [(0.5 * K, 0), (0.5 * K, D)])
        t = time.perf_counter()
        dense = sampled_roots(loop, dense_max=10**9)
        td = time.perf_counter() - t
        t = time.perf_counter()
        sparse = sampled_roots(loop, dense_max=0)
        ts = time.perf_counter() - t
        assert dense.certified and sparse.certified
        print(
            f"{D:6d} {loop.size:6d} {td:9.3f} {ts:9.3f} {td / ts:7.1f} "
            f"{abs(dense.rho - sparse.rho):9.1e}"
        )


if __name__ == "__main__":
    part1()
    part2()
