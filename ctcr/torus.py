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


def _pick(lam, target):
    """Index of the eigenvalue of each stacked matrix closest to ``target`` (shape (P,))."""
    return np.argmin(np.abs(lam - target[:, None]), axis=1)


def branch_data(A0, A, nu, target):
    """At each phase vector, the eigenvalue of M(nu) nearest ``target`` and its sensitivities.

    Returns ``lam`` (P,) and ``a`` (P, m) with a_k = w_k^T A_k z_k v / (w^T v), so that
    d lambda / d nu_k = -i a_k (first-order eigenvalue perturbation) and, at a root s = i omega,
    ds/dtau_k = -s a_k / (1 + sum_j tau_j a_j) (Olgac & Sipahi 2002, root tendency).
    """
    nu = np.atleast_2d(np.asarray(nu, dtype=float))
    M = m_matrix(A0, A, nu)
    lam, V, W = eig_lr(M)
    idx = _pick(lam, np.asarray(target, dtype=complex).reshape(-1))
    P = nu.shape[0]
    rows = np.arange(P)
    v = V[rows, :, idx]  # (P, n)
    w = W[rows, idx, :]  # (P, n)
    z = np.exp(-1j * nu)
    a = np.empty((P, len(A)), dtype=complex)
    for k, Ak in enumerate(A):
        a[:, k] = np.einsum("pi,ij,pj->p", w, Ak, v) * z[:, k]
    return lam[rows, idx], a


def project_to_curve(A0, A, nu, target, scale, iters=8):
    """Newton projection of phase vectors onto {Re lambda(nu) = 0} along the gradient.

    Minimum-norm Newton steps on the single real equation Re lambda = 0 (for one delay this is
    plain Newton). Converges quadratically near a simple imaginary eigenvalue.

    Returns ``nu`` (P, m), ``lam`` (P,), ``a`` (P, m) and a boolean ``ok`` (P,) that is False for
    points that did not converge to |Re lambda| <= 1e-12 * scale.
    """
    nu = np.array(np.atleast_2d(nu), dtype=float)
    target = np.asarray(target, dtype=complex).reshape(-1).copy()
    lam = np.empty(len(nu), complex)
    a = np.empty(nu.shape, complex)
    active = np.arange(len(nu))
    for _ in range(iters + 1):
        if len(active) == 0:
            break
        la, aa = branch_data(A0, A, nu[active], target[active])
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
