"""Argument parsing shared by the sub-commands."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager

from ctcr.errors import InputError
from ctcr.system import check_delays
from problems.load import load_problem

from design.execution.atomic import write_json

__all__ = [
    "add_points_argument",
    "emit_json",
    "flags",
    "load",
    "parse_box",
    "parse_floats",
    "parse_points",
]


@contextmanager
def flags(**names):
    """Errors raised inside name the command line's flags: ``with flags(points="--at"):``.

    Library code names its own arguments (``points``, ``dask``, ...); only the command line
    knows the flags they came from, so it translates an :class:`InputError`'s field here.
    """
    try:
        yield
    except InputError as exc:
        if exc.field not in names:
            raise
        raise exc.renamed(names[exc.field]) from None


def parse_floats(text: str, field: str, count: int | None = None) -> list:
    """'a,b,...' as floats, or an InputError naming ``field``."""
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError:
        raise InputError(field, text, "must be comma-separated numbers") from None
    if count is not None and len(vals) != count:
        raise InputError(field, text, f"must have {count} comma-separated numbers")
    for v in vals:
        if v != v or v in (float("inf"), float("-inf")):
            raise InputError(field, text, "has NaN or infinite entries")
    return vals


def parse_box(text: str, m: int) -> list:
    vals = parse_floats(text, "--box", 2 * m)
    return [[vals[2 * k], vals[2 * k + 1]] for k in range(m)]


def emit_json(data, path=None):
    """Write ``data`` to ``path`` atomically, or to stdout when ``path`` is None or '-'."""
    if path in (None, "-"):
        sys.stdout.write(json.dumps(data, indent=1, allow_nan=False) + "\n")
    else:
        write_json(path, data)


def load(problem):
    return load_problem(problem)


def add_points_argument(p):
    """The repeatable ``--at T1,T2`` option of the point queries."""
    p.add_argument(
        "--at",
        action="append",
        required=True,
        metavar="T1,T2",
        help="a delay point, one number per delay (repeatable)",
    )


def parse_points(values, m: int) -> list:
    """The ``--at`` values as validated delay vectors of length ``m``."""
    return [check_delays(parse_floats(a, "--at", m), m, "--at") for a in values]
