"""``delaysched schedule``: prolong given inherent delays into the best safe point.

One delay: the stable intervals of the exact map are the regions; two delays: the pockets of the
CTCR map; three or more: points graded on the sample grid by certified rightmost roots.

The search's points are graded in batches over the local worker processes (``--workers``) or a
Dask cluster (``--dask``), each graded point kept in the store (``--store``) under a content key
of the closed loop's matrices and the point, so a schedule run again (or stopped and restarted)
reuses what was graded; the schedule is the same however it was computed.
"""

from __future__ import annotations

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
    parse_floats,
)
from design.execution import budget
from design.execution.pool import CandidateStore
from design.grading.grader import content_key
from design.scheduling.regions import map_regions
from design.scheduling.schedule import schedule_delays
from design.search.spec import parse_design

NAME = "schedule"
HELP = "delay scheduling for the problem's gain from given inherent delays"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    p.add_argument(
        "--inherent",
        metavar="T1[,T2,...]",
        help="inherent delays (in the problem's time unit), one per delay (default: the problem's)",
    )
    p.add_argument(
        "--margin",
        type=int,
        default=None,
        help="safety margin in whole samples (default: the problem's, else 2)",
    )
    p.add_argument(
        "--delay-weight",
        metavar="W",
        default=None,
        help="cost of added delay, 1/time of Re s_dom per time unit of delay (default: the "
        "problem's design.schedule.delay_weight, else scale-free: 5 %% of "
        "|Re lambda_ref| per closed-loop time constant)",
    )
    p.add_argument("--json", action="store_true", help="print JSON (the default output)")
    add_gain_argument(p)
    add_executor_arguments(p)
    p.add_argument(
        "--store",
        default=None,
        help="folder of graded points (default .delaysched-cache/<problem>)",
    )


def point_keys(system):
    """Plain data naming one graded point -> its content key: the closed loop's matrices (what
    the point's roots and verdict depend on; any gain, either problem form) with the point."""
    loop = {
        "A0": np.round(system.A0, 15).tolist(),
        "A": [np.round(a, 15).tolist() for a in system.A],
    }
    return lambda point: content_key({"schedule_point": point, "loop": loop, "version": 1})


def run(args) -> int:
    prob = load(args.problem, args.gain)
    m = prob.system.m
    if args.inherent is not None:
        inh = parse_floats(args.inherent, "--inherent", m)
        if any(v < 0 for v in inh):
            raise InputError("--inherent", args.inherent, "delays must be non-negative")
    elif prob.inherent is not None:
        inh = list(prob.inherent)
    else:
        raise InputError("--inherent", None, "is required: the problem gives no delays.inherent")
    spec = parse_design(prob)
    Ts = prob.sample_period or 1e-3
    margin = args.margin if args.margin is not None else spec.margin_samples
    if margin < 0:
        raise InputError("--margin", margin, "must be a whole number >= 0")
    weight = spec.delay_weight
    if args.delay_weight is not None:
        weight = parse_floats(args.delay_weight, "--delay-weight", 1)[0]
        if weight < 0:
            raise InputError("--delay-weight", args.delay_weight, "must not be negative")
    budget.check_schedule(prob, inh, budget.limits_from(args))  # priced before any work
    regions = map_regions(prob.system, prob.box_list)
    store = CandidateStore(args.store or Path(".delaysched-cache") / prob.sha256[:16])
    try:
        with executor(args, store) as ex, flags(dask="--dask", workers="--workers"):
            s = schedule_delays(
                regions,
                prob.system,
                inh,
                Ts,
                margin_samples=margin,
                delay_weight=weight,
                coarse=120 if m <= 2 else 30,
                executor=ex,
                key=point_keys(prob.system),
                time_unit=prob.units.time,
            )
    except InputError as exc:
        field = "--inherent" if exc.field == "inherent" else exc.field
        raise InputError(field, exc.value, exc.reason) from None
    emit_json(s.to_dict(), units=prob.units)
    return 0
