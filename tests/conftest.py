"""Shared fixtures: the paper's plant and cases, seeded random systems."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    """The command line runs with one BLAS thread per process (design.cli); so do the tests."""
    from design.cli import limit_blas_threads

    limit_blas_threads()


@pytest.fixture(scope="session")
def case_i():
    from problems.load import load_problem

    return load_problem("case_i")


@pytest.fixture(scope="session")
def case_ii():
    from problems.load import load_problem

    return load_problem("case_ii")


@pytest.fixture(scope="session")
def map_case_ii(case_ii):
    from ctcr.stability_map import stability_map

    return stability_map(case_ii.system, case_ii.box_list)


@pytest.fixture(scope="session")
def map_case_i(case_i):
    from ctcr.stability_map import stability_map

    return stability_map(case_i.system, case_i.box_list)


def run_cli(*argv):
    """Run the command line in-process: (exit status, stdout, stderr)."""
    import contextlib
    import io
    from design.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


SLOW_LIST = Path(__file__).with_name("slow_tests.txt")


def slow_times() -> dict:
    """The node ids that tests/slow_tests.txt names (measured, see its header), each with its
    seconds (0 where the file gives "-"): each line the seconds, then the id (which may hold
    spaces)."""
    times = {}
    for line in SLOW_LIST.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            sec, nodeid = line.split(None, 1)
            times[nodeid] = 0.0 if sec == "-" else float(sec)
    return times


#: the seconds counted for a test the list does not time: a fast one, and one marked slow in
#: its file (the fast tier's tests take well under a second each; the marked ones 5-20 s)
FAST_SECONDS, MARKED_SLOW_SECONDS = 0.2, 8.0


def pytest_collection_modifyitems(config, items):
    """Mark slow the tests that tests/slow_tests.txt names, so that the fast tier
    (``-m "not slow"``) leaves them out; the file holds their measured times.

    Then order the modules by their expected cost, the costliest first, each module's own order
    kept: with ``--dist loadscope --no-loadscope-reorder`` (the Makefile's) pytest-xdist hands
    whole modules to the workers in this order, so the long modules start first and the short
    ones fill in at the end (longest-processing-time-first scheduling) instead of a long module
    starting last on one worker while the others sit idle."""
    times = slow_times()
    cost: dict = {}
    for item in items:
        if item.nodeid in times:
            item.add_marker(pytest.mark.slow)
            sec = times[item.nodeid]
        elif item.get_closest_marker("slow") is not None:
            sec = MARKED_SLOW_SECONDS
        else:
            sec = FAST_SECONDS
        module = item.nodeid.split("::", 1)[0]
        cost[module] = cost.get(module, 0.0) + sec
    first = {}
    for i, item in enumerate(items):
        first.setdefault(item.nodeid.split("::", 1)[0], i)
    items.sort(
        key=lambda it: (-cost[it.nodeid.split("::", 1)[0]], first[it.nodeid.split("::", 1)[0]])
    )
