"""Shared primitives of the rightmost-root engines: characteristic matrices, Newton, root sets.

Used by :mod:`ctcr.roots` (certified rightmost roots at one point) and by the dominant-root sweep
(:mod:`ctcr.dominant`, :mod:`ctcr.sweep`, :mod:`ctcr.rootsets`). For
x'(t) = A0 x(t) + sum_k A_k x(t - tau_k) the characteristic roots are the zeros of det Delta(s),
Delta(s) = s I - A0 - sum_k A_k exp(-s tau_k); everything here is batched over many s and many
delay points.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems. An
Eigenvalue-Based Approach", 2nd ed., SIAM, 2014 (section 2.2.1: Newton correction of
approximate characteristic roots).
F. Tisseur, "Backward error and condition of polynomial eigenvalue problems", Linear Algebra
Appl. 309, 2000 (the relative residual as a backward error).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "AXIS_TOL",
    "DUPLICATE_TOL",
    "EXP_MAX",
    "NEWTON_MAXIT",
    "RESIDUAL_TOL",
    "STEP_TOL",
    "active_terms",
    "collocation_candidates",
    "cut_below",
    "delta_batch",
    "expand_pairs",
    "newton_roots",
    "polish_bordered",
    "relative_residuals",
    "residual_ok",
    "select_rightmost",
    "solve_batched",
    "spectral_norms",
    "upper_unique",
]

# A polished root is accepted when the smallest singular value of Delta(s), relative to the size
# of its terms, is at most this. That quotient is the relative backward error of s (Tisseur,
# Linear Algebra Appl. 309, 2000, for matrix polynomials; the same argument holds for Delta):
# Newton-converged roots reach ~1e-15, so 1e-10 keeps five orders of margin for ill-conditioned
# roots, while a stalled or spurious candidate sits many orders above.
RESIDUAL_TOL = 1e-10
# Two polished roots closer than this (relative to 1 + |s|) are one root. Simple roots carry a
# forward error of about backward error x condition, i.e. <= ~1e-12 here, so 1e-8 merges copies
# of one root with four orders of margin while genuine distinct roots of the systems met
# (separations >= 1e-4) stay apart.
DUPLICATE_TOL = 1e-8
# A root with |Re s| <= AXIS_TOL * max(1, |s|) is "on the axis" (verdict boundary): the polished
# roots are accurate to ~1e-12 relative (see DUPLICATE_TOL), so 1e-9 never calls a root that is
# certainly off the axis a boundary root by more than a factor 1e3, and never decides a sign that
# the arithmetic cannot resolve.
AXIS_TOL = 1e-9
# Newton stops after a step below this, relative to 1 + |s|: convergence is quadratic at a
# simple root, so the error left after such a step is ~(1e-12)^2 relative, below rounding;
# asking for smaller steps only makes the iteration wander in rounding noise.
STEP_TOL = 1e-12
NEWTON_MAXIT = 40
# Arguments of exp beyond this overflow double precision (exp(709) ~ 8e307).
EXP_MAX = 700.0


def active_terms(system, tau):
    """(A0, (A_k...), (tau_k...)) with zero delays folded into A0 (exact) and zero A_k dropped."""
    A0 = np.array(system.A0, dtype=float)
    mats, taus = [], []
    for Ak, tk in zip(system.A, tau):
        if not np.any(Ak):
            continue
        if tk == 0.0:
            A0 = A0 + Ak
        else:
            mats.append(np.asarray(Ak, dtype=float))
            taus.append(float(tk))
    return A0, tuple(mats), np.array(taus, dtype=float)


def delta_batch(A0, Astack, taus, s):
    """Delta(s) and Delta'(s) for a batch: s of shape (c,), taus (c, m) or (m,)."""
    n = A0.shape[0]
    s = np.asarray(s, dtype=complex)
    taus = np.broadcast_to(np.asarray(taus, dtype=float), s.shape + (Astack.shape[0],))
    with np.errstate(over="ignore", invalid="ignore"):
        E = np.exp(-s[:, None] * taus)
    m = Astack.shape[0]
    idx = np.arange(n)
    # sum_k E_k A_k as one (c, m) x (m, n^2) product (BLAS; einsum does not use it here)
    flat = Astack.reshape(m, n * n).astype(complex)
    if m:
        D = -(E @ flat).reshape(s.size, n, n)
        Dp = ((taus * E) @ flat).reshape(s.size, n, n)
    else:
        D = np.zeros((s.size, n, n), complex)
        Dp = np.zeros((s.size, n, n), complex)
    D -= A0
    D[:, idx, idx] += s[:, None]
    Dp[:, idx, idx] += 1.0
    return D, Dp


_NORMS: dict = {}


def spectral_norms(A0, mats):
    """(||A0||_2, ||A_1||_2, ...), cached per matrix set (the sweep asks for the same few sets
    thousands of times; each 2-norm is an SVD)."""
    key = (A0.shape, A0.tobytes()) + tuple(np.asarray(Ak, float).tobytes() for Ak in mats)
    val = _NORMS.get(key)
    if val is None:
        if len(_NORMS) > 256:
            _NORMS.clear()
        val = _NORMS[key] = np.array(
            [np.linalg.norm(A0, 2)] + [np.linalg.norm(np.asarray(Ak, float), 2) for Ak in mats]
        )
    return val


def _norm_sum(A0, mats, E):
    """||A0|| + sum_k ||A_k|| |exp(-s tau_k)| per row of E = |exp(-s tau)| (c, m)."""
    nr = spectral_norms(np.asarray(A0, float), mats)
    out = np.full(E.shape[0], nr[0])
    if len(mats):
        out = out + E @ nr[1:]
    return out


def relative_residuals(A0, mats, taus, s):
    """sigma_min(Delta(s)) / (|s| + ||A0|| + sum ||A_k|| |exp(-s tau_k)|) for each s.

    ``taus`` is (m,) or (len(s), m). This is the relative backward error of s as a root.
    """
    s = np.asarray(s, dtype=complex).reshape(-1)
    if s.size == 0:
        return np.zeros(0)
    Astack = np.array(mats, dtype=float).reshape(len(mats), *A0.shape)
    D, _ = delta_batch(A0, Astack, taus, s)
    sv = np.linalg.svd(D, compute_uv=False)[:, -1]
    taus = np.broadcast_to(np.asarray(taus, float), s.shape + (len(mats),))
    with np.errstate(over="ignore"):
        E = np.abs(np.exp(-s[:, None] * taus))
    size = np.abs(s) + _norm_sum(A0, mats, E)
    return sv / np.maximum(size, 1e-300)


def residual_ok(A0, mats, taus, s):
    """relative_residuals(...) <= RESIDUAL_TOL, decided mostly without an SVD.

    For any b, sigma_min(Delta) <= |b| / |Delta^-1 b| (one inverse-iteration step), so a small
    bound accepts a root safely; only roots the bound does not accept get the exact SVD value.
    """
    Astack = np.array(mats, dtype=float).reshape(len(mats), *A0.shape)
    D, _ = delta_batch(A0, Astack, taus, s)
    n = A0.shape[0]
    b = np.exp(1j * np.arange(1, n + 1))[:, None]  # fixed, generic direction
    with np.errstate(all="ignore"):
        # an exactly singular Delta(s) gives v = inf, bound 0: s is an exact root
        v = solve_batched(D, np.broadcast_to(b, (s.size, n, 1)).astype(complex))[:, :, 0]
        bound = np.sqrt(n) / np.linalg.norm(v, axis=1)
        E = np.abs(np.exp(-s[:, None] * np.asarray(taus, float)))
    size = np.abs(s) + _norm_sum(A0, mats, E)
    ok = np.nan_to_num(bound / np.maximum(size, 1e-300), nan=np.inf) <= RESIDUAL_TOL
    rest = ~ok
    if rest.any():
        ok[rest] = relative_residuals(A0, mats, taus[rest], s[rest]) <= RESIDUAL_TOL
    return ok


def newton_roots(A0, mats, taus, s0, maxit: int = NEWTON_MAXIT):
    """Newton on det Delta(s) from each start in ``s0``: (roots, converged mask).

    The step is s <- s - 1 / trace(Delta(s)^-1 Delta'(s)) (Michiels & Niculescu 2014, section
    2.2.1, Newton correction of approximate characteristic roots). ``taus`` is (m,) or
    (len(s0), m), so one call can polish roots at many delay points at once.
    """
    s = np.array(s0, dtype=complex).reshape(-1)
    c = s.size
    Astack = np.array(mats, dtype=float).reshape(len(mats), *A0.shape)
    taus = np.broadcast_to(np.asarray(taus, dtype=float), (c, len(mats)))
    tmax = taus.max(axis=1) if len(mats) else np.zeros(c)
    done = np.zeros(c, bool)
    failed = np.zeros(c, bool)
    active = np.arange(c)
    for _ in range(maxit):
        if active.size == 0:
            break
        sa = s[active]
        D, Dp = delta_batch(A0, Astack, taus[active], sa)
        X = solve_batched(D, Dp)
        tr = np.trace(X, axis1=1, axis2=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(np.isfinite(tr), 1.0 / tr, np.nan)
        exact = ~np.isfinite(tr) & np.all(np.isfinite(D.reshape(len(sa), -1)), axis=1)
        # an exactly singular Delta(s) (solve fell back to inf): s is a root already
        step = np.where(exact, 0.0, step)
        snew = sa - step
        bad = ~np.isfinite(snew) | (-snew.real * tmax[active] > EXP_MAX)
        conv = ~bad & (np.abs(step) <= STEP_TOL * (1.0 + np.abs(snew)))
        s[active] = np.where(bad, sa, snew)
        failed[active[bad]] = True
        done[active[conv]] = True
        active = active[~(bad | conv)]
    return s, done & ~failed


def polish_bordered(A0, mats, taus, s0, maxit: int = 30) -> tuple[complex, bool]:
    """Newton on the bordered system Delta(s) v = 0, c^H v = 1 from ``s0``.

    ``c`` is the null vector of Delta(s0). The Jacobian [[Delta, Delta' v], [c^H, 0]] is regular
    at a simple root however close its neighbours are, so the iteration converges quadratically
    inside a cluster of nearly coincident roots, where Newton on det Delta (whose step is the
    reciprocal of a trace that nearly cancels there) stalls or jumps to a neighbour
    (Michiels & Niculescu 2014, section 2.2). Returns (iterate, converged): converged when a step
    fell below :data:`STEP_TOL`, or when the steps settled below :data:`DUPLICATE_TOL` (both
    relative to 1 + |s|) -- inside a tight cluster the roots are ill-conditioned and the steps
    level off at the rounding noise (~1e-9 for the triple ties of an abscissa optimum met in
    design), which is then the accuracy of the iterate returned (the one after the smallest
    step). Near a cluster a small residual alone does not make a root (the backward error of a
    point at distance d from k close roots is ~d^k), so a caller keeps converged iterates only.
    """
    n = A0.shape[0]
    Astack = np.array(mats, dtype=float).reshape(len(mats), n, n)
    taus = np.asarray(taus, dtype=float)
    s = complex(s0)
    D, _ = delta_batch(A0, Astack, taus, np.array([s]))
    v = np.linalg.svd(D[0])[2][-1].conj()
    c = v / np.vdot(v, v)
    best, smallest = s, np.inf
    for _ in range(maxit):
        D, Dp = delta_batch(A0, Astack, taus, np.array([s]))
        J = np.zeros((n + 1, n + 1), complex)
        J[:n, :n], J[:n, n], J[n, :n] = D[0], Dp[0] @ v, c.conj()
        F = np.concatenate([D[0] @ v, [np.vdot(c, v) - 1.0]])
        try:
            step = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)) or -(s + step[n]).real * taus.max(initial=0) > EXP_MAX:
            break
        v, s = v + step[:n], s + step[n]
        rel = abs(step[n]) / (1 + abs(s))
        if rel <= STEP_TOL:
            return s, True
        if rel < smallest:
            best, smallest = s, rel
    return best, bool(smallest <= DUPLICATE_TOL)


def solve_batched(D, B):
    """Batched solve D X = B; a singular D gives X = inf (its s is an exact root).

    One LAPACK call for the batch. LAPACK's LU meets an exactly zero pivot more often than one
    would think (Newton lands on a root to the last bit, and structured plants make entries
    cancel exactly), and the batched solve then raises for the whole batch; the singular members
    are the ones with det exactly 0 (the same partial-pivoting LU), so only they are set aside
    and the rest is solved again in one call. A member whose det underflows to 0 without being
    singular is set aside too (treated as an exact root, which only ends its Newton iteration;
    acceptance is decided by the residual test). The per-member loop remains as a last resort.
    """
    try:
        return np.linalg.solve(D, B)
    except np.linalg.LinAlgError:
        pass
    out = np.full(
        np.broadcast_shapes(D.shape[:-2], B.shape[:-2]) + B.shape[-2:],
        np.inf,
        dtype=np.result_type(D, B),
    )
    with np.errstate(all="ignore"):
        regular = np.linalg.det(D) != 0
    try:
        out[regular] = np.linalg.solve(D[regular], B[regular])
        return out
    except np.linalg.LinAlgError:
        pass
    for i in np.nonzero(regular)[0]:
        try:
            out[i] = np.linalg.solve(D[i], B[i])
        except np.linalg.LinAlgError:
            out[i] = np.inf
    return out


def upper_unique(s, resid, ok):
    """Accepted roots with Im >= 0, duplicates merged (keeping the smaller residual)."""
    s, resid = s[ok], resid[ok]
    # a conjugate-symmetric spectrum: fold every root into the closed upper half-plane
    s = np.where(s.imag < 0, np.conj(s), s)
    realish = np.abs(s.imag) <= DUPLICATE_TOL * (1.0 + np.abs(s))
    s = np.where(realish, s.real + 0j, s)
    order = np.argsort(resid)
    kept, kr = [], []
    for i in order:
        z = s[i]
        if any(abs(z - u) <= DUPLICATE_TOL * (1.0 + abs(z)) for u in kept):
            continue
        kept.append(z)
        kr.append(resid[i])
    kept = np.array(kept, dtype=complex)
    kr = np.array(kr, dtype=float)
    o = np.lexsort((-kept.imag, -kept.real)) if kept.size else np.zeros(0, int)
    return kept[o], kr[o]


def expand_pairs(up, res):
    """Upper-half roots -> full list, each pair as (s, conj s), rightmost first."""
    roots, rr = [], []
    for z, r in zip(up, res):
        roots.append(z)
        rr.append(r)
        if z.imag != 0.0:
            roots.append(np.conj(z))
            rr.append(r)
    return np.array(roots, dtype=complex), np.array(rr, dtype=float)


def select_rightmost(up, res, count):
    """The first upper roots whose full list reaches ``count``; and the next real part."""
    total, k = 0, 0
    while k < len(up) and total < count:
        total += 1 if up[k].imag == 0.0 else 2
        k += 1
    # ties in real part (to rounding) cannot be split by a vertical cut
    while k < len(up) and abs(up[k].real - up[k - 1].real) <= DUPLICATE_TOL * (1 + abs(up[k])):
        k += 1
    nxt = float(up[k].real) if k < len(up) else None
    return k, nxt


def cut_below(last_re: float, nxt: float | None) -> float:
    """A vertical line in the gap below the last returned root (midway to the next one)."""
    # Midway keeps the line as far from both roots as possible (cheap, robust phase tracking);
    # a cut far to the left only makes the root bound r(sigma), hence the count, more costly, so
    # the distance is capped at 1 + |Re s| / 10 (any line in the gap gives the same count).
    room = 1.0 + 0.1 * abs(last_re)
    if nxt is None:
        return last_re - room
    return last_re - min(0.5 * (last_re - nxt), room)


def collocation_candidates(ev, N: int, tmax: float, count: int):
    """Starting points for Newton among the collocation eigenvalues ``ev`` at size ``N``.

    The rightmost eigenvalues in the resolved disc |s| <= N / tau_max (Chebyshev interpolation of
    exp(s theta) on an interval of length tau_max needs N >~ |s| tau_max / 2; a factor 2 of
    slack), at most 2 count + 8 of them, plus the rightmost four outside it in case the disc is
    too small (Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27(2), 2005, section 4).
    """
    up_ev = ev[ev.imag >= -1e-9 * (1 + np.abs(ev))]
    inside = up_ev[np.abs(up_ev) <= N / tmax]
    outside = up_ev[np.abs(up_ev) > N / tmax]
    k_in = min(inside.size, 2 * count + 8)
    return np.concatenate(
        [inside[np.argsort(-inside.real)[:k_in]], outside[np.argsort(-outside.real)[:4]]]
    )
