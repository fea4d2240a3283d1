"""Benchmark: ``delaysched report PROBLEM`` for a 4-state plant, end to end.

Run: .venv/bin/python tests/benchmarks/bench_any_report.py [PROBLEM]

Default problem: problems/quadruple_tank.toml (4 states, 2 pumps, a delay on each, time
constants of tens of seconds). The full command (default 40 x 40 dominant-root grid, the
problem's whole [design] search, no --quick) runs into a temporary folder with a fresh candidate
store; the wall time of the whole command and of each stage is printed. Target (issue 10):
60 s or less on 2 cores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv):
    problem = argv[0] if argv else str(ROOT / "problems" / "quadruple_tank.toml")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        t0 = time.perf_counter()
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "design.cli",
                "report",
                problem,
                "--out",
                str(out),
                "--workers",
                "2",
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stderr[-2000:])
            return 1
        res = json.loads((out / "result.json").read_text())
        timings = res["provenance"]["timings"]
        last = p.stderr.strip().splitlines()[-1]
    print(
        f"report of {Path(problem).name}: {wall:.1f} s wall on {os.cpu_count()} cores "
        f"({last.split('(')[1].split(')')[0]})"
    )
    for k, v in timings.items():
        print(f"  {k:24s} {v:6.1f} s")
    ok = wall <= 60.0
    print(f"target (report of a 4-state plant <= 60 s on 2 cores): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
