"""Benchmark: the main job (``delaysched report``) on the default problem, end to end.

Run: .venv/bin/python tests/benchmarks/bench_report.py

Runs the README's main-job command into a temporary folder with a fresh candidate store (nothing
cached) and prints the wall time of the whole job and of each stage. Target (issue 6): 60 s or
less on this 2-core machine.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main():
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        t0 = time.perf_counter()
        p = subprocess.run(
            [sys.executable, "-m", "design.cli", "report", "--out", str(out)],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stderr[-2000:])
            return 1
        timings = json.loads((out / "result.json").read_text())["provenance"]["timings"]
        pages = p.stderr.strip().splitlines()[-1]
    print(f"main job: {wall:.1f} s wall ({pages})")
    for k, v in timings.items():
        print(f"  {k:24s} {v:6.1f} s")
    ok = wall <= 60.0
    print(f"target (main job <= 60 s): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
