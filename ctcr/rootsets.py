"""Operations on tracked root sets of the dominant-root sweep, and batched certified computations.

A tracked set is an array of ``L`` upper-half-plane characteristic roots per grid point (NaN: an
empty slot), every member a Newton-polished root. The functions here are vectorised over points
(the last axis is the set). :func:`certified_batch` makes the certified computation of
:func:`ctcr.roots.rightmost_roots` at many points with the generator matrices, eigenproblems,
Newton iterations and argument-principle counts batched (:mod:`ctcr.batched`), and
:func:`verify_batch` certifies switch points with their counts batched the same way.

References
----------
D. Breda, S. Maset, R. Vermiglio, SIAM J. Sci. Comput. 27(2), 2005 (the collocation).
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (Newton correction, the count right of a line).
"""

from __future__ import annotations

import numpy as np

from .argument import count_samples
from .batched import count_right_of_many, newton_certified
from .collocation import (
    AXIS_TOL,
    DUPLICATE_TOL,
    RESIDUAL_TOL,
    active_terms,
    collocation_candidates,
    cut_below,
    expand_pairs,
    relative_residuals,
    select_rightmost,
    upper_unique,
)
from .errors import ConsistencyError
from .roots import rightmost_roots
from .spectral import generator_matrices
from .system import DelaySystem

__all__ = [
    "Done",
    "certified_batch",
    "disagrees",
    "dominant_of",
    "fold_upper",
    "lattice_indices",
    "merge_sets",
    "n_rhp",
    "near_axis",
    "rightmost_index",
    "saturated",
    "scaled_size",
    "verify_batch",
]


def n_rhp(up):
    """Roots with Re > 0 represented by upper-half members (a complex one stands for two)."""
    pos = up.real > AXIS_TOL * np.maximum(1.0, np.abs(up))
    return np.sum(np.where(pos, np.where(up.imag > 0, 2, 1), 0), axis=-1)


def saturated(up, L):
    """Every tracked root in the right half-plane and 2 L - 1 or more roots represented."""
    valid = ~np.isnan(up)
    return np.all(np.where(valid, up.real > 0, True), axis=-1) & (n_rhp(up) >= 2 * L - 1)


def disagrees(up, cnt, L):
    """The tracked RHP count differs from the CTCR count ``cnt`` (saturation allowed)."""
    n = n_rhp(up)
    return (n != cnt) & ~(saturated(up, L) & (cnt >= n))


def rightmost_index(s):
    """Index of the rightmost tracked root per row (NaN entries are absent roots)."""
    re = np.where(np.isnan(s.real), -np.inf, s.real)
    return np.argmax(re, axis=-1)


def near_axis(up):
    return np.any(np.abs(up.real) <= AXIS_TOL * np.maximum(1.0, np.abs(up)), axis=-1)


def lattice_indices(n, step):
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def fold_upper(s):
    """Representatives in the closed upper half-plane (nearly real roots made real)."""
    s = np.where(s.imag < 0, np.conj(s), s)
    return np.where(np.abs(s.imag) <= DUPLICATE_TOL * (1 + np.abs(s)), s.real + 0j, s)


def merge_sets(old, new, L):
    """Per row, the L rightmost distinct roots of two sets of genuine roots (NaN: no root).

    Returns (merged, changed); unchanged rows keep ``old`` as it is (branch order kept).
    """
    allr = np.concatenate([old, new], axis=1)
    K = allr.shape[1]
    with np.errstate(invalid="ignore"):
        dist = np.abs(allr[:, :, None] - allr[:, None, :])
        close = dist <= DUPLICATE_TOL * (1 + np.abs(allr))[:, :, None]
    earlier = np.tril(np.ones((K, K), bool), -1)[None]
    allr = np.where(np.any(close & earlier, axis=2), np.nan + 0j, allr)
    key = np.where(np.isnan(allr.real), np.inf, -allr.real)
    order = np.argsort(key, axis=1, kind="stable")[:, :L]
    merged = np.take_along_axis(allr, order, axis=1)
    changed = np.any((order >= L) & ~np.isnan(merged), axis=1) | (
        np.isnan(merged).sum(axis=1) != np.isnan(old).sum(axis=1)
    )
    return np.where(changed[:, None], merged, old), changed


def dominant_of(s):
    return np.take_along_axis(s, rightmost_index(s)[:, None], axis=1)[:, 0]


class Done:
    """A finished result with the interface of a future."""

    def __init__(self, value):
        self._value = value

    def result(self):
        return self._value


# A certified computation may choose how deep its cut lies (the roots below it are tracked but
# not certified complete). The count on a deep line costs ~exp(-sigma tau_max) samples (the root
# bound); 8000 initial samples (~20 ms at n = 4) is about the cost of the collocation itself, so
# a deeper cut would make the certificate, not the computation, the price of a point.
SAMPLE_BUDGET = 8000


def _choose_cut(A0, mats, taus, up, ur, count, need):
    """The selection (k upper roots) and cut of a certified computation.

    ``count`` roots (full list) are wanted; at least ``need`` roots and every root found with
    Re s >= 0 and the next one are certified, so that the cut lies left of the axis whenever a
    root left of it was found. Between the two, the largest selection whose count costs at most
    SAMPLE_BUDGET samples is taken.
    """
    n_rhp_up = int(np.sum(up.real >= 0))
    with_next, _ = expand_pairs(up[: n_rhp_up + 1], ur[: n_rhp_up + 1])
    k_min, _ = select_rightmost(up, ur, max(1, need, with_next.size))
    k, nxt = select_rightmost(up, ur, count)
    if k < k_min:
        k = k_min
        nxt = float(up[k].real) if k < up.size else None
    while True:
        cut = cut_below(float(up[k - 1].real), nxt)
        if k <= k_min or count_samples(A0, mats, taus, cut) <= SAMPLE_BUDGET:
            return k, cut
        k -= 1
        while k > k_min and abs(up[k].real - up[k - 1].real) <= DUPLICATE_TOL * (1 + abs(up[k])):
            k -= 1  # a cut cannot split roots of equal real part
        nxt = float(up[k].real)


def _structure(system, tau):
    """The delays active at ``tau`` (non-zero matrix and delay): points with the same ones share
    the matrices of :func:`ctcr.collocation.active_terms` and batch together."""
    return tuple(i for i, (Ak, t) in enumerate(zip(system.A, tau)) if np.any(Ak) and t > 0)


def scaled_size(N: int, tmax: float, tmax_ref: float | None) -> int:
    """The collocation size for a point whose largest delay is ``tmax``, given the size ``N``
    certified at a point with largest delay ``tmax_ref``.

    Chebyshev collocation resolves a root s when N >~ |s| tau_max / 2 (Breda, Maset &
    Vermiglio 2005), so for roots of the same size N scales with tau_max; rounded up to a
    multiple of 4 (points of one line then share sizes and batch their eigenproblems), at least
    16 (where :func:`ctcr.roots.rightmost_roots` starts its growth), at most N. A point whose
    certificate fails at this size is recomputed with automatic growth.
    """
    if not tmax_ref or tmax_ref <= 0:
        return int(N)
    return int(min(N, max(16, 4 * np.ceil(N * tmax / tmax_ref / 4))))


def certified_batch(
    system: DelaySystem,
    points,
    count: int,
    N: int,
    need=None,
    keep: int = 0,
    tmax_ref: float | None = None,
):
    """Certified rightmost roots at many delay points, the eigenproblems and Newton batched.

    Per point: collocation eigenvalues at size ``N``, Newton polish of the candidates (the
    Newton iterations of all points with the same active delays in one vectorised call), and an
    argument-principle count right of a cut (:func:`ctcr.argument.count_right_of`), as in
    :func:`ctcr.roots.rightmost_roots`. The cut lies below the ``count`` rightmost roots unless
    counting there costs more than SAMPLE_BUDGET samples (deep cuts at small delays, where the
    roots beyond the first few lie near Re s ~ -1 / tau); it then lies below fewer roots, but
    always below ``need[k]`` roots (default 1), below every root found with Re s >= 0 and the next
    one. Points where the count disagrees at a scaled size are first recomputed in one more
    batch at ``N`` itself, and those where it still disagrees by
    :func:`ctcr.roots.rightmost_roots` (automatic growth of N) for the number of roots chosen.

    Parameters
    ----------
    count : int
        Roots wanted right of the cut (full list).
    need : sequence of int, optional
        Per point, roots that must be certified (full list).
    keep : int
        Return at least this many upper roots where the collocation gives them (genuine
        Newton-polished roots, not certified complete below the cut).
    tmax_ref : float, optional
        The largest delay of the point where ``N`` was certified: each point then uses
        :func:`scaled_size` (default: N everywhere).

    Returns
    -------
    list of (roots, cut) per point: ``roots`` upper-half-plane roots, rightmost first, every root
    right of ``cut`` among them. Raises ConsistencyError where no certificate is reached.
    """
    pts = [tuple(float(x) for x in t) for t in points]
    need = [1] * len(pts) if need is None else [int(x) for x in need]
    out = [None] * len(pts)
    redo = {}
    used = {}
    # A point whose certificate fails at its scaled size (the collocation missed a root right of
    # a deep cut: small delays, where scaled_size gives few nodes) is retried in a second batch
    # at N itself, before the per-point computation with automatic growth.
    for ref in (tmax_ref, None) if tmax_ref else (None,):
        groups = {}
        for k, tau in enumerate(pts):
            if out[k] is not None:
                continue
            A0, mats, taus = active_terms(system, tau)
            if mats:
                Nk = scaled_size(N, float(taus.max()), ref)
                if used.get(k) == Nk:
                    continue
                used[k] = Nk
                groups.setdefault(_structure(system, tau) + (Nk,), []).append((k, A0, mats, taus))
        for key, members in groups.items():
            A0, mats, Nk = members[0][1], members[0][2], key[-1]
            ev = np.linalg.eigvals(
                generator_matrices(A0, mats, np.array([t for _, _, _, t in members]), Nk)
            )
            cand, owner, taus_c = [], [], []
            for (k, _, _, taus), e in zip(members, ev):
                c = collocation_candidates(e, Nk, float(taus.max()), max(count, need[k]))
                cand.append(c)
                owner.append(np.full(c.size, k))
                taus_c.append(np.tile(taus, (c.size, 1)))
            cand, owner, taus_c = np.concatenate(cand), np.concatenate(owner), np.vstack(taus_c)
            sr, conv, _ = newton_certified(A0, mats, taus_c, cand, accept=False)
            res = np.full(sr.size, np.inf)
            if conv.any():
                res[conv] = relative_residuals(A0, mats, taus_c[conv], sr[conv])
            okr = conv & (res <= RESIDUAL_TOL)
            todo = []
            for k, _, _, taus in members:
                m = owner == k
                up, ur = upper_unique(sr[m], res[m], okr[m])
                if up.size == 0:
                    redo[k] = max(count, need[k])
                    continue
                kk, cut = _choose_cut(A0, mats, taus, up, ur, max(count, need[k]), need[k])
                full_list, _ = expand_pairs(up[:kk], ur[:kk])
                redo[k] = full_list.size
                todo.append((k, taus, cut, up, kk))
            if todo:
                # the certificates of the group in one batch (ctcr.batched)
                got = count_right_of_many(
                    A0,
                    mats,
                    np.array([t for _, t, _, _, _ in todo]),
                    np.array([c for _, _, c, _, _ in todo]),
                    hints=[u for _, _, _, u, _ in todo],
                )
                for (k, _, cut, up, kk), g in zip(todo, got):
                    if g == redo[k]:
                        out[k] = (up[: max(kk, keep)], cut)
    for k, tau in enumerate(pts):
        if out[k] is None:
            r = rightmost_roots(system, tau, max(redo.get(k, count), need[k], 1))
            if not r.certified:
                raise ConsistencyError(
                    f"rightmost roots at tau = {list(tau)} could not be "
                    f"certified ({r.status}): {'; '.join(r.notes)}"
                )
            out[k] = (r.roots[r.roots.imag >= 0], r.cut)
    return out


def verify_batch(system: DelaySystem, points, sets, N: int, tmax_ref: float | None = None):
    """Certify the dominant member of each tracked set, by one count where it suffices.

    At each point the cut is placed in the gap below the rightmost tracked root (below the
    first gap wider than the duplicate tolerance, midway, as :func:`ctcr.collocation.cut_below`
    places it) and the roots right of it are counted by the argument principle. The members of
    a tracked set are distinct genuine roots, so when the count equals the number of roots the
    members right of the cut represent, no untracked root lies right of the cut and the
    rightmost member is the certified rightmost root. Elsewhere (a count that disagrees or is
    not made, no delay active) the rightmost roots are computed by :func:`certified_batch`
    (``N``, ``tmax_ref`` as there).

    Returns
    -------
    list of (roots, cut, by_count) per point: upper-half-plane roots, rightmost first, every root
    right of ``cut`` among them; ``by_count`` True where the count alone certified the set.
    """
    pts = [tuple(float(x) for x in t) for t in points]
    out = [None] * len(pts)
    groups = {}  # the counts of points with the same active terms are made in one batch
    for k, (tau, up) in enumerate(zip(pts, sets)):
        up = np.asarray(up)
        up = up[~np.isnan(up)]
        A0, mats, taus = active_terms(system, tau)
        if not mats or up.size == 0:
            continue
        up = up[np.argsort(-up.real, kind="stable")]
        m = 1
        while m < up.size and up[m - 1].real - up[m].real <= DUPLICATE_TOL * (1 + abs(up[m])):
            m += 1
        cut = cut_below(float(up[m - 1].real), float(up[m].real) if m < up.size else None)
        represented = int(np.sum(np.where(up[:m].imag > 0, 2, 1)))
        if count_samples(A0, mats, taus, cut) <= SAMPLE_BUDGET:
            key = _structure(system, tau)
            groups.setdefault(key, (A0, mats, []))[2].append((k, taus, cut, up, represented))
    for A0, mats, members in groups.values():
        counts = count_right_of_many(
            A0,
            mats,
            np.array([t for _, t, _, _, _ in members]),
            np.array([c for _, _, c, _, _ in members]),
            hints=[u for _, _, _, u, _ in members],
        )
        for (k, _, cut, up, represented), got in zip(members, counts):
            if got == represented:
                out[k] = (up, cut, True)
    rest = [k for k in range(len(pts)) if out[k] is None]
    if rest:
        for k, (roots, cut) in zip(
            rest, certified_batch(system, [pts[k] for k in rest], 2, N, tmax_ref=tmax_ref)
        ):
            out[k] = (roots, cut, False)
    return out
