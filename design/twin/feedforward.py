"""The reference trajectory of a linear plant and its model-inverting input, as phasors.

A reference ``X_d,i = a_i sin(w_i t)`` (the seed paper's eq. (14) generalised) fixes the
referenced states; at each frequency ``w`` the free states and the input follow from
``(i w I - A) Xh = B Uh``, solved by least squares. A zero residual (relative ``1e-8``: a
consistent system solved by a backward-stable least-squares routine leaves about ``1e-16`` times
its condition number, an inconsistent one O(1)) makes ``X_d`` a trajectory of the plant and
``u_d`` its exact model inverse, eq. (7) generalised: for the cart-pendulum, whose lower rows of B
are invertible, it is eq. (7) itself. Otherwise tracking is by feedback only (``u_d = 0``).

References
----------
B. A. Francis, "The linear multivariable regulator problem", SIAM J. Control Optim. 15(3), 1977
(the regulator equations, of which this is the frequency-domain form for sines).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from design.twin.linear_settings import SineReference, omega

__all__ = ["FeedForward", "feedforward_plan"]

_RESIDUAL_TOL = 1e-8


@dataclass(frozen=True)
class FeedForward:
    """The reference as phasors: ``X_d(t) = sum_w Re(Xh_w e^{i w t})``, ``u_d`` likewise.

    ``mode`` is ``"model-inverting"``, ``"feedback-only"`` or ``"none"`` (no reference);
    ``residual`` the largest relative least-squares residual over the frequencies.
    """

    omegas: tuple
    Xh: tuple
    Uh: tuple
    mode: str
    residual: float
    note: str

    def evaluate(self, t, n: int, p: int):
        t = np.asarray(t, dtype=float)
        X = np.zeros((t.size, n))
        U = np.zeros((t.size, p))
        for w, xh, uh in zip(self.omegas, self.Xh, self.Uh):
            ph = np.exp(1j * w * t)[:, None]
            X += (ph * xh[None, :]).real
            U += (ph * uh[None, :]).real
        return X, U


def feedforward_plan(A, B, state_names, reference: SineReference) -> FeedForward:
    """Phasors of the reference trajectory and its model-inverting input (module docstring)."""
    n, p = B.shape
    names = tuple(state_names)
    if not reference.targets:
        return FeedForward((), (), (), "none", 0.0, "no reference: regulation at the origin")
    fixed = [names.index(k) for k in reference.targets]
    free = [i for i in range(n) if i not in fixed]
    w_of = omega(reference)
    omegas = tuple(sorted(set(w_of.values())))
    Xs, Us, worst = [], [], 0.0
    for w in omegas:
        xf = np.array(
            [-1j * a if w_of[k] == w else 0.0 for k, (a, _) in reference.targets.items()],
            dtype=complex,
        )
        M = 1j * w * np.eye(n) - A
        lhs = np.hstack([M[:, free], -B.astype(complex)])
        rhs = -M[:, fixed] @ xf
        z = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
        res = np.linalg.norm(lhs @ z - rhs)
        scale = np.linalg.norm(lhs, 2) * np.linalg.norm(z) + np.linalg.norm(rhs)
        worst = max(worst, float(res / scale) if scale > 0 else 0.0)
        xh = np.zeros(n, dtype=complex)
        xh[fixed], xh[free] = xf, z[: len(free)]
        Xs.append(xh)
        Us.append(z[len(free) :])
    if worst <= _RESIDUAL_TOL:
        return FeedForward(
            omegas,
            tuple(Xs),
            tuple(Us),
            "model-inverting",
            worst,
            "the reference is a trajectory of the plant: model-inverting "
            "feed-forward (eq. (7) generalised)",
        )
    # feedback only: referenced states and the derivatives the kinematic rows of A demand
    kin = {}
    for i in range(n):
        row = A[i]
        nz = np.nonzero(row)[0]
        if nz.size == 1 and row[nz[0]] == 1.0 and not np.any(B[i]):
            kin[i] = int(nz[0])  # x_i' = x_j
    Xs = []
    for w in omegas:
        xh = np.zeros(n, dtype=complex)
        for k, (a, _) in reference.targets.items():
            if w_of[k] == w:
                xh[names.index(k)] = -1j * a
        known = set(fixed)
        for _ in range(n):
            for i, j in kin.items():
                if i in known and j not in known:
                    xh[j] = 1j * w * xh[i]
                    known.add(j)
        Xs.append(xh)
    return FeedForward(
        omegas,
        tuple(Xs),
        tuple(np.zeros(p, complex) for _ in omegas),
        "feedback-only",
        worst,
        f"the reference is not a trajectory of the plant (relative residual "
        f"{worst:.2g} of the model inversion): feedback-only tracking",
    )
