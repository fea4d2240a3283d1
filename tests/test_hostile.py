"""Hostile input and faults: one line on stderr, the promised exit status, nothing half written."""

from __future__ import annotations

import json
from design.grading.grader import grade_all
import os

import pytest

from tests.conftest import run_cli

RAW = """
[system]
A0 = {A0}
A = [ [[-1.0, 0.0], [0.0, -1.0]] ]
[analysis]
box = [[0.0, 2.0]]
"""

FEEDBACK = """
[plant]
A = [[0.0, 1.0], [-1.0, -0.5]]
B = [[0.0], [1.0]]
[controller]
K = [[1.0, 0.5]]
[delays]
kind = "measurement"
lines = {lines}
[analysis]
box = [[0.0, 1.0], [0.0, 1.0]]
"""


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err


def test_negative_delay_is_our_error_not_argparse(case_ii):
    code, out, err = run_cli("stability", "case_ii", "--at", "-1,1")
    assert code == 2 and one_line(err)
    assert "--at" in err and "expected one argument" not in err


def test_library_names_its_argument_and_the_command_line_its_flag(case_ii):
    """A point the rightmost roots cannot reach: ctcr names ``points``, the CLI ``--at``."""
    from ctcr.cost import CostError, Limits
    from ctcr.point import reach_check

    with pytest.raises(CostError) as info:
        reach_check(case_ii.system, [[1000.0, 1000.0]], Limits())
    assert info.value.field == "points" and "--" not in str(info.value)
    renamed = info.value.renamed("--at")
    assert isinstance(renamed, CostError) and renamed.cost == info.value.cost
    assert str(renamed) == "--at" + str(info.value)[len("points") :]
    code, out, err = run_cli("roots", "case_ii", "--at", "1000,1000")
    assert code == 2 and one_line(err) and out == ""
    assert err.startswith("delaysched: error: --at: the rightmost roots would need")


@pytest.mark.parametrize(
    "a0, field",
    [("[[true, 0.0], [0.0, -1.0]]", "system.A0"), ("[[-1e308, 0.0], [0.0, -1.0]]", "system.A0")],
)
def test_bad_matrix_entries_are_refused(tmp_path, a0, field):
    f = tmp_path / "p.toml"
    f.write_text(RAW.format(A0=a0))
    code, out, err = run_cli("map", str(f), "--json", "-")
    assert code == 2 and one_line(err) and field in err and out == ""


def test_fractional_line_index_is_refused(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(FEEDBACK.format(lines="[[0], [1.5]]"))
    code, out, err = run_cli("map", str(f))
    assert code == 2 and one_line(err) and "delays.lines[1]" in err


@pytest.mark.parametrize("option", ["--json", "--png"])
def test_output_into_a_folder_or_under_a_file_fails_before_work(tmp_path, option):
    code, out, err = run_cli("map", "case_ii", option, str(tmp_path))
    assert code == 2 and one_line(err) and option in err and "folder" in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, out, err = run_cli("map", "case_ii", option, str(blocker / "out.json"))
    assert code == 2 and one_line(err) and option in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_store_that_is_a_file_fails_before_work(tmp_path):
    f = tmp_path / "store"
    f.write_text("not a folder")
    code, out, err = run_cli(
        "design", "case_ii", "--store", str(f), "--json", str(tmp_path / "d.json")
    )
    assert code == 2 and one_line(err) and "--store" in err
    assert not (tmp_path / "d.json").exists()


def test_damaged_store_entries_are_set_aside_and_recomputed(tmp_path):
    store, out = tmp_path / "store", tmp_path / "d.json"
    code, _, err = run_cli(
        "design", "case_ii", "--store", str(store), "--json", str(out), "--workers", "1"
    )
    assert code in (0, 1), err
    first = json.loads(out.read_text())
    # the design's own grade (the store also holds the baseline's: the given gain at the
    # inherent delays, graded for the recommendation)
    entries = [store / f"{first['best']['key']}.json"]
    assert entries[0].exists()
    for damage in (b"\x00\xff not json", json.dumps({"K": [[1.0]]}).encode()):
        entries[0].write_bytes(damage)
        code, _, err = run_cli(
            "design", "case_ii", "--store", str(store), "--json", str(out), "--workers", "1"
        )
        assert code in (0, 1)
        assert "damaged store entry" in err and entries[0].name in err
        assert (store / (entries[0].name + ".damaged")).exists()
        again = json.loads(out.read_text())

        def same(g):
            return {k: v for k, v in g.items() if k != "seconds"}

        assert same(again["best"]) == same(first["best"]) and again["computed"] == 1
        json.loads(entries[0].read_text())  # rewritten whole


def test_unexpected_exception_is_one_line_exit_1(monkeypatch):
    from design.cli import map as map_command

    def boom(args):
        raise ValueError("a bug\nover two lines")

    monkeypatch.setattr(map_command, "run", boom)
    code, out, err = run_cli("map", "case_ii")
    assert code == 1 and one_line(err)
    assert "internal error: ValueError: a bug over two lines" in err and "test_hostile.py" in err


def test_dask_cluster_without_workers_stops_with_a_message(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from ctcr.errors import InputError
    from design.execution.pool import CandidateStore, Executor
    from design.search.spec import parse_design
    from problems.load import load_problem

    prob = load_problem("case_ii")
    st = parse_design(prob).grading_settings()
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cl:
        ex = Executor(CandidateStore(tmp_path / "store"), dask=cl.scheduler_address)
        ex.DASK_NO_WORKER_GRACE, ex.DASK_POLL = 1.0, 0.25
        with ex, pytest.raises(InputError, match="no worker"):
            grade_all(ex, [(prob, prob.K, st, "K")], ["k"])


def test_report_cleans_what_a_killed_run_left(tmp_path, monkeypatch):
    """A killed report leaves its figure folder, a temporary report folder and temporary figure
    files; the next report into the same folder removes them (dead writers only)."""
    import subprocess
    import sys
    from design.cli import report as report_command

    out = tmp_path / "out"
    (out / ".figures-tmp").mkdir(parents=True)
    (out / ".figures-tmp" / "fig.png").write_bytes(b"x")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale_dir = tmp_path / f".out.report-{dead.pid}-abc"
    stale_dir.mkdir()
    stale_file = out / f".map.png.tmp{dead.pid}.xyz.png"
    stale_file.write_bytes(b"x")
    live_dir = tmp_path / f".out.report-{os.getpid()}-abc"
    live_dir.mkdir()
    report_command.clean_leftovers(out)
    assert not (out / ".figures-tmp").exists() and not stale_dir.exists()
    assert not stale_file.exists() and live_dir.exists()


def test_a_device_or_fifo_as_output_is_written_through_never_replaced(tmp_path):
    """``--json /dev/null`` as root once renamed the output over the null device. A FIFO stands
    in for the device here (the same kind of target, and no harm if the code regressed): the
    whole JSON arrives through it and it stays a FIFO."""
    import os
    import stat
    import threading

    from design.execution.atomic import write_json

    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    write_json(fifo, {"a": 1})
    reader.join(timeout=10)
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert json.loads(got[0]) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fifo"]  # no temporary left
