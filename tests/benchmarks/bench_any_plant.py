"""Benchmark: ``delaysched design`` on every literature plant, side by side.

Run: .venv/bin/python tests/benchmarks/bench_any_plant.py [PROBLEM ...]

Default: every problem file in problems/ with a [design] table and a plant given by matrices
(the literature plants; the paper's cart-pendulum files are benchmarked by bench_design.py).
Each runs as the command line does (``--workers 2``, a fresh candidate store in a temporary
folder, the problem's whole search) and the table prints, per plant: delays and kind of line,
candidates feasible / graded, the best feasible design (its label, stable length or area,
scheduled point and Re s_dom there), its tracking error on the linear twin against each
tracking_rms bound (as recorded by the design), and the wall time of the command.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from problems.load import load_problem  # noqa: E402


def literature_plants() -> list:
    out = []
    for f in sorted((ROOT / "problems").glob("*.toml")):
        p = load_problem(f)
        if p.design and p.model is None and getattr(p, "form", None) == "feedback":
            out.append(f)
    return out


def run(path: Path, tmp: Path) -> dict:
    js = tmp / f"{path.stem}.json"
    t0 = time.perf_counter()
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "design.cli",
            "design",
            str(path),
            "--workers",
            "2",
            "--store",
            str(tmp / path.stem),
            "--json",
            str(js),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    if p.returncode not in (0, 1):  # 1: no feasible design, still a result
        return {"error": (p.stderr.strip().splitlines() or ["?"])[-1], "wall": wall}
    return {"result": json.loads(js.read_text()), "wall": wall}


def row(path: Path, r: dict) -> list:
    prob = load_problem(path)
    lines = f"{prob.system.m} {prob.line_kind}"
    if "error" in r:
        return [path.stem, lines, "-", f"FAILED: {r['error']}", "", "", "", "", f"{r['wall']:.1f}"]
    res = r["result"]
    cands = res["candidates"]
    n_ok = sum(g["feasible"] for g in cands)
    best = res["best"]
    if best is None:
        return [
            path.stem,
            lines,
            f"0/{len(cands)}",
            "no feasible design",
            "",
            "",
            "",
            "",
            f"{r['wall']:.1f}",
        ]
    bound = (prob.design.get("constraints") or {}).get("tracking_rms") or {}
    rms = ((best.get("performance") or {}).get("tracking") or {}).get("rms") or {}
    err = ", ".join(f"{k} {rms.get(k, float('nan')):.3g} <= {b:.3g}" for k, b in bound.items())
    tau = ", ".join(f"{t:.4g}" for t in best["schedule"]["tau"])
    return [
        path.stem,
        lines,
        f"{n_ok}/{len(cands)}",
        best["label"],
        f"{best['stable_area']:.4g} {best['measure_unit']}",
        f"({tau})",
        f"{best['scheduled_re_sdom']:.4g}",
        err or "(no tracking bound)",
        f"{r['wall']:.1f}",
    ]


def main(argv) -> int:
    paths = [Path(a).resolve() for a in argv] or literature_plants()
    head = [
        "plant",
        "delays",
        "feasible",
        "best",
        "stable measure",
        "scheduled (s)",
        "Re s_dom",
        "tracking rms (recorded) vs bound",
        "wall s",
    ]
    rows, failed = [], 0
    with tempfile.TemporaryDirectory() as d:
        for path in paths:
            r = run(path, Path(d))
            failed += "error" in r
            rows.append(row(path, r))
            print(f"  {path.stem}: {rows[-1][-1]} s", file=sys.stderr)
    w = [max(len(str(x[i])) for x in [head, *rows]) for i in range(len(head))]
    for x in [head, ["-" * n for n in w], *rows]:
        print("  ".join(str(c).ljust(n) for c, n in zip(x, w)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
