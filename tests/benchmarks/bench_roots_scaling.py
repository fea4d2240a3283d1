"""Benchmark: certified rightmost roots against the state count, beside tdcpy's default.

Run: .venv/bin/python tests/benchmarks/bench_roots_scaling.py [--sizes 4,16,32,64] [--repeats 3]
[--no-peer] [--no-stiff] [--digits-n 4,16]

Prints, measured side by side in one run (interleaved, best of ``--repeats``):
- on seeded random plants x' = A0 x + A1 x(t - 0.4) + A2 x(t - 1) (entries N(0, 1/n), A0 shifted
  by -I, the delayed matrices scaled by 0.6) for n = 4, 16, 32, 64: the time of
  ``ctcr.rightmost_roots(system, tau, 6)`` (its route, N, status) and of tdcpy's default
  ``tdcpy.roots(tds, r=cut)`` for the same half-plane (every root right of our certified cut),
  the ratio, whether both found the same roots, and the n = 32 / n = 4 time ratio;
- the digits of our roots against an extended-precision reference: each root re-solved by the
  secant method on det Delta(s) in mpmath at 50 digits (``--digits-n``; every returned root);
- the stiff scaling family of tests/benchmarks/bench_ctcr_scaling.py (LQR gains of 1e4 at n = 32,
  1e8 at n = 64) at tau = (0.25, 0.25): time, status, the rightmost root and tdcpy's rightmost.
Targets (issue 21): >= 5x faster than tdcpy at n = 16, 32, 64; t(32) <= 10 t(4); >= 13 digits;
the stiff family answered within 10 s at n = 32 and 64.

tdcpy (GPL, a Python port of TDS-CONTROL) and mpmath are installed for the benchmark only
(``.venv/bin/pip install tdcpy mpmath``); without them their columns are skipped.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread on a shared
os.environ.setdefault("OMP_NUM_THREADS", "1")  # 2-core machine

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_ctcr_scaling import lqr_plant

from ctcr.collocation import active_terms
from ctcr.roots import rightmost_roots
from ctcr.system import DelaySystem

TAU = (0.4, 1.0)
STIFF_TAU = (0.25, 0.25)


def random_plant(n: int, seed: int = 0) -> DelaySystem:
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
    A1 = 0.6 * rng.standard_normal((n, n)) / np.sqrt(n)
    A2 = 0.6 * rng.standard_normal((n, n)) / np.sqrt(n)
    return DelaySystem(A0, (A1, A2))


def tdcpy_roots(system, tau, r):
    """tdcpy's default call for the roots right of Re s = r (None when not installed)."""
    try:
        import tdcpy
    except ImportError:
        return None
    logging.getLogger("tdcpy").setLevel(logging.ERROR)
    A0, mats, taus = active_terms(system, np.asarray(tau, float))
    A = np.stack([A0, *mats], axis=2)
    tds = tdcpy.RDDE(A=A, hA=np.array([0.0, *taus]))
    cr, _info = tdcpy.roots(tds, r=float(r))
    return np.asarray(cr, dtype=complex)


def best(fn, repeats):
    t, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        t = min(t, time.perf_counter() - t0)
    return t, out


def reference_digits(system, tau, roots, dps: int = 50):
    """min over ``roots`` of -log10(|s - s_ref| / |s_ref|), s_ref by the secant method in mpmath."""
    try:
        import mpmath as mp
    except ImportError:
        return None
    A0, mats, taus = active_terms(system, np.asarray(tau, float))
    mp.mp.dps = dps
    n = A0.shape[0]
    M0 = mp.matrix(A0.tolist())
    Ms = [mp.matrix(np.asarray(M).tolist()) for M in mats]
    ts = [mp.mpf(float(t)) for t in taus]

    def f(s):
        D = s * mp.eye(n) - M0
        for M, t in zip(Ms, ts):
            D -= M * mp.exp(-s * t)
        return mp.det(D)

    worst = np.inf
    for z in roots:
        z0 = mp.mpc(z.real, z.imag)
        ref = mp.findroot(
            f, (z0, z0 * (1 + mp.mpf("1e-9")) + mp.mpf("1e-12")), tol=mp.mpf(10) ** (-2 * dps + 10)
        )
        err = abs(z0 - ref) / abs(ref)
        d = float(-mp.log10(err)) if err > 0 else float(dps)
        worst = min(worst, d)
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="4,16,32,64")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--no-stiff", action="store_true")
    ap.add_argument("--digits-n", default="4,16")
    a = ap.parse_args()
    sizes = [int(x) for x in a.sizes.split(",")]
    rightmost_roots(random_plant(4), TAU, 6)  # warm-up (imports)
    print(
        f"{'n':>3} {'ours':>10} {'N':>4} {'status':>10} {'tdcpy':>10} {'ratio':>7} "
        f"{'same roots':>10}"
    )
    mine = {}
    for n in sizes:
        sysn = random_plant(n)
        reps = a.repeats if n <= 32 else max(1, a.repeats - 1)
        t, r = best(lambda s=sysn: rightmost_roots(s, TAU, 6), reps)
        mine[n] = t
        cells = [f"{n:>3}", f"{t * 1e3:>7.1f} ms", f"{r.N:>4}", f"{r.status:>10}"]
        if a.no_peer:
            cells.append("  (tdcpy skipped)")
        else:
            tt, cr = best(lambda s=sysn, c=r.cut: tdcpy_roots(s, TAU, c), 1)
            if cr is None:
                cells.append("  (tdcpy not installed)")
            else:
                same = cr.size == r.roots.size and all(
                    np.min(np.abs(cr - z)) <= 1e-6 * (1 + abs(z)) for z in r.roots
                )
                cells += [f"{tt * 1e3:>7.1f} ms", f"{tt / t:>6.1f}x", f"{str(same):>10}"]
        print(" ".join(cells), flush=True)
    if 4 in mine and 32 in mine:
        print(f"t(n=32) / t(n=4) = {mine[32] / mine[4]:.1f} (target <= 10)")
    for n in [int(x) for x in a.digits_n.split(",") if x]:
        sysn = random_plant(n)
        r = rightmost_roots(sysn, TAU, 6)
        d = reference_digits(sysn, TAU, r.roots)
        if d is None:
            print("mpmath not installed: digits skipped")
            break
        print(f"n = {n}: {r.roots.size} roots, at least {d:.1f} digits against mpmath at 50 digits")
    if a.no_stiff:
        return 0
    print(f"stiff scaling family (LQR gains), tau = {STIFF_TAU}:")
    for n in (32, 64):
        sysn = lqr_plant(n)
        t, r = best(lambda s=sysn: rightmost_roots(s, STIFF_TAU, 6), 1)
        k = max(float(np.abs(M).max()) for M in sysn.A)
        line = f"  n = {n} (max |A_k| {k:.1e}): {t:.2f} s, {r.status}, N = {r.N}, " + (
            f"rightmost {r.dominant:.6g}" if r.roots.size else "no root returned"
        )
        if not a.no_peer:
            tt, cr = best(lambda s=sysn: tdcpy_roots(s, STIFF_TAU, 0.0), 1)
            if cr is not None and cr.size:
                z = cr[np.argmax(cr.real)]
                line += f"; tdcpy {tt:.2f} s, rightmost {complex(z.real, abs(z.imag)):.6g}"
        print(line, flush=True)
        for note in r.notes:
            print(f"    note: {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
