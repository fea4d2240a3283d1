"""Seeded random delay systems across structural classes, and an independent reference count.

Used by the quick fuzz test (tests/test_ctcr_fuzz.py) and the campaign benchmark
(tests/benchmarks/bench_ctcr_fuzz.py). Each case is a system, a box and delay points inside it;
the CTCR answer at a point is compared with the certified rightmost roots of
:func:`ctcr.roots.rhp_roots`: Chebyshev collocation of the generator (Breda, Maset & Vermiglio,
SIAM J. Sci. Comput. 2005), Newton polishing on det Delta, and a count of the roots right of a
cut left of the axis by the argument principle, with repeated roots measured by their winding
number. That route shares no code with the curve tracing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctcr.errors import ConsistencyError
from ctcr.roots import rhp_roots
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem

CLASSES = (
    "dense1",
    "dense2",
    "rank_one",
    "companion",
    "commensurate",
    "absent_delay",
    "symmetric",
    "offset_box",
)
# A point whose rightmost root is this close to the axis (relative to 1 + |s|) is skipped as a
# boundary point: the polished roots are accurate to ~1e-12 and the CTCR boundary to ~1e-12 s,
# so a root 1e-6 from the axis is decided by both with six orders to spare, and closer roots
# sit within ~1e-6 / |ds/dtau| of a curve, where a verdict means nothing physically.
NEAR_AXIS = 1e-6


@dataclass(frozen=True)
class Case:
    name: str
    system: DelaySystem
    box: list
    points: np.ndarray


def _stable_shift(rng, A, margin=(0.2, 1.5)):
    return A - (np.max(np.linalg.eigvals(A).real) + rng.uniform(*margin)) * np.eye(len(A))


def _scaled(rng, M, ref):
    return M * rng.uniform(0.5, 2.0) / max(np.linalg.norm(M, 2), 1e-12) * ref


def make_case(kind: str, seed: int, npoints: int = 6) -> Case:
    """One seeded case of class ``kind`` (see :data:`CLASSES`)."""
    rng = np.random.default_rng([seed, CLASSES.index(kind)])
    n = int(rng.integers(2, 7))
    A0 = _stable_shift(rng, rng.normal(size=(n, n)))
    r0 = np.linalg.norm(A0, 2)
    two = True
    if kind == "dense1":
        mats = (_scaled(rng, rng.normal(size=(n, n)), r0),)
        two = False
    elif kind in ("dense2", "offset_box"):
        mats = tuple(_scaled(rng, rng.normal(size=(n, n)), r0) for _ in range(2))
    elif kind == "rank_one":
        mats = tuple(
            _scaled(rng, np.outer(rng.normal(size=n), rng.normal(size=n)), r0) for _ in range(2)
        )
    elif kind == "companion":
        # x^(n) + c_{n-1} x^(n-1) + ... = -k1 . x(t - tau1) - k2 . x(t - tau2)
        roots = -rng.uniform(0.3, 2.0, n)
        c = np.poly(roots)[1:][::-1]
        A0 = np.zeros((n, n))
        A0[:-1, 1:] = np.eye(n - 1)
        A0[-1] = -c
        r0 = np.linalg.norm(A0, 2)
        mats = []
        for _ in range(2):
            M = np.zeros((n, n))
            M[-1] = -rng.normal(size=n) * rng.uniform(0.2, 1.0) * max(abs(c[0]), 0.5)
            mats.append(M)
        mats = tuple(mats)
    elif kind == "commensurate":
        mats = tuple(_scaled(rng, rng.normal(size=(n, n)), r0) for _ in range(2))
    elif kind == "absent_delay":
        k = int(rng.integers(0, 2))
        mats = [None, None]
        mats[k] = _scaled(rng, rng.normal(size=(n, n)), r0)
        mats[1 - k] = np.zeros((n, n))
        mats = tuple(mats)
    elif kind == "symmetric":
        if rng.uniform() < 0.5:
            k1, k2 = rng.uniform(0.3, 1.5, 2)
            S = rng.normal(size=(n, n))
            A0 = -(S @ S.T) / n - rng.uniform(0.0, 0.5) * np.eye(n)
            mats = (-k1 * np.eye(n), -k2 * np.eye(n))
        else:  # block-diagonal copies of one small dense system
            m = max(1, n // 2)
            a0 = _stable_shift(rng, rng.normal(size=(m, m)))
            blocks = [a0] + [
                _scaled(rng, rng.normal(size=(m, m)), np.linalg.norm(a0, 2)) for _ in range(2)
            ]
            Z = np.zeros((m, m))
            A0, M1, M2 = (np.block([[b, Z], [Z, b]]) for b in blocks)
            mats = (M1, M2)
        r0 = max(np.linalg.norm(A0, 2), 0.5)
    else:
        raise ValueError(kind)
    sysm = DelaySystem(A0, mats)
    T = 3.0 / max(r0, 1e-3) * rng.uniform(1.0, 4.0)
    if two:
        if kind == "offset_box":
            lo = rng.uniform(0.5, 2.0, 2) * T
            box = [[float(lo[0]), float(lo[0] + T)], [float(lo[1]), float(lo[1] + T)]]
        else:
            box = [[0.0, T], [0.0, T]]
        lo = np.array([b[0] for b in box])
        hi = np.array([b[1] for b in box])
        pts = rng.uniform(lo, hi, size=(npoints, 2))
        if kind == "commensurate":  # points on tau2 = 2 tau1 and tau2 = tau1
            t = rng.uniform(0.0, T / 2, npoints)
            pts = np.column_stack([t, np.where(np.arange(npoints) % 2, t, 2 * t)])
    else:
        box = [[0.0, 3 * T]]
        pts = rng.uniform(0.0, 3 * T, size=(npoints, 1))
    return Case(f"{kind}-{seed}-n{sysm.n}", sysm, box, pts)


def reference(system: DelaySystem, tau):
    """(count, note): roots with Re s > 0 from the certified rightmost roots, or (None, why)."""
    r = rhp_roots(system, tau)
    if not (r.certified and r.cut < 0):
        return None, f"reference not certified ({r.status})"
    s = r.roots
    if np.any(np.abs(s.real) <= NEAR_AXIS * (1 + np.abs(s))):
        return None, "near boundary"
    return r.unstable_count(), ""


@dataclass
class Tally:
    systems: int = 0
    points: int = 0
    compared: int = 0
    wrong_verdicts: int = 0
    wrong_counts: int = 0
    consistency_errors: int = 0
    inconclusive: int = 0
    boundary: int = 0
    reference_skipped: int = 0
    ill_posed: int = 0

    def line(self) -> str:
        return (
            f"systems {self.systems} (ill-posed, skipped: {self.ill_posed}), points "
            f"{self.points}, compared {self.compared}: wrong verdicts {self.wrong_verdicts}, "
            f"wrong counts {self.wrong_counts}, consistency errors "
            f"{self.consistency_errors}, inconclusive {self.inconclusive}, boundary "
            f"{self.boundary}, reference skipped {self.reference_skipped}"
        )


def run_case(case: Case, tally: Tally, failures: list) -> None:
    """Map the case, answer every point, compare with the reference; update ``tally``."""
    tally.systems += 1
    sysm = case.system
    if np.linalg.svd(sysm.delay_free, compute_uv=False)[-1] <= 1e-12 * max(sysm.scale(), 1):
        tally.ill_posed += 1  # a root at s = 0 for every delay
        return
    try:
        m = stability_map(sysm, case.box)
    except ConsistencyError as e:
        tally.consistency_errors += 1
        tally.points += len(case.points)
        failures.append((case.name, None, f"map: {e}"))
        return
    for tau in case.points:
        tally.points += 1
        try:
            v = m.query(tau)  # one or two delays: ctcr.DelayMap
            n, verdict = v.unstable_roots, v.verdict
        except ConsistencyError as e:
            tally.consistency_errors += 1
            failures.append((case.name, tau.tolist(), f"query: {e}"))
            continue
        if verdict == "boundary":
            tally.boundary += 1
            continue
        if verdict == "inconclusive":
            tally.inconclusive += 1
            continue
        ref, _why = reference(sysm, tau)
        if ref is None:
            tally.reference_skipped += 1
            continue
        tally.compared += 1
        if (ref == 0) != (n == 0):
            tally.wrong_verdicts += 1
            failures.append((case.name, tau.tolist(), f"verdict: ctcr {n}, reference {ref}"))
        elif ref != n:
            tally.wrong_counts += 1
            failures.append((case.name, tau.tolist(), f"count: ctcr {n}, reference {ref}"))
