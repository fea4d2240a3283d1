"""Argument parsing shared by the sub-commands."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager

from ctcr.errors import InputError
from ctcr.system import check_delays
from problems.load import load_problem

from design.execution.atomic import write_json
from design.execution.pool import Executor, cap_workers

__all__ = [
    "add_executor_arguments",
    "add_points_argument",
    "emit_json",
    "executor",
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


def emit_json(data, path=None, units=None):
    """Write ``data`` to ``path`` atomically, or to stdout when ``path`` is None or '-'.

    With the problem's ``units`` (:class:`problems.units.Units`), the fields named for seconds
    are named for the problem's time unit (:meth:`~problems.units.Units.relabel`: the identity
    for a problem in seconds)."""
    if units is not None:
        data = units.relabel(data)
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


def add_executor_arguments(p):
    """``--dask ADDRESS`` and ``--workers N``: where a costly command evaluates its tasks."""
    p.add_argument("--dask", metavar="ADDRESS", help="evaluate on a Dask cluster (tcp://HOST:PORT)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes (default: one per usable core; never more than the cores)",
    )


def check_workers(args) -> int | None:
    """``--workers`` checked (a whole number >= 1), and one line on stderr when the cores cap
    it (:func:`design.execution.pool.cap_workers`)."""
    w = getattr(args, "workers", None)
    if w is not None and w < 1:
        raise InputError("--workers", w, "must be at least 1")
    if getattr(args, "dask", None) is None:
        _, note = cap_workers(w)
        if note:
            sys.stderr.write(f"delaysched: --workers: {note}\n")
    return w


def executor(args, store) -> Executor:
    """The command's :class:`~design.execution.pool.Executor` over ``store``: local processes
    (``--workers``, capped by the cores) or the Dask cluster of ``--dask``."""
    w = check_workers(args)
    with flags(dask="--dask", workers="--workers"):
        return Executor(
            store, workers=w, dask=getattr(args, "dask", None), progress=sys.stderr.isatty()
        )
