"""Benchmark: the exact CTCR map of case II against a brute-force spectral grid.

Run: .venv/bin/python tests/benchmarks/bench_ctcr.py

Prints, measured side by side in one run:
- the wall time of the exact map over the paper's box (best and median of repeated runs),
- the accuracy of its boundary points, checked by an independent route (a Newton correction on
  det(Delta(i omega, tau)) in (omega, tau2) at every vertex, which uses no eigen-branch machinery),
- the cost per point of a brute-force spectral count (Chebyshev collocation, Breda et al. 2005)
  and the projected cost of a grid that locates the boundary to 1e-3 s, and the ratio.
Targets (issue 2): map <= 0.25 s, boundary <= 1e-9 s, >= 100 x cheaper than the grid.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from ctcr.spectral import generator_eigenvalues
from ctcr.stability_map import stability_map
from problems.load import load_problem


def boundary_error(system, curves):
    """max distance of a vertex to the curve: one Newton step on det(Delta) = 0 per vertex.

    The step is taken in (omega, tau2) with tau1 fixed and in (omega, tau1) with tau2 fixed, and
    the smaller delay step counts: at a turning point of the curve (tangent parallel to one
    axis) the step along that axis is singular, while the distance to the curve is at most the
    step along the other.
    """
    worst = 0.0
    A0, (A1, A2) = system.A0, system.A
    n = system.n
    for c in curves:
        for (t1, t2), w in zip(c.tau, c.omega):
            s = 1j * w
            e1, e2 = np.exp(-s * t1), np.exp(-s * t2)
            D = s * np.eye(n) - A0 - A1 * e1 - A2 * e2
            f = np.linalg.det(D)
            try:
                Dinv = np.linalg.inv(D)
            except np.linalg.LinAlgError:
                continue  # Delta singular to working precision: the vertex is on the curve
            dD_dw = 1j * (np.eye(n) + t1 * A1 * e1 + t2 * A2 * e2)
            fw = f * np.trace(Dinv @ dD_dw)
            best = np.inf
            for dD_dt in (s * A2 * e2, s * A1 * e1):
                ft = f * np.trace(Dinv @ dD_dt)
                Jm = np.array([[fw.real, ft.real], [fw.imag, ft.imag]])
                try:
                    step = np.linalg.solve(Jm, [-f.real, -f.imag])
                except np.linalg.LinAlgError:
                    continue
                best = min(best, abs(step[1]))
            if np.isfinite(best):
                worst = max(worst, best)
    return worst


def main():
    prob = load_problem("case_ii")
    box = prob.box_list
    stability_map(prob.system, box)  # warm-up (imports, caches)
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        m = stability_map(prob.system, box)
        times.append(time.perf_counter() - t0)
    t_map = min(times)
    err = boundary_error(prob.system, m.curves)
    # Brute force: spectral count per point, N chosen so the count has converged at the box
    # corner (largest delays), checked against 2N.
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0, 0.3, 40), rng.uniform(0, 1.5, 40)])
    N = 24
    while True:
        ok = all(
            np.sum(generator_eigenvalues(prob.system.A0, prob.system.A, p, N).real > 0)
            == np.sum(generator_eigenvalues(prob.system.A0, prob.system.A, p, 2 * N).real > 0)
            for p in pts[:10]
        )
        if ok:
            break
        N *= 2
    t0 = time.perf_counter()
    for p in pts:
        lam = generator_eigenvalues(prob.system.A0, prob.system.A, p, N)
        int(np.sum(lam.real > 0))
    per_point = (time.perf_counter() - t0) / len(pts)
    grid_points = (round(0.3 / 1e-3) + 1) * (round(1.5 / 1e-3) + 1)
    t_grid = per_point * grid_points
    ratio = t_grid / t_map
    print(
        f"exact CTCR map, case II, box {box}: best {t_map * 1e3:.1f} ms, "
        f"median {statistics.median(times) * 1e3:.1f} ms over {len(times)} runs"
    )
    print(
        f"  {len(m.pockets)} pockets, stable area {m.stable_area:.6f} s^2, "
        f"{sum(len(c.tau) for c in m.curves)} boundary points, kernel grid {m.kernel_grid}"
    )
    print(f"  boundary accuracy (independent Newton check): max |d tau| = {err:.2e} s")
    print(
        f"brute-force spectral count: N = {N}, {per_point * 1e3:.2f} ms per point; a grid "
        f"locating the boundary to 1e-3 s has {grid_points} points = {t_grid:.0f} s"
    )
    print(f"ratio brute-force grid / exact map = {ratio:.0f}")
    ok = t_map <= 0.25 and err <= 1e-9 and ratio >= 100
    print(
        f"targets (map <= 0.25 s, boundary <= 1e-9 s, ratio >= 100): {'met' if ok else 'NOT met'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
