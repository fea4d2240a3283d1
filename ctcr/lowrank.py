"""Newton steps on det Delta(s) for delay matrices of low rank, without an n x n solve per root.

Feedback through delayed lines gives delay matrices A_k = B_k K_k of rank r_k (the inputs of
line k), often r = sum r_k < n. With A_k = U_k V_k^T (the nonzero part of its SVD), U = [U_1 ...],
V = [V_1 ...], E(s) = diag(exp(-s tau_k) repeated r_k times) and R(s) = (s I - A0)^-1,

    Delta(s) = (s I - A0) - U E(s) V^T,
    det Delta(s) = det(s I - A0) det C(s),   C(s) = I_r - E(s) V^T R(s) U

(the matrix determinant lemma), so the Newton quotient det Delta / (det Delta)' is
1 / (tr R(s) + tr(C^-1 C')), C' = diag(tau E) V^T R U + E V^T R^2 U (R' = -R^2). With the complex
Schur form A0 = Q T Q^H (computed once), R(s) U = Q (s I - T)^-1 Q^H U is a triangular solve, i.e.
a few array operations over all roots of a batch, and C is r x r (closed form for r <= 2).
Near an eigenvalue of A0 (s within 1e-3 (1 + |s|) of a diagonal entry of T) the two terms of the
quotient cancel; there, and wherever the quotient is not finite, the dense step of
:func:`ctcr.batched.newton_certified` is taken instead.

The Schur factors carry a backward error of a few eps ||A0|| (measured: the limits of the
low-rank iteration lie up to ~4e-13 from the dense ones on the flexible joint of
tests/dominant_plants.py, ||A0|| ~ 400), so :func:`ctcr.batched.newton_certified` ends every
low-rank convergence with dense Newton steps (one, as a rule) and takes the residual test from
the last of them.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (section 2.2.1, Newton correction).
G. H. Golub, C. F. Van Loan, "Matrix Computations", 4th ed., 2013 (section 7.1: the Schur
decomposition).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["LowRank", "lowrank_quotient", "lowrank_structure"]

# Singular values of A_k below this, relative to the largest, are rounding of an exactly
# low-rank product (B_k K_k gives ~1e-16); the step only needs the operator to rounding, and the
# acceptance of a root is decided on the dense matrices.
RANK_TOL = 1e-13
# The quotient's two terms grow like 1 / |s - lambda_i(A0)| and cancel near an eigenvalue of A0;
# at 1e-3 relative the cancellation costs at most three digits of a step that is then ~1e-12.
NEAR_EIG = 1e-3


@dataclass(frozen=True)
class LowRank:
    """The factors of one (A0, A_k) set: A0 = Q T Q^H, U~ = Q^H U, V~^T = V^T Q."""

    T: np.ndarray  # (n, n) upper triangular (complex Schur form of A0)
    Q: np.ndarray  # (n, n) unitary
    diag: np.ndarray  # (n,) the diagonal of T
    Ut: np.ndarray  # (n, r)
    Vt: np.ndarray  # (r, n)
    owner: np.ndarray  # (r,) the delay of each rank column


_CACHE: dict = {}


def lowrank_structure(A0, mats) -> LowRank | None:
    """The factors of (A0, mats), or None when the total rank of the A_k is not below n (the
    dense step is then as cheap); cached per matrix set."""
    A0 = np.asarray(A0, dtype=float)
    key = (A0.shape, A0.tobytes()) + tuple(np.asarray(Ak, float).tobytes() for Ak in mats)
    if key in _CACHE:
        return _CACHE[key]
    n = A0.shape[0]
    us, vs, owner = [], [], []
    for k, Ak in enumerate(mats):
        u, sv, vh = np.linalg.svd(np.asarray(Ak, float))
        keep = sv > RANK_TOL * max(sv[0], 1e-300) if sv.size else np.zeros(0, bool)
        us.append(u[:, keep] * sv[keep])
        vs.append(vh[keep].T)
        owner += [k] * int(keep.sum())
    r = len(owner)
    out = None
    if 0 < r < n:
        T, Q = sla.schur(A0, output="complex")
        U, V = np.hstack(us), np.hstack(vs)
        out = LowRank(T, Q, np.diag(T).copy(), Q.conj().T @ U, V.T @ Q, np.array(owner))
    if len(_CACHE) > 64:
        _CACHE.clear()
    _CACHE[key] = out
    return out


def _backsolve(T, dinvT, B):
    """(s I - T) Y = B for every root, in row-first layout: T (n, n) upper triangular, dinvT
    (n, c) = 1 / (s - T_ii), B (n, q) or (n, c, q). Returns Y (n, c, q)."""
    n, c = dinvT.shape
    q = B.shape[-1]
    B = np.broadcast_to(B[:, None, :] if B.ndim == 2 else B, (n, c, q))
    Y = np.empty((n, c * q), complex)
    flatB = B.reshape(n, c * q) if B.flags.c_contiguous else None
    for i in range(n - 1, -1, -1):
        acc = flatB[i] if flatB is not None else B[i].reshape(-1)
        if i + 1 < n:
            acc = acc + T[i, i + 1 :] @ Y[i + 1 :]
        Y[i] = (acc.reshape(c, q) * dinvT[i, :, None]).reshape(-1)
    return Y.reshape(n, c, q)


def _trace_inv_prod(C, Cp):
    """trace(C^-1 C') per root, C and C' (c, r, r)."""
    r = C.shape[1]
    if r == 1:
        return Cp[:, 0, 0] / C[:, 0, 0]
    if r == 2:
        det = C[:, 0, 0] * C[:, 1, 1] - C[:, 0, 1] * C[:, 1, 0]
        num = (
            C[:, 1, 1] * Cp[:, 0, 0]
            - C[:, 0, 1] * Cp[:, 1, 0]
            - C[:, 1, 0] * Cp[:, 0, 1]
            + C[:, 0, 0] * Cp[:, 1, 1]
        )
        return num / det
    return np.trace(np.linalg.solve(C, Cp), axis1=1, axis2=2)


def lowrank_quotient(lr: LowRank, taus, s):
    """(det Delta)' / det Delta at each s (c,) with delays ``taus`` (c, m), and a mask of the
    roots where it is not to be trusted (near an eigenvalue of A0, or not finite)."""
    E = np.exp(-s[:, None] * taus)
    Er = E[:, lr.owner]
    tEr = taus[:, lr.owner] * Er
    dist = s[None, :] - lr.diag[:, None]  # (n, c)
    dinv = 1.0 / dist
    Y = _backsolve(lr.T, dinv, lr.Ut)  # (s I - T)^-1 U~, (n, c, r)
    Z = _backsolve(lr.T, dinv, Y)  # (s I - T)^-2 U~
    G = np.tensordot(lr.Vt, Y, axes=(1, 0)).transpose(1, 0, 2)  # (c, r, r)
    G2 = np.tensordot(lr.Vt, Z, axes=(1, 0)).transpose(1, 0, 2)
    r = lr.owner.size
    C = -Er[:, :, None] * G
    C[:, np.arange(r), np.arange(r)] += 1.0
    Cp = tEr[:, :, None] * G + Er[:, :, None] * G2
    q = dinv.sum(axis=0) + _trace_inv_prod(C, Cp)
    distrust = (np.abs(dist).min(axis=0) <= NEAR_EIG * (1.0 + np.abs(s))) | ~np.isfinite(q)
    return q, distrust
