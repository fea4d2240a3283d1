"""Benchmark: the dominant-root map on three plants other than the cart-pendulum, and case II.

Run as ``.venv/bin/python tests/benchmarks/bench_dominant_plants.py [--n 200] [--check 40]
[--plants two_mass,quadruple_tank,flexible_joint,case_ii] [--profile]``. Not collected by pytest.
BLAS is pinned to one thread before numpy loads (small eigenproblems on a shared 2-core machine).

The plants and their boxes are described in tests/dominant_plants.py; ``case_ii`` is the
paper's cart-pendulum (problems/case_ii) on its box. Prints one row per plant, side by side:
the map's wall time, the CPU time it took (this process and its verifier worker), the share of
grid points recomputed in full (certified computations over grid points) with their reasons,
the switch points certified by one count, and the largest difference from per-point certified
rightmost roots at ``--check`` random points; then the load average (the machine is shared:
wall times move with it). Target (issue 11): 200 x 200 in 5 s or less on each of the three
plants. ``--profile`` prints a cProfile summary per plant (in-process, no worker).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from ctcr.dominant import dominant_map
from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map
from tests.dominant_plants import PLANTS


def plant(name):
    """(system, box as [[lo, hi], [lo, hi]])."""
    if name == "case_ii":
        from problems.load import load_problem

        prob = load_problem("case_ii")
        return prob.system, [list(map(float, b)) for b in prob.box_list]
    sysm, (h1, h2) = PLANTS[name]()
    return sysm, [[0.0, h1], [0.0, h2]]


def bench(name, n, check, profile=False):
    sysm, box = plant(name)
    t1, t2 = np.linspace(*box[0], n), np.linspace(*box[1], n)
    stab = stability_map(sysm, box)
    c0, w0 = os.times(), time.perf_counter()
    if profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        dm = pr.runcall(dominant_map, sysm, t1, t2, stability=stab)
    else:
        dm = dominant_map(sysm, t1, t2, stability=stab)
    wall = time.perf_counter() - w0
    c1 = os.times()
    cpu = sum(b - a for a, b in zip(c0[:4], c1[:4]))  # user + sys, self and children
    st = dict(dm.stats)
    reasons = ", ".join(f"{k[5:]} {v}" for k, v in st.items() if k.startswith("full_") and v)
    rng = np.random.default_rng(1)
    worst = 0.0
    for i, j in zip(rng.integers(0, n, check), rng.integers(0, n, check)):
        r = rightmost_roots(sysm, (t1[i], t2[j]), 2)
        worst = max(
            worst, abs(dm.real[i, j] - r.roots[0].real), abs(dm.imag[i, j] - abs(r.roots[0].imag))
        )
    by_count = st.get("verified_by_count", 0)
    row = (
        f"{name:>15} {n:>3} x {n:<3} {wall:7.2f} s {cpu:7.2f} s  {st['full']:>4} = "
        f"{100 * st['full'] / (n * n):5.2f} %  {by_count:>5}   {worst:8.1e}   {reasons}"
    )
    if profile:
        pstats.Stats(pr).sort_stats("cumulative").print_stats(20)
    return wall, row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--check", type=int, default=40)
    ap.add_argument("--plants", default=",".join(list(PLANTS) + ["case_ii"]))
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args(argv)
    names = [p for p in a.plants.split(",") if p]
    load0 = os.getloadavg()
    res = {p: bench(p, a.n, a.check, a.profile) for p in names}
    load1 = os.getloadavg()
    print(
        f"{'plant':>15} {'grid':^9} {'wall':>9} {'cpu':>9}  {'full recomputations':<19}"
        f" {'count':>5}   {'max err':>8}   reasons of full"
    )
    for p in names:
        print(res[p][1])
    print(
        f"load average (1, 5, 15 min) before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} on {os.cpu_count()} cores; "
        f"'count': switch points certified by one argument-principle count; 'max err': "
        f"max |map - per-point rightmost_roots| over {a.check} random points"
    )
    three = [res[p][0] for p in names if p in PLANTS]
    if a.n == 200 and len(three) == 3 and not a.profile:
        ok = all(t <= 5.0 for t in three)
        print(
            f"target (200 x 200 in <= 5 s wall on each of the three plants): "
            f"{'met' if ok else 'NOT met'} at this load"
        )
        return 0 if ok else 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
