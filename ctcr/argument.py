"""The number of characteristic roots right of a vertical line, by the argument principle.

Used to certify that no root is missing right of a cut (:mod:`ctcr.roots`, :mod:`ctcr.rootsets`,
:mod:`ctcr.sweep`).

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (section 1.1: the bound on the roots in a right half-plane).
G. Stepan, "Retarded Dynamical Systems: Stability and Characteristic Functions", Longman, 1989
(the count on a vertical line).
B. N. Parlett, C. Reinsch, "Balancing a matrix for calculation of eigenvalues and
eigenvectors", Numer. Math. 13, 1969.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .collocation import delta_batch, solve_batched

__all__ = ["balanced_norms", "count_right_of", "count_samples", "frequency_range"]


_BALANCED: dict = {}


def balanced_norms(A0, mats):
    """:func:`_balanced_norms`, cached per matrix set (each count needs them; SVDs)."""
    A0 = np.asarray(A0, dtype=float)
    key = (A0.shape, A0.tobytes()) + tuple(np.asarray(Ak, float).tobytes() for Ak in mats)
    val = _BALANCED.get(key)
    if val is None:
        if len(_BALANCED) > 256:
            _BALANCED.clear()
        val = _BALANCED[key] = _balanced_norms(A0, mats)
    return val[0], val[1].copy()


def _balanced_norms(A0, mats):
    """2-norms of A0 and the A_k after one diagonal balancing of |A0| + sum |A_k|.

    Any similarity T leaves the roots unchanged, so the root bound may use the norms of
    T^-1 A T; balancing (Parlett & Reinsch) makes them much smaller for badly scaled plants.
    """
    total = np.abs(A0) + sum((np.abs(Ak) for Ak in mats), np.zeros_like(A0))
    try:
        _, (scl, _perm) = sla.matrix_balance(total, permute=False, separate=True)
    except (ValueError, np.linalg.LinAlgError):
        scl = np.ones(A0.shape[0])
    scl = np.where(np.isfinite(scl) & (scl > 0), scl, 1.0)

    def nrm(M):  # D^-1 M D with D = diag(scl)
        return float(np.linalg.norm(M * scl[None, :] / scl[:, None], 2))

    plain = [float(np.linalg.norm(A0, 2))] + [float(np.linalg.norm(Ak, 2)) for Ak in mats]
    bal = [nrm(A0)] + [nrm(Ak) for Ak in mats]
    use = bal if sum(bal) < sum(plain) else plain
    return use[0], np.array(use[1:])


def _frequency_range(A0, mats, taus, sigma):
    """(W, h): the line is sampled on [0, W] with spacing h (see :func:`count_right_of`)."""
    n = A0.shape[0]
    a0, ak = balanced_norms(A0, mats)
    with np.errstate(over="ignore"):
        r = a0 + float(np.sum(ak * np.exp(-sigma * taus)))
    if not np.isfinite(r):
        return np.inf, 1.0
    q = np.sin(np.pi / (2 * n))
    W = max(r / q, 2.0 * abs(sigma), 1.0)
    tmax = float(taus.max()) if taus.size else 0.0
    h = min(np.pi / (4.0 * tmax) if tmax > 0 else W, W / 64.0)
    return W, h


def frequency_range(A0, mats, taus, sigma: float):
    """(W, h): :func:`count_right_of` samples the line Re s = sigma on [0, W] with spacing h
    (W = inf where the root bound overflows); for kernels that make the same count."""
    return _frequency_range(
        np.asarray(A0, dtype=float), tuple(mats), np.asarray(taus, float).reshape(-1), sigma
    )


def count_samples(A0, mats, taus, sigma: float) -> float:
    """The number of initial samples :func:`count_right_of` takes on the line Re s = sigma.

    It grows like exp(-sigma tau_max) for cuts left of the axis (the root bound r(sigma)), so it
    is the price of a deep cut; callers that may choose their cut use it to keep counts cheap.
    """
    A0 = np.asarray(A0, dtype=float)
    W, h = _frequency_range(A0, tuple(mats), np.asarray(taus, dtype=float).reshape(-1), sigma)
    return float(W / h) + 1.0 if np.isfinite(W) else np.inf


def count_right_of(A0, mats, taus, sigma: float, max_samples: int = 400_000, hints=None):
    """The number of roots (with multiplicity) with Re s > sigma, by the argument principle.

    On the line s = sigma + i omega, with n states, Stepan's formula for retarded equations gives
    ``count = n / 2 - Delta_arg / pi``, Delta_arg the continuous change of arg det Delta(s) for
    omega from 0 to +infinity (the half line suffices because det Delta(conj s) = conj det
    Delta(s)). Beyond W = r / sin(pi / (2 n)), r = ||A0|| + sum ||A_k|| exp(-sigma tau_k),
    det Delta(s) = s^n det(I - M(s)/s) with ||M(s)/s|| <= sin(pi / (2 n)), so the remaining change
    of arg det(I - M/s) is below pi / 2 in size and is read off exactly from its principal value.
    On [0, W] the phase is sampled at 8 points per period of the fastest exponential and
    bisected wherever two neighbours differ by more than pi / 4 or the phase rate
    Re trace(Delta^-1 Delta') times the gap exceeds pi / 4, so that no winding hides between
    samples (a root at distance d from the line forces gaps below ~d).

    ``hints`` are approximate roots known to the caller (both sides of the line). The bisection
    tests only see the phase at the samples: a root at distance d from the line changes the
    phase by about pi within ~d of its frequency, and where the smooth part of the phase happens
    to add about -pi over the same gap the two cancel to a multiple of 2 pi that no sample sees
    (found on case II at tau = (0.2985, 1.0327): a root 0.0015 left of the line was counted on
    the right). So the initial samples include, for every hint, its frequency and offsets of
    d * (1/2, 1, 2, 4, 8) on both sides, which resolves that root's half-turn.

    Returns
    -------
    int or None
        None when the count cannot be made reliably: a root on (or within rounding of) the line,
        or more than ``max_samples`` samples needed (deep cuts with long delays).
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    mats = tuple(mats)
    taus = np.asarray(taus, dtype=float).reshape(-1)
    Astack = np.array(mats, dtype=float).reshape(len(mats), n, n)
    W, h = _frequency_range(A0, mats, taus, sigma)
    if not np.isfinite(W):
        return None
    ns = int(np.ceil(W / h)) + 1
    if ns > max_samples:
        return None
    w = np.linspace(0.0, W, ns)
    if hints is not None and np.size(hints):
        hz = np.asarray(hints, dtype=complex).reshape(-1)
        d = np.maximum(np.abs(hz.real - sigma), 1e-12 * (1.0 + np.abs(hz)))
        offs = np.array([-8, -4, -2, -1, -0.5, 0.0, 0.5, 1, 2, 4, 8])
        extra = (np.abs(hz.imag)[:, None] + d[:, None] * offs[None, :]).ravel()
        w = np.unique(np.concatenate([w, extra[(extra > 0) & (extra < W)]]))

    def phase(om):
        D, Dp = delta_batch(A0, Astack, taus, sigma + 1j * om)
        sign, logabs = np.linalg.slogdet(D)
        # T = trace(Delta^-1 dDelta/ds) = f'/f (Jacobi's formula): d arg f / d omega = Re T,
        # d log|f| / d omega = -Im T
        T = np.trace(solve_batched(D, Dp), axis1=1, axis2=2)
        return sign, logabs, np.where(np.isfinite(T), T, np.inf)

    ph, la, rt = phase(w)
    for _ in range(60):
        d = np.angle(ph[1:] / ph[:-1])
        # refine where the phase moved by more than pi/4, or could have (the local rate times
        # the gap): the rate sees a root passing close to the line even when the samples on
        # either side happen to differ by almost a full turn
        gaps = w[1:] - w[:-1]
        bad = (np.abs(d) > np.pi / 4) | (
            np.maximum(np.abs(rt[1:].real), np.abs(rt[:-1].real)) * gaps > np.pi / 4
        )
        # ... or where the logarithmic derivative f'/f changed by more than pi/4 over the gap.
        # A zero of multiplicity m at distance d from the line, between two samples g1, g2 >> d
        # from its frequency, turns the phase by about m pi: for even m a whole number of turns
        # that neither the principal increments nor the rates at the samples (~ m d / g^2) see
        # (det Delta a perfect square, A_k = -k I: a double root counted as none). Its
        # d log|f| / d omega, ~ -m / g1 and + m / g2 on the two sides, changes by at least
        # 4 m / (g1 + g2), so this test refines the gap down to ~ d and the phase test takes
        # over; the smooth part (zeros at distance D) changes f'/f by ~ gap^2 / D^2 only.
        bad |= np.abs(rt[1:] - rt[:-1]) * gaps > np.pi / 4
        if not bad.any():
            break
        idx = np.nonzero(bad)[0]
        if np.any(gaps[idx] <= 1e-13 * W):
            return None  # a root on (or within rounding of) the line
        mid = 0.5 * (w[idx] + w[idx + 1])
        pm, lm, rm = phase(mid)
        w = np.insert(w, idx + 1, mid)
        ph = np.insert(ph, idx + 1, pm)
        la = np.insert(la, idx + 1, lm)
        rt = np.insert(rt, idx + 1, rm)
        if w.size > max_samples:
            return None
    else:
        return None
    if not np.all(np.isfinite(la)):
        return None  # det exactly zero on the line
    total = float(np.sum(np.angle(ph[1:] / ph[:-1])))
    sW = sigma + 1j * W
    D, _ = delta_batch(A0, Astack, taus, np.array([sW]))
    M = sW * np.eye(n) - D[0]
    g = np.linalg.det(np.eye(n) - M / sW)
    tail = n * (np.pi / 2 - np.angle(sW)) - np.angle(g)
    value = n / 2.0 - (total + tail) / np.pi
    k = round(value)
    # The count is an integer; a value off by more than 0.1 means the phase was not tracked.
    if abs(value - k) > 0.1 or k < 0:
        return None
    return k


def winding_number(A0, Astack, taus, center, radius, samples: int = 64):
    """Number of zeros of det Delta inside the circle |s - center| = radius (or None).

    The phase of det Delta is sampled on the circle and bisected wherever two neighbours differ
    by more than pi / 4, so that the sum of the principal increments is the winding number
    (argument principle); None when the phase cannot be tracked (a zero on the circle).
    """
    t = np.linspace(0.0, 2.0 * np.pi, samples + 1)
    for _ in range(30):
        s = center + radius * np.exp(1j * t)
        D, _ = delta_batch(A0, Astack, taus, s)
        sign, logabs = np.linalg.slogdet(D)
        if not np.all(np.isfinite(logabs)):
            return None
        d = np.angle(sign[1:] / sign[:-1])
        bad = np.abs(d) > np.pi / 4
        if not bad.any():
            k = float(np.sum(d)) / (2.0 * np.pi)
            return round(k) if abs(k - round(k)) < 0.1 else None
        if t.size > 20000:
            return None
        idx = np.nonzero(bad)[0]
        t = np.insert(t, idx + 1, 0.5 * (t[idx] + t[idx + 1]))
    return None


def multiplicities(A0, mats, taus, roots):
    """Multiplicity of each root (winding number on a small circle), or None if not made.

    The radius is a third of the distance to the nearest other root (so that each circle holds
    one distinct root), at most 1e-3 (1 + |s|): Newton on det Delta converges to a root of
    multiplicity m only linearly, but to well within that radius.
    """
    Astack = np.array(mats, dtype=float).reshape(len(mats), *A0.shape)
    pts = np.concatenate([roots, np.conj(roots[roots.imag != 0])])
    out = []
    for z in roots:
        d = np.abs(pts - z)
        d = d[d > 0]
        r = min(d.min() / 3.0 if d.size else np.inf, 1e-3 * (1.0 + abs(z)))
        if z.imag != 0:
            r = min(r, abs(z.imag) / 3.0)
        k = winding_number(A0, Astack, taus, z, r)
        if k is None or k < 1:
            return None
        out.append(k)
    return np.array(out, dtype=int)
