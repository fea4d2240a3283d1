"""The candidate store proves what it returns: nothing read from it can change a design.

A small design (the maglev's alpha sweep: two delays, three gains, about 5 s) is run once into a
clean store; that store is then copied, its entries forged or damaged, and the design run again
on the copy. Whatever an entry holds, the design must give the clean run's answer (the whole
result as plain data, wall times and the run's computed/reused counts aside: the code is
deterministic and a stored float is read back exactly), with a one-line warning naming the entry
that was set aside. The forged best (valid JSON under its own key, a score of 5 and a stable
area of 5 s^2 in a box of 9e-4 s^2) is refused by the area bound; a subtler forgery inside the
box (a stable area equal to the box's, its score to match) passes every bound and is caught when
the chosen grade is recomputed. Each kind of damage is also read by the store alone (no design:
milliseconds each): an entry above the size cap (a K of 2e6 numbers, a sparse 200 MB file), one
nested 100000 deep, booleans, strings, NaN, infinities and oversized integers for numbers, counts
that are not whole, a list above its bound, special files. A store that cannot be written
(chmod, or ``chattr +i`` for root, whom chmod does not bind) warns and ignores instead of
raising. A hypothesis property test writes random JSON, and random mutations of the real
entries, into the store under the real keys.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from design import Abscissa, Alpha, design
from design.execution import CandidateStore, Executor
from design.execution.store import MAX_ENTRY_BYTES, BadEntry, nesting, parse_entry
from design.grading.grader import GRADES, candidate_key, check_grade, decode_grade
from design.search.spec import parse_design
from problems.load import load_problem
from tests.cluster import timeless
from tests.conftest import ROOT

PROBLEM = ROOT / "problems" / "maglev.toml"
SEARCH = Alpha(alpha_range=(0.7, 1.0), alpha_grid=3, refine=0)


def run(store: Path, warned: list):
    """The small design on ``store``, its warnings appended to ``warned``."""
    with Executor(CandidateStore(store, warn=warned.append), workers=1) as ex:
        return design(load_problem(PROBLEM), SEARCH, executor=ex)


def answer(result) -> dict:
    """What two runs must agree on: the whole result, wall times and counts aside."""
    d = timeless(result.to_dict())
    for k in ("computed", "reused"):
        d.pop(k, None)
    return d


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """(answer, store folder, {label: entry path}) of the design run into an empty store."""
    root = tmp_path_factory.mktemp("clean")
    warned = []
    r = run(root, warned)
    assert not warned and r.best is not None and r.computed == 3
    paths = {}
    for p in root.glob("*.json"):
        paths[json.loads(p.read_text())["result"]["label"]] = p.name
    assert set(paths) == {"alpha=0.7", "alpha=0.85", "alpha=1"}
    assert r.best.label == "alpha=0.7"  # the largest area (a smaller gain, a larger pocket)
    return answer(r), root, paths


@pytest.fixture
def copy_of(clean, tmp_path):
    """A fresh copy of the clean store: (folder, {label: path}, the entries' data)."""
    _, root, names = clean
    store = tmp_path / "store"
    shutil.copytree(root, store)
    paths = {lab: store / n for lab, n in names.items()}
    return store, paths, {lab: json.loads(p.read_text()) for lab, p in paths.items()}


# -- damage of every kind: what the store alone does with it ------------------------------------


def _set(field, value):
    def f(entry):
        entry["result"][field] = value
        return json.dumps(entry).encode()

    return f


def _text(field, literal: str):
    """The entry with ``field`` spelled as the raw JSON text ``literal``."""

    def f(entry):
        entry["result"][field] = "@@"
        return json.dumps(entry).replace('"@@"', literal).encode()

    return f


#: name -> entry -> the bytes written in its place (each refused by the store or the decoder)
DAMAGE = {
    "K of 2e6 numbers": _text("K", "[[" + ", ".join(["0.5"] * 2_000_000) + "]]"),
    "K of 70000 numbers": _text("K", "[[" + ", ".join(["0.5"] * 70_000) + "]]"),
    "booleans for the area": lambda e: _set("pocket_areas", [True])(
        json.loads(_set("stable_area", True)(e))
    ),
    "a boolean for a count": _set("pockets", True),
    "a string for the score": _set("score", "5"),
    "a string for the area": _set("stable_area", "0.0005"),
    "NaN for the area": _text("stable_area", "NaN"),
    "Infinity for the score": _text("score", "Infinity"),
    "a float that overflows": _text("score", "1e999"),
    "an integer of 5000 digits": _text("pockets", "7" * 5000),
    "a count that is not whole": _set("pockets", 1.5),
    "a negative count": _set("pockets", -1),
    "nested 100000 deep": _text("remarks", "[" * 100_000 + "]" * 100_000),
    "a large array": _set("pocket_areas", [0.0] * 200_000),
    "a long remark": _set("remarks", ["x" * 100_000]),
    "an unknown status": _set("status", "splendid"),
    "an unknown field": _set("verified_by", "me"),
    "an area not the sum of its pockets": _set("stable_area", 1e-5),
    "feasible but violating": _set("violations", ["max_re_sdom: -1 > -2"]),
    "a list for the result": lambda e: json.dumps(dict(e, result=[1, 2])).encode(),
    "cut short": lambda e: json.dumps(e).encode()[:100],
    "not UTF-8": lambda e: b'{"format": 1, "key": "\xff\xfe"}',
}


def _sparse(path: Path, entry: dict, size: int):
    """A file of ``size`` bytes that starts as the entry (a remarks list left open) and holds
    no disk blocks beyond the first (a sparse file: nothing is filled)."""
    head = json.dumps(entry)[:-2] + ', "remarks": ["'
    with open(path, "wb") as f:
        f.write(head.encode())
        f.truncate(size)


@pytest.mark.parametrize("kind", list(DAMAGE))
def test_a_damaged_entry_is_refused_by_the_store(kind, copy_of):
    store, paths, data = copy_of
    p = paths["alpha=0.7"]
    p.write_bytes(DAMAGE[kind](copy.deepcopy(data["alpha=0.7"])))
    warned = []
    assert CandidateStore(store, warn=warned.append).get(p.stem, GRADES) is None
    assert len(warned) == 1 and "\n" not in warned[0]
    assert "store entry" in warned[0] and p.name in warned[0] and "set aside" in warned[0]
    assert (store / (p.name + ".damaged")).exists() and not p.exists()


@pytest.mark.parametrize("size", [MAX_ENTRY_BYTES + 1, 200_000_000])
def test_an_entry_above_the_cap_is_set_aside_unread(size, copy_of):
    store, paths, data = copy_of
    p = paths["alpha=0.7"]
    _sparse(p, data["alpha=0.7"], size)
    assert p.stat().st_blocks * 512 < 1 << 20  # sparse: the test fills no disk
    warned = []
    assert CandidateStore(store, warn=warned.append).get(p.stem, GRADES) is None
    assert len(warned) == 1 and f"{size} bytes (at most {MAX_ENTRY_BYTES})" in warned[0]


@pytest.mark.parametrize("special", ["fifo", "link to /dev/zero", "dangling link"])
def test_a_special_file_in_place_of_an_entry_is_set_aside(special, copy_of):
    store, paths, _ = copy_of
    p = paths["alpha=0.7"]
    p.unlink()
    if special == "fifo":
        os.mkfifo(p)
    elif special == "link to /dev/zero":
        p.symlink_to("/dev/zero")
    else:
        p.symlink_to(store / "nowhere.json")
    warned = []
    assert CandidateStore(store, warn=warned.append).get(p.stem, GRADES) is None  # no hang
    assert len(warned) == 1 and p.name in warned[0]
    assert os.path.lexists(store / (p.name + ".damaged"))


def test_nesting_is_measured_without_parsing_and_strings_do_not_count():
    assert nesting(b'{"a": [[1], {"b": "[[[[[["}]}') == 3
    assert nesting(b"[" * 100_000 + b"]" * 100_000) == 100_000
    assert nesting(b'"\\"[[["') == 0  # an escaped quote does not end the string


def test_every_legitimate_entry_reads_back_as_written(copy_of):
    store, paths, data = copy_of
    s = CandidateStore(store)
    for lab, p in paths.items():
        assert parse_entry(p) == data[lab]
        g = s.get(p.stem, GRADES)
        assert GRADES.encode(g) == data[lab]["result"]  # nothing lost, nothing changed
    assert s.served == {p.stem for p in paths.values()}


def _task(problem, data):
    spec = replace(parse_design(problem), search=SEARCH)
    K = data["result"]["K"]
    settings = spec.grading_settings()
    assert candidate_key(problem, K, settings) == data["key"]  # the task of that entry
    return K, settings


def test_what_depends_on_the_problem_is_checked_against_it(copy_of):
    """Entries that are well formed but not the grade of their task: K of another shape or
    other entries, a stable area or a pocket above the box's area, an operating point outside
    the box, poles that are not the loop's, a score its figures do not give."""
    _, _, data = copy_of
    problem = load_problem(PROBLEM)
    entry = data["alpha=1"]
    K, settings = _task(problem, entry)
    assert check_grade(decode_grade(entry["result"]), problem, K, settings) is None
    box = 0.03 * 0.03

    def why(**change):
        r = copy.deepcopy(entry["result"]) | change
        return check_grade(decode_grade(r), problem, K, settings)

    assert "1 x 3" in why(K=[[1.0, 2.0, 2.0]], gain_norm=3.0)
    assert "not the gain of its key" in why(K=[[1.0, 2.0]], gain_norm=5**0.5)
    assert "exceeds the box" in why(stable_area=5.0, pocket_areas=[5.0], score=5.0)
    assert "exceeds the box" in why(
        stable_area=1.2 * box, pocket_areas=[0.6 * box] * 2, pockets=2, score=1.2 * box
    )
    sched = dict(entry["result"]["schedule"], tau=[0.5, 0.001])
    assert "outside the box" in why(schedule=sched)
    poles = [[-1.0, 0.0], [-2.0, 0.0]]
    assert "poles" in why(delay_free_poles=poles)
    assert "score" in why(score=entry["result"]["score"] * 2)
    with pytest.raises(BadEntry, match="unstable_roots_at_origin"):
        decode_grade(dict(entry["result"], unstable_roots_at_origin=1))


# -- the design on a damaged or forged store -----------------------------------------------------


def _forge(entry: dict, area: float) -> dict:
    """The entry with a stable area of ``area`` s^2 in one pocket, its score to match: every
    relation inside the entry holds."""
    r = entry["result"]
    r.update(stable_area=area, pocket_areas=[area], pockets=1, score=area)
    return entry


@pytest.mark.parametrize(
    "area",
    [5.0, pytest.param(0.03 * 0.03, marks=pytest.mark.slow)],
    ids=["5 s^2", "the whole box"],
)
def test_a_forged_best_does_not_become_the_best(area, clean, copy_of):
    """A forged entry under its own key (valid JSON, in the form the store writes): an area of
    5 s^2 in the 9e-4 s^2 box (refused by the area bound), or one equal to the box's, which
    passes every bound and becomes the search's choice until the choice is recomputed."""
    ref, _, _ = clean
    store, paths, data = copy_of
    p = paths["alpha=1"]
    p.write_text(json.dumps(_forge(data["alpha=1"], area)))
    warned = []
    r = run(store, warned)
    assert answer(r) == ref and r.best.label == "alpha=0.7"
    assert len(warned) == 1 and p.name in warned[0] and "set aside" in warned[0]
    assert ("exceeds the box" if area > 1 else "recomputation differs") in warned[0]
    # the forged entry replaced by the recomputed grade: the clean run's, wall time aside
    assert timeless(json.loads(p.read_text())) == timeless(
        json.loads((clean[1] / p.name).read_text())
    )


@pytest.mark.slow
@pytest.mark.parametrize("kinds", [list(DAMAGE)[i : i + 3] for i in range(0, len(DAMAGE), 3)])
def test_the_design_on_damaged_entries_equals_the_clean_run(kinds, clean, copy_of):
    """Three entries damaged at once, each in its own way: each set aside with a warning and
    recomputed, and the design's answer is the clean run's."""
    ref, _, _ = clean
    store, paths, data = copy_of
    for kind, lab in zip(kinds, sorted(paths)):
        paths[lab].write_bytes(DAMAGE[kind](copy.deepcopy(data[lab])))
    warned = []
    r = run(store, warned)
    assert answer(r) == ref
    assert len(warned) == len(kinds)
    for _, lab in zip(kinds, sorted(paths)):
        assert sum(paths[lab].name in w for w in warned) == 1


@pytest.mark.slow
def test_a_sparse_200_mb_entry_in_a_design(clean, copy_of):
    ref, _, _ = clean
    store, paths, data = copy_of
    _sparse(paths["alpha=0.7"], data["alpha=0.7"], 200_000_000)
    warned = []
    assert answer(run(store, warned)) == ref and len(warned) == 1


def _read_only(folder: Path):
    """Make ``folder`` unwritable: chmod for a user, ``chattr +i`` for root (whom chmod does
    not bind); returns the undo, or skips where neither binds."""
    if os.geteuid() != 0:
        os.chmod(folder, 0o555)
        return lambda: os.chmod(folder, 0o755)
    chattr = shutil.which("chattr")
    if (
        chattr is None
        or subprocess.run([chattr, "+i", str(folder)], capture_output=True).returncode
    ):
        pytest.skip("running as root, where chmod does not bind, and chattr +i is not available")
    return lambda: subprocess.run([chattr, "-i", str(folder)], check=True)


def test_a_read_only_store_warns_and_ignores(clean, copy_of):
    """A damaged entry and a forged one in a store that cannot be written: each is ignored with
    a one-line warning (no PermissionError), the results are recomputed and kept in memory, the
    answer is the clean run's and the folder is as it was."""
    ref, _, _ = clean
    store, paths, data = copy_of
    paths["alpha=0.7"].write_bytes(
        DAMAGE["a string for the score"](copy.deepcopy(data["alpha=0.7"]))
    )
    paths["alpha=0.85"].write_text(json.dumps(_forge(data["alpha=0.85"], 0.03 * 0.03)))
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    undo = _read_only(store)
    try:
        warned = []
        r = run(store, warned)
        after = {p.name: p.read_bytes() for p in store.iterdir()}
    finally:
        undo()
    assert answer(r) == ref
    assert after == before
    assert all("\n" not in w for w in warned)
    assert sum(paths["alpha=0.7"].name in w and "ignored" in w for w in warned) == 1
    assert sum(paths["alpha=0.85"].name in w and "ignored" in w for w in warned) == 1
    assert sum("cannot be written" in w for w in warned) == 1


# -- the property: no content of the store changes the recommendation ---------------------------

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20),
    lambda kids: (
        st.lists(kids, max_size=5) | st.dictionaries(st.text(max_size=8), kids, max_size=5)
    ),
    max_leaves=20,
)

FIELDS = [
    "K", "status", "score", "stable_area", "pocket_areas", "pockets", "schedulable",
    "scheduled_re_sdom", "violations", "schedule", "roots", "constraints", "delay_free_poles",
    "gain_norm", "measure_unit", "feasible", "performance", "remarks",
]  # fmt: skip


@st.composite
def damage(draw, entry: dict):
    """Bytes for one entry: random JSON in its place, random JSON as its result, or the real
    entry with a field (or a field of its schedule or roots) replaced by random JSON or
    removed, a top-level number scaled, or any one number or string in it changed (these often
    pass every check of the entry: the recomputation of the chosen grade must catch them)."""
    how = draw(st.sampled_from(["whole", "result", "field", "nested", "scale", "remove", "leaf"]))
    e = copy.deepcopy(entry)
    r = e["result"]
    if how == "leaf":  # one number or string anywhere in the result, changed in kind
        path, value = draw(st.sampled_from(_leaves(r)))
        *up, last = path
        holder = r
        for k in up:
            holder = holder[k]
        if isinstance(value, str):
            holder[last] = draw(st.text(max_size=12))
        else:
            holder[last] = value * draw(st.sampled_from([-1.0, 0.999, 1.001, 3.0]))
        return json.dumps(e).encode()
    if how == "whole":
        return json.dumps(draw(JSON)).encode()
    if how == "result":
        e["result"] = draw(JSON)
    elif how in ("field", "remove", "scale"):
        f = draw(st.sampled_from(FIELDS))
        if how == "remove":
            r.pop(f, None)
        elif how == "scale" and isinstance(r.get(f), (int, float)):
            r[f] = r[f] * draw(st.sampled_from([-1.0, 0.5, 2.0, 1e6]))
        else:
            r[f] = draw(JSON)
    else:
        part = draw(st.sampled_from(["schedule", "roots"]))
        f = draw(st.sampled_from(sorted(r[part])))
        r[part][f] = draw(JSON)
    return json.dumps(e).encode()  # NaN and Infinity written as Python spells them


def _leaves(x, path=()):
    """(path, value) of every number (not a bool) and string in plain data ``x``."""
    if isinstance(x, dict):
        return [leaf for k, v in x.items() for leaf in _leaves(v, (*path, k))]
    if isinstance(x, list):
        return [leaf for i, v in enumerate(x) for leaf in _leaves(v, (*path, i))]
    if isinstance(x, (int, float, str)) and not isinstance(x, bool):
        return [(path, x)]
    return []


@pytest.mark.slow
@settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_no_store_content_changes_the_recommendation(data, clean, tmp_path_factory):
    """Random JSON, or a random mutation of the real entry, under one or more of the real keys:
    the design never crashes and its answer is always the clean run's."""
    ref, root, names = clean
    store = tmp_path_factory.mktemp("prop")
    shutil.rmtree(store)
    shutil.copytree(root, store)
    labels = data.draw(st.sets(st.sampled_from(sorted(names)), min_size=1, max_size=2))
    for lab in sorted(labels):
        p = store / names[lab]
        p.write_bytes(data.draw(damage(json.loads(p.read_text()))))
    warned = []
    r = run(store, warned)
    # the recommendation: the chosen candidate whole and the design's status (a damaged entry
    # of a candidate not chosen may be kept when it is well formed and fits its task, e.g. a
    # remark changed; it is shown as a candidate, never chosen unchecked)
    got = answer(r)
    assert (got["best"], got["status"]) == (ref["best"], ref["status"])
    assert all("\n" not in w for w in warned)


@pytest.mark.slow
def test_a_forged_descent_does_not_choose_the_gain(tmp_path):
    """An abscissa design (two starts) whose losing start's stored descent is forged to a far
    better value (its roots edited to match, so every check of the entry holds): the forged
    start is chosen and its gain graded, whose certified Re s_dom is not the descent's value;
    the descent is set aside and recomputed and the choice made again: the design's answer is
    the clean run's."""
    problem = load_problem(PROBLEM)

    def go(store, warned):
        with Executor(CandidateStore(store, warn=warned.append), workers=1) as ex:
            return design(problem, Abscissa(starts=2, seed=1), executor=ex)

    ref = go(tmp_path / "clean", [])
    other = 1 - ref.search["best_start"]  # the start the clean run did not choose
    store = tmp_path / "store"
    shutil.copytree(tmp_path / "clean", store)
    (forged,) = [
        p
        for p in store.glob("*.json")
        if "rounds" in (e := json.loads(p.read_text()))["result"]
        and e["result"]["start"] == ref.search["starts"][other]["start"]
    ]
    e = json.loads(forged.read_text())
    e["result"]["value"] = -1000.0
    for r in e["result"]["roots"]:
        r["roots"], r["residuals"] = [[-1000.0, 0.0]], [0.0]
    forged.write_text(json.dumps(e))
    warned = []
    again = go(store, warned)
    assert answer(again) == answer(ref)
    assert len(warned) == 1 and forged.name in warned[0]
    assert "is not the certified Re s_dom of its gain" in warned[0]
