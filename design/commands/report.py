"""``delaysched report``: the main job (the paper's cart-pendulum by default)."""

from __future__ import annotations

from pathlib import Path

NAME = "report"
HELP = "run the main job and write its results (figures, result.json) into --out"
ORDER = 90


def add_arguments(p):
    p.add_argument("problem", nargs="?", help="(reserved) a problem file; default: the paper")
    p.add_argument("--out", default="out", help="output folder (default: out)")


def run(args) -> int:
    from ctcr.errors import InputError
    from design.atomic import write_json
    from design.pipeline import run_paper
    if args.problem is not None:
        raise InputError("problem", args.problem, "only the paper's problem is run for now")
    out = Path(args.out)
    result = run_paper(out)
    write_json(out / "result.json", result)
    print(f"wrote {out / 'result.json'}")
    return 0
