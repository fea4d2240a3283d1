"""The crossings of many parallel lines tau_c = p with the delay curves, polished in one batch.

:func:`ctcr.dominant.ctcr_grid_counts` needs the crossings of every grid line tau2 = p (Olgac &
Sipahi 2002: the count changes by 2 at each). :func:`ctcr.counting.line_crossings` finds those of
one line (the chords it cuts, then Newton on Re lambda(nu) = 0, nu_c + 2 pi J_c - p omega(nu) = 0
from each chord's linear estimate, the branch kept by eigenvector continuity); here the same
Newton runs for the crossings of all lines together (one batched eigenproblem per iteration
instead of one per line and iteration). The common case only is handled: a line with any
crossing that line_crossings would send to its chord-local fallbacks (a polished crossing that
is not a crossing or left its chord, two chords polished onto one point, a fold's tip on the
line, a doubled-back polyline) is reported as None, and the caller computes that line with
line_crossings itself, so that every line gets exactly line_crossings' treatment.
"""

from __future__ import annotations

import numpy as np

from .counting import LineCrossings, Segments
from .tendency import root_tendency
from .torus import branch_data, branch_vectors, chord_reference

__all__ = ["lines_crossings"]

TWO_PI = 2.0 * np.pi


def _nudge(seg: Segments, c: int, ps):
    """Each line moved off the chords' end points as line_crossings moves it (1e-12 (1 + |p|)
    at a time, at most 8 times)."""
    ends = np.concatenate([seg.ta[:, c], seg.tb[:, c]])
    ps = np.array(ps, dtype=float)
    if ends.size == 0:
        return ps
    for _ in range(8):
        near = np.abs(ends[:, None] - ps[None, :]).min(axis=0) <= 1e-13 * (1 + np.abs(ps))
        if not near.any():
            break
        ps = np.where(near, ps + 1e-12 * (1 + np.abs(ps)), ps)
    return ps


def lines_crossings(A0, A, seg: Segments, c: int, ps, scale: float):
    """Crossings of the lines tau_c = ps[l]: a list of LineCrossings (or None) per line.

    None marks a line that needs one of line_crossings' fallbacks (see the module docstring);
    every other entry holds what line_crossings gives for that line: positions along the other
    delay (sorted), frequencies, root tendencies and count changes.
    """
    o = 1 - c
    ps = _nudge(seg, c, ps)
    nl = ps.size
    out = [None] * nl
    da = seg.ta[:, c][:, None] - ps[None, :]
    db = seg.tb[:, c][:, None] - ps[None, :]
    hit = ((da <= 0) & (db > 0)) | ((da > 0) & (db <= 0))
    empty = LineCrossings(np.zeros(0), np.zeros(0), np.zeros((0, 2), complex), True, np.zeros(0))
    segs, line = np.nonzero(hit.T)[::-1]  # crossings ordered by line, then by chord
    if segs.size == 0:
        return [empty] * nl
    p = ps[line]
    t = (da[segs, line] / (da[segs, line] - db[segs, line]))[:, None]
    nu = seg.nua[segs] + t * (seg.nub[segs] - seg.nua[segs])
    w = seg.wa[segs] + t[:, 0] * (seg.wb[segs] - seg.wa[segs])
    J = seg.jk[segs]
    target = 1j * w
    va = branch_vectors(A0, A, seg.nua[segs], seg.wa[segs])
    vb = branch_vectors(A0, A, seg.nub[segs], seg.wb[segs])
    ref = chord_reference(va, vb, t[:, 0])
    for _ in range(10):
        lam, a, ref = branch_data(A0, A, nu, target, ref, True)
        F1 = lam.real
        F2 = nu[:, c] + TWO_PI * J[:, c] - p * lam.imag
        j11, j12 = a[:, 0].imag, a[:, 1].imag
        j2 = p[:, None] * a.real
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
    w_new = np.where(lam.imag > 0, lam.imag, 1.0)
    pos = (nu[:, o] + TWO_PI * J[:, o]) / w_new
    pos_lin = seg.ta[segs, o] + t[:, 0] * (seg.tb[segs, o] - seg.ta[segs, o])
    chord = np.linalg.norm(seg.tb[segs] - seg.ta[segs], axis=1)
    bad |= np.abs(pos - pos_lin) > chord
    # lines with a crossing for the fallbacks: bad ones; two crossings of the line within 2e-9
    # of each other in position (line_crossings' coincidence test is 1e-11, its zigzag merge
    # 1e-9: both only act below this); a fold's tip on the line (consecutive chords of one
    # polyline meeting within 1e-10 of it)
    irregular = np.zeros(nl, bool)
    irregular[line[bad]] = True
    order = np.lexsort((pos, line))
    lo, po = line[order], pos[order]
    close = (lo[1:] == lo[:-1]) & (np.abs(np.diff(po)) <= 2e-9 * (1 + np.abs(po[1:])))
    irregular[lo[1:][close]] = True
    pair = (line[1:] == line[:-1]) & (segs[1:] == segs[:-1] + 1)
    pair &= np.all(seg.tb[segs[:-1]] == seg.ta[segs[1:]], axis=1)
    tip = pair & (np.abs(seg.tb[segs[:-1], c] - p[:-1]) <= 1e-10 * (1 + np.abs(p[:-1])))
    irregular[line[:-1][tip]] = True
    tau = np.empty((segs.size, 2))
    tau[:, c] = p
    tau[:, o] = pos
    wl = lam.imag
    ds = root_tendency(tau, wl, a)
    r = ds[:, o].real
    change = 2.0 * seg.mult[segs] * np.sign(r)
    change[np.abs(r) <= 1e-9 * np.abs(ds).max(axis=1)] = np.nan
    change = np.where(np.isnan(seg.fixed[segs]), change, seg.fixed[segs])
    change[seg.undecided[segs]] = np.nan
    bounds = np.searchsorted(line, np.arange(nl + 1))
    for ell in range(nl):
        a0, a1 = bounds[ell], bounds[ell + 1]
        if a0 == a1:
            out[ell] = empty
        elif not irregular[ell]:
            k = a0 + np.argsort(pos[a0:a1])
            out[ell] = LineCrossings(pos[k], wl[k], ds[k], True, change[k])
    return out
