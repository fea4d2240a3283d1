"""A few eigenvalues of the collocated generator near chosen shifts, by shift-invert Arnoldi.

The Chebyshev collocation of the infinitesimal generator of x' = A0 x + sum_k A_k x(t - tau_k)
(:func:`ctcr.spectral.generator_matrix`, Breda, Maset & Vermiglio 2005) is a matrix G of size
n (N + 1): the first block row carries the delay equation, the other N block rows are the
differentiation matrix times the identity, c D (x) I_n with c = 2 / tau_max. Its dense
eigenvalues cost O(n^3 N^3); the rightmost roots need only a few of them.

Solving (G - sigma I) x = b reduces to one n x n solve. Write x = (x_0, ..., x_N), node 0 being
theta = 0. The rows j >= 1 read (c D_11 - sigma I_N) (x) I_n x_1: = b_1: - c D_10 (x) x_0, so with
the N x N scalar matrix S = c D_11 - sigma I_N,

    x_j = q_j x_0 + y_j,   q = -S^-1 c D_10,   y = (S^-1 (x) I_n) b_1:,

and the first block row becomes an n x n system in x_0,

    Delta_N(sigma) x_0 = -(b_0 - sum_k A_k sum_{j>=1} l_j(-tau_k) y_j),
    Delta_N(sigma) = sigma I - A0 - sum_k e_k(sigma) A_k,
    e_k = l_0(-tau_k) + sum_j l_j(-tau_k) q_j,

where l_j is the Lagrange basis on the nodes. e_k(sigma) is the collocation solution of
phi' = sigma phi, phi(0) = 1 read at theta = -tau_k, an approximation of exp(-sigma tau_k):
Delta_N is the characteristic matrix of the discretised equation. One shift costs an N x N and an
n x n LU; one application of (G - sigma I)^-1 costs O(N^2 n + m n N + n^2 m) instead of the
O(n^2 N^2) of a dense solve. ARPACK's implicitly restarted Arnoldi (scipy.sparse.linalg.eigs) on
this operator returns the eigenvalues mu of largest modulus, i.e. the eigenvalues
lambda = sigma + 1 / mu of G nearest sigma (Saad, "Numerical Methods for Large Eigenvalue
Problems", 2nd ed., SIAM 2011, section 7.2 on shift-and-invert; Jarlebring, Meerbergen & Michiels,
SIAM J. Sci. Comput. 32(6), 2010, for the same reduction of the generator's resolvent).

Every eigenvalue with |lambda - sigma| below the distance of the farthest one returned is among
those returned (for the discretised problem): :func:`nearest_eigenvalues` reports that radius, so
a caller can tell which disc it has covered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from .spectral import chebyshev

__all__ = ["ShiftInvert", "eigenvalues_right_of", "lagrange_rows", "nearest_eigenvalues"]

# Implicit restarts ARPACK may take per call (its default, 10 x the size, is minutes on a badly
# conditioned operator); past it the converged eigenvalues are kept and the pass is incomplete.
MAXITER = 60
# ARPACK's relative accuracy of the Ritz values: they are only starting points of the Newton
# polish (which converges from far coarser ones), so 1e-8 is ample and far cheaper than rounding.
ARPACK_TOL = 1e-8


def lagrange_rows(x, t):
    """Values at each point of ``t`` of the Lagrange basis on the nodes ``x``: (len(t), len(x)).

    The second barycentric form for the Chebyshev extremal nodes (weights (-1)^j, halved at
    both ends; Berrut & Trefethen, SIAM Review 46(3), 2004); a point on a node gives the unit row.
    """
    x = np.asarray(x, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    N = x.size - 1
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    d = t[:, None] - x[None, :]
    out = np.empty((t.size, x.size))
    for i in range(t.size):
        hit = np.abs(d[i]) <= 1e-15
        if hit.any():
            out[i] = 0.0
            out[i, np.argmax(hit)] = 1.0
        else:
            q = w / d[i]
            out[i] = q / q.sum()
    return out


@dataclass
class ShiftInvert:
    """(G - sigma I)^-1 of the collocated generator at size ``N``, applied by the block reduction.

    ``A0`` (n, n), ``mats`` the delayed matrices and ``taus`` their (positive) delays, as
    :func:`ctcr.collocation.active_terms` returns them.
    """

    A0: np.ndarray
    mats: tuple
    taus: np.ndarray
    N: int

    def __post_init__(self):
        self.A0 = np.asarray(self.A0, dtype=float)
        self.n = self.A0.shape[0]
        self.taus = np.asarray(self.taus, dtype=float).reshape(-1)
        tmax = float(self.taus.max())
        x, D = chebyshev(self.N)
        self.Dc = D * (2.0 / tmax)
        # rows of the Lagrange basis at theta = -tau_k, i.e. x = 1 - 2 tau_k / tau_max
        self.L = lagrange_rows(x, 1.0 - 2.0 * self.taus / tmax)
        self.Astack = np.array(self.mats, dtype=float).reshape(len(self.mats), self.n, self.n)
        self.size = self.n * (self.N + 1)

    def factor(self, sigma: complex):
        """The factors of one shift: (LU of S, q, LU of Delta_N(sigma), e)."""
        sigma = complex(sigma)
        N = self.N
        S = self.Dc[1:, 1:] - sigma * np.eye(N)
        luS = sla.lu_factor(S.astype(complex), check_finite=False)
        q = -sla.lu_solve(luS, self.Dc[1:, 0].astype(complex), check_finite=False)
        e = self.L[:, 0] + self.L[:, 1:] @ q
        Delta = sigma * np.eye(self.n) - self.A0 - np.tensordot(e, self.Astack, axes=1)
        luD = sla.lu_factor(Delta, check_finite=False)
        for lu, _ in (luS, luD):
            d = np.abs(np.diag(lu))
            if not np.all(np.isfinite(d)) or d.min() <= 1e-14 * max(d.max(), 1e-300):
                raise np.linalg.LinAlgError(f"the shift {sigma} is an eigenvalue to rounding")
        return luS, q, luD, e

    def operator(self, sigma: complex) -> spla.LinearOperator:
        """The LinearOperator b -> (G - sigma I)^-1 b (complex, of size n (N + 1))."""
        luS, q, luD, _ = self.factor(sigma)
        n, N, L, Ast = self.n, self.N, self.L, self.Astack

        def solve(b):
            B = np.asarray(b, dtype=complex).reshape(N + 1, n)
            Y = sla.lu_solve(luS, B[1:], check_finite=False)  # (N, n)
            z = L[:, 1:] @ Y  # (m, n): sum_j l_j(-tau_k) y_j
            rhs = B[0] - np.einsum("kij,kj->i", Ast, z)
            x0 = -sla.lu_solve(luD, rhs, check_finite=False)
            X = np.empty((N + 1, n), dtype=complex)
            X[0] = x0
            X[1:] = q[:, None] * x0[None, :] + Y
            return X.reshape(-1)

        def matmat(Bm):
            return np.column_stack([solve(Bm[:, j]) for j in range(Bm.shape[1])])

        return spla.LinearOperator(
            (self.size, self.size), matvec=solve, matmat=matmat, dtype=complex
        )


def nearest_eigenvalues(op: ShiftInvert, sigma: complex, k: int, seed: int = 0):
    """The ``k`` eigenvalues of the collocated generator nearest ``sigma`` and the disc covered.

    Returns
    -------
    (lam, radius) : (ndarray of complex, float)
        ``lam`` the eigenvalues found (those ARPACK reports converged), ``radius`` the distance
        from ``sigma`` of the farthest of them: every eigenvalue of the discretisation strictly
        inside the disc |lambda - sigma| < radius is in ``lam`` when all k converged (radius 0
        otherwise). The start vector is seeded, so the result is reproducible.

    Raises
    ------
    scipy.sparse.linalg.ArpackError
        When ARPACK fails outright (the caller falls back to the dense eigenproblem).
    numpy.linalg.LinAlgError
        When ``sigma`` is an eigenvalue of the discretisation to rounding (the caller moves it).
    """
    size = op.size
    k = int(min(k, size - 2))
    ncv = int(min(size, max(2 * k + 1, k + 20)))
    rng = np.random.default_rng(seed)
    v0 = rng.standard_normal(size) + 1j * rng.standard_normal(size)
    T = op.operator(sigma)
    try:
        mu = spla.eigs(
            T,
            k=k,
            which="LM",
            ncv=ncv,
            v0=v0,
            tol=ARPACK_TOL,
            return_eigenvectors=False,
            maxiter=MAXITER,
        )
        complete = True
    except spla.ArpackNoConvergence as exc:
        mu = exc.eigenvalues
        complete = False
    mu = mu[np.isfinite(mu) & (mu != 0)]
    lam = sigma + 1.0 / mu
    radius = float(np.max(np.abs(lam - sigma))) if (complete and lam.size) else 0.0
    return lam, radius


def eigenvalues_right_of(op: ShiftInvert, line: float, width: float, k: int, seed: int = 0):
    """Eigenvalues of the collocated generator right of Re s = ``line``, by a Cayley transform.

    C = (G - sigma I)^-1 (G - alpha I), sigma = line + width, alpha = line - width, maps an
    eigenvalue lambda to mu = (lambda - alpha) / (lambda - sigma), and |mu| > 1 exactly when
    Re lambda > line (the line is the bisector of alpha and sigma): the eigenvalues right of the
    line are those of C of largest modulus (Meerbergen & Roose, IMA J. Numer. Anal. 16, 1996, on
    Cayley transforms for the rightmost eigenvalues). C = I + 2 width (G - sigma I)^-1 costs the
    same as the shift-invert operator. ARPACK returns the ``k`` of largest |mu|.

    Returns
    -------
    (lam, complete) : (ndarray of complex, bool)
        The eigenvalues found; ``complete`` when all k converged and the smallest |mu| among them
        is below 1, so that every eigenvalue of the discretisation right of the line is in
        ``lam``.
    """
    size = op.size
    k = int(min(k, size - 2))
    ncv = int(min(size, max(2 * k + 1, k + 30)))
    sigma = complex(line + width)
    T = op.operator(sigma)
    scale = 2.0 * width
    C = spla.LinearOperator(T.shape, matvec=lambda b: b + scale * T.matvec(b), dtype=complex)
    rng = np.random.default_rng(seed)
    v0 = rng.standard_normal(size) + 1j * rng.standard_normal(size)
    try:
        mu = spla.eigs(
            C,
            k=k,
            which="LM",
            ncv=ncv,
            v0=v0,
            tol=ARPACK_TOL,
            return_eigenvectors=False,
            maxiter=MAXITER,
        )
        converged = True
    except spla.ArpackNoConvergence as exc:
        mu = exc.eigenvalues
        converged = False
    mu = mu[np.isfinite(mu) & (mu != 1)]
    lam = sigma + scale / (mu - 1.0)
    complete = bool(converged and mu.size == k and np.min(np.abs(mu)) < 1.0)
    return lam, complete
