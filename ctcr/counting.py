"""Counting unstable roots anywhere in the delay plane.

NU(0, 0) is the number of eigenvalues of A0 + A1 + A2 in the open right half-plane. Along a path
from the origin, NU changes by 2 (a conjugate pair) at each crossing of a curve, up or down as the
root tendency says (Olgac & Sipahi, IEEE TAC 2002, section 4). The path used here runs along one
delay axis, where the system has a single delay and the crossings are exact
(:mod:`ctcr.single`), then parallel to the other axis, where the crossings with the offspring
curves are found on their polylines and polished by Newton on

    Re lambda(nu) = 0,   nu_c + 2 pi J_c - p omega(nu) = 0      (the line tau_c = p).

Two such paths (axis 1 first, or axis 2 first) are independent routes to the same count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tendency import root_tendency
from .torus import branch_data, project_to_curve

__all__ = ["Segments", "segments_of", "line_crossings", "LineCrossings"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Segments:
    """All chords of all delay curves, flattened for vectorised queries."""

    ta: np.ndarray    # (S, 2) start points
    tb: np.ndarray    # (S, 2) end points
    nua: np.ndarray
    nub: np.ndarray
    wa: np.ndarray
    wb: np.ndarray
    jk: np.ndarray    # (S, 2) integer shifts


def segments_of(curves) -> Segments:
    parts = [[], [], [], [], [], [], []]
    for c in curves:
        s = len(c.tau) - 1
        if s < 1:
            continue
        parts[0].append(c.tau[:-1]); parts[1].append(c.tau[1:])
        parts[2].append(c.nu[:-1]); parts[3].append(c.nu[1:])
        parts[4].append(c.omega[:-1]); parts[5].append(c.omega[1:])
        parts[6].append(np.tile(np.array(c.jk, float), (s, 1)))
    if not parts[0]:
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return Segments(z2, z2, z2, z2, z1, z1, z2)
    return Segments(*(np.concatenate(p) if p[0].ndim == 1 else np.vstack(p) for p in parts))


@dataclass(frozen=True)
class LineCrossings:
    """Crossings of the line tau_c = p: positions along the other delay, omega, ds/dtau."""

    position: np.ndarray   # tau_other at each crossing, sorted
    omega: np.ndarray
    ds: np.ndarray         # (C, 2)
    converged: bool


def line_crossings(A0, A, seg: Segments, c: int, p: float, scale: float) -> LineCrossings:
    """Crossings of the curves with the line tau_c = p, Newton-polished."""
    o = 1 - c
    da = seg.ta[:, c] - p
    db = seg.tb[:, c] - p
    hit = ((da <= 0) & (db > 0)) | ((da > 0) & (db <= 0))
    if not hit.any():
        e = np.zeros(0)
        return LineCrossings(e, e, np.zeros((0, 2), complex), True)
    idx = np.nonzero(hit)[0]
    t = (da[idx] / (da[idx] - db[idx]))[:, None]
    nu = seg.nua[idx] + t * (seg.nub[idx] - seg.nua[idx])
    w = seg.wa[idx] + t[:, 0] * (seg.wb[idx] - seg.wa[idx])
    J = seg.jk[idx]
    target = 1j * w
    for _ in range(10):
        lam, a = branch_data(A0, A, nu, target)
        F1 = lam.real
        F2 = nu[:, c] + TWO_PI * J[:, c] - p * lam.imag
        j11, j12 = a[:, 0].imag, a[:, 1].imag
        j2 = p * a.real
        j2[:, c] += 1.0
        det = j11 * j2[:, 1] - j12 * j2[:, 0]
        det = np.where(det == 0, 1e-300, det)
        d1 = (-F1 * j2[:, 1] + F2 * j12) / det
        d2 = (-F2 * j11 + F1 * j2[:, 0]) / det
        nu = nu + np.column_stack([d1, d2])
        target = 1j * lam.imag
        if np.all(np.abs(F1) <= 1e-13 * scale) and np.all(np.abs(F2) <= 1e-13 * (1 + TWO_PI * np.abs(J[:, c]))):
            break
    lam, a = branch_data(A0, A, nu, target)
    bad = ~((np.abs(lam.real) <= 1e-10 * scale) & (lam.imag > 0) &
            (np.abs(nu[:, c] + TWO_PI * J[:, c] - p * lam.imag) <= 1e-9 * (1 + np.abs(J[:, c]))))
    if bad.any():
        # Near a turning point of the curve (tangent to the line) Newton may wander: fall back
        # to bisection along the chord, each trial point projected onto the curve.
        b = np.nonzero(bad)[0]
        nb, lb, ab = _bisect(A0, A, seg, idx[b], c, p, scale)
        nu[b], lam[b], a[b] = nb, lb, ab
    w = lam.imag
    converged = bool(np.all(np.abs(lam.real) <= 1e-10 * scale) and np.all(w > 0))
    tau = np.empty((len(idx), 2))
    tau[:, c] = p
    tau[:, o] = (nu[:, o] + TWO_PI * J[:, o]) / w
    ds = root_tendency(tau, w, a)
    order = np.argsort(tau[:, o])
    # The same crossing reached from two chords (a vertex exactly on the line) counts once.
    pos, w, ds = tau[order, o], w[order], ds[order]
    keep = np.ones(len(pos), bool)
    keep[1:] = ~((np.abs(np.diff(pos)) < 1e-11 * (1 + np.abs(pos[1:]))) &
                 (np.abs(np.diff(w)) < 1e-9 * (1 + np.abs(w[1:]))))
    return LineCrossings(pos[keep], w[keep], ds[keep], converged)


def _bisect(A0, A, seg: Segments, idx, c, p, scale, iters=60):
    """Crossings of tau_c = p on the chords ``idx`` by bisection along the projected chord."""
    J = seg.jk[idx]
    lo_t = np.zeros(len(idx))
    hi_t = np.ones(len(idx))
    sign_lo = np.sign(seg.ta[idx, c] - p)

    def at(t):
        nu = seg.nua[idx] + t[:, None] * (seg.nub[idx] - seg.nua[idx])
        w = seg.wa[idx] + t * (seg.wb[idx] - seg.wa[idx])
        nu, lam, a, _ = project_to_curve(A0, A, nu, 1j * w, scale)
        return nu, lam, a, (nu[:, c] + TWO_PI * J[:, c]) / lam.imag - p

    for _ in range(iters):
        mid = 0.5 * (lo_t + hi_t)
        _, _, _, f = at(mid)
        left = np.sign(f) == sign_lo
        lo_t = np.where(left, mid, lo_t)
        hi_t = np.where(left, hi_t, mid)
    nu, lam, a, _ = at(0.5 * (lo_t + hi_t))
    return nu, lam, a
