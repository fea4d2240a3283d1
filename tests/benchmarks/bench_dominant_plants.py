"""Benchmark: the dominant-root map on case II and on plants other than the cart-pendulum.

Run as ``.venv/bin/python tests/benchmarks/bench_dominant_plants.py [--n 200] [--check 40]
[--plants two_mass,quadruple_tank,flexible_joint,mass_chain,case_ii] [--against REV] [--jit]
[--repeat 1] [--profile]``. Not collected by pytest. BLAS is pinned to one thread before numpy
loads (small eigenproblems on a shared 2-core machine).

The plants and their boxes are described in tests/dominant_plants.py (``mass_chain`` has 10
states, the others 4); ``case_ii`` is the paper's cart-pendulum (problems/case_ii) on its box.
Every map is made in a fresh process (``--one``), after the CTCR stability map of its box, and
timed alone: wall time and CPU time (user + system of that process; the switch verifications
run in it too). Prints one row per plant and variant, side by side:

* ``now``: this tree, the numpy kernels (the default: the dense batched Newton below 6 states,
  the low-rank one of ctcr.lowrank from 6 on);
* ``jit`` (``--jit``, numba installed): this tree with ``CTCR_JIT=1`` (the compiled Newton
  kernel; the process compiles or loads it before the timed map);
* ``REV`` (``--against REV``, e.g. the commit before the batched kernels): that commit's ctcr,
  exported with ``git archive`` into a temporary folder and run the same way.

The variants of one plant run one after the other, ``--repeat`` times interleaved (the lowest
CPU time is kept), so that they see the same load; the load average is printed before and
after. Each row gives the share of grid points recomputed in full, the switch points certified
by one count, and the largest difference from per-point certified rightmost roots
(:func:`ctcr.roots.rightmost_roots`) at ``--check`` seeded random points.

Target (issue 21): 200 x 200 in 0.8 s or less on case II and 2 s or less on three other plants
up to 10 states, the largest error against certified per-point roots 1e-12 or less. The machine
is shared: the verdict is printed for wall and for CPU time. ``--profile`` prints a cProfile
summary per plant (this tree, numpy kernels, in this process).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PLANT_NAMES = ("two_mass", "quadruple_tank", "flexible_joint", "mass_chain", "case_ii")
TARGET = {"case_ii": 0.8}  # seconds; every other plant 2 s


def plant(name):
    """(system, box as [[lo, hi], [lo, hi]])."""
    if name == "case_ii":
        from problems.load import load_problem

        prob = load_problem("case_ii")
        return prob.system, [list(map(float, b)) for b in prob.box_list]
    from tests.dominant_plants import BENCH_PLANTS

    sysm, (h1, h2) = BENCH_PLANTS[name]()
    return sysm, [[0.0, h1], [0.0, h2]]


def one(name, n, check, profile=False):
    """Map one plant in this process; a dict of the measurements."""
    import numpy as np

    from ctcr.dominant import dominant_map
    from ctcr.roots import rightmost_roots
    from ctcr.stability_map import stability_map

    if os.environ.get("CTCR_JIT") == "1":
        from ctcr.batched import jit_kernel, newton_certified

        w = time.perf_counter()
        newton_certified(np.eye(1), [np.eye(1)], [[1.0]], [-1.0 + 0j], kernel="jit")
        warm = time.perf_counter() - w
        assert jit_kernel() is not None
    else:
        warm = 0.0
    sysm, box = plant(name)
    t1, t2 = np.linspace(*box[0], n), np.linspace(*box[1], n)
    stab = stability_map(sysm, box)
    c0, w0 = time.process_time(), time.perf_counter()
    if profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        dm = pr.runcall(dominant_map, sysm, t1, t2, stability=stab)
    else:
        dm = dominant_map(sysm, t1, t2, stability=stab)
    wall = time.perf_counter() - w0
    cpu = time.process_time() - c0
    if profile:
        pstats.Stats(pr).sort_stats("tottime").print_stats(20)
    st = dict(dm.stats)
    rng = np.random.default_rng(1)
    worst = 0.0
    for i, j in zip(rng.integers(0, n, check), rng.integers(0, n, check)):
        r = rightmost_roots(sysm, (t1[i], t2[j]), 2)
        assert r.certified
        worst = max(
            worst, abs(dm.real[i, j] - r.roots[0].real), abs(dm.imag[i, j] - abs(r.roots[0].imag))
        )
    return {
        "wall": wall,
        "cpu": cpu,
        "warm": warm,
        "full": st["full"],
        "count": st.get("verified_by_count", 0),
        "err": worst,
        "states": int(sysm.n),
        "reasons": ", ".join(f"{k[5:]} {v}" for k, v in st.items() if k.startswith("full_") and v),
    }


def run_variant(src: Path, name, n, check, jit=False):
    """One map in a fresh process on the ctcr of ``src``."""
    env = dict(os.environ, CTCR_JIT="1" if jit else "0", BENCH_ROOT=str(src))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--one", name]
    cmd += ["--n", str(n), "--check", str(check)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{name} on {src}: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def export(rev: str, into: Path) -> Path:
    """The tree of ``rev`` (ctcr, problems, the benchmark's plants) under ``into``."""
    files = ["ctcr", "problems", "tests/__init__.py", "tests/dominant_plants.py"]
    arch = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, *files], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=arch, check=True)
    plants = into / "tests" / "dominant_plants.py"
    if "BENCH_PLANTS" not in plants.read_text():
        # an older tree: its three plants, and this tree's mass chain
        here = (ROOT / "tests" / "dominant_plants.py").read_text()
        plants.write_text(here)
    return into


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--check", type=int, default=40)
    ap.add_argument("--plants", default=",".join(PLANT_NAMES))
    ap.add_argument("--against", default=None, help="a git revision to run side by side")
    ap.add_argument("--jit", action="store_true", help="also the compiled kernel (numba)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(a.one, a.n, a.check)))
        return 0
    names = [p for p in a.plants.split(",") if p]
    if a.profile:
        for p in names:
            print(p, one(p, a.n, a.check, profile=True))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        variants = [("now", ROOT, False)]
        if a.jit:
            variants.append(("jit", ROOT, True))
        if a.against:
            variants.append((a.against[:10], export(a.against, Path(tmp)), False))
        load0 = os.getloadavg()
        res = {}
        for p in names:
            for _ in range(a.repeat):
                for label, src, jit in variants:
                    r = run_variant(src, p, a.n, a.check, jit)
                    if (p, label) not in res or r["cpu"] < res[p, label]["cpu"]:
                        res[p, label] = r
        load1 = os.getloadavg()
    print(
        f"{'plant':>15} {'n':>3} {'variant':>10} {'grid':^9} {'wall':>8} {'cpu':>8} "
        f"{'x cpu':>6} {'full':>5} {'count':>5} {'max err':>8}  reasons of full"
    )
    ok_wall = ok_cpu = True
    for p in names:
        base = res.get((p, variants[-1][0]))
        for label, _, _ in variants:
            r = res[p, label]
            gain = base["cpu"] / r["cpu"] if base and label != variants[-1][0] else 1.0
            warm = f" (jit load {r['warm']:.2f} s)" if r["warm"] else ""
            print(
                f"{p:>15} {r['states']:>3} {label:>10} {a.n:>3} x {a.n:<3} {r['wall']:6.2f} s "
                f"{r['cpu']:6.2f} s {gain:6.2f} {r['full']:>5} {r['count']:>5} "
                f"{r['err']:8.1e}  {r['reasons']}{warm}"
            )
            if label == "now":
                lim = TARGET.get(p, 2.0)
                ok_wall &= r["wall"] <= lim and r["err"] <= 1e-12
                ok_cpu &= r["cpu"] <= lim and r["err"] <= 1e-12
    print(
        f"load average (1, 5, 15 min) before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} on {os.cpu_count()} cores; "
        f"'x cpu': CPU time of the last variant / this row's; 'full': certified computations; "
        f"'count': switch points certified by one argument-principle count; 'max err': "
        f"max |map - per-point rightmost_roots| over {a.check} random points"
    )
    if a.n == 200:
        print(
            "target (200 x 200: case II <= 0.8 s, the other plants <= 2 s, max err <= 1e-12; "
            f"numpy kernels): {'met' if ok_wall else 'NOT met'} in wall time, "
            f"{'met' if ok_cpu else 'NOT met'} in CPU time, at this load"
        )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.environ.get("BENCH_ROOT", str(ROOT)))
    raise SystemExit(main())
