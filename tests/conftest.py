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


def slow_ids() -> set:
    """The node ids that tests/slow_tests.txt names (measured, see its header): each line the
    seconds, then the id (which may hold spaces)."""
    ids = set()
    for line in SLOW_LIST.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            ids.add(line.split(None, 1)[1])
    return ids


def pytest_collection_modifyitems(config, items):
    """Mark slow the tests that tests/slow_tests.txt names, so that the fast tier
    (``-m "not slow"``) leaves them out; the file holds their measured times."""
    slow = slow_ids()
    for item in items:
        if item.nodeid in slow:
            item.add_marker(pytest.mark.slow)
