"""Dominant-root maps: the rightmost characteristic root at every point of a delay grid.

The analogue of the seed paper's Figs. 7 and 8 (Re s_dom over the delay plane). A certified
per-point computation (:func:`ctcr.roots.rightmost_roots`) costs a collocation eigenproblem; here
most points are reached by continuation instead:

* the grid is swept line by line (tau2 = const); every line starts from the roots of the previous
  line (with a linear predictor) and all its points are Newton-polished in one batch
  (:func:`ctcr.roots.newton_roots`), tracking a set of the ``track`` rightmost roots (upper
  half-plane members) from the last full computation;
* roots are continuous in the delays, so a root that becomes rightmost is missed only if an
  untracked root rises above the tracked dominant one. At a full computation every root right of
  a certified cut is tracked; from there a *floor* below which all untracked roots lie is carried
  along, raised at every step by ``speed_factor`` times the largest move of a tracked root. When
  the floor reaches the dominant root, or when the dominant root switches between tracked roots,
  the point is re-certified by an argument-principle count on a line below the tracked set
  (:func:`ctcr.roots.count_right_of`), and a full computation replaces the tracked set if the
  count shows a root that is not tracked;
* the number of tracked roots with Re s > 0 is compared at every point with the exact CTCR count
  (Olgac & Sipahi 2002); a disagreement triggers a full computation, and a disagreement that
  survives it raises :class:`ctcr.errors.ConsistencyError` naming the point;
* a Newton failure, a residual above :data:`ctcr.roots.RESIDUAL_TOL`, two tracked roots merging
  or a root jumping further than a quarter of its distance to its neighbours also trigger a full
  computation.

References
----------
D. Breda, S. Maset, R. Vermiglio, SIAM J. Sci. Comput. 27(2), 2005 (the collocation).
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (continuity of the rightmost roots in the delays, Newton correction).
N. Olgac, R. Sipahi, IEEE TAC 47(5), 2002 (the exact counts used as a check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .counting import line_crossings
from .errors import ConsistencyError, InputError
from .roots import (AXIS_TOL, DUPLICATE_TOL, RESIDUAL_TOL, count_right_of, newton_roots,
                    relative_residuals, rightmost_roots)
from .system import DelaySystem

__all__ = ["DominantMap", "dominant_map", "ctcr_grid_counts"]


@dataclass(frozen=True)
class DominantMap:
    """Re and Im of the rightmost root over the grid ``tau1 x tau2``.

    Attributes
    ----------
    tau1, tau2 : ndarray
        The grid axes; arrays below are indexed [i, j] for (tau1[i], tau2[j]).
    real, imag : ndarray
        Re s_dom and |Im s_dom| (the frequency of the dominant pair).
    unstable_roots : ndarray of int
        The exact CTCR count of roots with Re s > 0.
    boundary : ndarray of bool
        Points that CTCR (or a root within AXIS_TOL of the axis) puts on a stability boundary.
    full : ndarray of bool
        Points where a full certified computation was made.
    certified : ndarray of bool
        Points where an argument-principle count confirmed the tracked set (full points included).
    N : int
        The collocation size of the full computations.
    track : int
        Roots tracked (upper half-plane members).
    stats : tuple of (str, int)
        Counts: full computations, certificates, CTCR mismatches resolved, missed roots found.
    notes : tuple of str
    """

    tau1: np.ndarray
    tau2: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    unstable_roots: np.ndarray
    boundary: np.ndarray
    full: np.ndarray
    certified: np.ndarray
    N: int
    track: int
    stats: tuple
    notes: tuple

    def stat(self, name: str) -> int:
        return dict(self.stats)[name]


def ctcr_grid_counts(stab, tau1, tau2):
    """Exact CTCR counts and boundary flags on a grid, one polished line per tau2 value.

    The same count as ``StabilityMap.count(tau, path=1)`` (along the tau2 axis, then parallel to
    tau1), but with the crossings of each line tau2 = const found once for all its points.
    """
    from .stability_map import BOUNDARY_TOL
    tau1 = np.asarray(tau1, float)
    sysm = stab.system
    sc = sysm.scale()
    counts = np.zeros((tau1.size, len(tau2)), int)
    bnd = np.zeros((tau1.size, len(tau2)), bool)
    tol = BOUNDARY_TOL * np.maximum(1.0, tau1)
    for j, p in enumerate(tau2):
        nu, on = stab.axis[1].unstable_roots(float(p), BOUNDARY_TOL)
        col = np.full(tau1.size, nu, int)
        b = np.zeros(tau1.size, bool)
        b |= on & (np.abs(tau1) <= tol)
        if np.any(tau1 > 0):
            lc = line_crossings(sysm.A0, sysm.A, stab.segments, 1, float(p), sc)
            if not lc.converged:
                raise ConsistencyError(f"crossing polish did not converge on the line tau2 = {p!r}")
            for pos, ds in zip(lc.position, lc.ds):
                near = np.abs(pos - tau1) <= tol
                b |= near
                col += np.where(~near & (pos > 0) & (pos < tau1), int(2 * np.sign(ds[0].real)), 0)
        col[tau1 == 0] = nu
        counts[:, j] = col
        bnd[:, j] = b | stab.zero_root
    return counts, bnd


def _upper(r, L):
    """The first L upper-half-plane roots of a RootsResult and the floor below all untracked."""
    up = r.roots[r.roots.imag >= 0]
    if up.size < L:
        return None, None
    floor = r.cut if up.size == L else 0.5 * (up[L - 1].real + up[L].real)
    return up[:L].copy(), float(floor)


def _n_rhp(up):
    """Roots with Re > 0 represented by upper-half members (a complex one stands for two)."""
    pos = up.real > AXIS_TOL * np.maximum(1.0, np.abs(up))
    return np.sum(np.where(pos, np.where(up.imag > 0, 2, 1), 0), axis=-1)


def _nanargmax(s):
    """Index of the rightmost tracked root per row (NaN entries are absent roots)."""
    re = np.where(np.isnan(s.real), -np.inf, s.real)
    return np.argmax(re, axis=1)


def _near_axis(up):
    return np.any(np.abs(up.real) <= AXIS_TOL * np.maximum(1.0, np.abs(up)), axis=-1)


def dominant_map(system: DelaySystem, tau1, tau2, *, track: int = 4, stability=None,
                 speed_factor: float = 4.0, strict: bool = True) -> DominantMap:
    """The rightmost root at every point of the grid ``tau1 x tau2`` (two delays).

    Parameters
    ----------
    system : DelaySystem with two delays.
    tau1, tau2 : 1-D arrays of non-negative, increasing delays.
    track : int
        Upper-half-plane roots tracked from point to point (default 4, i.e. up to 8 roots).
    stability : StabilityMap, optional
        A CTCR map whose box contains the grid (built over [0, max] if not given).
    speed_factor : float
        The floor of the untracked roots rises per step by this factor times the largest move
        of a tracked root (untracked roots lie further out, where roots move faster: |ds/dtau_k|
        grows like |s|; 4 covers the frequency ratios between the tracked and the next roots of
        the systems tested). Whenever the floor reaches the lowest tracked root, the point is
        re-certified by a count, so tracked and untracked roots never mix unnoticed.

    strict : bool
        Re-certify when the floor reaches the lowest tracked root (default; tracked and
        untracked roots can then never swap unnoticed). With False, only when it reaches the
        dominant root: several times cheaper, and the dominant root is still right unless
        Newton continuation swaps a tracked root for an untracked one that the predictor check
        does not see.

    Returns
    -------
    DominantMap
    """
    if not isinstance(system, DelaySystem) or system.m != 2:
        raise InputError("system", system, "the dominant-root map is for a two-delay DelaySystem")
    t1 = np.asarray(tau1, dtype=float).reshape(-1)
    t2 = np.asarray(tau2, dtype=float).reshape(-1)
    for name, t in (("tau1", t1), ("tau2", t2)):
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) <= 0):
            raise InputError(name, t, "must be finite, non-negative and increasing")
    if isinstance(track, bool) or not isinstance(track, (int, np.integer)) or track < 1:
        raise InputError("track", track, "must be an integer >= 1")
    L = int(track)
    if stability is None:
        from .stability_map import stability_map
        stability = stability_map(system, [[0.0, max(t1[-1], 1e-6)], [0.0, max(t2[-1], 1e-6)]])
    counts, bnd = ctcr_grid_counts(stability, t1, t2)
    A0, mats = system.A0, system.A
    n1, n2 = t1.size, t2.size
    stats = {"full": 0, "certificates": 0, "ctcr_rechecks": 0, "missed_roots_found": 0,
             "switches": 0}
    notes = []

    # The collocation size for full computations: certified at the far corner (largest delays
    # need the most nodes), then used everywhere (each full computation is still certified).
    corner = rightmost_roots(system, (t1[-1], t2[-1]), 2 * L)
    N_map = corner.N

    def full(i, j):
        stats["full"] += 1
        cnt = 2 * L
        while True:
            r = rightmost_roots(system, (t1[i], t2[j]), cnt, N=N_map if N_map else None)
            if not r.certified:
                r = rightmost_roots(system, (t1[i], t2[j]), cnt)
            if not r.certified:
                raise ConsistencyError(f"rightmost roots at tau = {[t1[i], t2[j]]} could not be "
                                       f"certified ({r.status}): {'; '.join(r.notes)}")
            up, floor = _upper(r, L)
            if up is not None:
                return up, floor
            if r.status == "exact":
                # no delay active: the spectrum is finite; absent roots are NaN, so that the
                # next point (where roots come in from -infinity) is computed in full
                up = r.roots[r.roots.imag >= 0]
                return np.concatenate([up, np.full(L - up.size, np.nan + 0j)]), -np.inf
            cnt *= 2

    def certify(i, j, up):
        """Count below the tracked set: True when every root right of the line is tracked."""
        stats["certificates"] += 1
        # below the lowest tracked root, by 10% of its size: the count must then equal the
        # number of tracked roots, and the new floor leaves room before it reaches them again
        lo = float(np.nanmin(up.real))
        sigma = lo - 0.1 * (1.0 + abs(lo))
        taus = np.array([t1[i], t2[j]])
        k = count_right_of(A0, mats, taus, sigma)
        if k is None:
            return False, sigma
        above = up.real > sigma
        return k == int(np.sum(np.where(up.imag[above] > 0, 2, 1))), sigma

    R = np.empty((n1, n2, L), complex)       # tracked upper roots per point
    F = np.empty((n1, n2))                   # floor of the untracked roots
    isfull = np.zeros((n1, n2), bool)
    iscert = np.zeros((n1, n2), bool)
    dom_idx = np.zeros((n1, n2), int)

    def settle(i, j, up, floor, src_dom):
        """Final checks at one point after continuation; may replace ``up`` by a full result."""
        d = int(np.nanargmax(up.real))
        need_cert = False
        if src_dom is not None and d != src_dom:
            stats["switches"] += 1
            need_cert = True
        if floor >= (np.min(up.real) if strict else up[d].real) and not np.isnan(up).any():
            need_cert = True
        if need_cert:
            ok, sigma = certify(i, j, up)
            if ok:
                iscert[i, j] = True
                floor = sigma
            else:
                stats["missed_roots_found"] += 1
                up, floor = full(i, j)
                isfull[i, j] = iscert[i, j] = True
        # With every tracked root in the right half-plane the tracked count saturates at
        # 2 L - 1 or 2 L; a larger CTCR count is then consistent, not a miss.
        def disagrees(up):
            n = _n_rhp(up)
            saturated = bool(np.all(up.real[~np.isnan(up)] > 0)) and n >= 2 * L - 1
            return n != counts[i, j] and not (saturated and counts[i, j] >= n)

        if not bnd[i, j] and not _near_axis(up) and disagrees(up):
            stats["ctcr_rechecks"] += 1
            if not isfull[i, j]:
                up, floor = full(i, j)
                isfull[i, j] = iscert[i, j] = True
            if not _near_axis(up) and disagrees(up):
                raise ConsistencyError(f"unstable-root count at tau = {[t1[i], t2[j]]}: CTCR "
                                       f"gives {counts[i, j]}, the rightmost roots "
                                       f"{_n_rhp(up)}")
        R[i, j], F[i, j] = up, floor
        dom_idx[i, j] = int(np.nanargmax(up.real))

    def continue_batch(guess, prev, taus, predicted=None):
        """Newton from ``guess`` (P, L); flags of points that need a full computation."""
        P = guess.shape[0]
        s, conv = newton_roots(A0, mats, np.repeat(taus, L, axis=0), guess.reshape(-1))
        res = np.full(s.size, np.inf)
        if conv.any():
            res[conv] = relative_residuals(A0, mats, np.repeat(taus, L, axis=0)[conv], s[conv])
        s = s.reshape(P, L)
        # keep the representatives in the closed upper half-plane
        s = np.where(s.imag < 0, np.conj(s), s)
        s = np.where(np.abs(s.imag) <= DUPLICATE_TOL * (1 + np.abs(s)), s.real + 0j, s)
        bad = ~np.all(conv.reshape(P, L) & (res.reshape(P, L) <= RESIDUAL_TOL), axis=1)
        if L > 1:
            eye = np.eye(L, dtype=bool)[None]
            dist = np.where(eye, np.inf, np.abs(s[:, :, None] - s[:, None, :]))
            bad |= np.any(dist <= DUPLICATE_TOL * (1 + np.abs(s))[:, :, None], axis=(1, 2))
            # a root that moved further than a quarter of its distance to the other tracked
            # roots may have jumped to another root's basin
            dp = np.where(eye, np.inf, np.abs(prev[:, :, None] - prev[:, None, :]))
            bad |= np.any(np.abs(s - prev) > 0.25 * dp.min(axis=2), axis=1)
        if predicted is not None:
            # with a linear predictor the correction is second order in the step, a jump to
            # another root is first order: a correction above half the predicted motion is a jump
            mot = np.abs(guess - prev)
            bad |= predicted & np.any(np.abs(s - guess) > 0.5 * mot + 1e-9 * (1 + np.abs(s)),
                                      axis=1)
        move = np.max(np.abs(s - prev), axis=1)
        return s, bad, move

    # first line (tau2 = t2[0]), sequentially along tau1
    up, floor = full(0, 0)
    isfull[0, 0] = iscert[0, 0] = True
    settle(0, 0, up, floor, None)
    for i in range(1, n1):
        g = R[i - 1, 0][None]
        s, bad, move = continue_batch(g, g, np.array([[t1[i], t2[0]]]))
        if bad[0]:
            up, floor = full(i, 0)
            isfull[i, 0] = iscert[i, 0] = True
        else:
            up, floor = s[0], F[i - 1, 0] + speed_factor * move[0]
        settle(i, 0, up, floor, None if isfull[i, 0] else dom_idx[i - 1, 0])
    # the other lines, each as one batch from the line before
    taus_line = np.column_stack([t1, np.zeros(n1)])
    for j in range(1, n2):
        prev = R[:, j - 1]
        guess = prev.copy()
        same = np.zeros(n1, bool)
        if j >= 2:
            # linear predictor where the previous two points track the same roots
            same = ~isfull[:, j - 1]
            guess[same] = 2 * prev[same] - R[same, j - 2]
            guess = np.where(guess.imag < 0, guess.real + 0j, guess)
        taus_line[:, 1] = t2[j]
        s, bad, move = continue_batch(guess, prev, taus_line, same)
        floor = F[:, j - 1] + speed_factor * move
        src = dom_idx[:, j - 1]
        d = _nanargmax(s)
        dre = np.take_along_axis(s, d[:, None], axis=1)[:, 0].real
        lim = np.min(s.real, axis=1) if strict else dre
        slow = (bad | (d != src) | (floor >= lim) |
                np.isnan(s).any(axis=1) |
                (~bnd[:, j] & ~_near_axis(s) & (_n_rhp(s) != counts[:, j])))
        fast = ~slow
        R[fast, j], F[fast, j], dom_idx[fast, j] = s[fast], floor[fast], d[fast]
        for i in np.nonzero(slow)[0]:
            if bad[i]:
                up, fl = full(i, j)
                isfull[i, j] = iscert[i, j] = True
                settle(i, j, up, fl, None)
            else:
                settle(i, j, s[i], floor[i], src[i])
    dom = np.take_along_axis(R, dom_idx[:, :, None], axis=2)[:, :, 0]
    bnd_all = bnd | _near_axis(R)
    for a in (dom.real, dom.imag):
        a.setflags(write=False)
    return DominantMap(t1, t2, np.ascontiguousarray(dom.real), np.abs(dom.imag), counts,
                       bnd_all, isfull, iscert, int(N_map), L, tuple(stats.items()),
                       tuple(notes))
