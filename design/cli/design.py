"""``delaysched design``: gain synthesis, candidate search, grading and delay scheduling."""

from __future__ import annotations

import sys
from pathlib import Path

from ctcr.errors import InputError

from design.cli.common import add_executor_arguments, emit_json, executor, flags, load
from design.engine import run_design
from design.jobs.recommendation import grade_baseline, recommendation, recommendation_lines
from design.execution.pool import CandidateStore
from design.search.spec import parse_design

NAME = "design"
HELP = "run the problem's [design]: nominal gain, search, grading, schedule"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML) with a [design] table")
    add_executor_arguments(p)
    p.add_argument(
        "--store",
        default=None,
        help="folder of finished candidates (default .delaysched-cache/<problem>)",
    )
    p.add_argument(
        "--json",
        metavar="FILE",
        help="write the design and its recommendation as JSON ('-' for stdout, which then holds "
        "only the JSON); without it the recommendation is printed",
    )


def run(args) -> int:
    prob = load(args.problem)
    spec = parse_design(prob)  # validate before any work
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be at least 1")
    store = CandidateStore(args.store or Path(".delaysched-cache") / prob.sha256[:16])
    with executor(args, store) as ex, flags(dask="--dask", workers="--workers"):
        result = run_design(prob, ex, spec)
        baseline = grade_baseline(prob, spec, ex)
    rec = recommendation(prob, result, baseline)
    if args.json is not None:
        # the edge: plain data, its fields named for the problem's time unit
        emit_json(result.to_dict() | {"recommendation": rec}, args.json, prob.units)
    if args.json != "-":  # stdout is the person's: the recommendation first
        print("\n".join(recommendation_lines(rec, prob.units)))
    best = result.best
    if best is None:
        sys.stderr.write(
            f"delaysched: {result.status.value} ({result.status.message}): "
            "nothing is presented as a design\n"
        )
        if "robust" in result.search:
            sys.stderr.write("delaysched: robust: " + result.search["robust"]["verdict"] + "\n")
        return 1
    if args.json != "-":
        u = prob.units
        meas = (
            ""
            if best.stable_area is None
            else f", {'length' if best.measure_unit == 's' else 'area'} "
            f"{best.stable_area:.4g} {u.unit_of(best.measure_unit)}, "
            f"{best.pockets} stable region(s)"
        )
        tau = [round(t, 6) for t in best.tau]
        print(
            f"best: {best.label}  at {tau} {u.time} ({best.schedule.get('rule', 'scheduled')}), "
            f"Re s_dom {best.scheduled_re_sdom:.4g} {u.rate}{meas}"
        )
        if "robust" in result.search:  # [design] robust: the worst case, certified
            print("robust: " + result.search["robust"]["verdict"])
    return 0
