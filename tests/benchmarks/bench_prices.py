"""The price of a two-delay map against its measured time, on mass-spring chains.

For each state count the map of :func:`bench_linear_twin.chain` (two measurement delays, each
delayed matrix of rank one) is priced (:func:`ctcr.cost.map_cost`); its kernel is traced alone
(:func:`ctcr.kernel.trace_kernel`, the grid it ended at) and the whole map run, each with a time
cap. With the points a sweep is priced at (``ctcr.cost.line_solutions`` x 96 lines x
``POINTS_PER_SOLUTION``) the kernel's time gives the seconds per point
(``ctcr.cost.POINT_SECONDS``).

Run: ``.venv/bin/python tests/benchmarks/bench_prices.py [CAP_SECONDS] N...``
(default 90 s and 10 14 20 30 40).

``--sweep`` instead times the kernel's first sweep alone (``trace_kernel(grid=48,
max_grid=48)``: what :func:`ctcr.cost.kernel_cost` prices as ``seconds``; ``seconds_max`` is
that times the grid doublings) and prints its price against the measured wall and CPU time, so
that the price of large plants (60 states and more, whose whole map runs for many minutes) can
be checked against measurement on a loaded machine:
``.venv/bin/python tests/benchmarks/bench_prices.py --sweep [CAP_SECONDS] N...`` (default 600 s
and 60).

Measured with ``--sweep`` (crowded cells paired by the blossom matching; a shared 2-core machine
at a load of 3 to 6), price / CPU time of the first sweep: 10 states 0.85 / 0.69 s, 14 states
2.2 / 2.0 s, 60 states 74 / 57 s (wall 59 s), 200 states 169 / 183 s (wall 202 s). The whole
60-state kernel goes on doubling its grid (66 cells ambiguous at 48 lines, 53 at 200 states),
priced up to 15 sweeps (``seconds_max``); it did not finish within 400 s.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from bench_linear_twin import chain  # noqa: E402
from ctcr.cost import POINTS_PER_SOLUTION, kernel_cost, line_solutions, map_cost  # noqa: E402
from ctcr.kernel import trace_kernel  # noqa: E402
from ctcr.stability_map import stability_map  # noqa: E402
from design.execution.threads import limit_blas_threads  # noqa: E402
from problems.load import parse_problem  # noqa: E402


class Capped(Exception):
    pass


def capped(fn, cap):
    """(fn(), seconds, "done") or (None, cap, "stopped at CAP s")."""
    signal.alarm(cap)
    t0 = time.perf_counter()
    try:
        out, status = fn(), "done"
    except Capped:
        out, status = None, f"stopped at {cap} s"
    signal.alarm(0)
    return out, time.perf_counter() - t0, status


def sweep(argv):
    """One line per state count: the first sweep's price against its measured time."""
    cap = int(argv[0]) if argv else 600
    sizes = [int(a) for a in argv[1:]] or [60]
    for n in sizes:
        s = parse_problem(chain(n)).system
        t0 = time.perf_counter()
        price = kernel_cost(s)
        priced = time.perf_counter() - t0
        c0 = time.process_time()
        k, wall, status = capped(lambda: trace_kernel(s.A0, *s.A, grid=48, max_grid=48), cap)
        cpu = time.process_time() - c0
        row = {
            "n": n,
            "sweep_price_s": round(price.seconds, 2),
            "kernel_price_max_s": round(price.seconds_max or price.seconds, 2),
            "priced_in_s": round(priced, 3),
            "sweep_wall_s": round(wall, 2),
            "sweep_cpu_s": round(cpu, 2),
            "sweep": status,
            "price_over_cpu": round(price.seconds / cpu, 2) if k is not None else None,
            "curves": None if k is None else len(k.curves),
            "ambiguous_cells": None if k is None else k.ambiguous_cells,
            "what": price.what,
        }
        print(json.dumps(row), flush=True)


def expired(signum, frame):
    raise Capped


def main(argv):
    limit_blas_threads()
    signal.signal(signal.SIGALRM, expired)
    if argv and argv[0] == "--sweep":
        return sweep(argv[1:])
    cap = int(argv[0]) if argv else 90
    sizes = [int(a) for a in argv[1:]] or [10, 14, 20, 30, 40]
    for n in sizes:
        p = parse_problem(chain(n))
        s = p.system
        hi = np.array([b[1] for b in p.box_list])
        t0 = time.perf_counter()
        price = map_cost(s, hi)
        priced = time.perf_counter() - t0
        per_line, _ = line_solutions(s)
        points = POINTS_PER_SOLUTION * 96 * per_line
        k, kt, kstatus = capped(lambda: trace_kernel(s.A0, *s.A), cap)
        _, mt, mstatus = capped(lambda: stability_map(s, p.box_list), cap)
        sweeps = 1 if k is None else sum(2**j for j in range(int(np.log2(k.grid / 48)) + 1))
        row = {
            "n": n,
            "price_s": round(price.seconds, 3),
            "price_max_s": round(price.seconds_max or price.seconds, 3),
            "priced_in_s": round(priced, 3),
            "kernel_s": round(kt, 3),
            "kernel": kstatus,
            "kernel_grid": None if k is None else k.grid,
            "ms_per_point": round(1e3 * kt / (points * sweeps), 3),
            "map_s": round(mt, 3),
            "map": mstatus,
            "what": price.what,
        }
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
