"""The line problem of the spectral delay space: unimodular z where C + z A has an imaginary
eigenvalue.

On a line of the torus every phase but one is fixed, so M = C + z A with C complex (everything
fixed) and A real (the matrix whose phase z = exp(-i nu) is free). The kernel points on the line
are the unimodular z for which C + z A has an eigenvalue s = i omega. Two exact routes:

Kronecker route (any A). If C + z A has the eigenvalue i omega, conj(C) + conj(z) A has -i omega,
so the Kronecker sum is singular; with conj(z) = 1/z on the unit circle this is the quadratic
eigenvalue problem

    z^2 (A (x) I) + z [ C (x) I + I (x) conj(C) ] + (I (x) A) = 0,

a generalised eigenproblem of size 2 n^2 (Ergenc, Olgac & Fazelinia, SIAM J. Control Optim.
46(1), 2007; Louisell, 2001; Chen, Gu & Nett, 1995, for one delay).

Low-rank route (rank A = r < n). det(s I - C - z A) has degree r in z: with A = U V^T,
det(s I - C - z A) = det(s I - C) det(I_r - z G(s)), G(s) = V^T (s I - C)^{-1} U (matrix
determinant lemma). A unimodular z and s = i omega solve it iff G(i omega) has the eigenvalue
mu = 1/z on the unit circle; conj(G(i omega)) = G_c(i omega), G_c(s) = -V^T (s I + conj C)^{-1} U,
then has 1/mu, so det(I - G(s) (x) G_c(s)) = 0. That is the characteristic polynomial of the
2 n r matrix

    T = [[ C (x) I_r,   -U (x) V^T      ],
         [ V^T (x) U,   -I_r (x) conj(C) ]],

(the closed loop of G (x) I and I (x) G_c in series): if (C + z A) x = i omega x with |z| = 1,
then [x (x) conj(V^T x); -z (V^T x) (x) conj(x)] is an eigenvector of T for i omega. So the
frequencies are the imaginary eigenvalues of T, and z = 1/mu follows from the r x r matrix
G(i omega). For r = 1 (a single-input or single-output line) T has size 2 n, and this is the
level-set test |g(i omega)| = 1 of Boyd, Balakrishnan & Kabamba (Math. Control Signals Systems 2,
1989) for a scalar transfer function. The test is necessary, not sufficient: the callers check
every candidate against the eigenvalues of C + z A and polish it.

The route is picked by the numerical rank of A: low-rank when r < n, Kronecker otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .errors import InputError

__all__ = [
    "METHODS",
    "UNIMODULAR_TOL",
    "LineSolver",
    "line_solver",
    "no_crossing_certificate",
    "unimodular_solutions",
]

# A computed solution is accepted as unimodular within this distance of the unit circle (and a
# computed eigenvalue of T as imaginary within this distance of the axis, relative to ||T||):
# eigenvalues carry errors of order machine eps for simple roots and sqrt(eps) ~ 1.5e-8 at double
# roots (tangencies), so 1e-6 keeps tangential contacts with a margin of about 70; false candidates
# are removed by the eigenvalue check and the Newton polish of the callers.
UNIMODULAR_TOL = 1e-6

METHODS = ("auto", "kronecker", "lowrank")


def numerical_rank(A, s=None):
    """Rank of ``A`` with the usual threshold max(shape) * eps * sigma_max (as numpy's)."""
    if s is None:
        s = np.linalg.svd(A, compute_uv=False)
    if s.size == 0 or s[0] == 0:
        return 0
    return int(np.sum(s > max(A.shape) * np.finfo(float).eps * s[0]))


@dataclass(frozen=True)
class LineSolver:
    """Solver of the line problem for one free matrix ``A``, set up once and reused per line.

    ``method`` is ``"kronecker"`` or ``"lowrank"``; for the low-rank route ``U`` (n, r) and
    ``V`` (n, r) are real with A = U V^T (from the SVD, each factor carrying sqrt(sigma)).
    """

    A: np.ndarray
    method: str
    U: np.ndarray | None = None
    V: np.ndarray | None = None

    @property
    def rank(self) -> int:
        return self.A.shape[0] if self.U is None else self.U.shape[1]

    def __call__(self, C) -> np.ndarray:
        """Unimodular z (1-D complex, projected onto the unit circle) for the fixed part ``C``."""
        C = np.asarray(C, dtype=complex)
        if self.method == "kronecker":
            return _kronecker(self.A, C)
        return _lowrank(self.U, self.V, C)


def line_solver(A, method: str = "auto") -> LineSolver:
    """A :class:`LineSolver` for the free matrix ``A``, the route picked by rank for ``"auto"``."""
    if method not in METHODS:
        raise InputError("method", method, f"must be one of {', '.join(METHODS)}")
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if method == "kronecker":
        return LineSolver(A, "kronecker")
    Us, s, Vh = np.linalg.svd(A)
    r = numerical_rank(A, s)
    if method == "auto" and r >= n:
        return LineSolver(A, "kronecker")
    r = max(r, 1)  # A = 0: a rank-one zero factor keeps the shapes valid (no solution)
    root = np.sqrt(s[:r])
    return LineSolver(A, "lowrank", Us[:, :r] * root, Vh[:r].T * root)


def unimodular_solutions(Ak, C, method: str = "auto") -> np.ndarray:
    """Unimodular z for which ``C + z Ak`` may have an imaginary eigenvalue (see module doc).

    Parameters
    ----------
    Ak : (n, n) real array, the matrix whose phase is unknown.
    C : (n, n) complex array, everything else in M.
    method : ``"auto"`` (by the rank of ``Ak``), ``"kronecker"`` or ``"lowrank"``.

    Returns
    -------
    z : 1-D complex array of the solutions within UNIMODULAR_TOL of the unit circle,
        projected onto it.
    """
    return line_solver(Ak, method)(C)


def _kronecker(Ak, C):
    n = C.shape[0]
    eye = np.eye(n)
    Q2 = np.kron(Ak, eye)
    Q1 = np.kron(C, eye) + np.kron(eye, np.conj(C))
    Q0 = np.kron(eye, Ak)
    N = n * n
    # First companion linearisation: [0 I; -Q0 -Q1] - z [I 0; 0 Q2].
    L = np.zeros((2 * N, 2 * N), dtype=complex)
    L[:N, N:] = np.eye(N)
    L[N:, :N] = -Q0
    L[N:, N:] = -Q1
    R = np.zeros((2 * N, 2 * N), dtype=complex)
    R[:N, :N] = np.eye(N)
    R[N:, N:] = Q2
    alpha, beta = sla.eig(L, R, right=False, homogeneous_eigvals=True)
    ok = np.abs(beta) > 1e-12 * np.maximum(np.abs(alpha), 1e-300)
    z = alpha[ok] / beta[ok]
    z = z[np.abs(np.abs(z) - 1.0) < UNIMODULAR_TOL]
    return z / np.abs(z)


def _lowrank(U, V, C):
    n, r = U.shape
    Ir = np.eye(r)
    T = np.block([[np.kron(C, Ir), -np.kron(U, V.T)], [np.kron(V.T, U), -np.kron(Ir, np.conj(C))]])
    lam = np.linalg.eigvals(T)
    size = np.linalg.norm(C, 1) + np.linalg.norm(U, 1) * np.linalg.norm(V, 1)
    omegas = lam.imag[np.abs(lam.real) <= UNIMODULAR_TOL * max(size, 1e-300)]
    out = []
    for w in omegas:
        D = 1j * w * np.eye(n) - C
        try:
            G = V.T @ np.linalg.solve(D, U)
            mu = np.linalg.eigvals(G)
            mu = mu[np.isfinite(mu)]
            z = 1.0 / mu[np.abs(mu) > 0]
        except np.linalg.LinAlgError:
            # i omega is also an eigenvalue of C: roots z of det(D - z U V^T) from the pencil.
            al, be = sla.eig(D, U @ V.T, right=False, homogeneous_eigvals=True)
            good = np.abs(be) > 1e-12 * np.maximum(np.abs(al), 1e-300)
            z = al[good] / be[good]
        out.append(z[np.abs(np.abs(z) - 1.0) < UNIMODULAR_TOL])
    if not out:
        return np.zeros(0, complex)
    z = np.concatenate(out)
    return z / np.abs(z)


def no_crossing_certificate(A0, delayed) -> bool:
    """True if no root can sit on the imaginary axis for any delays (a sufficient test).

    If sigma_min(i omega I - A0) > gamma = sum_k ||A_k||_2 for every real omega, then
    i omega I - A0 - sum_k A_k exp(-i omega tau_k) is nonsingular for every omega and every
    delays. sigma_min(A0 - i omega I) = gamma somewhere iff the Hamiltonian matrix
    H = [[A0, -gamma I], [gamma I, -A0^T]] has an imaginary eigenvalue i omega (Byers, SIAM J.
    Sci. Stat. Comput. 9(5), 1988); sigma_min grows without bound with |omega|, so with no
    imaginary eigenvalue of H and sigma_min(A0) > gamma at omega = 0 the bound holds everywhere.
    The eigenvalues of H are accepted as off the axis only beyond UNIMODULAR_TOL * ||H||, and
    gamma is enlarged by the same relative amount, so rounding cannot fake a certificate.
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    gamma = sum(np.linalg.norm(np.asarray(Ak, float), 2) for Ak in delayed)
    if gamma == 0:
        return not np.any(
            np.abs(np.linalg.eigvals(A0).real)
            <= UNIMODULAR_TOL * max(np.linalg.norm(A0, 2), 1e-300)
        )
    gamma *= 1.0 + UNIMODULAR_TOL
    if np.linalg.svd(A0, compute_uv=False)[-1] <= gamma:
        return False
    eye = np.eye(n)
    H = np.block([[A0, -gamma * eye], [gamma * eye, -A0.T]])
    lam = np.linalg.eigvals(H)
    return bool(np.all(np.abs(lam.real) > UNIMODULAR_TOL * np.linalg.norm(H, 2)))
