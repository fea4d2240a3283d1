"""Diagonal similarity scaling of a delay system, and backward-error tests on its roots.

A diagonal similarity D^-1 (.) D applied to A0 and every A_k leaves the characteristic function
det Delta(s) = det(s I - A0 - sum_k A_k exp(-s tau_k)) unchanged, so the roots, the crossing
curves and every count of a map are the same for the scaled system. The numbers are not:
tolerances relative to the size of the terms, eigenvalue solvers and Newton steps all work on
the matrices as given, and a plant with a large coupling (A0 = [[-1, 1e8], [0, -2]]) or a badly
scaled copy T^-1 A T of a plain one makes those sizes meaningless. :func:`balance_terms` picks
D by powers of two (exact in floating point):

- The pattern of |A0| + sum |A_k| is split into its strongly connected components. Where it is
  reducible, Delta(s) is block triangular for every s and every delay, det Delta is the product
  of the diagonal blocks' determinants, and the couplings between blocks do not enter it at all:
  they are scaled down to the size of the diagonal blocks.
- Each component (irreducible) is balanced by LAPACK's gebal (Parlett & Reinsch), through
  :func:`scipy.linalg.matrix_balance`.

Whether a root lies on the imaginary axis is then judged on the characteristic function itself,
by a backward error: the point i omega of the axis nearest to a root s is a root of a system
whose terms differ from the given ones by the relative amount

    eta(i omega) = sigma_min(Delta(i omega)) / (omega + ||A0|| + sum_k ||A_k||)

(:func:`ctcr.collocation.relative_residuals`; Tisseur 2000 for the matrix-polynomial case), on
the scaled terms. When eta is at rounding level (:func:`backward_tol`: a small multiple of
machine epsilon, the size of the errors with which the terms themselves are formed and Delta is
evaluated), the root is within its error of the axis and no side can be decided for it; when it
is larger, the root is certainly on the side its real part says. The zero root for every delay
is the case s = 0: Delta(0) = -(A0 + sum_k A_k), whatever the delays.

References
----------
B. N. Parlett, C. Reinsch, "Balancing a matrix for calculation of eigenvalues and
eigenvectors", Numer. Math. 13, 1969.
F. Tisseur, "Backward error and condition of polynomial eigenvalue problems", Linear Algebra
Appl. 309, 2000.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from .collocation import RESIDUAL_TOL, relative_residuals

__all__ = [
    "AxisTest",
    "axis_test",
    "backward_tol",
    "balance_terms",
    "balanced_system",
    "delay_free_roots",
    "describe_root",
    "scaling_exponents",
    "zero_root_error",
]

EPS = float(np.finfo(float).eps)
# A backward error at most BACKWARD_FACTOR * n * eps is rounding: the terms A0 + sum A_k carry
# errors of a few eps relative from their own formation (A - B K products, sums), an SVD of an
# n x n matrix is backward stable with a factor ~n eps, and 16 leaves an order of margin for both.
BACKWARD_FACTOR = 16.0
# Balancing is applied when it shrinks the sum of the terms' 2-norms by more than this factor: a
# plant already near balance is left bit-for-bit as given (its results do not move by rounding).
WORTH = 2.0
# Exponents of the scaling are kept within +-MAX_EXP: the scaled entries of a diagonal block
# never leave the double range, and a coupling scaled below it only underflows (it does not
# enter the characteristic function).
MAX_EXP = 600


def backward_tol(n: int) -> float:
    """The backward error below which a root is within rounding of a point: 16 n eps."""
    return BACKWARD_FACTOR * max(int(n), 1) * EPS


def _components(P):
    """(labels, order): strongly connected components of the pattern of P, topologically sorted.

    An entry P[i, j] != 0 (x_i' depends on x_j) is an edge from the component of i to that of
    j; ``order`` lists the components so that every edge goes from an earlier one to a later
    one (the block upper triangular form).
    """
    n = P.shape[0]
    off = P.copy()
    np.fill_diagonal(off, 0.0)
    ncomp, labels = connected_components(csr_matrix(off != 0), directed=True, connection="strong")
    ii, jj = np.nonzero(off)
    a, b = labels[ii], labels[jj]
    cross = a != b
    edges = set(zip(a[cross].tolist(), b[cross].tolist()))
    indeg = np.zeros(ncomp, int)
    succ: dict = {}
    for u, v in edges:
        succ.setdefault(u, []).append(v)
        indeg[v] += 1
    order, ready = [], [c for c in range(ncomp) if indeg[c] == 0]
    while ready:
        u = ready.pop()
        order.append(u)
        for v in succ.get(u, ()):
            indeg[v] -= 1
            if indeg[v] == 0:
                ready.append(v)
    if len(order) != ncomp or n == 0:  # cannot happen for a condensation; keep all in place
        order = list(range(ncomp))
    return labels, order


def scaling_exponents(A0, mats) -> np.ndarray:
    """Integer exponents e: D = diag(2^e) makes D^-1 A_k D balanced (see the module notes)."""
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    P = np.abs(A0) + sum((np.abs(np.asarray(Ak, float)) for Ak in mats), np.zeros_like(A0))
    labels, order = _components(P)
    e = np.zeros(n, dtype=int)
    for c in range(labels.max(initial=-1) + 1):
        idx = np.flatnonzero(labels == c)
        if idx.size < 2:
            continue
        try:
            _, (scl, _perm) = sla.matrix_balance(P[np.ix_(idx, idx)], permute=False, separate=True)
        except (ValueError, np.linalg.LinAlgError):
            continue
        ok = np.isfinite(scl) & (scl > 0)
        e[idx] = np.where(ok, np.round(np.log2(np.where(ok, scl, 1.0))), 0).astype(int)
    # The scaled pattern: entry (i, j) is P[i, j] 2^(e_j - e_i).
    S = np.ldexp(P, e[None, :] - e[:, None])
    same = labels[:, None] == labels[None, :]
    R = float(np.max(S[same], initial=0.0))
    if R > 0 and len(order) > 1:
        # Block multipliers 2^f in topological order: every coupling from block a to a later
        # block b ends at most R (f_b <= f_a + log2(R / c_ab)); entries never grow (f_b <= f_a).
        f = np.zeros(len(order), dtype=int)
        for b in order:
            rows_in = labels[:, None] != b
            cols = labels == b
            coupl = np.where(rows_in & cols[None, :], S, 0.0)
            preds = np.unique(labels[np.nonzero(coupl)[0]])
            fb = 0
            for a in preds:
                c_ab = float(np.max(coupl[labels == a]))
                step = int(np.floor(np.log2(R / c_ab))) if c_ab > R else 0
                fb = min(fb, f[a] + step)
            f[b] = max(fb, -MAX_EXP)
        e = e + f[labels]
    return np.clip(e - int(np.round(np.median(e))), -MAX_EXP, MAX_EXP)


def _apply(M, e):
    return np.ldexp(np.asarray(M, dtype=float), e[None, :] - e[:, None])


def _size(A0, mats) -> float:
    return float(np.linalg.norm(A0, 2) + sum(np.linalg.norm(Ak, 2) for Ak in mats))


def balance_terms(A0, mats):
    """(A0, mats, e): the terms scaled by D = diag(2^e), or as given when that does not help.

    The scaled terms are used when they are smaller than the given ones by more than a factor
    :data:`WORTH` in the sum of their 2-norms (then e is returned as computed); otherwise the
    given terms come back unchanged with e = 0. The scaling is by powers of two: entries are
    scaled exactly (a coupling between blocks may underflow, which leaves det Delta unchanged).
    """
    A0 = np.asarray(A0, dtype=float)
    mats = tuple(np.asarray(Ak, dtype=float) for Ak in mats)
    e = scaling_exponents(A0, mats)
    if not np.any(e):
        return A0, mats, e
    B0, Bk = _apply(A0, e), tuple(_apply(Ak, e) for Ak in mats)
    if WORTH * _size(B0, Bk) < _size(A0, mats):
        return B0, Bk, e
    return A0, mats, np.zeros_like(e)


def balanced_system(system):
    """The same :class:`ctcr.system.DelaySystem` scaled by :func:`balance_terms` (or itself)."""
    B0, Bk, e = balance_terms(system.A0, system.A)
    if not np.any(e):
        return system
    return type(system)(B0, Bk, system.names)


def zero_root_error(A0, mats) -> float:
    """Relative backward error of s = 0 as a root for every delay, on the balanced terms.

    sigma_min(A0 + sum A_k) / (||A0|| + sum ||A_k||): the smallest relative change of the terms
    that makes A0 + sum A_k singular (to first order in the 2-norm). 0 for an exactly singular
    sum; compare with :func:`backward_tol`.
    """
    B0, Bk, _ = balance_terms(A0, mats)
    M = B0 + sum(Bk, np.zeros_like(B0))
    sv = float(np.linalg.svd(M, compute_uv=False)[-1])
    size = _size(B0, Bk)
    return sv / size if size > 0 else 0.0


@dataclass(frozen=True)
class AxisTest:
    """Where a set of roots lies with respect to the imaginary axis.

    Attributes
    ----------
    roots : ndarray of complex
        The roots tested.
    eta : ndarray of float
        Relative backward error of i Im s (the axis point nearest to each root) as a root.
    near : ndarray of bool
        Roots within their error of the axis: eta at rounding level (:func:`backward_tol`), or
        below ten times the root's own backward error (at most RESIDUAL_TOL, that of any
        accepted root). No side is decided for these.
    right : ndarray of bool
        Roots certainly right of the axis (Re s > 0 and not near).
    """

    roots: np.ndarray
    eta: np.ndarray
    near: np.ndarray
    right: np.ndarray

    @property
    def certainly_right(self) -> int:
        """Number of roots certainly right of the axis."""
        return int(np.sum(self.right))

    def near_roots(self) -> np.ndarray:
        """The roots within their error of the axis."""
        return self.roots[self.near]


def axis_test(A0, mats, taus, roots) -> AxisTest:
    """The :class:`AxisTest` of ``roots`` of x' = A0 x + sum A_k x(t - tau_k).

    ``taus`` (m,) are the delays of ``mats`` (zero delays allowed: exp(0) = 1). The backward
    errors are taken on the balanced terms (:func:`balance_terms`), so that a badly scaled or
    strongly coupled plant is judged by its characteristic function, not by the size of its
    entries.
    """
    roots = np.asarray(roots, dtype=complex).reshape(-1)
    B0, Bk, _ = balance_terms(A0, mats)
    taus = np.asarray(taus, dtype=float).reshape(-1)
    if roots.size == 0:
        z = np.zeros(0)
        return AxisTest(roots, z, z.astype(bool), z.astype(bool))
    eta = relative_residuals(B0, Bk, taus, 1j * roots.imag)
    # A root's own backward error widens its band (an axis point nearly as good a root as s
    # itself cannot be told from it); capped at RESIDUAL_TOL, the most an accepted root has, so
    # that a point that is no root at all is not called near the axis for that.
    own = np.minimum(relative_residuals(B0, Bk, taus, roots), RESIDUAL_TOL)
    near = eta <= np.maximum(backward_tol(B0.shape[0]), 10.0 * own)
    return AxisTest(roots, eta, near, (roots.real > 0) & ~near)


def delay_free_roots(A0, mats) -> AxisTest:
    """The :class:`AxisTest` of the eigenvalues of A0 + sum A_k (all delays zero).

    The eigenvalues are those of the balanced sum; the backward errors use the terms of the
    characteristic function (A0 and every A_k, each with exp(0) = 1).
    """
    B0, Bk, _ = balance_terms(A0, mats)
    lam = np.linalg.eigvals(B0 + sum(Bk, np.zeros_like(B0)))
    return axis_test(B0, Bk, np.zeros(len(Bk)), lam)


def describe_root(s: complex) -> str:
    """A root in words: ``s = 0``, ``s = -1e-13``, ``s = +-2.5i``, ``s = 1e-12 +- 2.5i``."""
    re, im = float(np.real(s)), abs(float(np.imag(s)))
    if im == 0.0:
        return "s = 0" if re == 0.0 else f"s = {re:.3g}"
    if re == 0.0:
        return f"s = +-{im:.10g}i"
    return f"s = {re:.3g} +- {im:.10g}i"
