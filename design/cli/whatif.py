"""``delaysched whatif``: how the grade of the gain moves as one entry of K, or alpha, moves."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ctcr.errors import InputError

from design.cli.common import (
    add_executor_arguments,
    add_gain_argument,
    emit_json,
    executor,
    flags,
    load,
)
from design.execution import budget
from design.execution.pool import CandidateStore, cap_workers
from design.search.spec import parse_design
from design.studies.whatif import parse_vary, whatif, whatif_grid

NAME = "whatif"
HELP = "grade the gain as one entry of K (or alpha) moves along a range"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML) in feedback form, or case_i / case_ii")
    p.add_argument(
        "--vary",
        required=True,
        action="append",
        metavar="NAME=START:STOP:STEPS",
        help="K[row,col] (0-based entry of K = alpha K0), alpha (K' = alpha K0), or "
        "a plant parameter with the gain held: plant.NAME (model-based plant, "
        "e.g. plant.K_T2) or plant.A[i,j] / plant.B[i,j]; STEPS values from "
        "START to STOP inclusive. Give it twice for a grid of two parameters.",
    )
    p.add_argument("--json", metavar="FILE", help="write the study as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="FILE", help="draw area, pocket count and Re s_dom (PNG/SVG)")
    add_gain_argument(p)
    add_executor_arguments(p)
    p.add_argument(
        "--store",
        default=None,
        help="folder of finished candidates (default .delaysched-cache/<problem>)",
    )


def run(args) -> int:
    """Validate everything, grade the values, then write the figure and the JSON (atomically)."""
    prob = load(args.problem, args.gain)
    if len(args.vary) > 2:
        raise InputError("--vary", args.vary, "give one parameter, or two for a grid")
    varied = [parse_vary(v, prob, field="--vary") for v in args.vary]
    settings = parse_design(prob).grading_settings()
    if args.png and Path(args.png).suffix.lower() not in (".png", ".svg"):
        raise InputError("--png", args.png, "must name a .png or .svg file")
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be at least 1")
    rows = int(np.prod([len(values) for _, values in varied]))
    processes = 1 if args.dask else cap_workers(args.workers)[0]
    price = budget.check_grades(prob, rows, budget.limits_from(args), processes, "--vary")
    if price.seconds > 60:
        sys.stderr.write(f"delaysched: whatif: priced at {price.describe()}\n")
    store = CandidateStore(args.store or Path(".delaysched-cache") / prob.sha256[:16])
    # the library names its arguments; the command line its flag
    vary = {f: "--vary" for f in ("name", "values", "first", "second")}
    with executor(args, store) as ex, flags(dask="--dask", workers="--workers", **vary):
        if len(varied) == 1:
            result = whatif(prob, *varied[0], ex, settings)
        else:
            result = whatif_grid(prob, varied[0], varied[1], ex, settings)
    data = result.to_dict()  # the edge: plain data for the figure and the JSON
    if args.png:
        from reports.whatif_figure import whatif_figure, whatif_grid_figure  # lazy: matplotlib

        names = " and ".join(n for n, _ in varied)
        draw = whatif_figure if len(varied) == 1 else whatif_grid_figure
        draw(data, args.png, title=f"{prob.title}: what if {names} change", units=prob.units)
    to_stdout = args.json == "-" or (args.json is None and not args.png)
    if args.json or not args.png:
        emit_json(data, args.json, prob.units)
    if not to_stdout:
        m = prob.system.m
        u = prob.units
        measure = {1: f"length ({u.time})", 2: f"area ({u.area})"}.get(m, "no map")
        rs = f"Re s_dom ({u.rate})"
        print(f"{'value':>12} {'regions':>7} {measure:>11} {rs:>14}  status")
        for r in result.rows:
            re_s = "-" if r.scheduled_re_sdom is None else f"{r.scheduled_re_sdom:.4f}"
            area = "-" if r.stable_area is None else f"{r.stable_area:.5f}"
            value = ",".join(f"{v:.6g}" for v in np.atleast_1d(r.value))
            print(f"{value:>12} {r.pockets:>7d} {area:>11} {re_s:>14}  {r.status.value}")
    return 0
