"""``delaysched report``: the whole pipeline as HTML, PDF, figures and result.json.

Without a problem: the paper's main job (both gain cases, design searches, the reproduction of
the paper's claims). With a problem file: the study of that problem (:mod:`design.jobs.study`), with
the sections that apply to it.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

from ctcr.errors import InputError
from design.cli.common import (
    add_executor_arguments,
    add_gain_argument,
    check_workers,
    executor,
    flags,
    load,
)
from design.execution.atomic import clean_stale, process_alive

NAME = "report"
HELP = (
    "run the pipeline (the paper's problem, or the given problem file) and write "
    "report.html, report.pdf, the figures and result.json into --out"
)


def add_arguments(p):
    p.add_argument(
        "problem",
        nargs="?",
        help="problem file (TOML) or case_i / case_ii; omit for the paper's report",
    )
    p.add_argument("--out", default="out", help="output folder (default: out)")
    add_executor_arguments(p)
    p.add_argument(
        "--store",
        default=None,
        help="folder of finished candidates, e.g. the one `design` used: its grades are reused "
        "(default OUT/.candidates)",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=None,
        help="dominant-root map points per axis (default 200 for the paper's "
        "report, 40 for a problem file)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced design searches (a smoke test of the pipeline)",
    )
    add_gain_argument(p)


def clean_leftovers(out: Path):
    """What a killed run into ``out`` left behind: its figure folder, the staging folders of
    report sets whose process is gone (a commit it had begun is rolled back first, so that the
    previous set is whole again: :mod:`reports.fileset`), the temporary folders of earlier
    versions (``.<out>.report-<pid>-*`` beside ``out``), and temporary figure files of dead
    writers."""
    from reports import fileset  # lazy: the reports package loads jinja2, not for --help

    shutil.rmtree(out / ".figures-tmp", ignore_errors=True)
    if out.is_dir():
        clean_stale(out)
        for pid, folder in fileset.staging_folders(out):
            if not process_alive(pid):
                fileset.roll_back(folder, out)
                shutil.rmtree(folder, ignore_errors=True)
    parent = out.absolute().parent
    pat = re.compile(rf"^\.{re.escape(out.name)}\.report-(\d+)-")
    for d in parent.glob(f".{out.name}.report-*"):
        mt = pat.match(d.name)
        if mt is not None and d.is_dir() and not process_alive(int(mt.group(1))):
            shutil.rmtree(d, ignore_errors=True)


def run(args) -> int:
    out = Path(args.out)
    grid = args.grid if args.grid is not None else (200 if args.problem is None else 40)
    if grid < 10:
        raise InputError("--grid", grid, "must be at least 10")
    if args.gain is not None and args.problem is None:
        raise InputError(
            "--gain", args.gain, "needs a problem file: the paper's report keeps the paper's gains"
        )
    check_workers(args)
    if args.dask is not None:
        with executor(args, None):  # the scheduler reached now, not after the maps
            pass
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")

    def progress(msg):
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    clean_leftovers(out)
    existed = out.exists()
    try:
        return _run(args, out, grid, progress)
    except BaseException:
        # a time or memory bound, an interrupt or an error: no figure folder left behind, and
        # no empty output folder this run created
        shutil.rmtree(out / ".figures-tmp", ignore_errors=True)
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise


def _run(args, out: Path, grid: int, progress) -> int:
    from reports import fileset  # lazy: jinja2 and the templates, not for --help
    from reports.render import write_report  # lazy: as above

    # what both pipelines take from the command line
    opts = dict(workers=args.workers, store=args.store, grid=grid, quick=args.quick, dask=args.dask)
    prob = None
    if args.problem is None:
        from design.jobs.paper.job import run_paper  # lazy: the pipeline, not for --help

        with flags(dask="--dask", workers="--workers"):
            result, figures = run_paper(out, progress, **opts)
    else:
        from design.jobs.study import run_study  # lazy: the pipeline, not for --help

        prob = load(args.problem, args.gain)  # bad input: exit 2 before any work
        command = (
            f"delaysched report {args.problem} --out {out}"
            + (" --quick" if args.quick else "")
            + (f" --grid {grid}" if args.grid else "")
            + (f" --gain {args.gain}" if args.gain else "")
        )
        with flags(dask="--dask", workers="--workers"):
            result, figures = run_study(prob, out, progress, command=command, **opts)
    # Figures, result.json and the report appear together, as one set with its manifest: the
    # previous run's set or this one, never a mixture (reports.fileset).
    # result.json names its fields for the problem's time unit (the identity for seconds)
    units = None if prob is None else prob.units
    text = json.dumps(result if units is None else units.relabel(result), indent=1, allow_nan=False)
    text += "\n"
    info = write_report(result, out, figures, also={**figures, "result.json": text})
    shutil.rmtree(out / ".figures-tmp", ignore_errors=True)
    progress(
        f"wrote {info['html']}, {info['pdf']} ({info['pages']} pages), "
        f"{len(figures)} figures and {out / 'result.json'}, named in {out / fileset.MANIFEST}"
    )
    return 0
