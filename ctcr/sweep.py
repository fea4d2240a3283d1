"""The line-by-line sweep behind :func:`ctcr.dominant.dominant_map`, as an object with named state.

(About 450 lines, above the ~400 of the other modules: every step below reads and updates the
same state arrays of one :class:`DominantSweep`, and splitting the class over modules would
scatter that state; the stateless operations on root sets are already in :mod:`ctcr.rootsets`.)

The scheme (continuation of tracked root sets from line to line, certified computations where
the continuation is not trusted, on a coarse lattice and at dominant-branch switches, repairs
spread by continuation where a miss is found) and its guarantees are described in
:mod:`ctcr.dominant`. Here each step is a method of :class:`DominantSweep`, and the arrays it
updates are its attributes:

``R`` (n1, n2, L)
    tracked upper-half-plane roots per point (NaN: empty slot);
``F`` (n1, n2)
    floor below which every untracked root lies (strict mode);
``isfull``, ``iscert``, ``done``, ``reseeded`` (n1, n2)
    a certified computation was made / the rightmost root is certified / the point has a set /
    the branch order was not continued from the line before;
``dom_idx`` (n1, n2)
    the slot of the dominant root.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (continuity of the rightmost roots in the delays, Newton correction).
N. Olgac, R. Sipahi, IEEE TAC 47(5), 2002 (the exact counts used as a check).
"""

from __future__ import annotations

import numpy as np

from .argument import count_right_of
from .batched import newton_certified
from .collocation import DUPLICATE_TOL
from .errors import ConsistencyError
from .roots import rightmost_roots
from .rootsets import (
    Done,
    certified_batch,
    disagrees,
    dominant_of,
    fold_upper,
    lattice_indices,
    merge_sets,
    n_rhp,
    near_axis,
    rightmost_index,
    saturated,
    verify_batch,
)

__all__ = ["BAND_STEPS", "STAT_NAMES", "DominantSweep"]

# Look-ahead of the competitive band in grid steps: roots move continuously with the delays, so
# a root outside the band cannot reach the dominant one before the band has reached it, unless
# the relative speed grows by this factor within one step (the same allowance as the default
# speed_factor of strict mode).
BAND_STEPS = 4.0

STAT_NAMES = (
    "full",
    "full_lattice",
    "full_verify",
    "full_jump",
    "full_ctcr",
    "full_missed",
    "switches",
    "ctcr_rechecks",
    "missed_roots_found",
    "reseeded",
    "neighbourhood_fixed",
    "certificates",
    "saturated",
    "verified_by_count",
)


class DominantSweep:
    """State and steps of one dominant-root sweep over the grid ``t1 x t2``.

    Parameters
    ----------
    system : DelaySystem with two delays.
    t1, t2 : validated grid axes.
    counts, bnd : exact CTCR counts and boundary flags on the grid.
    track : tracked upper-half-plane roots per point.
    lattice : spacing of the sub-lattice of certified computations (None: about 8 per axis).
    strict, speed_factor, submit : as in :func:`ctcr.dominant.dominant_map`.
    """

    def __init__(self, system, t1, t2, counts, bnd, track, lattice, strict, speed_factor, submit):
        self.system = system
        self.A0, self.mats = system.A0, system.A
        self.t1, self.t2 = t1, t2
        self.counts, self.bnd = counts, bnd
        self.L = L = int(track)
        self.strict, self.speed_factor, self.submitter = strict, speed_factor, submit
        n1, n2 = self.n1, self.n2 = t1.size, t2.size
        S1 = int(lattice) if lattice else max(1, int(np.ceil((n1 - 1) / 8)))
        S2 = int(lattice) if lattice else max(1, int(np.ceil((n2 - 1) / 8)))
        self.lat_row = np.zeros(n1, bool)
        self.lat_row[lattice_indices(n1, S1)] = True
        self.lat_col = np.zeros(n2, bool)
        self.lat_col[lattice_indices(n2, S2)] = True
        self.stats = dict.fromkeys(STAT_NAMES, 0)
        self.notes = []
        # The collocation size for full computations: certified at the far corner (largest
        # delays need the most nodes), then used everywhere; a point whose certificate fails
        # with it is recomputed with automatic growth.
        corner = rightmost_roots(system, (t1[-1], t2[-1]), 2 * L)
        self.N_map = int(corner.N)
        self.tmax = float(max(t1[-1], t2[-1]))
        self.R = np.full((n1, n2, L), np.nan + 0j)
        self.F = np.full((n1, n2), -np.inf)
        self.isfull = np.zeros((n1, n2), bool)
        self.iscert = np.zeros((n1, n2), bool)
        self.done = np.zeros((n1, n2), bool)
        self.reseeded = np.zeros((n1, n2), bool)
        self.dom_idx = np.zeros((n1, n2), int)
        self.pending, self.futures = [], []

    # ------------------------------------------------------------------ certified computations
    def need(self, i, j):
        """Roots a certified computation at (i, j) must certify: the CTCR count and one more
        (so that its cut lies left of the axis), at most the 2 L tracked."""
        return int(min(self.counts[i, j] + 1, 2 * self.L))

    def full(self, i, j, reason, pre=None):
        """Certified upper roots (L of them) and the floor below the untracked ones at (i, j).

        ``pre``: the result of :func:`certified_batch` for this point, if already made. Slots
        that the collocation does not fill (no delay active: a finite spectrum) are empty.
        """
        L = self.L
        self.stats["full"] += 1
        self.stats["full_" + reason] += 1
        if pre is None:
            pre = certified_batch(
                self.system,
                [(self.t1[i], self.t2[j])],
                2 * L,
                self.N_map or 16,
                [self.need(i, j)],
                L,
                self.tmax,
            )[0]
        roots, cut = pre
        up = np.concatenate([roots[:L], np.full(max(0, L - roots.size), np.nan + 0j)])
        if roots.size > L and roots[L].real > cut:
            # the next root is certified too: every untracked root lies below it
            return up, float(0.5 * (roots[L - 1].real + roots[L].real))
        return up, float(cut)

    def certify(self, i, j, up):
        """Count below the tracked set: True when every root right of the line is tracked."""
        self.stats["certificates"] += 1
        lo = float(np.nanmin(up.real))
        sigma = lo - 0.1 * (1.0 + abs(lo))
        k = count_right_of(self.A0, self.mats, np.array([self.t1[i], self.t2[j]]), sigma)
        if k is None:
            return False, sigma
        above = up.real > sigma
        return k == int(np.sum(np.where(up.imag[above] > 0, 2, 1))), sigma

    def ctcr_bad(self, i, j, up):
        """The tracked set disagrees with the CTCR count at a non-boundary point."""
        return (
            not self.bnd[i, j]
            and not near_axis(up[None])[0]
            and bool(disagrees(up[None], self.counts[i, j], self.L)[0])
        )

    def put_full(self, i, j, reason, pre=None):
        """Replace the set at (i, j) by the certified one (checked against CTCR)."""
        up, floor = self.full(i, j, reason, pre)
        self.isfull[i, j] = self.iscert[i, j] = self.done[i, j] = self.reseeded[i, j] = True
        if self.ctcr_bad(i, j, up):
            raise ConsistencyError(
                f"unstable-root count at tau = {[self.t1[i], self.t2[j]]}: "
                f"CTCR gives {self.counts[i, j]}, the certified rightmost "
                f"roots {n_rhp(up)}"
            )
        self.R[i, j], self.F[i, j] = up, floor
        self.dom_idx[i, j] = int(rightmost_index(up))
        return up

    def missed(self, i, j, cont, up):
        """Compare a continued dominant root with the full result at the same point."""
        fd = up[int(rightmost_index(up))]
        tol = DUPLICATE_TOL * (1.0 + abs(fd))
        if cont.real > fd.real + tol:
            raise ConsistencyError(
                f"at tau = {[self.t1[i], self.t2[j]]} a continued root "
                f"{cont!r} lies right of the certified rightmost root {fd!r}"
            )
        return bool(fd.real > cont.real + tol)

    # ------------------------------------------------------------------ continuation
    def newton_valid(self, guess, taus):
        """Newton from ``guess`` (P, L) at ``taus`` (P, 2): roots folded, NaN where not valid."""
        L = self.L
        P = guess.shape[0]
        tt = np.repeat(taus, L, axis=0)
        g = guess.reshape(-1)
        s = np.full(g.size, np.nan + 0j)
        ok = np.zeros(g.size, bool)
        fin = ~np.isnan(g)
        if fin.any():
            # Newton and the residual test in one batch (ctcr.batched)
            s[fin], _, ok[fin] = newton_certified(self.A0, self.mats, tt[fin], g[fin])
        valid = ok.reshape(P, L)
        s = fold_upper(s.reshape(P, L))
        return np.where(valid, s, np.nan + 0j), valid

    def continue_batch(self, guess, prev, taus):
        """Newton from ``guess`` (P, L); flags of points whose continuation is not trusted.

        Only roots in the competitive band are checked for jumps and merges: a root whose gap
        below the dominant root (at the previous point or the new one) is at most BAND_STEPS
        times the distance the two moved in this step (a root that could reach the dominant
        one within a few steps at their present speeds; a root that failed Newton is given the
        largest move of its row), and at most 1 + |s_dom| (the earlier absolute band, which
        still bounds it on coarse grids where roots move far per step). On fine grids the band
        is thus scaled to the plant and to the grid step (on a slow plant the absolute band
        alone covered every tracked root). A far root that jumps or merges is only a weaker
        member of the tracked set, no longer a tracked branch (its slot is emptied or refilled
        at the next re-seed); a far root that fails Newton leaves an empty slot.
        """
        L = self.L
        s, valid = self.newton_valid(guess, taus)
        pd, sd = dominant_of(prev), dominant_of(s)
        with np.errstate(invalid="ignore"):
            rm = np.abs(s - prev)
            rm = np.where(
                np.isnan(rm), np.nanmax(np.where(np.isnan(rm), 0.0, rm), axis=1, keepdims=True), rm
            )
            lead = np.abs(sd - pd)
            lead = np.where(np.isnan(lead), 0.0, lead)[:, None]
            reach = (
                np.minimum(BAND_STEPS * (rm + lead), (1.0 + np.abs(pd))[:, None])
                + DUPLICATE_TOL * (1 + np.abs(pd))[:, None]
            )
            band = (prev.real >= pd.real[:, None] - reach) | (s.real >= sd.real[:, None] - reach)
        band &= ~np.isnan(prev)
        bad = np.any(band & ~valid, axis=1) | np.isnan(sd)
        # two tracked roots on one root, or a jump to another root's basin: Newton's correction
        # from the prediction is large against the distance from the root to its nearest
        # neighbour among the other tracked roots and their conjugates. A root's own conjugate
        # is not such a neighbour (the sets are folded into the upper half-plane, so a jump to
        # it is no jump; for a real root it is the root itself): the one event it stands for, a
        # complex pair splitting into two real roots (or two real roots joining into a pair),
        # changes how many roots the member represents and is flagged as such below.
        with np.errstate(invalid="ignore"):
            nb = np.abs(s[:, :, None] - np.concatenate([s, np.conj(s)], axis=1)[:, None, :])
            nb[:, np.arange(L), np.arange(L)] = np.inf
            nb[:, np.arange(L), L + np.arange(L)] = np.inf
            dup = nb <= DUPLICATE_TOL * (1 + np.abs(s))[:, :, None]
            dup[:, :, L:] = False
            merge = np.any(dup, axis=2)
            spacing = np.where(dup, np.inf, nb).min(axis=2)
            jump = np.abs(s - guess) > 0.25 * spacing
        real_prev = np.abs(prev.imag) <= DUPLICATE_TOL * (1 + np.abs(prev))
        real_new = np.abs(s.imag) <= DUPLICATE_TOL * (1 + np.abs(s))
        split = ~np.isnan(s) & (real_prev != real_new)
        bad |= np.any(band & (merge | jump | split), axis=1)
        # outside the band: a merged copy becomes an empty slot
        later = np.any(dup & np.tril(np.ones((L, 2 * L), bool), -1)[None], axis=2)
        s = np.where(later & ~band, np.nan + 0j, s)
        with np.errstate(invalid="ignore"):
            move = np.nanmax(np.where(np.isnan(s) | np.isnan(prev), 0.0, np.abs(s - prev)), axis=1)
        return s, bad, move

    def spread(self, front, jmax, column_only, improve):
        """Carry improved root sets to neighbouring points by continuation and union.

        ``front``: points whose sets are new. A neighbour (done, not full, line <= jmax) takes
        the union of its set and the continued one; it joins the next front when its set
        changed (``improve`` False: re-seeding) or its dominant root moved right (``improve``
        True: repairing a miss). Returns the points whose dominant root moved right.
        """
        n1, n2 = self.n1, self.n2
        better = []
        for _ in range(4 * (n1 + n2)):
            if not front:
                break
            pairs, seen = [], set()
            for i, j in front:
                nbrs = (
                    ((i - 1, j), (i + 1, j))
                    if column_only
                    else ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
                )
                for a, b in nbrs:
                    if (
                        0 <= a < n1
                        and 0 <= b <= jmax
                        and (a, b) not in seen
                        and self.done[a, b]
                        and not self.isfull[a, b]
                    ):
                        seen.add((a, b))
                        pairs.append((i, j, a, b))
            if not pairs:
                break
            pr = np.array(pairs)
            src = self.R[pr[:, 0], pr[:, 1]]
            taus = np.column_stack([self.t1[pr[:, 2]], self.t2[pr[:, 3]]])
            s, _ = self.newton_valid(src, taus)
            old = self.R[pr[:, 2], pr[:, 3]]
            merged, changed = merge_sets(old, s, self.L)
            od, nd = dominant_of(old), dominant_of(merged)
            with np.errstate(invalid="ignore"):
                up = (nd.real > od.real + DUPLICATE_TOL * (1 + np.abs(nd))) | (
                    np.isnan(od) & ~np.isnan(nd)
                )
            sel = up if improve else changed
            front = []
            for k in np.nonzero(sel)[0]:
                a, b = int(pr[k, 2]), int(pr[k, 3])
                self.R[a, b] = merged[k]
                self.dom_idx[a, b] = int(rightmost_index(merged[k]))
                self.reseeded[a, b] = True
                self.stats["reseeded" if not improve else "neighbourhood_fixed"] += 1
                front.append((a, b))
                if up[k]:
                    better.append((a, b))
        return better

    def repair(self, seeds, jmax):
        """A miss at ``seeds``: repair the neighbourhood, then re-check it against CTCR."""
        if not seeds:
            return
        self.stats["missed_roots_found"] += len(seeds)
        fixed = self.spread(list(seeds), jmax, False, True)
        for a, b in fixed:
            if not self.isfull[a, b] and self.ctcr_bad(a, b, self.R[a, b]):
                self.stats["ctcr_rechecks"] += 1
                cont = self.R[a, b, self.dom_idx[a, b]]
                up = self.put_full(a, b, "ctcr")
                if self.missed(a, b, cont, up):
                    self.repair([(a, b)], jmax)

    # ------------------------------------------------------------------ switch verification
    def submit(self):
        """Send the pending switch points to the verifier (or verify them here)."""
        if not self.pending:
            return
        # the verification certifies the rightmost root only: a count just below the continued
        # dominant root where that suffices, else a certified computation of two roots
        pts = [(self.t1[i], self.t2[j]) for i, j in self.pending]
        sets = [self.R[i, j].copy() for i, j in self.pending]
        args = (verify_batch, self.system, pts, sets, self.N_map or 16, self.tmax)
        fut = self.submitter(*args) if self.submitter is not None else Done(args[0](*args[1:]))
        self.futures.append((list(self.pending), fut))
        self.pending.clear()

    def verify_all(self):
        """(b): a certified computation at every switch point; a miss is repaired."""
        self.submit()
        results = [(idx, f.result()) for idx, f in self.futures]
        for idx, res in results:
            for (i, j), (roots, _cut, by_count) in zip(idx, res):
                if by_count:
                    # the set sent was certified right of the cut: its dominant member is the
                    # rightmost root (the comparison below guards against a later change)
                    self.stats["verified_by_count"] += 1
                else:
                    self.stats["full"] += 1
                    self.stats["full_verify"] += 1
                    self.isfull[i, j] = True
                self.iscert[i, j] = True
                cont = self.R[i, j, self.dom_idx[i, j]]
                if self.missed(i, j, cont, roots):
                    self.isfull[i, j] = False
                    self.put_full(i, j, "missed")
                    self.repair([(i, j)], self.n2 - 1)

    # ------------------------------------------------------------------ one line
    def process(self, j, rows, s, bad, floor, src):
        """Checks (a) and (b) on continued roots ``s`` at points ``rows`` of line j, and the
        lattice points of (c)."""
        L, counts, bnd, stats = self.L, self.counts, self.bnd, self.stats
        # points whose certified set was made before the continuation reached them (the
        # lattice points of the first line, where its chains start): only compared below
        seeded = self.isfull[rows, j]
        kept = [a[rows[seeded], j].copy() for a in (self.R, self.F, self.dom_idx)]
        d = rightmost_index(s)
        self.R[rows, j], self.F[rows, j], self.dom_idx[rows, j] = s, floor, d
        self.done[rows, j] = True
        ok = ~bad
        reason = np.full(rows.size, "", dtype=object)
        reason[bad] = "jump"
        switch = ok & (src >= 0) & (d != src)
        stats["switches"] += int(np.sum(switch))
        reason[switch] = "switch"
        mism = ok & ~switch & ~bnd[rows, j] & ~near_axis(s) & disagrees(s, counts[rows, j], L)
        stats["ctcr_rechecks"] += int(np.sum(mism))
        reason[mism] = "ctcr"
        # saturated: more unstable roots than tracked, so an untracked one may be rightmost;
        # verified like a switch
        sat = ok & (reason == "") & ~bnd[rows, j] & saturated(s, L) & (counts[rows, j] > n_rhp(s))
        stats["saturated"] += int(np.sum(sat))
        reason[sat] = "verify"
        if self.strict:
            with np.errstate(invalid="ignore"):
                hit = ok & (reason == "") & (floor >= np.nanmin(s.real, axis=1))
            for k in np.nonzero(hit)[0]:
                good, sigma = self.certify(rows[k], j, s[k])
                if good:
                    self.iscert[rows[k], j] = True
                    self.F[rows[k], j] = sigma
                else:
                    reason[k] = "missed"
        if self.lat_col[j]:
            reason[self.lat_row[rows] & np.isin(reason, ["", "switch", "verify"])] = "lattice"
        # switches are verified later, in batches (and on the second core): the continued set
        # is kept, and a verification that finds a root right of it repairs the map then
        for k in np.nonzero((reason == "switch") | (reason == "verify"))[0]:
            self.pending.append((int(rows[k]), j))
        if len(self.pending) >= 16:
            self.submit()
        ks = np.nonzero((reason != "") & (reason != "switch") & (reason != "verify") & ~seeded)[0]
        pre = [None] * ks.size
        if ks.size > 1:
            pre = certified_batch(
                self.system,
                [(self.t1[rows[k]], self.t2[j]) for k in ks],
                2 * L,
                self.N_map or 16,
                [self.need(int(rows[k]), j) for k in ks],
                L,
                self.tmax,
            )
        misses = []
        for k, pk in zip(ks, pre):
            i = int(rows[k])
            up = self.put_full(i, j, reason[k], pk)
            if ok[k] and self.missed(i, j, s[k, d[k]], up):
                misses.append((i, j))
        idx = rows[seeded]
        self.R[idx, j], self.F[idx, j], self.dom_idx[idx, j] = kept
        for k in np.nonzero(seeded)[0]:
            i = int(rows[k])
            if ok[k] and self.missed(i, j, s[k, d[k]], self.R[i, j]):
                misses.append((i, j))
        self.repair(misses, j)

    def reseed_line(self, j):
        """(c): carry the lattice full sets of line j along it to every other point."""
        front = [(int(i), j) for i in np.nonzero(self.lat_row & self.isfull[:, j])[0]]
        better = self.spread(front, j, True, False)
        self.repair(better, j)
        for i in np.nonzero(self.reseeded[:, j] & ~self.isfull[:, j])[0]:
            if self.ctcr_bad(i, j, self.R[i, j]):
                self.stats["ctcr_rechecks"] += 1
                cont = self.R[i, j, self.dom_idx[i, j]]
                up = self.put_full(i, j, "ctcr")
                if self.missed(i, j, cont, up):
                    self.repair([(i, j)], j)

    # ------------------------------------------------------------------ the sweep
    def run(self):
        """Sweep every line; returns the dominant root per point (n1, n2) complex."""
        t1, t2, R, F, dom_idx = self.t1, self.t2, self.R, self.F, self.dom_idx
        # first line (tau2 = t2[0]): its lattice points certified in one batch, then one chain
        # of continuation along tau1 from each to the next, the chains advanced together (each
        # step one batch); a chain's last step reaches the next lattice point, where the
        # continued root is compared with the certified one (a miss is repaired)
        lat = np.nonzero(self.lat_row)[0]
        pre = certified_batch(
            self.system,
            [(t1[i], t2[0]) for i in lat],
            2 * self.L,
            self.N_map or 16,
            [self.need(int(i), 0) for i in lat],
            self.L,
            self.tmax,
        )
        for i, p in zip(lat, pre):
            self.put_full(int(i), 0, "lattice", p)
        starts, ends = lat[:-1], lat[1:]
        for step in range(1, int(np.max(ends - starts, initial=0)) + 1):
            rows = (starts + step)[starts + step <= ends]
            g = R[rows - 1, 0]
            taus = np.column_stack([t1[rows], np.full(rows.size, t2[0])])
            s, bad, move = self.continue_batch(g, g, taus)
            self.process(
                0, rows, s, bad, F[rows - 1, 0] + self.speed_factor * move, dom_idx[rows - 1, 0]
            )
        self.reseed_line(0)
        # the other lines, each as one batch from the line before
        rows_all = np.arange(self.n1)
        taus_line = np.column_stack([t1, np.zeros(self.n1)])
        for j in range(1, self.n2):
            prev = R[:, j - 1]
            guess = prev.copy()
            if j >= 2:
                # linear predictor where the previous two points carry the same branches
                same = ~self.reseeded[:, j - 1]
                guess[same] = 2 * prev[same] - R[same, j - 2]
                guess = np.where(np.isnan(guess), prev, guess)
                guess = np.where(guess.imag < 0, guess.real + 0j, guess)
            taus_line[:, 1] = t2[j]
            s, bad, move = self.continue_batch(guess, prev, taus_line)
            self.process(
                j,
                rows_all,
                s,
                bad,
                F[:, j - 1] + self.speed_factor * move,
                dom_idx[:, j - 1].copy(),
            )
            if self.lat_col[j]:
                self.reseed_line(j)
        self.verify_all()
        if self.stats["saturated"]:
            self.notes.append(
                f"{self.stats['saturated']} points have more unstable roots than "
                f"the {2 * self.L} tracked: each was verified by a certified "
                f"computation"
            )
        return np.take_along_axis(R, dom_idx[:, :, None], axis=2)[:, :, 0]
