"""The price of a two-delay map against its measured time, on mass-spring chains.

For each state count the map of :func:`bench_linear_twin.chain` (two measurement delays, each
delayed matrix of rank one) is priced (:func:`ctcr.cost.map_cost`) and then run with a time cap;
the kernel's sweeps (grid, points found, seconds) are recorded by wrapping
``ctcr.kernel._trace``, so that the seconds per kernel point (``ctcr.cost.POINT_SECONDS``) and
the points per line solution (``ctcr.cost.POINTS_PER_SOLUTION``) can be read off.

Run: ``.venv/bin/python tests/benchmarks/bench_prices.py [CAP_SECONDS] N...``
(default 90 s and 10 14 20 30 40).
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

import ctcr.kernel as kernel  # noqa: E402
from bench_linear_twin import chain  # noqa: E402
from ctcr.cost import map_cost  # noqa: E402
from ctcr.stability_map import stability_map  # noqa: E402
from design.execution.threads import limit_blas_threads  # noqa: E402
from problems.load import parse_problem  # noqa: E402


class Capped(Exception):
    pass


def main(argv):
    limit_blas_threads()
    cap = int(argv[0]) if argv else 90
    sizes = [int(a) for a in argv[1:]] or [10, 14, 20, 30, 40]
    sweeps = []
    trace = kernel._trace

    def timed_trace(A0, A1, A2, N, scale, solvers):
        t0 = time.perf_counter()
        out = trace(A0, A1, A2, N, scale, solvers)
        sweeps.append({"grid": N, "points": len(out[0]), "seconds": time.perf_counter() - t0})
        return out

    kernel._trace = timed_trace

    def expired(signum, frame):
        raise Capped

    signal.signal(signal.SIGALRM, expired)
    for n in sizes:
        sweeps.clear()
        p = parse_problem(chain(n))
        hi = np.array([b[1] for b in p.box_list])
        t0 = time.perf_counter()
        price = map_cost(p.system, hi)
        priced = time.perf_counter() - t0
        signal.alarm(cap)
        t0 = time.perf_counter()
        try:
            stability_map(p.system, p.box_list)
            status = "done"
        except Capped:
            status = f"stopped at {cap} s"
        signal.alarm(0)
        row = {
            "n": n,
            "price_s": round(price.seconds, 3),
            "price_max_s": round(price.seconds_max or price.seconds, 3),
            "priced_in_s": round(priced, 3),
            "measured_s": round(time.perf_counter() - t0, 3),
            "status": status,
            "what": price.what,
            "sweeps": sweeps[:],
        }
        for s in row["sweeps"]:
            s["ms_per_point"] = round(1e3 * s["seconds"] / max(s["points"], 1), 3)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
