"""Benchmark: the robust design of case II at P5 beside the nominal optimum (issue 19, item 3).

Run: OMP_NUM_THREADS=1 .venv/bin/python tests/benchmarks/bench_robust.py [--starts N]

1. The nominal optimum: ``problems/paper_abscissa.toml`` (the four nonzero entries of K,
   minimising Re s_dom at P5 with the printed model), its whole multistart.
2. The robust optimum: ``problems/paper_robust.toml`` (every entry of K, the worst case over
   the printed model and the readings of the paper's table, P5 and the corners of its +-2-sample
   box), on 2 worker processes with a fresh candidate store; its wall time is the number the
   issue's target (60 s on 2 cores) is about.
3. Both gains certified at every member and over the whole box of every model
   (:func:`design.search.robust.certify_robust`: certified rightmost roots at the members, the
   exact CTCR crossing curves over each box, certified roots on a 5 x 5 grid of each box), and
   graded under ``lines_swapped``, which the design does not cover.

Printed side by side: per model, the worst member's Re s_dom of each gain, the box verdicts, the
grid's worst; then the worst cases, their ratio, the target (-1.0 1/s) and the wall times. The
exit status is 1 when the robust gain misses the target or is not certified.

Measured on the shared 2-core machine (2026-12-21): nominal optimum -1.861 1/s at P5, worst
case -0.5052 1/s (hub_constant); robust optimum worst case -1.1971 1/s (four models tied),
certified at all 20 members and inside one pocket over every box; robust design 27.5 s at a
load average of 7 and 62.1 s at 10 (2 starts, 40-77 s of descents). With ``--readings all``
(lines_swapped in the set): worst case -0.5854 1/s, certified at all 25 members (the nominal
optimum is unstable under lines_swapped, +1.25 1/s), 70 s at a load of 10.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from design.engine import run_design  # noqa: E402
from design.execution.pool import CandidateStore, Executor  # noqa: E402
from design.jobs.paper.robust import OUTSIDE, ROBUST_PROBLEM  # noqa: E402
from design.search.abscissa import resolve_points  # noqa: E402
from design.search.robust import ModelMember, Robust, certify_robust, parse_robust  # noqa: E402
from design.search.spec import parse_design, with_search_settings  # noqa: E402
from problems.load import HERE, load_problem  # noqa: E402

TARGET = -1.0  # 1/s: the worst case for the robust gain
SECONDS = 60.0  # the wall-time target on 2 cores


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=None, help="robust starts (default: file's)")
    ap.add_argument(
        "--readings",
        default=None,
        help='the model set, comma-separated reading names or "all" (default: the file\'s)',
    )
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        nprob = load_problem(HERE / "paper_abscissa.toml")
        t0 = time.perf_counter()
        with Executor(CandidateStore(Path(tmp) / "nominal"), workers=2) as ex:
            nom = run_design(nprob, ex, parse_design(nprob))
        t_nom = time.perf_counter() - t0
        prob = load_problem(ROBUST_PROBLEM)
        spec = parse_design(prob)
        if args.starts:
            spec = with_search_settings(spec, starts=args.starts)
        if args.readings:
            names = "all" if args.readings == "all" else args.readings.split(",")
            table = {"readings": names, "jitter_samples": spec.robust.jitter["samples"]}
            spec = replace(spec, robust=parse_robust(table, prob))
        t0 = time.perf_counter()
        with Executor(CandidateStore(Path(tmp) / "robust"), workers=2) as ex:
            rob = run_design(prob, ex, spec)
        t_rob = time.perf_counter() - t0
    if nom.best is None or rob.best is None:
        print(f"no design: nominal {nom.status.value}, robust {rob.status.value}")
        return 1
    points = resolve_points(spec.search.points, prob)
    rs = spec.robust
    outside_names = [n for n in OUTSIDE if n not in [m.name for m in rs.models]]
    out_set = Robust(
        tuple(ModelMember(n, n) for n in outside_names), rs.box, rs.jitter, grid=rs.grid
    )
    t0 = time.perf_counter()
    cert = {
        k: certify_robust(prob, g.K, points, rs) for k, g in (("nom", nom.best), ("rob", rob.best))
    }
    t_cert = time.perf_counter() - t0
    outside = {
        k: certify_robust(prob, g.K, points, out_set) if out_set.models else None
        for k, g in (("nom", nom.best), ("rob", rob.best))
    }
    print(
        f"case II at P5 {list(points[0][1])} s, +-{rs.jitter['samples']} samples of "
        f"{rs.jitter['sample_period']} s; Re s_dom in 1/s"
    )
    print(
        f"{'model':<18}{'nominal worst':>15}{'box':>10}{'robust worst':>15}{'box':>10}"
        f"{'grid worst':>12}"
    )
    for name in [m.name for m in rs.models] + outside_names:
        row = []
        for k in ("nom", "rob"):
            c = cert[k] if name not in outside_names else outside[k]
            w = max(r["re_sdom"] for r in c["members"] if r["model"] == name)
            (b,) = [b for b in c["boxes"] if b["model"] == name]
            row.append((w, b["verdict"], b["grid_worst"]))
        mark = "  (outside the model set)" if name in outside_names else ""
        print(
            f"{name:<18}{row[0][0]:>15.4f}{row[0][1]:>10}{row[1][0]:>15.4f}{row[1][1]:>10}"
            f"{row[1][2]:>12.4f}{mark}"
        )
    wn, wr = cert["nom"]["worst"], cert["rob"]["worst"]
    print(
        f"nominal optimum: Re s_dom {nom.search['re_sdom']:.4f} at P5 (printed), worst case "
        f"{wn['re_sdom']:.4f} ({wn['model']} at {wn['tau']}); {t_nom:.1f} s"
    )
    print(
        f"robust optimum:  worst case {wr['re_sdom']:.4f} ({wr['model']} at {wr['tau']}), "
        f"{rob.status.value}; {cert['rob']['verdict']}"
    )
    print(
        f"worst case, robust / nominal: {wr['re_sdom'] / wn['re_sdom']:.2f} x "
        f"(target {TARGET} 1/s: {'met' if wr['re_sdom'] <= TARGET else 'MISSED'})"
    )
    starts = rob.search["starts"]
    print(
        f"robust design wall time {t_rob:.1f} s on 2 workers ({len(starts)} starts, "
        f"{sum(s['seconds'] for s in starts):.1f} s in descents; target {SECONDS:.0f} s: "
        f"{'met' if t_rob <= SECONDS else 'MISSED'}); certification of both gains "
        f"{t_cert:.1f} s"
    )
    ok = rob.status.value == "ok" and cert["rob"]["certified"] and wr["re_sdom"] <= TARGET
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
