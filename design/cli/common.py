"""Argument parsing shared by the sub-commands."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from ctcr.errors import InputError
from ctcr.system import check_delays
from problems.load import load_problem, nesting_depth, read_regular

from design.execution.atomic import write_json
from design.execution.pool import Executor, cap_workers

__all__ = [
    "add_executor_arguments",
    "add_gain_argument",
    "add_points_argument",
    "emit_json",
    "executor",
    "flags",
    "load",
    "parse_box",
    "parse_floats",
    "parse_points",
    "read_gain",
    "text_table",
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


def load(problem, gain=None):
    """The problem file, with the gain of the design result ``gain`` in place of its own when
    one is given (see :func:`read_gain`; its delays become the point named ``design``)."""
    prob = load_problem(problem)
    if gain is None:
        return prob
    K, tau, made_for = read_gain(gain, prob.system.m)
    if prob.form != "feedback":
        raise InputError("--gain", gain, "a raw-form problem has no gain to replace")
    try:
        prob = prob.with_gain(K, 1.0)
    except InputError as exc:
        raise exc.renamed("--gain") from None
    if made_for is not None and made_for != prob.title:
        sys.stderr.write(f"delaysched: --gain: the design was made for '{made_for}'\n")
    if tau is not None:
        prob = replace(prob, points={**prob.points, "design": tuple(tau)})
    return prob


#: The deepest nesting a gain file may have: a design result is about 8 levels deep.
MAX_GAIN_NESTING = 64


def read_gain(path, m: int) -> tuple:
    """(K, delays or None, the problem title the design was made for or None) of a gain file.

    The file is the JSON that ``delaysched design --json`` writes (its best candidate: the gain
    and its scheduled delays), a report's ``result.json`` (its recommendation's design), or a
    plain ``{"K": [[...]], "tau": [...]}`` (``tau`` optional). ``K`` is the gain the loop applies
    (u = -K x, any alpha already in it). Refused in one line naming ``--gain``: a file that is
    not a regular JSON file of at most 8 MB, a design that found no gain, delays of the wrong
    count.
    """
    data = read_regular(Path(path), str(path), "--gain", "a gain is a regular JSON file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("--gain", path, "is not UTF-8 text") from None
    if nesting_depth(text, MAX_GAIN_NESTING) > MAX_GAIN_NESTING:
        raise InputError("--gain", path, f"is nested deeper than {MAX_GAIN_NESTING} levels")

    def no_constant(name):
        raise ValueError(f"{name} is not a number")

    try:
        doc = json.loads(text, parse_constant=no_constant)
    except ValueError as exc:
        raise InputError("--gain", path, f"is not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError("--gain", path, "must hold a JSON object")
    made_for = doc.get("problem") if isinstance(doc.get("problem"), str) else None
    if "best" in doc:  # delaysched design --json
        best = doc["best"]
        if not isinstance(best, dict):
            status = doc.get("status")
            raise InputError("--gain", path, f"the design found no gain (status {status!r})")
        K, tau = best.get("K"), (best.get("schedule") or {}).get("tau")
    elif isinstance(doc.get("recommendation"), dict):  # a report's result.json
        rec = doc["recommendation"]
        des = rec.get("design")
        if not isinstance(des, dict) or des.get("K") is None:
            raise InputError("--gain", path, "the report recommends no gain")
        K, tau = des["K"], des.get("tau")
        made_for = rec.get("problem") if isinstance(rec.get("problem"), str) else None
    elif "K" in doc:
        K, tau = doc["K"], doc.get("tau")
    else:
        raise InputError(
            "--gain",
            path,
            "holds no gain: expected a design result (best.K), a report's "
            'result.json (recommendation.design.K) or {"K": [[...]]}',
        )
    if K is None:
        raise InputError("--gain", path, "holds no gain (K is null)")
    if tau is not None:
        if not isinstance(tau, list):
            raise InputError("--gain", path, f"its delays must be a list, not {tau!r}")
        tau = check_delays(tau, m, "--gain")
    return K, tau, made_for


def add_gain_argument(p):
    """``--gain FILE``: act on a design (its gain in place of the problem's own)."""
    p.add_argument(
        "--gain",
        metavar="FILE",
        help="use the gain of a design: the JSON of 'delaysched design --json', a report's "
        'result.json or {"K": [[...]], "tau": [...]}; its delays are the point \'design\'',
    )


def text_table(headers, rows) -> str:
    """A plain-text table: the headers, a rule, the rows; columns right-aligned."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    width = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, width)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in width))
    return "\n".join(lines)


def add_points_argument(p):
    """The repeatable ``--at T1,T2`` option of the point queries."""
    p.add_argument(
        "--at",
        action="append",
        required=True,
        metavar="T1,T2",
        help="a delay point, one number per delay, or the name of one of the problem's points "
        "(analysis.points; 'design' with --gain) (repeatable)",
    )


def parse_points(values, m: int, named=None) -> list:
    """The ``--at`` values as validated delay vectors of length ``m``: numbers, or the names of
    the points in ``named`` (the problem's ``analysis.points``)."""
    named = named or {}
    out = []
    for a in values:
        if a in named:
            out.append(check_delays(list(named[a]), m, "--at"))
        else:
            try:
                out.append(check_delays(parse_floats(a, "--at", m), m, "--at"))
            except InputError as exc:
                if named and any(ch.isalpha() for ch in str(a)):
                    raise InputError(
                        "--at", a, "is neither delays nor a point name; points: " + ", ".join(named)
                    ) from None
                raise exc
    return out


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
