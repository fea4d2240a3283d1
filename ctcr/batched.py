"""Batched kernels of the dominant-root sweep: Newton with its residual test, argument-principle
counts at many delay points at once.

The sweep (:mod:`ctcr.sweep`) continues every tracked root of a whole grid line in one call, and
certifies the switch points of a batch together (:mod:`ctcr.rootsets`). The per-call cost of
numpy (~5-20 us for each array operation, whatever its size) then outweighs the arithmetic of
the small characteristic matrices (a 4 x 4 complex solve is ~0.7 us inside a batched LAPACK
call), so the kernels here keep the number of numpy calls per root batch small:

* :func:`newton_certified` is :func:`ctcr.collocation.newton_roots` followed by
  :func:`ctcr.collocation.residual_ok`, with the residual bound taken from the same batched
  solve as the last Newton step (one extra right-hand side) instead of a second pass;
* :func:`count_right_of_many` is :func:`ctcr.argument.count_right_of` for many points sharing
  their matrices (one active-delay structure), the samples of all points held in one flat array
  and refined together, one stacked determinant/solve per bisection round for all of them.

Both decide exactly what the per-point functions decide (the same iteration, stopping rule,
sample sets, bisection tests and acceptance thresholds); only the grouping of the arithmetic
differs. tests/test_dominant_kernels.py compares them with the per-point functions.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (section 2.2.1: Newton correction; section 1.1: the root bound).
G. Stepan, "Retarded Dynamical Systems: Stability and Characteristic Functions", Longman, 1989
(the count on a vertical line).
F. Tisseur, Linear Algebra Appl. 309, 2000 (the relative residual as a backward error).
"""

from __future__ import annotations

import os

import numpy as np

from .argument import frequency_range
from .collocation import (
    EXP_MAX,
    NEWTON_MAXIT,
    RESIDUAL_TOL,
    STEP_TOL,
    relative_residuals,
    spectral_norms,
)
from .errors import InputError
from .lowrank import lowrank_quotient, lowrank_structure

__all__ = [
    "count_right_of_many",
    "delta_pair",
    "inverse_batched",
    "jit_kernel",
    "newton_certified",
]


def delta_pair(A0, flat, taus, s):
    """Delta(s) and Delta'(s) stacked for a batch: s (c,), taus (c, m), ``flat`` the delay
    matrices as one complex (m, n^2) array. One matrix product for both (the same sums as
    :func:`ctcr.collocation.delta_batch`)."""
    n = A0.shape[0]
    c = s.size
    idx = np.arange(n)
    E = np.exp(-s[:, None] * taus)
    if flat.shape[0]:
        both = np.concatenate([-E, taus * E]) @ flat
        D = both[:c].reshape(c, n, n)
        Dp = both[c:].reshape(c, n, n)
    else:
        D = np.zeros((c, n, n), complex)
        Dp = np.zeros((c, n, n), complex)
    D -= A0
    D[:, idx, idx] += s[:, None]
    Dp[:, idx, idx] += 1.0
    return D, Dp, E


# The low-rank step is the default from this many states on (where it applies), and with
# CTCR_JIT=1 the compiled dense kernel below it. Measured on 800 roots of one grid line (min of
# 7 runs; numpy dense / low-rank with its dense end / compiled dense): 3.3 / 2.7 / 1.5 ms on
# case II, 3.9 / 2.5 / 1.4 ms on the two-mass plant (n = 4), 11.1 / 6.2 / 7.6 ms on the 10-state
# mass chain. At n = 4 the gain is small and the low-rank iterates, equal to rounding where both
# converge, now and then converge where the dense ones do not (or the reverse), which moves a
# few jump and CTCR events of the sweep (the flexible joint: 139 full computations instead of
# 147); the dense step keeps the 4-state maps event for event as they were.
LOWRANK_STATES = 6
JIT_STATES = LOWRANK_STATES
# Dense Newton steps allowed after the low-rank phase (one suffices where it converged: its
# limit is within ~1e-12 of the dense one, and Newton converges quadratically from there).
DENSE_POLISH = 4


def newton_certified(
    A0, mats, taus, s0, maxit: int = NEWTON_MAXIT, kernel: str | None = None, accept: bool = True
):
    """Newton on det Delta(s) from each start, and the residual test of the converged roots.

    The iteration and its stopping rule are those of :func:`ctcr.collocation.newton_roots`
    (s <- s - 1 / trace(Delta^-1 Delta'), converged when the step is at most STEP_TOL (1 + |s|),
    failed on a non-finite iterate or one whose exp(-s tau) would overflow). The acceptance is
    that of :func:`ctcr.collocation.residual_ok`: relative backward error
    sigma_min(Delta(s)) / (|s| + ||A0|| + sum ||A_k|| |exp(-s tau_k)|) <= RESIDUAL_TOL.

    Each Newton step inverts Delta(s_k) (one batched LU: the trace and, for a fixed generic b
    with |b| = sqrt(n), Delta(s_k)^-1 b follow from the inverse):
    sigma_min(Delta(s_k)) <= |b| / |Delta(s_k)^-1 b|. At the last iterate s = s_k - step, since
    sigma_min moves by at most ||Delta(s) - Delta(s_k)||_2
    <= |step| (1 + sum ||A_j|| tau_j |exp(-s_k tau_j)| exp(|step| tau_j)),
    that bound plus the move bounds sigma_min(Delta(s)); where it accepts, the root is accepted
    (a rigorous upper bound below the threshold), and every other converged root gets the exact
    SVD value at s (:func:`ctcr.collocation.relative_residuals`), as in residual_ok.

    Parameters
    ----------
    A0 : (n, n) array
    mats : sequence of (n, n) arrays, the active delay matrices.
    taus : (c, m) or (m,) array of delays per start.
    s0 : (c,) complex starts.
    kernel : {None, "numpy", "lowrank", "jit"}
        "numpy": the vectorised dense kernel (the reference); "lowrank": the steps of
        :mod:`ctcr.lowrank` (delay matrices of total rank below n); "jit": the compiled dense
        kernel of :mod:`ctcr.batched_jit` (numba); None (default): lowrank from
        LOWRANK_STATES states on where it applies, else numpy, or with ``CTCR_JIT=1``
        (:func:`jit_kernel`) the compiled kernel.
    accept : bool
        False: Newton only (the caller computes residuals itself); ``accepted`` is then None.

    Returns
    -------
    (roots, converged, accepted) : the iterates, Newton's convergence mask (as newton_roots),
    and converged & residual accepted.
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    s = np.array(s0, dtype=complex).reshape(-1)
    c = s.size
    m = len(mats)
    flat = np.array(mats, dtype=float).reshape(m, n * n).astype(complex)
    taus = np.ascontiguousarray(np.broadcast_to(np.asarray(taus, dtype=float), (c, m)))
    tmax = taus.max(axis=1) if m else np.zeros(c)
    norms = spectral_norms(A0, mats)
    b = np.exp(1j * np.arange(1, n + 1))  # fixed, generic direction (as residual_ok)
    if kernel not in (None, "numpy", "lowrank", "jit"):
        raise InputError("kernel", kernel, "must be None, 'numpy', 'lowrank' or 'jit'")
    lr = None
    if m and (kernel == "lowrank" or (kernel is None and n >= LOWRANK_STATES)):
        lr = lowrank_structure(A0, mats)
    if kernel == "lowrank" and lr is None:
        raise InputError("kernel", kernel, "the delay matrices' total rank is not below n")
    jit = None
    if kernel == "jit" or (kernel is None and (lr is None or n < JIT_STATES)):
        jit = jit_kernel(kernel == "jit")
    if kernel == "jit" and jit is None:
        raise InputError("kernel", kernel, "the compiled kernel needs numba installed")
    if jit is not None:
        lr = None
    done = np.zeros(c, bool)
    failed = np.zeros(c, bool)
    bound = np.full(c, np.inf)  # upper bound of sigma_min(Delta) at the final iterate
    active = np.arange(c) if jit is None else np.zeros(0, int)
    if jit is not None:
        Ak = np.array(mats, dtype=float).reshape(m, n, n)
        s, done, failed, bound = jit(
            A0, Ak, taus, s, int(maxit), STEP_TOL, EXP_MAX, b, np.asarray(norms[1:], float)
        )
    with np.errstate(all="ignore"):
        for phase in ((lr, None) if lr is not None else (None,)) if jit is None else ():
            its = maxit
            if phase is None and lr is not None:
                # after the low-rank phase, the dense step from every converged root: the limit is
                # then a fixed point of the dense iteration (the Schur factors carry a backward
                # error ~ n eps ||A0||, up to ~4e-13 in the roots of a stiff plant), its residual
                # bound from the dense inverse; it takes one step where the low-rank one converged
                active = np.nonzero(done & ~failed)[0]
                done[:] = False
                its = DENSE_POLISH
            for _ in range(its):
                if active.size == 0:
                    break
                sa = s[active]
                ta = taus[active]
                if phase is not None:
                    # low-rank delay matrices: the quotient without an n x n solve (ctcr.lowrank);
                    # the dense step where it is not trusted
                    tr, dense = lowrank_quotient(phase, ta, sa)
                else:
                    dense = slice(None)
                exact = np.zeros(sa.size, bool)
                if phase is None or dense.any():
                    D, Dp, E = delta_pair(A0, flat, ta[dense], sa[dense])
                    # one LU per matrix: the inverse (cheaper in a batch than a solve with the n + 1
                    # right-hand sides [Delta', b]), then trace(Delta^-1 Delta') and Delta^-1 b
                    Di = inverse_batched(D)
                    trd = np.einsum("cij,cji->c", Di, Dp)
                    # an exactly singular Delta(s) (the inverse fell back to inf): s is a root
                    exact[dense] = ~np.isfinite(trd) & np.all(np.isfinite(D.reshape(len(D), -1)), 1)
                    if phase is None:
                        tr = trd
                    else:
                        tr[dense] = trd
                fin = np.isfinite(tr)
                step = np.where(fin, 1.0 / tr, np.nan)
                step = np.where(exact, 0.0, step)
                snew = sa - step
                bad = ~np.isfinite(snew) | (-snew.real * tmax[active] > EXP_MAX)
                conv = ~bad & (np.abs(step) <= STEP_TOL * (1.0 + np.abs(snew)))
                s[active] = np.where(bad, sa, snew)
                failed[active[bad]] = True
                done[active[conv]] = True
                if conv.any() and phase is None:
                    v = Di[conv] @ b
                    bk = np.sqrt(n) / np.linalg.norm(v, axis=1)  # inf solve (exact root): 0
                    st = np.abs(step[conv])
                    move = st
                    if m:
                        tc = ta[conv]
                        grow = np.abs(E[conv]) * tc * np.exp(st[:, None] * tc)
                        move = st * (1.0 + grow @ norms[1:])
                    bound[active[conv]] = np.nan_to_num(bk, nan=np.inf) + move
                active = active[~(bad | conv)]
        conv_all = done & ~failed
        if not accept:
            return s, conv_all, None
        ok = np.zeros(c, bool)
        if conv_all.any():
            sc = s[conv_all]
            size = np.abs(sc) + norms[0]
            if m:
                size = size + np.abs(np.exp(-sc[:, None] * taus[conv_all])) @ norms[1:]
            okc = bound[conv_all] / np.maximum(size, 1e-300) <= RESIDUAL_TOL
            rest = ~okc
            if rest.any():
                okc[rest] = (
                    relative_residuals(A0, mats, taus[conv_all][rest], sc[rest]) <= RESIDUAL_TOL
                )
            ok[conv_all] = okc
    return s, conv_all, ok


def inverse_batched(D):
    """Batched inverse; a singular member gives inf entries (its s is an exact root), as
    :func:`ctcr.collocation.solve_batched` does for a solve."""
    try:
        return np.linalg.inv(D)
    except np.linalg.LinAlgError:
        pass
    out = np.full(D.shape, np.inf, dtype=np.result_type(D, complex))
    with np.errstate(all="ignore"):
        regular = np.linalg.det(D) != 0
    try:
        out[regular] = np.linalg.inv(D[regular])
        return out
    except np.linalg.LinAlgError:
        pass
    for i in np.nonzero(regular)[0]:
        try:
            out[i] = np.linalg.inv(D[i])
        except np.linalg.LinAlgError:
            out[i] = np.inf
    return out


_KERNEL: dict = {}


def jit_kernel(asked: bool = False):
    """The compiled Newton kernel (:func:`ctcr.batched_jit.newton_kernel`) where numba is
    installed and it is ``asked`` for or the environment sets ``CTCR_JIT=1``, else None.

    Opt-in: importing numba costs ~0.5 s per process and the first compilation ~8 s (then
    cached), more than it saves on a small map; the numpy kernel is the reference."""
    if not asked and os.environ.get("CTCR_JIT", "0") != "1":
        return None
    if "newton" not in _KERNEL:
        try:
            from .batched_jit import newton_kernel  # lazy: numba is optional, slow to import
        except ImportError:
            newton_kernel = None
        _KERNEL["newton"] = newton_kernel
    return _KERNEL["newton"]


def _phase(A0, flat, taus, sig, w):
    """sign det Delta, log |det Delta| and trace(Delta^-1 Delta') on s = sig + i w (batched)."""
    D, Dp, _ = delta_pair(A0, flat, taus, sig + 1j * w)
    sign, logabs = np.linalg.slogdet(D)
    T = np.einsum("cij,cji->c", inverse_batched(D), Dp)
    return sign, logabs, np.where(np.isfinite(T), T, np.inf)


def count_right_of_many(A0, mats, taus, sigmas, hints=None, max_samples: int = 400_000):
    """:func:`ctcr.argument.count_right_of` at many points that share A0 and the A_k.

    Point p has delays ``taus[p]`` and the line Re s = ``sigmas[p]``; ``hints[p]`` (optional)
    are its approximate roots. Every point gets the sample set, the bisection tests (phase jump,
    phase rate, change of the logarithmic derivative, each against pi / 4), the limits (60
    rounds, ``max_samples`` samples, gaps down to 1e-13 W) and the integer test of
    count_right_of; the samples of all points are refined in one flat array (sorted by point,
    then frequency), so that each bisection round is one stacked evaluation.

    Returns
    -------
    list of (int or None) per point, as count_right_of.
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    mats = tuple(mats)
    m = len(mats)
    taus = np.asarray(taus, dtype=float).reshape(-1, m)
    sigmas = np.asarray(sigmas, dtype=float).reshape(-1)
    P = sigmas.size
    out = [None] * P
    flat = np.array(mats, dtype=float).reshape(m, n * n).astype(complex)
    offs = np.array([-8, -4, -2, -1, -0.5, 0.0, 0.5, 1, 2, 4, 8])
    Ws = np.full(P, np.nan)
    ws, ids = [], []
    for p in range(P):
        W, h = frequency_range(A0, mats, taus[p], float(sigmas[p]))
        if not np.isfinite(W):
            continue
        ns = int(np.ceil(W / h)) + 1
        if ns > max_samples:
            continue
        w = np.linspace(0.0, W, ns)
        hz = None if hints is None else hints[p]
        if hz is not None and np.size(hz):
            hz = np.asarray(hz, dtype=complex).reshape(-1)
            hz = hz[~np.isnan(hz)]
            d = np.maximum(np.abs(hz.real - sigmas[p]), 1e-12 * (1.0 + np.abs(hz)))
            extra = (np.abs(hz.imag)[:, None] + d[:, None] * offs[None, :]).ravel()
            w = np.unique(np.concatenate([w, extra[(extra > 0) & (extra < W)]]))
        Ws[p] = W
        ws.append(w)
        ids.append(np.full(w.size, p))
    if not ws:
        return out
    w = np.concatenate(ws)
    pid = np.concatenate(ids)
    alive = np.isfinite(Ws)
    settled = np.zeros(P, bool)  # a round with nothing to refine was reached
    with np.errstate(all="ignore"):
        ph, la, rt = _phase(A0, flat, taus[pid], sigmas[pid], w)
        for _ in range(60):
            inside = pid[1:] == pid[:-1]
            d = np.angle(ph[1:] / ph[:-1])
            gaps = w[1:] - w[:-1]
            bad = (np.abs(d) > np.pi / 4) | (
                np.maximum(np.abs(rt[1:].real), np.abs(rt[:-1].real)) * gaps > np.pi / 4
            )
            bad |= np.abs(rt[1:] - rt[:-1]) * gaps > np.pi / 4
            bad &= inside & alive[pid[:-1]] & ~settled[pid[:-1]]
            owner = pid[:-1]
            needs = np.zeros(P, bool)
            needs[owner[bad]] = True
            settled |= alive & ~needs
            if not bad.any():
                break
            idx = np.nonzero(bad)[0]
            # a root on (or within rounding of) the line
            tiny = gaps[idx] <= 1e-13 * Ws[owner[idx]]
            alive[owner[idx[tiny]]] = False
            idx = idx[alive[owner[idx]]]
            if idx.size == 0:
                continue
            mid = 0.5 * (w[idx] + w[idx + 1])
            pm = pid[idx]
            sm, lm, rm = _phase(A0, flat, taus[pm], sigmas[pm], mid)
            w = np.insert(w, idx + 1, mid)
            pid = np.insert(pid, idx + 1, pm)
            ph = np.insert(ph, idx + 1, sm)
            la = np.insert(la, idx + 1, lm)
            rt = np.insert(rt, idx + 1, rm)
            alive &= np.bincount(pid, minlength=P) <= max_samples
        ok = alive & settled
        # det exactly zero on the line
        ok &= np.bincount(pid, weights=~np.isfinite(la), minlength=P) == 0
        if not ok.any():
            return out
        inside = pid[1:] == pid[:-1]
        inc = np.where(inside, np.angle(ph[1:] / ph[:-1]), 0.0)
        total = np.bincount(pid[:-1], weights=inc, minlength=P)
        pts = np.nonzero(ok)[0]
        sW = sigmas[pts] + 1j * Ws[pts]
        D, _, _ = delta_pair(A0, flat, taus[pts], sW)
        eye = np.eye(n)
        M = sW[:, None, None] * eye - D
        g = np.linalg.det(eye - M / sW[:, None, None])
        tail = n * (np.pi / 2 - np.angle(sW)) - np.angle(g)
        value = n / 2.0 - (total[pts] + tail) / np.pi
    for p, v in zip(pts, value):
        k = round(float(v))
        if abs(v - k) <= 0.1 and k >= 0:
            out[int(p)] = k
    return out
