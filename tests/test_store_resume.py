"""The candidate store's resume: an abscissa design, a joint design and a what-if grid stopped
part-way, then run again on the same store.

A run is stopped right after its second result is stored (a store whose second write raises),
or killed with SIGKILL from outside (the command line in a subprocess). The rerun must take the
stored results from the store (``reused``), compute only the rest, and give what an
uninterrupted run gives: the code is deterministic and a stored result is read back exactly
(JSON keeps every float), so the results must be equal, wall times aside. A damaged entry, and
foreign ones (another key's result, of the same kind or of another), are set aside and
recomputed, not trusted.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from design.execution.pool import PLAIN, CandidateStore, Executor
from tests.cluster import ENV, MAGLEV, RUNS, abscissa_run, stored, timeless
from tests.conftest import ROOT


class Stopped(Exception):
    """The run was stopped on purpose."""


class StopAfter(CandidateStore):
    """A store whose ``n``-th write is the last one of the run: made whole, then the run stops
    (as a run killed right after it)."""

    def __init__(self, root, n: int):
        super().__init__(root)
        self.left = n

    def put(self, key, result, codec=PLAIN):
        super().put(key, result, codec)
        self.left -= 1
        if self.left == 0:
            raise Stopped


def _plain(result) -> dict:
    """What two runs must agree on: the whole result as plain data, wall times and the run's
    own computed/reused counts aside."""
    d = timeless(result.to_dict())
    for k in ("computed", "reused"):
        d.pop(k, None)
    return d


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Each run uninterrupted into a store of its own: (result, results computed, store)."""
    done = {}

    def get(which):
        if which not in done:
            root = tmp_path_factory.mktemp(f"ref-{which}")
            with Executor(CandidateStore(root), workers=1) as ex:
                done[which] = (RUNS[which](ex), ex.computed, root)
        return done[which]

    return get


@pytest.mark.parametrize("which", list(RUNS))
def test_a_stopped_run_resumes_from_its_store(which, reference, tmp_path):
    ref, total, _ = reference(which)
    assert total > 2
    with Executor(StopAfter(tmp_path, 2), workers=1) as ex, pytest.raises(Stopped):
        RUNS[which](ex)
    assert len(stored(tmp_path)) == 2
    with Executor(CandidateStore(tmp_path), workers=1) as ex:
        again = RUNS[which](ex)
    print(f"\n{which}: {total} results; the rerun reused {ex.reused}, computed {ex.computed}")
    assert ex.reused == 2 and ex.computed == total - 2
    assert _plain(again) == _plain(ref)
    assert len(stored(tmp_path)) == total


def test_a_design_killed_from_outside_resumes(reference, tmp_path):
    """The command line's abscissa design (one worker process) SIGKILLed once two results are
    stored; the design run again on its store reuses every finished result."""
    ref, total, _ = reference("abscissa")
    text = MAGLEV.read_text()
    old = 'search = { kind = "alpha", alpha_range = [0.8, 1.0], alpha_grid = 3, refine = 0 }'
    assert old in text
    prob = tmp_path / "maglev_abscissa.toml"
    prob.write_text(text.replace(old, 'search = { kind = "abscissa", starts = 3, seed = 1 }'))
    store = tmp_path / "store"
    run = subprocess.Popen(
        [sys.executable, "-m", "design.cli", "design", str(prob), "--workers", "1"]
        + ["--store", str(store), "--json", str(tmp_path / "d.json")],
        cwd=ROOT,
        env=ENV,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        while len(stored(store)) < 2 and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
        run.wait()
    assert run.returncode == -signal.SIGKILL, "the design ended before it was killed"
    done = {p.name: p.read_text() for p in stored(store)}
    assert 2 <= len(done) < total and not (tmp_path / "d.json").exists()
    with Executor(CandidateStore(store), workers=1) as ex:
        again = abscissa_run(ex, prob)
    assert ex.reused == len(done) and ex.computed == total - len(done)
    assert _plain(again)["candidates"] == _plain(ref)["candidates"]
    assert _plain(again)["search"] == _plain(ref)["search"]
    for name, text in done.items():  # what was stored is read, not rewritten
        assert (store / name).read_text() == text


def _kind(entry: dict) -> str:
    r = entry["result"]
    return "descent" if "rounds" in r else "grade" if "label" in r else "?"


def test_damaged_and_foreign_entries_are_set_aside_and_recomputed(reference, tmp_path):
    ref, total, root = reference("abscissa")
    store = tmp_path / "store"
    shutil.copytree(root, store)
    files = {p: json.loads(p.read_text()) for p in stored(store)}
    descents = sorted(p for p, e in files.items() if _kind(e) == "descent")
    (grade,) = [p for p, e in files.items() if _kind(e) == "grade"]
    assert len(descents) == 3 and len(files) == total == 4
    a, b, c = descents
    a.write_bytes(b'{"format": 1, "key": "')  # cut short: does not parse
    b.write_text(c.read_text())  # another start's descent: the right form, the wrong key
    grade.write_text(c.read_text())  # a descent where the grade of the final gain belongs
    warned = []
    with Executor(CandidateStore(store, warn=warned.append), workers=1) as ex:
        again = abscissa_run(ex)
    assert ex.computed == 3 and ex.reused == total - 3
    assert _plain(again) == _plain(ref)
    assert len(warned) == 3
    assert sum("damaged store entry" in w and a.name in w for w in warned) == 1
    assert sum("foreign store entry" in w and b.name in w for w in warned) == 1
    assert sum("foreign store entry" in w and grade.name in w for w in warned) == 1
    for p in (a, b, grade):
        assert (store / (p.name + ".damaged")).exists()
        entry = json.loads(p.read_text())  # recomputed and written whole under its own key
        assert entry["key"] == p.stem
