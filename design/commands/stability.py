"""``delaysched stability``: stable, unstable or boundary at given delay points."""

from __future__ import annotations

from ctcr.point import point_stability
from ctcr.system import check_delays

from ._common import emit_json, load, parse_floats

NAME = "stability"
HELP = "unstable-root count and verdict at delay points"
ORDER = 20


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    p.add_argument("--at", action="append", required=True, metavar="T1,T2",
                   help="a delay point, one number per delay (repeatable)")
    p.add_argument("--json", action="store_true", help="print JSON (the default output)")


def run(args) -> int:
    prob = load(args.problem)
    m = prob.system.m
    pts = [check_delays(parse_floats(a, "--at", m), m, "--at").tolist() for a in args.at]
    out = point_stability(prob.system, pts, prob.box[1])
    emit_json({"points": out})
    return 0
