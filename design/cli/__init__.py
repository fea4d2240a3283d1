"""The ``delaysched`` command line.

Each sub-command lives in its own module of this package with ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; :data:`COMMANDS` lists them in the order
``delaysched --help`` shows them.
Bad input ends with one line on stderr naming the field and the value, and exit status 2.

Signals. Ctrl-C (SIGINT) and SIGTERM end a command alike: the work is unwound (temporary files
and folders removed, finished work kept in the stores), one line is printed, and the exit status
is 130 (SIGINT) or 143 (SIGTERM). A worker process forked by the command inherits the handler
and ends quietly on either signal: its parent says what happened, once, instead of every worker
printing its traceback.

Outputs. Every output path is checked before any work (:func:`check_outputs`): ``--json -`` and
``--json /dev/stdout`` write to the standard output as a stream; any other special file (a FIFO,
a device, a socket, or a link to one) is refused as an output.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
import traceback
from contextlib import contextmanager
from pathlib import Path

from ctcr.errors import ConsistencyError, InputError

from design.execution import budget
from design.execution.atomic import check_output_file, is_stdout
from design.execution.threads import limit_blas_threads
from design.cli import design, map, report, roots, schedule, simulate, stability, whatif

#: The sub-commands, in the order of ``delaysched --help``.
#:
#: :meta hide-value:
COMMANDS = (map, stability, roots, simulate, design, schedule, whatif, report)

__all__ = [
    "main",
    "build_parser",
    "check_outputs",
    "signals_as_interrupts",
    "Terminated",
    "COMMANDS",
    "limit_blas_threads",
]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would raise KeyboardInterrupt, so that it unwinds alike."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints usage too)
        sys.stderr.write(f"delaysched: error: {message}\n")
        raise SystemExit(2)


def build_parser():
    parser = _Parser(
        prog="delaysched",
        description="Full-state feedback design with delay "
        "scheduling: exact CTCR maps, rightmost roots, design search and reports.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for mod in COMMANDS:
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        if mod.NAME in BOUNDED:
            budget.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


#: Commands that take --max-memory / --max-seconds (design.execution.budget).
BOUNDED = ("map", "stability", "roots", "simulate", "design", "schedule", "whatif", "report")

_NEGATIVE = re.compile(r"^-(\d|\.\d)")

#: Options naming a file that a command writes, and options naming a folder it writes into.
FILE_OPTIONS = ("json", "csv", "png")
FOLDER_OPTIONS = ("out", "store")


def _join_negative_values(argv):
    """``--at -1,1`` as ``--at=-1,1``: argparse would take ``-1,1`` for an option."""
    out = []
    it = iter(range(len(argv)))
    for i in it:
        a = argv[i]
        if (
            a.startswith("--")
            and "=" not in a
            and i + 1 < len(argv)
            and _NEGATIVE.match(argv[i + 1])
        ):
            out.append(f"{a}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(a)
    return out


def _writable_place(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` if it is a writable folder, else None."""
    p = path.absolute()
    for q in (p, *p.parents):
        if q.exists():
            return q if q.is_dir() and os.access(q, os.W_OK | os.X_OK) else None
    return None


def check_outputs(args):
    """Every output path checked before any work, so that no work is lost at the end."""
    for name in FILE_OPTIONS:
        v = getattr(args, name, None)
        if not isinstance(v, str) or v == "-":
            continue
        if is_stdout(v):
            if name != "json":
                raise InputError(f"--{name}", v, "the standard output takes only --json -")
            args.json = "-"  # a stream, as '-': nothing renamed over the standard output
            continue
        check_output_file(v, f"--{name}")
        p = Path(v)
        if p.is_dir():
            raise InputError(f"--{name}", v, "is a folder; give a file name")
        if _writable_place(p.parent) is None:
            raise InputError(
                f"--{name}", v, "cannot be written (its folder is not a writable folder)"
            )
        if p.exists() and not os.access(p, os.W_OK):
            raise InputError(f"--{name}", v, "exists and cannot be overwritten")
    for name in FOLDER_OPTIONS:
        v = getattr(args, name, None)
        if not isinstance(v, str):
            continue
        p = Path(v)
        if p.exists() and not p.is_dir():
            raise InputError(f"--{name}", v, "is a file; give a folder")
        if _writable_place(p) is None:
            raise InputError(f"--{name}", v, "cannot be written (not a writable folder)")


def _internal_error(exc) -> str:
    """One line for an unexpected exception: its type, message and where it was raised."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = ""
    if tb:
        f = tb[-1]
        try:
            name = str(Path(f.filename).resolve().relative_to(Path(__file__).resolve().parents[2]))
        except ValueError:
            name = Path(f.filename).name
        where = f" (at {name}:{f.lineno})"
    msg = " ".join(str(exc).split())[:200]
    return f"delaysched: internal error: {exc.__class__.__name__}: {msg}{where}; please report it"


@contextmanager
def signals_as_interrupts():
    """SIGINT and SIGTERM raise in this process (KeyboardInterrupt, :class:`Terminated`); a
    process forked from it ends quietly on either. The previous handlers come back after.

    A signal the process was started ignoring (``nohup``, a background job's SIGINT) stays
    ignored. A second signal while the first one unwinds ends the process at once (one more line;
    temporary files it leaves are removed by the next write into their folder). Only in the
    main thread (signal handlers can only be set there); elsewhere a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    owner = os.getpid()
    seen = []

    def handler(signum, frame):
        if os.getpid() != owner:  # a forked worker: its parent reports, in one line
            os._exit(128 + signum)
        if seen:  # a second signal while the first unwinds: stop now, still in one line
            os.write(2, b"delaysched: interrupted again: stopped at once\n")
            os._exit(128 + signum)
        seen.append(signum)
        if signum == signal.SIGTERM:
            raise Terminated()
        raise KeyboardInterrupt()

    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is signal.SIG_IGN:  # ignored by whoever started us (nohup)
                continue
            previous[sig] = signal.signal(sig, handler)
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


def main(argv=None) -> int:
    limit_blas_threads()
    parser = build_parser()
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(argv)
    with signals_as_interrupts():
        return _main(args)


def _main(args) -> int:
    try:
        check_outputs(args)
        if args.command not in BOUNDED:
            return int(args._run(args) or 0)
        with budget.enforced(budget.limits_from(args)):
            return int(args._run(args) or 0)
    except budget.TimeUp as exc:
        sys.stderr.write(f"delaysched: time bound: {exc}\n")
        return 1
    except InputError as exc:
        sys.stderr.write(f"delaysched: error: {exc}\n")
        return 2
    except ConsistencyError as exc:
        sys.stderr.write(f"delaysched: inconsistent result: {exc}\n")
        return 3
    except Terminated:
        sys.stderr.write("delaysched: terminated (SIGTERM)\n")
        return 143
    except KeyboardInterrupt:
        sys.stderr.write("delaysched: interrupted\n")
        return 130
    except MemoryError:
        sys.stderr.write(
            "delaysched: out of memory: the problem is too large for this "
            "machine or its memory bound (fewer states, a smaller box or a coarser "
            "grid, or a larger --max-memory)\n"
        )
        return 1
    except Exception as exc:  # the last guard: one line, never a traceback
        sys.stderr.write(_internal_error(exc) + "\n")
        return 1
