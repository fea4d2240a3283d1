"""``delaysched map``: the exact CTCR stability map of a problem."""

from __future__ import annotations

from ctcr.cost import map_check
from ctcr.errors import InputError
from ctcr.serialize import map_to_dict
from ctcr.stability_map import stability_map

from design.execution import budget
from design.cli.common import add_gain_argument, emit_json, load, parse_box

NAME = "map"
HELP = "exact CTCR stability map over the delay box (one or two delays)"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    p.add_argument("--box", help="T1MIN,T1MAX[,T2MIN,T2MAX]: override the problem's box")
    p.add_argument("--json", metavar="FILE", help="write the map as JSON ('-' for stdout)")
    p.add_argument("--png", metavar="FILE", help="draw the map as a PNG figure")
    add_gain_argument(p)


def run(args) -> int:
    prob = load(args.problem, args.gain)
    box = parse_box(args.box, prob.system.m) if args.box else prob.box_list
    if prob.system.m > 2:
        raise InputError(
            "delays",
            prob.system.m,
            "the map is for one or two delays; use "
            "'delaysched stability' for points of a system with more delays",
        )
    field = "--box" if args.box else "analysis.box"
    m = stability_map(
        prob.system, box, cost_check=map_check(prob.system, box, field, budget.limits_from(args))
    )
    data = map_to_dict(m)
    data["problem"] = prob.title
    if args.png:
        from reports.figures import stability_map_figure  # lazy: matplotlib, for --png only

        stability_map_figure(
            m,
            args.png,
            title=prob.title,
            points=prob.points,
            names=prob.system.names,
            units=prob.units,
        )
    if args.json or not args.png:
        emit_json(data, args.json, prob.units)
    return 0
