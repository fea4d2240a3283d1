"""``delaysched stability``: stable, unstable or boundary at given delay points."""

from __future__ import annotations

from ctcr.point import point_stability

from design.execution import budget
from design.cli.common import add_points_argument, emit_json, flags, load, parse_points

NAME = "stability"
HELP = "unstable-root count and verdict at delay points"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    add_points_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON (the default output)")


def run(args) -> int:
    prob = load(args.problem)
    m = prob.system.m
    pts = [p.tolist() for p in parse_points(args.at, m)]
    with flags(points="--at"):
        out = point_stability(
            prob.system,
            pts,
            prob.box[1],
            limits=budget.limits_from(args),
            progress=lambda it: budget.progress(it, "points"),
        )
    emit_json({"points": out}, units=prob.units)
    return 0
