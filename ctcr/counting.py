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
from .torus import branch_data, branch_vectors, chord_reference, project_to_curve

__all__ = ["LineCrossings", "Segments", "line_crossings", "segments_of"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Segments:
    """All chords of all delay curves, flattened for vectorised queries."""

    ta: np.ndarray  # (S, 2) start points
    tb: np.ndarray  # (S, 2) end points
    nua: np.ndarray
    nub: np.ndarray
    wa: np.ndarray
    wb: np.ndarray
    jk: np.ndarray  # (S, 2) integer shifts
    mult: np.ndarray  # (S,) roots on the axis along the chord's curve
    fixed: np.ndarray  # (S,) count change decided for the whole curve (NaN: from the tendency)
    undecided: np.ndarray  # (S,) bool: the curve's crossing effect is undecided
    curve: np.ndarray | None = None  # (S,) index of the chord's curve in the list given


def segments_of(curves) -> Segments:
    parts = [[] for _ in range(10)]
    owner = []
    for i, c in enumerate(curves):
        s = len(c.tau) - 1
        if s < 1:
            continue
        parts[0].append(c.tau[:-1])
        parts[1].append(c.tau[1:])
        parts[2].append(c.nu[:-1])
        parts[3].append(c.nu[1:])
        parts[4].append(c.omega[:-1])
        parts[5].append(c.omega[1:])
        parts[6].append(np.tile(np.array(c.jk, float), (s, 1)))
        parts[7].append(np.full(s, float(getattr(c, "mult", 1))))
        parts[8].append(np.full(s, float(getattr(c, "fixed_change", np.nan))))
        parts[9].append(np.full(s, float(getattr(c, "undecided", False))))
        owner.append(np.full(s, i))
    if not parts[0]:
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return Segments(z2, z2, z2, z2, z1, z1, z2, z1, z1, z1.astype(bool), np.zeros(0, int))
    cat = [np.concatenate(p) if p[0].ndim == 1 else np.vstack(p) for p in parts]
    cat[9] = cat[9].astype(bool)
    return Segments(*cat, np.concatenate(owner))


@dataclass(frozen=True)
class LineCrossings:
    """Crossings of the line tau_c = p: positions along the other delay, omega, ds/dtau."""

    position: np.ndarray  # tau_other at each crossing, sorted
    omega: np.ndarray
    ds: np.ndarray  # (C, 2)
    converged: bool
    # (C,) count change crossing in the direction of travel; NaN: undecided
    change: np.ndarray = None


def line_crossings(A0, A, seg: Segments, c: int, p: float, scale: float) -> LineCrossings:
    """Crossings of the curves with the line tau_c = p, Newton-polished.

    A line through a vertex is moved off it by 1e-12 (1 + |p|), three orders below the boundary
    tolerance: then every crossing lies inside exactly one chord, a vertex at the tip of a fold
    (the line touching the polyline) gives no crossing or two, never one, and crossings from
    different chords are never merged.
    """
    o = 1 - c
    ends = np.concatenate([seg.ta[:, c], seg.tb[:, c]])
    for _ in range(8):
        if ends.size == 0 or np.min(np.abs(ends - p)) > 1e-13 * (1 + abs(p)):
            break
        p = p + 1e-12 * (1 + abs(p))
    da = seg.ta[:, c] - p
    db = seg.tb[:, c] - p
    hit = ((da <= 0) & (db > 0)) | ((da > 0) & (db <= 0))
    if not hit.any():
        e = np.zeros(0)
        return LineCrossings(e, e, np.zeros((0, 2), complex), True, e)
    idx = np.nonzero(hit)[0]
    t = (da[idx] / (da[idx] - db[idx]))[:, None]
    nu = seg.nua[idx] + t * (seg.nub[idx] - seg.nua[idx])
    w = seg.wa[idx] + t[:, 0] * (seg.wb[idx] - seg.wa[idx])
    J = seg.jk[idx]
    target = 1j * w
    # the chord's branch, kept by eigenvector continuity (ctcr.torus.BRANCH_WINDOW): a crossing
    # must not be polished onto a close curve of another branch
    va = branch_vectors(A0, A, seg.nua[idx], seg.wa[idx])
    vb = branch_vectors(A0, A, seg.nub[idx], seg.wb[idx])
    ref = chord_reference(va, vb, t[:, 0])
    for _ in range(10):
        lam, a, ref = branch_data(A0, A, nu, target, ref, True)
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
        if np.all(np.abs(F1) <= 1e-13 * scale) and np.all(
            np.abs(F2) <= 1e-13 * (1 + TWO_PI * np.abs(J[:, c]))
        ):
            break
    lam, a = branch_data(A0, A, nu, target, ref)
    bad = ~(
        (np.abs(lam.real) <= 1e-10 * scale)
        & (lam.imag > 0)
        & (np.abs(nu[:, c] + TWO_PI * J[:, c] - p * lam.imag) <= 1e-9 * (1 + np.abs(J[:, c])))
    )
    # Each crossing must stay on its own chord: near a fold of the curve (the line passes close
    # to a turning point) the chords on either side of the tip both cross the line, and Newton
    # from both may converge to the same crossing, losing the other. A result farther from the
    # chord's linear estimate than the chord is long goes to the chord-local bisection.
    w_new = np.where(lam.imag > 0, lam.imag, 1.0)
    pos_new = (nu[:, o] + TWO_PI * J[:, o]) / w_new
    pos_lin = seg.ta[idx, o] + t[:, 0] * (seg.tb[idx, o] - seg.ta[idx, o])
    chord = np.linalg.norm(seg.tb[idx] - seg.ta[idx], axis=1)
    bad |= np.abs(pos_new - pos_lin) > chord
    # Two chords whose polished crossings coincide: at least one went to its neighbour's
    # crossing (the line passes close to a fold's tip); both are redone chord-locally.
    pos_new = np.where(bad, np.nan, pos_new)
    order0 = np.argsort(pos_new)
    same = np.abs(np.diff(pos_new[order0])) <= 1e-11 * (1 + np.abs(pos_new[order0][1:]))
    for i in np.nonzero(same)[0]:
        bad[order0[i]] = bad[order0[i + 1]] = True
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
    # Count change in the direction of travel (increasing tau_o): a conjugate pair per root on
    # the axis, in the direction of the root tendency. Where Re ds/dtau_o vanishes to rounding
    # (the line meets the curve at a point where the root only touches the axis) the sign is
    # not decided: the crossing is marked undecided rather than guessed. 1e-9 relative is three
    # orders above the accuracy of the polished crossing's tendency (~1e-12).
    r = ds[:, o].real
    change = 2.0 * seg.mult[idx] * np.sign(r)
    change[np.abs(r) <= 1e-9 * np.abs(ds).max(axis=1)] = np.nan
    fixed = seg.fixed[idx]
    change = np.where(np.isnan(fixed), change, fixed)
    change[seg.undecided[idx]] = np.nan
    # A vertex within rounding of the line with both neighbours on the other side is the tip of
    # a fold touching the line: the two hits on its chords are an entry and an exit (or no
    # crossing at all), net zero, however the two tendencies come out so close to the tip.
    # 1e-10 (1 + |p|) is ten times below the boundary tolerance.
    pair = (idx[1:] == idx[:-1] + 1) & np.all(seg.tb[idx[:-1]] == seg.ta[idx[1:]], axis=1)
    tip = pair & (np.abs(seg.tb[idx[:-1], c] - p) <= 1e-10 * (1 + abs(p)))
    for i in np.nonzero(tip)[0]:
        change[i] = change[i + 1] = 0.0
    _merge_zigzags(seg, idx, tau[:, o], w, change)
    order = np.argsort(tau[:, o])
    pos, w, ds, change = tau[order, o], w[order], ds[order], change[order]
    return LineCrossings(pos, w, ds, converged, change)


def _merge_zigzags(seg: Segments, idx, pos, w, change) -> None:
    """One true crossing seen through a polyline that doubles back across the line (in place).

    Where continuation left a curve's vertices locally out of order (a chord it could not
    follow, reported in the map's remarks), the polyline crosses the line k > 1 times near a
    point where the curve itself crosses it once; every hit is polished onto the same crossing:
    the same delay point, the same frequency, the same branch, from chords of the same curve.
    They are one event, a root reaching i omega there (two roots at once would be one curve
    carrying multiplicity 2, see :func:`ctcr.degenerate.curve_multiplicity`; hits of two
    distinct curves that polish onto one point are never merged), so counting each would count
    it k times. By the
    parity of the polyline's hits, k odd is one crossing (the chain's ends lie on opposite sides
    of the line) and k even none (the curve touches the line, net zero, as at a fold's tip); the
    kept hit carries the change its root tendency gives. Coincidence is 1e-9 relative in position
    and frequency: three orders above the polished crossings' accuracy (~1e-12), far below the
    spacing of distinct crossings.
    """
    k = len(idx)
    if k < 2:
        return
    J = seg.jk[idx]
    owner = seg.curve[idx] if seg.curve is not None else np.arange(k)
    order = np.lexsort((w, pos))
    used = np.zeros(k, bool)
    for a in range(k):
        i = order[a]
        if used[i] or np.isnan(change[i]):
            continue
        group = [i]
        for b in range(a + 1, k):
            j = order[b]
            if abs(pos[j] - pos[i]) > 1e-9 * (1 + abs(pos[i])):
                break
            if (
                not used[j]
                and abs(w[j] - w[i]) <= 1e-9 * (1 + abs(w[i]))
                and np.all(J[j] == J[i])
                and owner[j] == owner[i]
                and not np.isnan(change[j])
            ):
                group.append(j)
        used[group] = True
        if len(group) > 1:
            # a fold tip's pair inside the group was already set to 0: the kept change is the
            # root tendency of a member that still carries one
            carried = change[group][change[group] != 0]
            keep = carried[0] if len(group) % 2 == 1 and carried.size else 0.0
            change[group] = 0.0
            change[i] = keep


def _bisect(A0, A, seg: Segments, idx, c, p, scale, iters=60):
    """Crossings of tau_c = p on the chords ``idx`` by bisection along the projected chord."""
    J = seg.jk[idx]
    lo_t = np.zeros(len(idx))
    hi_t = np.ones(len(idx))
    sign_lo = np.sign(seg.ta[idx, c] - p)
    va = branch_vectors(A0, A, seg.nua[idx], seg.wa[idx])
    vb = branch_vectors(A0, A, seg.nub[idx], seg.wb[idx])

    def at(t):
        nu = seg.nua[idx] + t[:, None] * (seg.nub[idx] - seg.nua[idx])
        w = seg.wa[idx] + t * (seg.wb[idx] - seg.wa[idx])
        ref = chord_reference(va, vb, t)
        nu, lam, a, _ = project_to_curve(A0, A, nu, 1j * w, scale, ref=ref)
        return nu, lam, a, (nu[:, c] + TWO_PI * J[:, c]) / lam.imag - p

    for _ in range(iters):
        mid = 0.5 * (lo_t + hi_t)
        _, _, _, f = at(mid)
        left = np.sign(f) == sign_lo
        lo_t = np.where(left, mid, lo_t)
        hi_t = np.where(left, hi_t, mid)
    nu, lam, a, _ = at(0.5 * (lo_t + hi_t))
    return nu, lam, a
