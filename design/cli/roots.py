"""``delaysched roots``: the rightmost characteristic roots at given delay points."""

from __future__ import annotations

from ctcr.errors import InputError
from ctcr.point import reach_check
from ctcr.roots import rightmost_roots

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
    add_gain_argument(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _count(text) -> int:
    try:
        k = int(str(text))
    except ValueError:
        raise InputError("--count", text, "must be an integer >= 1") from None
    if k < 1:
        raise InputError("--count", text, "must be an integer >= 1")
    return k


def run(args) -> int:
    prob = load(args.problem, args.gain)
    m = prob.system.m
    k = _count(args.count)
    pts = parse_points(args.at, m, prob.points)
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
    if args.json:
        emit_json({"points": out}, units=prob.units)
        return 0
    u = prob.units
    print(f"{prob.title}: rightmost roots, rightmost first")
    for q in out:
        tau = ", ".join(f"{t:g}" for t in q["tau"])
        print(f"\ndelays ({tau}) {u.time}: {q['status']} (N = {q['N']})")
        rows = [
            (f"{re:.10g}", f"{im:+.10g}", f"{res:.1e}", "" if re >= 0 else f"{-1 / re:.4g}")
            for (re, im), res in zip(q["roots"], q["residuals"])
        ]
        heads = (f"Re s ({u.rate})", f"Im s ({u.angular})", "residual", f"time constant ({u.time})")
        print(text_table(heads, rows))
        for n in q["notes"]:
            print(f"note: {n}")
    return 0
