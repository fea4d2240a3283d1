"""Peak memory and time of ``stability``, ``roots`` and ``map`` as the number of states grows.

For n = 10, 30, 60, 150 a seeded random two-delay system (A0 = -c I + noise, stable at zero
delay; full-rank delayed matrices, the costly Kronecker route of the kernel) is written as a
problem file, and each command runs in its own process under the bounds given here. Each run
must either answer within its bound or be refused (exit 2) in under a second beyond the time
taken to start and read the problem file (measured by a run refused right after loading; the
TOML of a 150-state system alone takes ~0.4 s to parse); the estimate
(ctcr.cost) is printed next to the measured numbers. Peak memory is the child's ru_maxrss.

    python tests/benchmarks/bench_resources.py [--max-seconds 60] [--max-memory 3G]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def system(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    A0 = -2.0 * np.eye(n) + rng.standard_normal((n, n)) / np.sqrt(n)
    A1 = 0.5 * rng.standard_normal((n, n)) / np.sqrt(n)
    A2 = 0.5 * rng.standard_normal((n, n)) / np.sqrt(n)
    return A0, A1, A2


def problem_file(folder: Path, n: int) -> Path:
    A0, A1, A2 = system(n)
    fmt = lambda M: json.dumps(M.round(12).tolist())  # noqa: E731
    text = (
        f"[system]\nA0 = {fmt(A0)}\nA = [{fmt(A1)}, {fmt(A2)}]\n"
        f"[analysis]\nbox = [[0.0, 2.0], [0.0, 2.0]]\n"
    )
    f = folder / f"random_{n}.toml"
    f.write_text(text)
    return f


def estimate(cmd, n):
    from ctcr import cost
    from ctcr.system import DelaySystem

    A0, A1, A2 = system(n)
    s = DelaySystem(A0, (A1, A2))
    if cmd == "roots":
        return cost.roots_cost(n)
    if cmd == "stability":
        return cost.map_cost(s, [0.5, 0.5], faces=False)
    return cost.map_cost(s, [2.0, 2.0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-seconds", default="60")
    ap.add_argument("--max-memory", default="3G")
    ap.add_argument("--states", default="10,30,60,150")
    a = ap.parse_args()
    bounds = ["--max-seconds", a.max_seconds, "--max-memory", a.max_memory]
    from design.execution.budget import parse_size

    hard = parse_size(a.max_memory) + 2e9  # the child's own cap, above the bound
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(v) for v in a.states.split(",")):
            f = str(problem_file(Path(tmp), n))
            out = os.path.join(tmp, f"map{n}.json")
            # start-up and reading the problem file: a bad --at is refused right after loading
            base = _isolated(["stability", f, "--at", "x"], hard)[1]
            for cmd, argv in (
                ("stability", ["stability", f, "--at", "0.5,0.5"]),
                ("roots", ["roots", f, "--at", "0.5,0.5", "--count", "4"]),
                ("map", ["map", f, "--json", out]),
            ):
                # ru_maxrss of RUSAGE_CHILDREN is the largest child so far: one process each
                code, dt, peak, err = _isolated(argv + bounds, hard)
                e = estimate(cmd, n)
                kind = {0: "answered", 2: "refused"}.get(code, f"exit {code}")
                ok = (code == 0 and dt <= float(a.max_seconds) + 5) or (
                    code == 2 and dt - base < 1.0
                )
                rows.append((n, cmd, kind, dt, base, peak, e.seconds, e.bytes / 1e6, ok, err))
                print(
                    f"n={n:4d} {cmd:10s} {kind:9s} {dt:8.2f} s (load {base:.2f} s) "
                    f"{peak:8.0f} MB   "
                    f"est {e.seconds:10.3g} s {e.bytes / 1e6:9.0f} MB  "
                    f"{'ok' if ok else 'FAIL'}  {err[:90] if code else ''}",
                    flush=True,
                )
    print()
    print(
        "| n | command | outcome | time (s) | start-up + load (s) | peak (MB) | estimate (s) "
        "| estimate (MB) | ok |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for n, cmd, kind, dt, base, peak, es, em, ok, _ in rows:
        print(
            f"| {n} | {cmd} | {kind} | {dt:.2f} | {base:.2f} | {peak:.0f} | {es:.3g} | "
            f"{em:.0f} | {'yes' if ok else 'NO'} |"
        )
    return 0 if all(r[8] for r in rows) else 1


def _isolated(argv, hard):
    """Run in a fresh grandchild so that ru_maxrss is this command's own peak."""
    code = (
        "import resource, subprocess, sys, time, json\n"
        f"argv = {argv!r}\n"
        "def cap():\n"
        f"    resource.setrlimit(resource.RLIMIT_AS, ({int(hard)}, {int(hard)}))\n"
        "t = time.monotonic()\n"
        "p = subprocess.run([sys.executable, '-m', 'design.cli', *argv], capture_output=True,"
        " text=True, preexec_fn=cap)\n"
        "dt = time.monotonic() - t\n"
        "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e3\n"
        "err = (p.stderr.strip().splitlines() or [''])[-1]\n"
        "print(json.dumps([p.returncode, dt, peak, err]))\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=3600
    )
    return tuple(json.loads(p.stdout.strip().splitlines()[-1]))


if __name__ == "__main__":
    raise SystemExit(main())
