"""Benchmark: dominant-root map vs per-point computation; Pade (python-control) and qpmr peers.

Run as ``.venv/bin/python tests/benchmarks/bench_roots.py [--n 200] [--check 300] [--strict]
[--workers 0] [--cases case_ii,case_i] [--no-peers]``: the 200 x 200 maps of case II (the issue's
5 s target) and case I, timed against per-point certified computations. Not collected
by pytest. BLAS is pinned to one thread (before numpy loads): on a 2-core machine shared with
other work, multi-threaded OpenBLAS makes small eigenproblems 10x slower at random.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from ctcr.dominant import dominant_map  # noqa: E402
from ctcr.roots import rightmost_roots  # noqa: E402
from ctcr.stability_map import stability_map  # noqa: E402
from design.execution.background import background  # noqa: E402
from problems.load import load_problem  # noqa: E402


def bench_map(case: str, n: int, check: int, strict: bool, workers):
    prob = load_problem(case)
    sysm = prob.system
    (lo1, lo2), (hi1, hi2) = prob.box
    t1 = np.linspace(lo1, hi1, n)
    t2 = np.linspace(lo2, hi2, n)
    stab = stability_map(sysm, prob.box_list)
    t0 = time.perf_counter()
    with background(None if workers is None else bool(workers)) as submit:
        dm = dominant_map(sysm, t1, t2, stability=stab, strict=strict, submit=submit)
    t_map = time.perf_counter() - t0
    rng = np.random.default_rng(2024)
    ii, jj = rng.integers(0, n, check), rng.integers(0, n, check)
    t0 = time.perf_counter()
    err = 0.0
    worst = None
    for i, j in zip(ii, jj):
        r = rightmost_roots(sysm, (t1[i], t2[j]), 2)
        e = max(abs(r.roots[0].real - dm.real[i, j]), abs(abs(r.roots[0].imag) - dm.imag[i, j]))
        if e > err:
            err, worst = e, (float(t1[i]), float(t2[j]))
    t_pt = (time.perf_counter() - t0) / max(check, 1)
    print(f"{case} dominant map {n}x{n} (strict={strict}): {t_map:.2f} s; stats {dict(dm.stats)}")
    print(
        f"  per-point certified computation: {t_pt * 1e3:.2f} ms/point -> {n * n} points "
        f"~ {t_pt * n * n:.1f} s; ratio per-point / map = {t_pt * n * n / t_map:.1f}"
    )
    print(f"  max |map - per-point| over {check} random grid points: {err:.2e} (at {worst})")
    for note in dm.notes:
        print(f"  note: {note}")


def pade_rightmost(sysm, tau, order):
    """What a python-control user does: replace each delay by a Pade approximant, take poles."""
    import control

    n = sysm.n
    # closed loop: x' = A0 x + sum_k A_k (delayed x); each delayed channel through pade(tau_k)
    blocks = []
    for Ak, tk in zip(sysm.A, tau):
        num, den = control.pade(tk, order)
        d = control.ss(control.tf(num, den))
        blocks.append((Ak, d))
    # assemble: state [x, z_1 (n copies of pade_1), z_2 ...]
    dims = [n] + [n * b[1].nstates for b in blocks]
    N = sum(dims)
    M = np.zeros((N, N))
    M[:n, :n] = sysm.A0
    off = n
    for Ak, d in blocks:
        q = d.nstates
        Ad, Bd, Cd, Dd = (np.asarray(x) for x in (d.A, d.B, d.C, d.D))
        Ib = np.eye(n)
        sl = slice(off, off + n * q)
        M[sl, sl] = np.kron(Ib, Ad)
        M[sl, :n] = np.kron(Ib, Bd)
        M[:n, sl] += Ak @ np.kron(Ib, Cd)
        M[:n, :n] += Ak * Dd[0, 0]
        off += n * q
    ev = np.linalg.eigvals(M)
    return ev[np.argmax(ev.real)]


def bench_peers():
    for case in ("case_i", "case_ii"):
        prob = load_problem(case)
        sysm = prob.system
        print(f"\n{case}: rightmost root at the paper's points")
        for name, tau in prob.points.items():
            t0 = time.perf_counter()
            r = rightmost_roots(sysm, tau, 2)
            t_me = time.perf_counter() - t0
            ref = r.roots[0]
            line = f"  {name} {tau}: ctcr.roots {ref.real:+.10f}{ref.imag:+.10f}i ({r.status}, "
            line += f"{t_me * 1e3:.1f} ms)"
            print(line)
            try:
                import control  # noqa: F401

                errs = []
                for order in range(1, 11):
                    t0 = time.perf_counter()
                    z = pade_rightmost(sysm, tau, order)
                    dt = time.perf_counter() - t0
                    z = complex(z.real, abs(z.imag))
                    errs.append(f"{order}:{abs(z - ref):.1e}/{dt * 1e3:.1f}ms")
                print("    pade order:error/time " + " ".join(errs))
            except ImportError:
                print("    python-control not installed: Pade comparison skipped")
            q = qpmr_rightmost(sysm, tau, ref)
            print("    " + q)


def qpmr_rightmost(sysm, tau, ref):
    try:
        import qpmr
    except ImportError:
        return "qpmr not installed (pip install qpmr): skipped"
    if sysm.m != 2 or any(np.linalg.matrix_rank(A) > 1 for A in sysm.A):
        return "qpmr: quasi-polynomial expansion here needs rank-one delay matrices"
    # det(sI - A0 - z1 A1 - z2 A2) is affine in z1 and in z2 (rank-one A_k): four terms
    A0, (A1, A2) = sysm.A0, sysm.A
    p00 = np.poly(A0)
    p10 = np.poly(A0 + A1) - p00
    p01 = np.poly(A0 + A2) - p00
    p11 = np.poly(A0 + A1 + A2) - p00 - p10 - p01
    coefs = np.array([p[::-1].real for p in (p00, p10, p01, p11)])
    delays = np.array([0.0, tau[0], tau[1], tau[0] + tau[1]])
    t0 = time.perf_counter()
    try:
        roots, _info = qpmr.qpmr(coefs, delays, region=[ref.real - 5, ref.real + 5, 0, 50])
    except Exception as exc:  # a peer's failure is reported, not fatal  # noqa: BLE001
        return f"qpmr failed: {type(exc).__name__}: {exc}"
    dt = time.perf_counter() - t0
    if roots is None or len(roots) == 0:
        return f"qpmr: no roots returned ({dt * 1e3:.1f} ms)"
    z = roots[np.argmax(roots.real)]
    z = complex(z.real, abs(z.imag))
    return f"qpmr: {z.real:+.10f}{z.imag:+.10f}i, |diff| {abs(z - ref):.1e} ({dt * 1e3:.1f} ms)"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--check", type=int, default=300)
    ap.add_argument(
        "--strict",
        action="store_true",
        help="strict=True (argument-principle recounts as well; much slower)",
    )
    ap.add_argument(
        "--workers",
        type=int,
        default=None,
        help="0: the switch verifications in this process (default: one background "
        "process, design.execution.background)",
    )
    ap.add_argument("--cases", default="case_ii,case_i", help="comma-separated problems to map")
    ap.add_argument("--no-map", action="store_true")
    ap.add_argument("--no-peers", action="store_true")
    a = ap.parse_args()
    if not a.no_map:
        for case in a.cases.split(","):
            bench_map(case.strip(), a.n, a.check, a.strict, a.workers)
    if not a.no_peers:
        bench_peers()


if __name__ == "__main__":
    main()
