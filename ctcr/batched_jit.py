"""The compiled Newton kernel of :func:`ctcr.batched.newton_certified` (optional: numba).

Imported only when the kernel is asked for (``CTCR_JIT=1`` or ``kernel="jit"``), and
``newton_kernel`` is None where numba is not installed:
:mod:`ctcr.batched` keeps the vectorised numpy kernel as the reference, and
tests/test_dominant_kernels.py runs both on the same starts. Here each root is iterated to its
end in compiled code: the characteristic matrices, an LU factorisation with partial pivoting
(pivot by |Re| + |Im|, as LAPACK's zgesv), the solve with the n + 1 right-hand sides
[Delta', b] and the trace, with the stopping rule of :func:`ctcr.collocation.newton_roots`.
The compiled code is cached next to the module (numba's ``cache=True``), so that only the first
process after an install pays the compilation.
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError:  # the kernel is optional: ctcr.batched.jit_kernel then gives None
    numba = None

__all__ = ["newton_kernel", "newton_loop"]


def newton_loop(A0, Ak, taus, s0, maxit, step_tol, exp_max, b, norms):  # pragma: no cover
    """Newton from each start: (iterates, converged, failed, bound of sigma_min at the end).

    ``Ak`` (m, n, n) float, ``taus`` (c, m), ``norms`` the 2-norms of the A_k (m,). The bound is
    |b| / |Delta(s_k)^-1 b| at the iterate before the last step plus the move of Delta over
    that step (see :func:`ctcr.batched.newton_certified`); inf where not converged.
    """
    n = A0.shape[0]
    m = Ak.shape[0]
    c = s0.shape[0]
    s_out = s0.copy()
    conv = np.zeros(c, np.bool_)
    failed = np.zeros(c, np.bool_)
    bound = np.full(c, np.inf)
    D = np.empty((n, n), np.complex128)
    X = np.empty((n, n + 1), np.complex128)
    E = np.empty(m, np.complex128)
    piv_inv = np.empty(n, np.complex128)
    sqn = np.sqrt(n)
    for r in range(c):
        s = s0[r]
        tmax = 0.0
        for k in range(m):
            tmax = max(tmax, taus[r, k])
        for _ in range(maxit):
            for k in range(m):
                E[k] = np.exp(-s * taus[r, k])
            for i in range(n):
                for j in range(n):
                    d = -A0[i, j] + 0j
                    p = 0j
                    for k in range(m):
                        a = Ak[k, i, j]
                        d -= E[k] * a
                        p += taus[r, k] * E[k] * a
                    D[i, j] = d
                    X[i, j] = p
                D[i, i] += s
                X[i, i] += 1.0
                X[i, n] = b[i]
            finite = True
            for i in range(n):
                for j in range(n):
                    if not (np.isfinite(D[i, j].real) and np.isfinite(D[i, j].imag)):
                        finite = False
            # LU with partial pivoting, applied to the right-hand sides as it goes
            singular = False
            for k in range(n):
                piv = k
                best = abs(D[k, k].real) + abs(D[k, k].imag)
                for i in range(k + 1, n):
                    v = abs(D[i, k].real) + abs(D[i, k].imag)
                    if v > best:
                        best, piv = v, i
                if best == 0.0:
                    singular = True
                    break
                if piv != k:
                    for j in range(n):
                        D[k, j], D[piv, j] = D[piv, j], D[k, j]
                    for j in range(n + 1):
                        X[k, j], X[piv, j] = X[piv, j], X[k, j]
                inv = 1.0 / D[k, k]
                piv_inv[k] = inv
                for i in range(k + 1, n):
                    f = D[i, k] * inv
                    for j in range(k + 1, n):
                        D[i, j] -= f * D[k, j]
                    for j in range(n + 1):
                        X[i, j] -= f * X[k, j]
            tr = 0j
            vnorm = 0.0
            if not singular:
                for j in range(n + 1):
                    for i in range(n - 1, -1, -1):
                        acc = X[i, j]
                        for q in range(i + 1, n):
                            acc -= D[i, q] * X[q, j]
                        X[i, j] = acc * piv_inv[i]
                for i in range(n):
                    tr += X[i, i]
                    vnorm += abs(X[i, n]) ** 2
            ok_tr = (not singular) and np.isfinite(tr.real) and np.isfinite(tr.imag)
            if ok_tr:
                step = 1.0 / tr
            elif finite:
                step = 0j  # an exactly singular Delta(s): s is a root already
            else:
                step = complex(np.nan, np.nan)
            snew = s - step
            if not (np.isfinite(snew.real) and np.isfinite(snew.imag)) or (
                -snew.real * tmax > exp_max
            ):
                failed[r] = True
                break
            st = abs(step)
            if st <= step_tol * (1.0 + abs(snew)):
                bk = 0.0  # an exactly singular Delta: an exact root
                if not singular:
                    bk = sqn / np.sqrt(vnorm) if vnorm > 0.0 else np.inf
                    if np.isnan(bk):
                        bk = np.inf
                move = st
                for k in range(m):
                    move += st * norms[k] * abs(E[k]) * taus[r, k] * np.exp(st * taus[r, k])
                bound[r] = bk + move
                s = snew
                conv[r] = True
                break
            s = snew
        s_out[r] = s
    return s_out, conv, failed, bound


# compiled once per install (numba's cache next to this module); None without numba
newton_kernel = numba.njit(cache=True, nogil=True)(newton_loop) if numba is not None else None
