"""The ``delaysched`` command line.

Each sub-command lives in its own module under :mod:`design.commands` with ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; they are discovered, not listed here.
Bad input ends with one line on stderr naming the field and the value, and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from ctcr.errors import ConsistencyError, InputError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):           # one line, exit 2 (argparse prints usage too)
        sys.stderr.write(f"delaysched: error: {message}\n")
        raise SystemExit(2)


def build_parser():
    from . import commands
    parser = _Parser(prog="delaysched", description="Full-state feedback design with delay "
                     "scheduling: exact CTCR maps, rightmost roots, design search and reports.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    mods = []
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        mod = importlib.import_module(f"{commands.__name__}.{info.name}")
        if hasattr(mod, "NAME"):
            mods.append(mod)
    for mod in sorted(mods, key=lambda m: getattr(m, "ORDER", 50)):
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def limit_blas_threads():
    """One BLAS thread per process.

    The matrices here are small (4x4 to a few hundred rows), where threaded BLAS gains nothing,
    and parallel work is done by processes: with OpenBLAS threads on top, a loaded 2-core
    machine slowed a 100x100 eigenvalue solve from 3 ms to 50 ms (measured on this machine).
    """
    from threadpoolctl import threadpool_limits
    threadpool_limits(1)


def main(argv=None) -> int:
    limit_blas_threads()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"delaysched: error: {exc}\n")
        return 2
    except ConsistencyError as exc:
        sys.stderr.write(f"delaysched: inconsistent result: {exc}\n")
        return 3
    except KeyboardInterrupt:
        sys.stderr.write("delaysched: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
