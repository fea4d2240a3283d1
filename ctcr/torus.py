"""Spectral delay space: M(nu) = A0 + sum_k A_k exp(-i nu_k) and its imaginary eigenvalues.

A delay point tau has a root s = i omega iff M(nu) has the eigenvalue i omega at nu_k = omega tau_k
(mod 2 pi). Working with nu (the spectral delay space of Fazelinia, Sipahi & Olgac, IEEE TAC 2007)
turns the search for crossings into a compact problem.

With every z_j but one fixed on the unit circle, the phases at which M has an eigenvalue on the
imaginary axis are the unimodular solutions z = z_k of an exact small eigenproblem (no grid in the
unknown phase; docs/theory.md, section 3.4; Ergenc, Olgac & Fazelinia, SIAM J. Control Optim.
2007): the Kronecker-sum pencil of size 2 n^2 for any A_k, or a matrix of size 2 n rank(A_k) when
A_k has low rank (:mod:`ctcr.pencil`). Every candidate is then checked against the eigenvalues of
M and polished here.
"""

from __future__ import annotations

import numpy as np

from .pencil import UNIMODULAR_TOL, unimodular_solutions

__all__ = ["UNIMODULAR_TOL", "eig_lr", "imaginary_eigs", "m_matrix", "unimodular_solutions"]


def m_matrix(A0, A, nu):
    """M(nu) for one phase vector ``nu`` of shape (m,) or a stack of shape (P, m)."""
    nu = np.asarray(nu, dtype=float)
    z = np.exp(-1j * nu)
    if nu.ndim == 1:
        return A0 + sum(Ak * zk for Ak, zk in zip(A, z))
    M = np.broadcast_to(A0.astype(complex), (nu.shape[0],) + A0.shape).copy()
    for k, Ak in enumerate(A):
        M += z[:, k, None, None] * Ak
    return M


def eig_lr(M):
    """Eigenvalues, right eigenvectors and left eigenvectors (rows, normalised W V = I), batched."""
    lam, V = np.linalg.eig(M)
    W = np.linalg.inv(V)
    return lam, V, W


def imaginary_eigs(M, tol):
    """Eigenvalues of M within ``tol`` of the imaginary axis (any sign of the imaginary part)."""
    lam = np.linalg.eigvals(M)
    return lam[np.abs(lam.real) < tol]


# Which eigenvalue of M(nu) is the branch being followed. Nearest to the target frequency i omega
# is right when the target's error e (a guess off the curve by d is off by ~|grad lambda| d) is
# below half the gap g to the next eigenvalue. Two nearly equal subsystems (two almost equal
# motors) give two branches whose eigenvalues are g ~ the subsystems' difference apart, down to
# 1e-9 |A| and less, while a chord point's guess is off by ~1e-4: nearest-to-target then picks
# either branch, and the refined curve jumps between the two close curves. So every eigenvalue
# within BRANCH_WINDOW times the nearest distance of the target is a candidate, and the one
# whose right eigenvector is closest in angle to the branch's at the reference point (a vertex of
# the curve) is taken: along a simple branch the eigenvector turns continuously, by little over a
# chord, while the eigenvectors of different branches are linearly independent. With g >> e
# (every ordinary system away from eigenvalue collisions) only the nearest is a candidate and
# nothing changes; with a factor 10 the true branch is a candidate whenever g > 1.1 e, and when
# g << e all of the cluster is.
BRANCH_WINDOW = 10.0


def _pick(lam, target, V=None, ref=None):
    """Index of the branch's eigenvalue in each stacked matrix (shape (P,)).

    Nearest to ``target``; with reference eigenvectors ``ref`` (P, n), among the eigenvalues
    within BRANCH_WINDOW times that distance, the one whose eigenvector (columns of ``V``) is
    closest in angle to the reference.
    """
    d = np.abs(lam - target[:, None])
    near = np.argmin(d, axis=1)
    if ref is None:
        return near
    dmin = d[np.arange(len(d)), near]
    cand = d <= BRANCH_WINDOW * dmin[:, None] + 1e-300
    r = ref / np.maximum(np.linalg.norm(ref, axis=1), 1e-300)[:, None]
    ov = np.abs(np.einsum("pi,pij->pj", np.conj(r), V)) / np.maximum(
        np.linalg.norm(V, axis=1), 1e-300
    )
    return np.argmax(np.where(cand, ov, -1.0), axis=1)


def branch_vectors(A0, A, nu, omega):
    """Unit right eigenvectors of M(nu) for the eigenvalue nearest i omega (points on a curve)."""
    lam, V = np.linalg.eig(m_matrix(A0, A, np.atleast_2d(nu)))
    k = np.argmin(np.abs(lam - 1j * np.asarray(omega).reshape(-1)[:, None]), axis=1)
    v = V[np.arange(len(k)), :, k]
    return v / np.linalg.norm(v, axis=1)[:, None]


def chord_reference(va, vb, t):
    """Reference eigenvectors at fractions ``t`` of chords with end eigenvectors ``va``, ``vb``.

    The end vectors are phase-aligned and interpolated (an eigenvector is defined up to a
    complex factor).
    """
    va, vb = np.atleast_2d(va), np.atleast_2d(vb)
    ph = np.einsum("pi,pi->p", np.conj(vb), va)
    vb = vb * np.where(np.abs(ph) > 0, ph / np.maximum(np.abs(ph), 1e-300), 1.0)[:, None]
    t = np.asarray(t, float).reshape(-1, 1)
    return (1.0 - t) * va + t * vb


def branch_data(A0, A, nu, target, ref=None, vectors=False):
    """At each phase vector, the branch's eigenvalue of M(nu) and its sensitivities.

    The branch is the eigenvalue nearest ``target`` or, with reference eigenvectors ``ref``
    (P, n), the one chosen by :func:`_pick` (see :data:`BRANCH_WINDOW`).

    Returns ``lam`` (P,) and ``a`` (P, m) with a_k = w_k^T A_k z_k v / (w^T v), so that
    d lambda / d nu_k = -i a_k (first-order eigenvalue perturbation) and, at a root s = i omega,
    ds/dtau_k = -s a_k / (1 + sum_j tau_j a_j) (Olgac & Sipahi 2002, root tendency); with
    ``vectors`` also the right eigenvectors v (P, n).
    """
    nu = np.atleast_2d(np.asarray(nu, dtype=float))
    M = m_matrix(A0, A, nu)
    lam, V, W = eig_lr(M)
    idx = _pick(lam, np.asarray(target, dtype=complex).reshape(-1), V, ref)
    P = nu.shape[0]
    rows = np.arange(P)
    v = V[rows, :, idx]  # (P, n)
    w = W[rows, idx, :]  # (P, n)
    z = np.exp(-1j * nu)
    a = np.empty((P, len(A)), dtype=complex)
    for k, Ak in enumerate(A):
        a[:, k] = np.einsum("pi,ij,pj->p", w, Ak, v) * z[:, k]
    if vectors:
        return lam[rows, idx], a, v
    return lam[rows, idx], a


def project_to_curve(A0, A, nu, target, scale, iters=8, ref=None):
    """Newton projection of phase vectors onto {Re lambda(nu) = 0} along the gradient.

    Minimum-norm Newton steps on the single real equation Re lambda = 0 (for one delay this is
    plain Newton). Converges quadratically near a simple imaginary eigenvalue. With reference
    eigenvectors ``ref`` (P, n) the branch is kept by eigenvector continuity from them, then
    from iterate to iterate (:func:`branch_data`).

    Returns ``nu`` (P, m), ``lam`` (P,), ``a`` (P, m) and a boolean ``ok`` (P,) that is False for
    points that did not converge to |Re lambda| <= 1e-12 * scale.
    """
    nu = np.array(np.atleast_2d(nu), dtype=float)
    target = np.asarray(target, dtype=complex).reshape(-1).copy()
    lam = np.empty(len(nu), complex)
    a = np.empty(nu.shape, complex)
    active = np.arange(len(nu))
    if ref is not None:
        ref = np.array(np.atleast_2d(ref), dtype=complex)
    for _ in range(iters + 1):
        if len(active) == 0:
            break
        if ref is None:
            la, aa = branch_data(A0, A, nu[active], target[active])
        else:
            la, aa, vv = branch_data(A0, A, nu[active], target[active], ref[active], True)
            ref[active] = vv
        lam[active], a[active] = la, aa
        g = la.real
        done = np.abs(g) <= 1e-13 * scale
        active, g, aa, la = active[~done], g[~done], aa[~done], la[~done]
        if len(active) == 0 or _ == iters:
            break
        grad = (-1j * aa).real  # d Re(lambda)/d nu
        gn = np.sum(grad * grad, axis=1)
        safe = np.where(gn > 0, gn, 1.0)
        nu[active] += np.where(gn[:, None] > 0, -g[:, None] * grad / safe[:, None], 0.0)
        target[active] = 1j * la.imag
    ok = np.abs(lam.real) <= 1e-12 * scale
    return nu, lam, a, ok
