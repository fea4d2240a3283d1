"""Spectral discretisation of the infinitesimal generator of a delay equation.

Pseudospectral (Chebyshev collocation) differencing of the generator of the solution semigroup
of x' = A0 x + sum_k A_k x(t - tau_k) on the state space C([-tau_max, 0], R^n), after D. Breda,
S. Maset, R. Vermiglio, "Pseudospectral differencing methods for characteristic roots of delay
differential equations", SIAM J. Sci. Comput. 27(2), 2005. The eigenvalues of the n(N+1) matrix
approximate the characteristic roots, the rightmost ones with spectral accuracy in N.
"""

from __future__ import annotations

import numpy as np

__all__ = ["chebyshev", "generator_eigenvalues", "generator_matrices", "generator_matrix"]


def chebyshev(N: int):
    """Chebyshev extremal nodes x_j = cos(j pi / N) and the differentiation matrix (Trefethen)."""
    if N == 0:
        return np.array([1.0]), np.zeros((1, 1))
    j = np.arange(N + 1)
    x = np.cos(np.pi * j / N)
    c = np.where((j == 0) | (j == N), 2.0, 1.0) * (-1.0) ** j
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _lagrange_row(x, t):
    """Values at t of the Lagrange basis on the Chebyshev extremal nodes x (barycentric)."""
    N = len(x) - 1
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    d = t - x
    hit = np.isclose(d, 0.0, atol=1e-15)
    if hit.any():
        row = np.zeros(N + 1)
        row[np.argmax(hit)] = 1.0
        return row
    q = w / d
    return q / q.sum()


def generator_matrix(A0, A, tau, N: int):
    """The n(N+1) collocation matrix; the node theta = 0 comes first."""
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    tau = np.asarray(tau, dtype=float)
    tmax = float(tau.max()) if tau.size else 0.0
    if tmax == 0.0:
        return A0 + sum(A)
    x, D = chebyshev(N)
    theta_scale = 2.0 / tmax  # theta = tmax (x - 1) / 2
    G = np.kron(D * theta_scale, np.eye(n))
    first = np.zeros((n, n * (N + 1)))
    first[:, :n] += A0
    for Ak, tk in zip(A, tau):
        row = _lagrange_row(x, 1.0 - 2.0 * tk / tmax)  # theta = -tk
        first += np.kron(row[None, :], Ak)
    G[:n, :] = first
    return G


def generator_matrices(A0, A, taus, N: int):
    """:func:`generator_matrix` for many delay vectors at once: ``taus`` (P, m), every row with
    a positive largest delay; returns (P, n(N+1), n(N+1)).

    The matrices of one size differ only in the scale 2 / tau_max of the differentiation block
    and in the Lagrange rows of the delays in the first block row, so the Kronecker product is
    formed once and the rows are evaluated for all points together (the same barycentric
    formula as :func:`generator_matrix`).
    """
    A0 = np.asarray(A0, dtype=float)
    n = A0.shape[0]
    taus = np.asarray(taus, dtype=float).reshape(len(taus), -1)
    P = taus.shape[0]
    tmax = taus.max(axis=1)
    x, D = chebyshev(N)
    G = np.kron(D, np.eye(n))[None] * (2.0 / tmax)[:, None, None]
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    first = np.zeros((P, n, n * (N + 1)))
    first[:, :, :n] += A0
    for k, Ak in enumerate(A):
        t = 1.0 - 2.0 * taus[:, k] / tmax  # theta = -tau_k
        d = t[:, None] - x[None, :]
        hit = np.isclose(d, 0.0, atol=1e-15)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = w / d
            rows = q / q.sum(axis=1, keepdims=True)
        anyhit = hit.any(axis=1)
        if anyhit.any():
            one = np.zeros((int(anyhit.sum()), N + 1))
            one[np.arange(one.shape[0]), np.argmax(hit[anyhit], axis=1)] = 1.0
            rows[anyhit] = one
        # kron(row, A_k) for every point: (P, n, (N + 1) n)
        first += (rows[:, None, :, None] * np.asarray(Ak, float)[None, :, None, :]).reshape(
            P, n, (N + 1) * n
        )
    G[:, :n, :] = first
    return G


def generator_eigenvalues(A0, A, tau, N: int):
    """All eigenvalues of the collocation matrix (approximations, spurious ones included)."""
    return np.linalg.eigvals(generator_matrix(A0, A, tau, N))
