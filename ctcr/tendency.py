"""Root tendency: how a root on the imaginary axis moves as the delays change.

At a root s = i omega of det(Delta(s, tau)) = 0 with right and left null vectors v, w,

    ds/dtau_k = -(w^H dDelta/dtau_k v) / (w^H dDelta/ds v),
    dDelta/dtau_k = s A_k exp(-s tau_k),   dDelta/ds = I + sum_j tau_j A_j exp(-s tau_j).

With v, w the eigenvectors of M(nu) for the eigenvalue i omega (normalised w^T v = 1) and
a_k = w^T A_k exp(-i nu_k) v (see :func:`ctcr.torus.branch_data`), this is
ds/dtau_k = -s a_k / (1 + sum_j tau_j a_j). The sign of Re(ds/dtau_k) is the same on a kernel
point and on all its offspring (Olgac & Sipahi, IEEE TAC 2002, Proposition 2); the magnitude is not.
"""

from __future__ import annotations

import numpy as np

__all__ = ["root_tendency"]


def root_tendency(tau, omega, a):
    """ds/dtau (P, m) at offspring points ``tau`` (P, m) with frequencies ``omega`` (P,)."""
    tau = np.atleast_2d(np.asarray(tau, dtype=float))
    a = np.atleast_2d(np.asarray(a, dtype=complex))
    s = 1j * np.asarray(omega, dtype=float).reshape(-1)
    denom = 1.0 + np.sum(tau * a, axis=1)
    return -s[:, None] * a / denom[:, None]
