"""Hostile files and outputs: the problem file, the bounds, the outputs and the report set.

Every bad input ends in one line on stderr naming the field and exit status 2; every output is
written whole or not at all, and a report is replaced as a set (the old set or the new one,
never a mixture).
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from problems.load import MAX_FILE_BYTES, MAX_INT_DIGITS, nesting_depth, parse_problem
from tests.conftest import run_cli
from tests.test_pdf_layout import assert_layout

ROOT = Path(__file__).resolve().parents[1]

FEEDBACK = """
[plant]
A = {A}
B = [[0.0], [1.0]]
{extra_plant}
[controller]
K = [[1.0, 0.5]]
alpha = {alpha}
[delays]
kind = "measurement"
lines = [[0], [1]]
{extra_delays}
[analysis]
box = {box}
"""


def feedback(
    A="[[0.0, 1.0], [-1.0, -0.5]]",
    alpha="1.0",
    box="[[0.0, 1.0], [0.0, 1.0]]",
    extra_plant="",
    extra_delays="",
):
    return FEEDBACK.format(
        A=A, alpha=alpha, box=box, extra_plant=extra_plant, extra_delays=extra_delays
    )


RAW = """
[system]
A0 = [[-2.0, 0.0], [0.0, -3.0]]
A = [ [[-1.0, 0.0], [0.0, -1.0]] ]
{extra}
[analysis]
box = [[0.0, 2.0]]
"""


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err and "internal error" not in err


def refused(tmp_path, text, field, *words):
    """``map`` of the problem ``text``: exit 2, one line naming ``field``, nothing on stdout."""
    f = tmp_path / "p.toml"
    f.write_text(text)
    code, out, err = run_cli("map", str(f), "--json", "-")
    assert code == 2 and one_line(err), err
    assert f"error: {field}:" in err, err
    for w in words:
        assert w in err, err
    assert out == ""
    return err


# ------------------------------------------------------------------------- the problem file


def test_a_fifo_as_the_problem_file_is_refused_at_once(tmp_path):
    """A FIFO with no writer would block a plain open for ever: a subprocess with a timeout, so
    that a regression fails instead of hanging the suite."""
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    r = subprocess.run(
        [sys.executable, "-m", "design.cli", "map", str(fifo)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert r.returncode == 2 and one_line(r.stderr), r.stderr
    assert "problem:" in r.stderr and "is a FIFO" in r.stderr
    assert stat.S_ISFIFO(fifo.stat().st_mode)


@pytest.mark.parametrize(
    "path, kind", [("/dev/zero", "a character device"), ("/dev/urandom", "a character device")]
)
def test_a_device_as_the_problem_file_is_refused_before_reading(path, kind):
    if not os.path.exists(path):
        pytest.skip(f"{path} missing")
    code, out, err = run_cli("map", path)
    assert code == 2 and one_line(err) and f"is {kind}" in err


def test_a_folder_as_the_problem_file_is_refused(tmp_path):
    code, out, err = run_cli("map", str(tmp_path))
    assert code == 2 and one_line(err) and "is a folder" in err


def test_a_problem_file_above_the_size_bound_is_refused_unread(tmp_path):
    """A sparse file one byte over the bound: refused by its size, not parsed (the TOML would
    be valid up to the NUL bytes, which would give a different error)."""
    f = tmp_path / "big.toml"
    with open(f, "wb") as fh:
        fh.write(b"# a comment\n")
        fh.truncate(MAX_FILE_BYTES + 1)
    code, out, err = run_cli("map", str(f))
    assert code == 2 and one_line(err)
    assert "problem files are read up to 8 MB" in err


# ------------------------------------------------------------------------- nesting


def test_nesting_depth_pre_scan_skips_strings_and_comments():
    assert nesting_depth("a = [[1, 2], [3]]\n[t]\nb = {c = [1]}") == 2
    assert nesting_depth('a = "[[[[[[" # [[[[[[\nb = [1]') == 1
    assert nesting_depth("a = '''\n[[[[[[\n'''\nb = 1") == 0
    assert nesting_depth('a = "x\\"[[[[["\nb = 1') == 0  # an escaped quote does not end it
    assert nesting_depth("a = " + "[" * 5000 + "]" * 5000) == 5000
    assert nesting_depth("a = " + "[" * 5000, limit=16) == 17  # stops once past the bound
    assert nesting_depth('a = """x\\"""[[[""" \nb = 1') == 0  # escaped quotes inside
    assert nesting_depth('a = """x""" \nb = [1]') == 1


@pytest.mark.parametrize("opener, closer", [("[", "]"), ("{b = ", "}")])
def test_toml_nested_a_thousand_deep_is_one_line(tmp_path, opener, closer):
    text = feedback() + "\n[design.search]\nbounds = " + opener * 1000 + "1" + closer * 1000
    refused(tmp_path, text, "problem", "nested more than 16 levels deep")


def test_nesting_by_dotted_keys_is_bounded_too(tmp_path):
    """``a.a.a...`` nests tables without a bracket; the parser does not recurse on it, but every
    walk of the data after it would: refused by the walk of the parsed file, naming the key."""
    text = feedback() + "\n[design.search.bounds" + ".a" * 40 + "]\nx = 1\n"
    # the first key past the bound: design (1), search (2), bounds (3) and 14 levels of a (17)
    refused(tmp_path, text, "design.search.bounds" + ".a" * 14, "nested more than 16 levels")


def test_the_paper_problems_are_within_the_nesting_bound():
    for name in ("case_i", "case_ii"):
        text = (ROOT / "problems" / f"{name}.toml").read_text()
        assert nesting_depth(text) <= 4


# ------------------------------------------------------------------------- integer range

BIG = "1" + "0" * 400  # an integer no float can hold (1e400)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"A": f"[[0.0, {BIG}], [-1.0, -0.5]]"}, "plant.A[0][1]"),
        ({"A": f"[[0.0, -{BIG}], [-1.0, -0.5]]"}, "plant.A[0][1]"),
        ({"alpha": BIG}, "controller.alpha"),
        ({"box": f"[[0.0, {BIG}], [0.0, 1.0]]"}, "analysis.box[0][1]"),
        ({"extra_delays": f"sample_period = {BIG}"}, "delays.sample_period"),
        ({"extra_delays": "inherent = [0, " + "9" * 5000 + "]"}, "delays.inherent[1]"),
    ],
)
def test_integers_beyond_a_float_are_named(tmp_path, kwargs, field):
    refused(tmp_path, feedback(**kwargs), field, "beyond the range of a float")


def test_integers_beyond_a_float_in_a_raw_system_and_beyond_the_digit_bound(tmp_path):
    text = RAW.format(extra="").replace("[[-2.0, 0.0]", f"[[-{BIG}, 0.0]")
    refused(tmp_path, text, "system.A0[0][0]", "beyond the range of a float")
    huge = "9" * (MAX_INT_DIGITS + 1)
    text = RAW.format(extra="").replace("[[-2.0, 0.0]", f"[[-{huge}, 0.0]")
    refused(tmp_path, text, "problem", f"more than {MAX_INT_DIGITS} digits")


def test_the_largest_float_integer_reaches_the_matrix_check(tmp_path):
    """An integer that does fit a float (10**300) is no longer the loader's to refuse: the
    matrix check says it is too large for the solvers, naming the matrix."""
    refused(
        tmp_path, feedback(A="[[0.0, 1" + "0" * 300 + "], [-1.0, -0.5]]"), "plant.A", "magnitude"
    )


# ------------------------------------------------------------------------- names and strings


@pytest.mark.parametrize(
    "names, field, words",
    [
        ("5", "plant.state_names", ["must be a list of 2 state name(s)"]),
        ('"ab"', "plant.state_names", ["must be a list"]),
        ('["p", "v", "w"]', "plant.state_names", ["must name 2 state(s)", "has 3"]),
        ('["p", "p"]', "plant.state_names", ["names 'p' twice"]),
        ('["p", 3]', "plant.state_names[1]", ["non-empty string"]),
        ('["p", ""]', "plant.state_names[1]", ["non-empty string"]),
    ],
)
def test_state_names_of_the_wrong_type_count_or_repeated(tmp_path, names, field, words):
    refused(tmp_path, feedback(extra_plant=f"state_names = {names}"), field, *words)


@pytest.mark.parametrize(
    "where, names, field",
    [
        ("plant", 'input_names = "u"', "plant.input_names"),
        ("delays", "names = 7", "delays.names"),
        ("delays", 'names = ["t1", "t2", "t3"]', "delays.names"),
        ("delays", 'names = ["t", "t"]', "delays.names"),
    ],
)
def test_input_and_delay_names(tmp_path, where, names, field):
    kw = {"extra_plant": names} if where == "plant" else {"extra_delays": names}
    refused(tmp_path, feedback(**kw), field)


def test_raw_form_delay_names(tmp_path):
    refused(tmp_path, RAW.format(extra="names = 1"), "system.names")
    refused(tmp_path, RAW.format(extra='names = ["a", "b"]'), "system.names", "has 2")


def test_good_names_are_kept_in_order():
    p = parse_problem(
        feedback(extra_plant='state_names = ["pos", "vel"]', extra_delays='names = ["a", "b"]')
    )
    assert p.state_names == ("pos", "vel") and p.input_names == ("u1",)
    assert p.system.names == ("a", "b")
    q = parse_problem(RAW.format(extra='names = ["lag"]'))
    assert q.system.names == ("lag",)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"A": '[[0.0, "1.0"], [-1.0, -0.5]]'}, "plant.A[0][1]"),
        ({"box": '[[0.0, "1.0"], [0.0, 1.0]]'}, "analysis.box[0][1]"),
    ],
)
def test_numeric_strings_in_a_matrix_are_refused(tmp_path, kwargs, field):
    refused(tmp_path, feedback(**kwargs), field, "not a string")


def test_numeric_strings_are_refused_in_code_too():
    from ctcr.errors import InputError
    from problems import Problem

    with pytest.raises(InputError, match=r"plant\.A\[1\]\[0\]: must be a number, not a string"):
        Problem.from_arrays(
            [[0.0, 1.0], ["-1", -0.5]], [[0.0], [1.0]], [[1.0, 0.5]], lines=[[0]], box=[[0, 1]]
        )
    with pytest.raises(InputError, match="plant.state_names"):
        Problem.from_arrays(
            [[0.0, 1.0], [-1, -0.5]],
            [[0.0], [1.0]],
            [[1.0, 0.5]],
            lines=[[0]],
            box=[[0, 1]],
            state_names="ab",
        )


# ------------------------------------------------------------------------- sample period


def test_a_sample_period_longer_than_the_box_is_refused(tmp_path):
    refused(
        tmp_path,
        feedback(extra_delays="sample_period = 2.0"),
        "delays.sample_period",
        "longer than the widest delay range of the box (1 s)",
    )


def test_a_sample_period_that_fits_is_kept():
    p = parse_problem(feedback(extra_delays="sample_period = 0.5"))
    assert p.sample_period == 0.5


# ------------------------------------------------------------------------- absurd bounds


def test_bounds_beyond_a_year_or_the_address_space_are_no_bound():
    from ctcr.errors import InputError
    from design.execution.budget import ADDRESS_SPACE, YEAR, parse_seconds, parse_size

    assert parse_seconds("1e308") is None and parse_seconds("inf") is None
    assert parse_seconds(str(YEAR)) == YEAR and parse_seconds("2.5") == 2.5
    assert parse_size("1e30") is None and parse_size("inf") is None
    assert parse_size("4G") == 4e9 and parse_size(str(ADDRESS_SPACE)) == ADDRESS_SPACE
    for bad in ("0", "-1", "nan", "soon"):
        with pytest.raises(InputError, match="--max-seconds"):
            parse_seconds(bad)
    for bad in ("0", "nan", "-1G", "lots"):
        with pytest.raises(InputError, match="--max-memory"):
            parse_size(bad)


def test_absurd_bounds_run_unbounded_and_say_so(case_ii):
    """``--max-seconds 1e308`` once overflowed the timer and ``--max-memory 1e30`` a C long:
    now both are no bound, said once each, and the answer is the bounded run's."""
    import json

    at = ["stability", "case_ii", "--at", "0.1,0.1", "--json"]
    code, out, err = run_cli(*at, "--max-seconds", "1e308", "--max-memory", "1e30")
    assert code == 0, err
    assert err.count("\n") == 2 and "Traceback" not in err
    assert "--max-seconds 1e308 is beyond a year: no time bound" in err
    assert "--max-memory 1e30 is beyond any process's address space" in err
    code0, out0, err0 = run_cli(*at)
    assert code0 == 0 and err0 == ""
    assert json.loads(out) == json.loads(out0)


# ------------------------------------------------------------------------- outputs


def test_a_fifo_or_a_link_to_one_is_refused_as_an_output(tmp_path, case_ii):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    link = tmp_path / "link.json"
    link.symlink_to(fifo)
    for target in (fifo, link):
        code, out, err = run_cli("map", "case_ii", "--json", str(target))
        assert code == 2 and one_line(err) and out == ""
        assert "--json: is a FIFO; outputs are written to regular files" in err
    assert stat.S_ISFIFO(fifo.stat().st_mode) and link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "out.fifo"]


@pytest.mark.parametrize("option", ["--json", "--png"])
def test_a_device_is_refused_as_an_output(option, case_ii):
    code, out, err = run_cli("map", "case_ii", option, "/dev/null")
    assert code == 2 and one_line(err) and f"{option}: is a character device" in err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_the_standard_output_by_name_is_a_stream(case_ii):
    import json

    code, out, err = run_cli("map", "case_ii", "--json", "/dev/stdout")
    assert code == 0 and err == ""
    code2, out2, _ = run_cli("map", "case_ii", "--json", "-")
    assert json.loads(out) == json.loads(out2)
    code, out, err = run_cli("map", "case_ii", "--png", "/dev/stdout")
    assert code == 2 and one_line(err) and "--png: the standard output takes only --json -" in err


def test_a_link_to_a_file_stays_a_link_and_its_file_is_written(tmp_path, case_ii):
    import json

    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    png = tmp_path / "real.png"
    png.write_text("old")
    png_link = tmp_path / "link.png"
    png_link.symlink_to(png)
    code, out, err = run_cli("map", "case_ii", "--json", str(link), "--png", str(png_link))
    assert code == 0, err
    assert link.is_symlink() and json.loads(real.read_text())["stable_area"] > 0
    assert png_link.is_symlink() and png.read_bytes().startswith(b"\x89PNG")
    names = ["link.json", "link.png", "real.json", "real.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == names


def _other_file_system(tmp_path) -> Path:
    shm = Path("/dev/shm")
    if not shm.is_dir() or not os.access(shm, os.W_OK):
        pytest.skip("no writable /dev/shm")
    if os.stat(shm).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("/dev/shm and tmp_path are one file system here")
    import tempfile

    return Path(tempfile.mkdtemp(prefix="delaysched-test-", dir=shm))


def test_an_output_folder_linked_to_another_file_system(tmp_path, case_ii):
    """The temporary file is made beside the real target, so the rename stays on one file
    system (it once failed with 'Invalid cross-device link' at the very end)."""
    import json
    import shutil

    other = _other_file_system(tmp_path)
    try:
        (tmp_path / "out").symlink_to(other)
        code, out, err = run_cli("map", "case_ii", "--json", str(tmp_path / "out" / "m.json"))
        assert code == 0, err
        assert json.loads((other / "m.json").read_text())["stable_area"] > 0
        assert os.listdir(other) == ["m.json"]
    finally:
        shutil.rmtree(other, ignore_errors=True)


def test_a_rename_that_cannot_be_done_is_a_copy(tmp_path, monkeypatch):
    """A target that is a mount point of its own (a bind-mounted file) cannot be renamed onto:
    EXDEV is simulated here, and the whole text is copied onto the target, no temporary left."""
    import errno

    from design.execution import atomic

    target = tmp_path / "t.json"
    target.write_text("old")

    def no_rename(src, dst):
        raise OSError(errno.EXDEV, "Invalid cross-device link")

    monkeypatch.setattr(atomic.os, "replace", no_rename)
    atomic.write_json(target, {"a": [1, 2]})
    assert target.read_text() == '{\n "a": [\n  1,\n  2\n ]\n}\n'
    assert os.listdir(tmp_path) == ["t.json"]


# ------------------------------------------------------------------------- signals

_SIGNAL_SCRIPT = """
import sys, time
from design.cli import signals_as_interrupts, Terminated
from design.execution.atomic import atomic_path
from design.execution.pool import Executor
target = sys.argv[1]
try:
    with signals_as_interrupts():
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            with Executor(None, workers=2) as ex:
                print("ready", flush=True)
                ex.map(time.sleep, [60.0, 0.01, 0.01], None)
except Terminated:
    print("terminated", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
"""


@pytest.mark.slow
@pytest.mark.parametrize("signame, said", [("SIGINT", "interrupted"), ("SIGTERM", "terminated")])
def test_a_signal_to_the_group_unwinds_quietly(tmp_path, signame, said):
    """SIGINT or SIGTERM to the whole process group (Ctrl-C from a terminal, or a job killer)
    while two pool workers run or wait: the parent unwinds (its temporary file removed, nothing
    written), and no worker prints a traceback (idle ones printed one each)."""
    import signal
    import time

    target = tmp_path / "result.json"
    p = subprocess.Popen(
        [sys.executable, "-c", _SIGNAL_SCRIPT, str(target)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )
    try:
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)  # the quick tasks done: one worker busy, one waiting
        os.killpg(p.pid, getattr(signal, signame))
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert out.strip() == said and p.returncode == 0
    assert "Traceback" not in err and err == ""
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_sigterm_ends_a_command_in_one_line(tmp_path):
    """``simulate`` of ten simulated minutes (about a minute of work) sent SIGTERM once it is
    computing: exit 143, one line, no output file and no temporary file."""
    import signal
    import time

    csv, js = tmp_path / "run.csv", tmp_path / "run.json"
    p = subprocess.Popen(
        [sys.executable, "-m", "design.cli", "simulate", "case_ii", "--at", "0.1,0.1"]
        + ["--duration", "600", "--csv", str(csv), "--json", str(js)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:  # past the imports: 2 s of CPU time
            with open(f"/proc/{p.pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK") > 2.0:
                break
            time.sleep(0.1)
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, err
    assert err == "delaysched: terminated (SIGTERM)\n"
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------------- the report as a set
# Two real reports of the cheapest problem there is (one state, one delay, a 10-point grid):
# set A, then set B written over it. Every interrupted write of B must leave exactly A (byte for
# byte) or a whole B (every file as its manifest says, B's title throughout), and no staging
# folder, figure folder or temporary file.

LAG = """
title = "{title}"
[system]
A0 = [[-2.0]]
A = [ [[-1.0]] ]
[analysis]
box = [[0.0, {hi}]]
"""


def _report(tmp_path_factory, name, title, hi, out=None):
    d = tmp_path_factory.mktemp(name)
    f = d / "p.toml"
    f.write_text(LAG.format(title=title, hi=hi))
    out = out or d / "out"
    code, _, err = run_cli("report", str(f), "--out", str(out), "--grid", "10", "--quick")
    assert code == 0, err
    assert_layout(out / "report.pdf")  # as every report the tests build
    return out


def _files(out: Path) -> dict:
    return {p.name: (p.read_bytes() if p.is_file() else None) for p in out.iterdir()}


def _whole_set_of(out: Path, title: str) -> bool:
    """Every entry of ``out`` is a file its manifest names, with the size and digest it says,
    and the report and result are of the problem ``title``."""
    import hashlib
    import json

    from reports.fileset import MANIFEST

    files = json.loads((out / MANIFEST).read_text())["files"]
    if sorted(_files(out)) != sorted([*files, MANIFEST]):
        return False
    for name, d in files.items():
        data = (out / name).read_bytes()
        if len(data) != d["bytes"] or hashlib.sha256(data).hexdigest() != d["sha256"]:
            return False
    result = json.loads((out / "result.json").read_text())
    return result["problem"]["title"] == title and title in (out / "report.html").read_text()


@pytest.fixture(scope="module")
def report_sets(tmp_path_factory):
    """(folder holding set A, A's files, B's result, folder holding set B, B's figure names).

    B is written by the command line over a copy of A, and checked here once: a whole B, no
    staging or figure folder, nothing of A left.
    """
    import json
    import shutil

    a = _report(tmp_path_factory, "a", "Set A lag", "2.0")
    b = tmp_path_factory.mktemp("ab") / "out"
    shutil.copytree(a, b)
    _report(tmp_path_factory, "b_problem", "Set B lag", "3.0", out=b)
    assert _whole_set_of(a, "Set A lag") and _whole_set_of(b, "Set B lag")
    result_b = json.loads((b / "result.json").read_text())
    figures = sorted(n for n in _files(b) if n.endswith(".png"))
    assert figures == ["dominant.png", "map.png"]
    return a, _files(a), result_b, b, figures


def _attempt(tmp_path, report_sets, drop=()):
    """A fresh copy of set A and fresh copies of B's figures: (out, result, figures, also)."""
    import json
    import shutil

    a, _, result_b, b, names = report_sets
    out = tmp_path / "out"
    shutil.copytree(a, out)
    figs = tmp_path / "figs"
    figs.mkdir()
    figures = {}
    for n in names:
        shutil.copy(b / n, figs / n)
        figures[n] = figs / n
    text = json.dumps(result_b, indent=1) + "\n"
    also = {**{n: p for n, p in figures.items() if n not in drop}, "result.json": text}
    return out, result_b, figures, also


def _old_or_new(out: Path, old_files: dict) -> str:
    if _files(out) == old_files:
        return "old"
    assert _whole_set_of(out, "Set B lag"), sorted(_files(out))
    return "new"


#: Where B's write is interrupted: the PDF, moving a figure into the staging folder, and the
#: commit before its first rename, after three of its six (five files, then the manifest), and
#: before the manifest's.
PHASES = ["pdf", "staging", "rename0", "rename3", "rename5"]


@pytest.mark.slow
@pytest.mark.parametrize("phase", PHASES)
def test_a_report_interrupted_in_each_phase_leaves_the_old_set(
    tmp_path, monkeypatch, report_sets, phase
):
    from reports import render

    out, result, figures, also = _attempt(tmp_path, report_sets)
    if phase == "pdf":

        def interrupted_pdf(html, target):
            Path(target).write_bytes(b"%PDF-1.7 half")
            raise KeyboardInterrupt

        monkeypatch.setattr(render, "write_pdf", interrupted_pdf)
    elif phase == "staging":
        real_move = render.shutil.move

        def interrupted_move(src, dst):
            if Path(src).name == "map.png":
                raise KeyboardInterrupt
            return real_move(src, dst)

        monkeypatch.setattr(render.shutil, "move", interrupted_move)
    else:
        j = int(phase[len("rename") :])
        real_replace = os.replace
        done = []

        def interrupted_replace(src, dst):
            if Path(dst).parent == out and Path(src).parent.name == "new":
                if len(done) == j:
                    raise KeyboardInterrupt
                done.append(dst)
            return real_replace(src, dst)

        monkeypatch.setattr(os, "replace", interrupted_replace)
    with pytest.raises(KeyboardInterrupt):
        render.write_report(result, out, figures, also=also)
    assert _old_or_new(out, report_sets[1]) == "old"


@pytest.mark.slow
def test_a_figure_the_new_set_lacks_is_removed_and_put_back_on_interrupt(
    tmp_path, monkeypatch, report_sets
):
    """B without its dominant-root figure: written whole, A's dominant.png goes (it would sit
    beside B's report as if it were B's); interrupted at that removal, A comes back whole."""
    from reports import render
    from reports.fileset import read_manifest

    out, result, figures, also = _attempt(tmp_path, report_sets, drop=("dominant.png",))
    real_unlink = Path.unlink

    def interrupted_unlink(self, missing_ok=False):
        if self == out / "dominant.png":
            raise KeyboardInterrupt
        return real_unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(Path, "unlink", interrupted_unlink)
    with pytest.raises(KeyboardInterrupt):
        render.write_report(result, out, figures, also=also)
    assert _old_or_new(out, report_sets[1]) == "old"
    monkeypatch.undo()
    out2, result, figures, also = _attempt(tmp_path / "again", report_sets, drop=("dominant.png",))
    info = render.write_report(result, out2, figures, also=also)
    assert _whole_set_of(out2, "Set B lag") and not (out2 / "dominant.png").exists()
    assert sorted(read_manifest(out2)) == ["map.png", "report.html", "report.pdf", "result.json"]
    assert info["set"][-1] == "manifest.json"


_KILL_SCRIPT = """
import json, os, signal, sys
from pathlib import Path
from design.cli import Terminated, signals_as_interrupts
from reports.render import write_report
out, figs, result = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
sig, after = sys.argv[4], int(sys.argv[5])
figures = {p.name: p for p in figs.iterdir()}
real_replace, done = os.replace, []
def replace(src, dst):
    if Path(dst).parent == out and Path(src).parent.name == "new":
        if len(done) == after:
            os.kill(os.getpid(), getattr(signal, sig))
        done.append(dst)
    return real_replace(src, dst)
os.replace = replace
try:
    with signals_as_interrupts():
        write_report(json.loads(Path(result).read_text()), out, figures,
                     also={**figures, "result.json": Path(result).read_text()})
    print("finished")
except Terminated:
    print("terminated")
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_report_process_killed_in_its_commit(tmp_path, report_sets, sig):
    """A real process sent SIGTERM after 3 of its 6 renames unwinds to the old set at once;
    one killed outright there leaves a mixture on disk that the next report into the folder
    (its clean-up, before any work) rolls back to the old set."""
    from design.cli.report import clean_leftovers

    out, result, figures, also = _attempt(tmp_path, report_sets)
    res = tmp_path / "result.json"
    res.write_text(also["result.json"])
    r = subprocess.run(
        [sys.executable, "-c", _KILL_SCRIPT, str(out), str(tmp_path / "figs"), str(res), sig, "3"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    if sig == "SIGTERM":
        assert r.returncode == 0 and r.stdout.strip() == "terminated", r.stderr
        assert _old_or_new(out, report_sets[1]) == "old"
    else:
        assert r.returncode == -9
        assert _files(out) != report_sets[1]  # three of B's files in place, a mixture
        clean_leftovers(out)
        assert _old_or_new(out, report_sets[1]) == "old"


@pytest.mark.slow
def test_a_report_into_a_folder_linked_to_another_file_system(tmp_path, report_sets):
    """``--out`` through a link to another file system: the set is staged inside the real
    folder, so every rename stays on it (the report's temporary folder beside ``--out`` once
    made the final moves cross devices)."""
    import shutil

    from reports import render

    other = _other_file_system(tmp_path)
    try:
        out, result, figures, also = _attempt(tmp_path, report_sets)
        shutil.rmtree(out)
        out.symlink_to(other)
        render.write_report(result, out, figures, also=also)
        assert _whole_set_of(other, "Set B lag")
        assert out.is_symlink() and sorted(p.name for p in tmp_path.iterdir()) == ["figs", "out"]
    finally:
        shutil.rmtree(other, ignore_errors=True)


def _old_set(out: Path) -> dict:
    """A previous set written by the set writer itself (html, a figure, its manifest), beside a
    user's file and a store folder that are not the report's."""
    from reports import fileset

    tmp = fileset.stage(out)
    (tmp / "new" / "report.html").write_text("old html")
    (tmp / "new" / "fig.png").write_bytes(b"old figure")
    fileset.commit(tmp, out)
    (out / "notes.txt").write_text("mine")
    (out / ".candidates").mkdir()
    (out / ".candidates" / "k.json").write_text("{}")
    return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}


def test_the_set_writer_replaces_only_the_set(tmp_path):
    """The new set replaces the old (its figure that the new one lacks removed); the user's
    file and the store are not the report's and stay; the manifest names exactly the set."""
    from reports import fileset

    out = tmp_path / "out"
    old = _old_set(out)
    assert sorted(fileset.read_manifest(out)) == ["fig.png", "report.html"]
    tmp = fileset.stage(out)
    (tmp / "new" / "report.html").write_text("new html")
    (tmp / "new" / "result.json").write_text("{}")
    assert fileset.commit(tmp, out) == ["report.html", "result.json", "manifest.json"]
    names = sorted(p.name for p in out.iterdir())
    assert names == [".candidates", "manifest.json", "notes.txt", "report.html", "result.json"]
    assert (out / "notes.txt").read_bytes() == old["notes.txt"]
    assert (out / ".candidates" / "k.json").exists()
    assert sorted(fileset.read_manifest(out)) == ["report.html", "result.json"]


def test_a_forged_manifest_cannot_make_a_commit_remove_other_files(tmp_path):
    import json

    from reports import fileset

    out = tmp_path / "out"
    _old_set(out)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    forged = {"files": {"../victim.txt": {}, "notes.txt": {}}}
    (out / fileset.MANIFEST).write_text(json.dumps(forged))
    assert fileset.read_manifest(out) == {}  # not plain names: not a manifest of this writer
    tmp = fileset.stage(out)
    (tmp / "new" / "report.html").write_text("new html")
    fileset.commit(tmp, out)
    assert victim.read_text() == "keep" and (out / "notes.txt").read_text() == "mine"


def test_a_roll_back_is_idempotent_and_a_missing_figure_in_also_is_one_error(tmp_path):
    """A commit killed after its first rename, rolled back twice (a second clean-up after a
    second kill must not undo the first), gives the old set; a file of ``also`` that is not
    there is a ReportError naming it, the old set untouched."""
    import shutil

    from reports import fileset, render
    from reports.checks import ReportError

    out = tmp_path / "out"
    old = _old_set(out)
    tmp = fileset.stage(out)
    (tmp / "new" / "report.html").write_text("new html")
    real_replace = os.replace
    calls = []

    def killed(src, dst):
        if Path(src).name.endswith(".part"):  # the journal
            return real_replace(src, dst)
        if calls:  # every rename after the set's first fails, the roll-back's too: as a kill
            raise SystemExit("killed")
        calls.append(dst)
        return real_replace(src, dst)

    os.replace = killed
    try:
        with pytest.raises(SystemExit):
            fileset.commit(tmp, out)
    finally:
        os.replace = real_replace
    assert (out / "report.html").read_text() == "new html"  # a mixture on disk
    left = fileset.staging_folders(out)
    assert len(left) == 1  # kept, with its journal and backups, for the next run
    for _ in range(2):  # what the next run's clean-up does, twice
        assert fileset.roll_back(left[0][1], out)
    shutil.rmtree(left[0][1])
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == old
    with pytest.raises(ReportError, match=r"also\.gone\.png: could not be put in the set"):
        render.write_report(
            {"problem": {"title": "t", "box": [[0.0, 1.0]]}},
            out,
            figures={},
            also={"gone.png": tmp_path / "nowhere.png"},
        )
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == old
    assert fileset.staging_folders(out) == []
