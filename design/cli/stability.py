"""``delaysched stability``: stable, unstable or boundary at given delay points."""

from __future__ import annotations

from ctcr.point import point_stability

from design.execution import budget
from design.cli.common import (
    add_gain_argument,
    add_points_argument,
    emit_json,
    flags,
    load,
    parse_points,
    text_table,
)

NAME = "stability"
HELP = "unstable-root count and verdict at delay points"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    add_points_argument(p)
    add_gain_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args) -> int:
    prob = load(args.problem, args.gain)
    m = prob.system.m
    pts = [list(map(float, p)) for p in parse_points(args.at, m, prob.points)]
    with flags(points="--at"):
        out = point_stability(
            prob.system,
            pts,
            prob.box[1],
            limits=budget.limits_from(args),
            progress=lambda it: budget.progress(it, "points"),
        )
    if args.json:
        emit_json({"points": out}, units=prob.units)
        return 0
    rows = [
        (
            ", ".join(f"{t:g}" for t in q["tau"]),
            q["verdict"],
            q["unstable_roots"],
            q["method"] + (f" ({q['reason']})" if q.get("reason") else ""),
        )
        for q in out
    ]
    print(f"{prob.title}: stability at {len(rows)} point(s)")
    print(text_table((f"delays ({prob.units.time})", "verdict", "unstable roots", "by"), rows))
    return 0
