"""``delaysched roots``: the rightmost characteristic roots at given delay points."""

from __future__ import annotations

from ctcr.errors import InputError
from ctcr.point import reach_check
from ctcr.roots import rightmost_roots

from design.execution import budget
from design.cli.common import add_points_argument, emit_json, flags, load, parse_points

NAME = "roots"
HELP = "rightmost characteristic roots at delay points (certified, rightmost first)"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    add_points_argument(p)
    p.add_argument(
        "--count",
        default="6",
        metavar="K",
        help="how many roots per point (both members of a pair are listed)",
    )
    p.add_argument("--json", action="store_true", help="print JSON (the default output)")


def _count(text) -> int:
    try:
        k = int(str(text))
    except ValueError:
        raise InputError("--count", text, "must be an integer >= 1") from None
    if k < 1:
        raise InputError("--count", text, "must be an integer >= 1")
    return k


def run(args) -> int:
    prob = load(args.problem)
    m = prob.system.m
    k = _count(args.count)
    pts = parse_points(args.at, m)
    with flags(points="--at"):
        reach_check(prob.system, pts, budget.limits_from(args))
    out = []
    for p in budget.progress(pts, "points"):
        r = rightmost_roots(prob.system, p, k)
        d = r.to_dict()
        out.append(
            {
                "tau": d["tau"],
                "roots": d["roots"],
                "residuals": d["residuals"],
                "N": d["N"],
                "status": d["status"],
                "notes": d["notes"],
            }
        )
    emit_json({"points": out}, units=prob.units)
    return 0
