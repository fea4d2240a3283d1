"""Benchmark: an abscissa design with a tracking bound imposed, beside the same design without it.

Run: .venv/bin/python tests/benchmarks/bench_tracking_design.py [--workers 2] [--tighten 0.3]

The plant is the test plant of tests/test_tracking_constraint.py: the two-mass-spring benchmark
asked to move both bodies together along a 0.05 Hz sine (feedback-only tracking), one
measurement delay, the abscissa search over the four entries of K from 4 seeded starts. In one
process, each on a fresh local executor of ``--workers`` processes (no candidate store: nothing
reused): the unconstrained design, its RMS tracking error of x2 on the twin, then the design with
``tracking_rms.x2`` bounded ``--tighten`` below that error. Printed side by side: the wall time,
the certified Re s_dom at the operating point, the twin's RMS error against the bound, the
status, and the re-check rounds, with the wall and CPU seconds of each: the CPU seconds are what
a machine shared with other work does not inflate; they are complete with ``--workers 1`` (all
work in this process), while with worker processes the resource accounting may miss the
workers' share. Target (issue 19): the constrained design in 10 s or less on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from design.engine import design  # noqa: E402
from design.execution import Executor  # noqa: E402
from design.search.spec import parse_design  # noqa: E402
from tests.test_tracking_constraint import rigid_move  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and of its finished workers."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def timed(problem, spec, workers: int):
    """The design, its wall time, and the CPU seconds of this process and of the workers the
    system accounts to it (module docstring)."""
    c0 = _cpu()
    t0 = time.perf_counter()
    with Executor(workers=workers) as ex:
        res = design(problem, spec=spec, executor=ex)
        wall = time.perf_counter() - t0
    return res, wall, _cpu() - c0


def row(label, res, seconds, cpu, bound=None) -> str:
    b = res.best
    head = f"{label:<14} {seconds:7.2f} s wall {cpu:7.2f} s cpu"
    if b is None:
        return f"{head}  status {res.status.value} (no feasible design)"
    rms = b.performance["tracking"]["rms"]["x2"]
    rounds = len((b.provenance.get("tracking") or {}).get("rounds") or [])
    limit = "" if bound is None else f" <= {bound:.5f} {'met' if rms <= bound else 'MISSED'}"
    return (
        f"{head}  Re s_dom {b.scheduled_re_sdom:+.5f} 1/s "
        f"(certified {b.roots['certified']})  twin rms x2 {rms:.5f} m{limit}  "
        f"status {res.status.value}  re-check rounds {rounds}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tighten", type=float, default=0.3)
    a = ap.parse_args(argv)
    p = rigid_move()
    spec = parse_design(p)
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    free, t_free, c_free = timed(p, spec, a.workers)
    print(row("unconstrained", free, t_free, c_free))
    bound = (1 - a.tighten) * free.best.performance["tracking"]["rms"]["x2"]
    tight_spec = replace(spec, constraints={"tracking_rms": {"x2": bound}})
    tight, t_tight, c_tight = timed(p, tight_spec, a.workers)
    print(row("tracking bound", tight, t_tight, c_tight, bound))
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    ok = tight.best is not None and t_tight <= 10.0
    print(f"target: constrained design <= 10 s wall on 2 cores: {'met' if ok else 'not met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
