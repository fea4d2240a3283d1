"""Benchmark: the ten-point front of speed against delay margin at P5 on case II.

Run: .venv/bin/python tests/benchmarks/bench_front.py [--workers 2] [--points 10]

The plant is the paper's (``problems/paper_abscissa.toml``: case II's gain 0.1 K as the start,
the four nonzero entries of K free in their default box), the operating point P5 = (0.010,
0.80) s. The front search (``search = { kind = "front", against = "delay_margin", points = 10
}``) runs the epsilon-constraint sweep of :mod:`design.search.margin_front` and grades every
sweep point as a candidate at P5 (the CTCR map, certified roots, the twin). Printed: the wall
and CPU seconds of the whole design, then every point with its floor, certified Re s_dom, exact
delay margin (a margin that reaches the look-up's reach is marked ">="), the nearest crossing
point and whether it is on the front; and the count of certified non-dominated points.
Target (issue 19): ten points in 120 s or less on 2 cores, at least ten of them non-dominated.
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
from design.search.front import Front  # noqa: E402
from design.search.spec import parse_design  # noqa: E402
from problems.load import load_problem  # noqa: E402


def _cpu() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--points", type=int, default=10)
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    problem = load_problem(ROOT / "problems" / "paper_abscissa.toml")
    spec = parse_design(problem)
    search = Front(entries=spec.entries, point="P5", against="delay_margin", points=a.points)
    spec = replace(spec, search=search)
    c0, t0 = _cpu(), time.perf_counter()
    with Executor(workers=a.workers) as ex:
        res = design(problem, spec=spec, executor=ex)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    s = res.search
    print(f"front at P5, case II: {wall:.1f} s wall, {cpu:.1f} s cpu ({a.workers} workers)")
    print(f"{'point':<28} {'floor (s)':>10} {'Re s_dom':>10} {'margin (s)':>11}  front")
    for m in s["members"]:
        fl = "" if m["floor"] is None else f"{m['floor']:.4f}"
        mg = (">=" if m["margin_capped"] else "") + f"{m['delay_margin']:.4f}"
        print(
            f"{m['label'][:28]:<28} {fl:>10} {m['re_sdom']:>10.4f} {mg:>11}  "
            f"{'yes' if m['on_front'] else ''}"
        )
    n = len(s["front"])
    print(f"{n} certified non-dominated points (target >= 10); status {res.status.value}")
    print(f"target 120 s wall on 2 cores: measured {wall:.1f} s (ratio {wall / 120:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
