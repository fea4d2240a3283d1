"""kill -9 at random moments of ``design``: the rerun gives the uninterrupted result, no leftovers.

A copy of problems/paper_alpha.toml with a small alpha grid (4 points, no refinement) keeps one
run to ~10 s. An uninterrupted run gives the reference. Then, for each trial, a design with a
fresh store is started in a new session, its parent process is killed with SIGKILL at a random
moment (seeded), and the same command is run again to the end. Each trial checks:

- the rerun's JSON equals the reference, ignoring timings and the computed/reused counts;
- no temporary file ``.<name>.tmp<pid>.*`` remains in the store or the output folder;
- no process of the killed run's process group survives (pool workers die with their parent).

    python tests/benchmarks/bench_kill_design.py [--runs 24] [--seed 1]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TEMP = re.compile(r"^\..+\.tmp\d+\.")
IGNORED = {"seconds", "computed", "reused"}


def strip(x):
    """The result without timings and store counts."""
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in IGNORED}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def design(problem, store, out, **kw):
    argv = [
        sys.executable,
        "-m",
        "design.cli",
        "design",
        str(problem),
        "--workers",
        "2",
        "--store",
        str(store),
        "--json",
        str(out),
    ]
    return subprocess.Popen(
        argv,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kw,
    )


def group_members(pgid: int) -> list:
    """Live processes (not zombies) whose process group is ``pgid`` (a /proc scan)."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        state, pgrp = fields[0], int(fields[2])
        if pgrp == pgid and state != "Z":
            found.append(int(d))
    return found


def temp_files(*folders) -> list:
    out = []
    for f in folders:
        for dirpath, _, names in os.walk(f):
            out += [os.path.join(dirpath, n) for n in names if TEMP.match(n)]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    src = (ROOT / "problems" / "paper_alpha.toml").read_text()
    small = re.sub(r"alpha_grid = \d+, refine = \d+", "alpha_grid = 4, refine = 0", src)
    assert small != src, "paper_alpha.toml no longer has the expected search line"
    rows, ok_all = [], True
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        prob = tmp / "alpha4.toml"
        prob.write_text(small)
        t0 = time.monotonic()
        p = design(prob, tmp / "ref-store", tmp / "ref.json")
        _, err = p.communicate()
        t_ref = time.monotonic() - t0
        if p.returncode != 0:
            print("reference run failed:", err.strip().splitlines()[-1:])
            return 1
        ref = strip(json.loads((tmp / "ref.json").read_text()))
        print(f"reference run: {t_ref:.1f} s")
        for i in range(a.runs):
            work = tmp / f"trial{i}"
            work.mkdir()
            store, out = work / "store", work / "out" / "d.json"
            out.parent.mkdir()
            # the reference ran alone on a loaded machine; later runs can be faster, so the
            # moments are drawn over the first 70 % of it to kill (nearly) every run mid-way
            at = rng.uniform(0.03, 0.7) * t_ref
            p = design(prob, store, out)
            time.sleep(at)
            finished = p.poll() is not None
            if not finished:
                os.kill(p.pid, signal.SIGKILL)
            p.wait()
            time.sleep(1.0)  # PR_SET_PDEATHSIG: workers get SIGKILL/SIGTERM
            orphans = group_members(p.pid)
            half = out.exists() and not _parses(out)
            stored = len(list(store.glob("*.json"))) if store.exists() else 0
            t1 = time.monotonic()
            q = design(prob, store, out)
            _, err = q.communicate()
            t_rerun = time.monotonic() - t1
            same = q.returncode == 0 and strip(json.loads(out.read_text())) == ref
            left = temp_files(store, out.parent)
            ok = same and not left and not orphans and not half
            ok_all &= ok
            for pid in orphans:  # never leave them running, whatever the verdict
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            rows.append((i, at, finished, stored, t_rerun, same, len(left), len(orphans), ok))
            print(
                f"trial {i:2d}: killed at {at:5.2f} s{' (had finished)' if finished else ''}"
                f", {stored} candidates stored, rerun {t_rerun:5.1f} s, same result {same}, "
                f"temp files {len(left)}, orphans {len(orphans)}"
                f"{'' if ok else '  FAIL ' + (err.strip().splitlines() or [''])[-1]}",
                flush=True,
            )
    print()
    print(
        "| trial | killed at (s) | candidates kept | rerun (s) | same result | temp files | "
        "orphans |"
    )
    print("|---|---|---|---|---|---|---|")
    for i, at, fin, st, tr, same, nl, no, ok in rows:
        print(
            f"| {i} | {at:.2f}{' (done)' if fin else ''} | {st} | {tr:.1f} | "
            f"{'yes' if same else 'NO'} | {nl} | {no} |"
        )
    kills = sum(not r[2] for r in rows)
    print(
        f"\nreference {t_ref:.1f} s; {kills} runs killed mid-way; "
        f"{sum(r[-1] for r in rows)} of {len(rows)} trials pass"
    )
    return 0 if ok_all else 1


def _parses(path) -> bool:
    try:
        json.loads(Path(path).read_text())
        return True
    except (OSError, ValueError):
        return False


if __name__ == "__main__":
    raise SystemExit(main())
