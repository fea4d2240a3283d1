"""H-infinity norm of a delayed transfer matrix, computed in the frequency domain.

    G(s) = Delta(s)^-1 B_in,    Delta(s) = s I - A0 - sum_k A_k exp(-s tau_k),
    ||G||_inf = sup_{omega >= 0} sigma_max(G(i omega))

for a stable retarded system (real matrices, so omega < 0 mirrors omega > 0). No rational
approximation of the delays is made: Delta(i omega) is evaluated exactly.

Method
    1. Stability first: with a characteristic root in the closed right half-plane the norm is
       infinite (a root on the axis: a pole of G on the axis; to the right: G is not in H-inf).
       The rightmost roots come from :func:`ctcr.roots.rightmost_roots`.
    2. A frequency beyond which no peak can lie: for omega > c = ||A0|| + sum ||A_k||,
       ``sigma_min(Delta(i omega)) >= omega - c`` (|exp(-i omega tau)| = 1 and Weyl's inequality),
       so ``sigma_max(G(i omega)) <= ||B_in|| / (omega - c)``, which is below the best value
       found so far, gamma, for omega > c + ||B_in|| / gamma.
    3. A sweep of [0, omega_max] on a grid whose spacing resolves the narrowest resonance: a
       root s_j = -sigma_j + i w_j makes a peak of half-width about sigma_j around w_j, so the
       spacing is a quarter of the smallest sigma_j among the rightmost roots (capped to keep
       the grid at most ``max_points``), and every w_j is added to the grid.
    4. Each local maximum of the sweep (and w = 0 when the sweep rises from it) is refined by
       bounded Brent iteration on [w_{i-1}, w_{i+1}] to a relative frequency tolerance of 1e-10;
       near a simple maximum sigma_max is quadratic, so the value is then exact to about
       1e-20 relative, i.e. to rounding.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems",
SIAM, 2014, ch. 7 (the H-infinity norm of time-delay systems and the frequency bound).
S. Boyd, V. Balakrishnan, P. Kabamba, "A bisection method for computing the H-infinity norm of a
transfer matrix", Math. Control Signals Systems 2, 1989 (the delay-free Hamiltonian test that
python-control implements; used in the tests as the independent reference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .errors import InputError
from .roots import AXIS_TOL, rightmost_roots
from .system import DelaySystem, as_matrix, check_delays

__all__ = ["HinfResult", "hinf_norm", "sigma_max"]

_XTOL = 1e-10


@dataclass(frozen=True)
class HinfResult:
    """The H-infinity norm at one delay point.

    ``status`` is ``"finite"`` (``value`` at ``frequency`` rad/s), ``"infinite"`` (a root on
    the imaginary axis) or ``"unstable"`` (a root in the right half-plane: G is not in H-inf);
    ``value`` and ``frequency`` are then None and ``reason`` says why. ``omega_max`` is the
    frequency beyond which sigma_max is provably below ``value``; ``evaluations`` counts
    frequencies evaluated; ``rightmost`` is the dominant root.
    """

    tau: tuple
    status: str
    value: float | None
    frequency: float | None
    omega_max: float | None
    evaluations: int
    rightmost: complex
    reason: str = ""

    @property
    def finite(self) -> bool:
        return self.status == "finite"

    def to_dict(self) -> dict:
        return {
            "tau": list(self.tau),
            "status": self.status,
            "value": self.value,
            "frequency_rad_s": self.frequency,
            "omega_max_rad_s": self.omega_max,
            "evaluations": self.evaluations,
            "rightmost": [self.rightmost.real, self.rightmost.imag],
            "reason": self.reason,
        }


def sigma_max(system: DelaySystem, B_in, tau, omega) -> np.ndarray:
    """``sigma_max(G(i omega))`` for an array of frequencies (rad/s), vectorised."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    n = system.n
    D = 1j * w[:, None, None] * np.eye(n)[None] - system.A0[None]
    for Ak, tk in zip(system.A, tau):
        D = D - np.exp(-1j * w * tk)[:, None, None] * Ak[None]
    G = np.linalg.solve(D, np.broadcast_to(B_in.astype(complex), (w.size,) + B_in.shape))
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def hinf_norm(
    system: DelaySystem, B_in, tau, *, max_points: int = 200_000, roots=None
) -> HinfResult:
    """``sup_omega sigma_max(G(i omega))`` of ``G(s) = Delta(s)^-1 B_in`` at the delays ``tau``.

    Parameters
    ----------
    system : DelaySystem
        x' = A0 x + sum A_k x(t - tau_k) (+ B_in w): a retarded system.
    B_in : (n, p) array
        Input matrix of the disturbance ``w``; the output is the full state.
    tau : sequence of float
        The delay point.
    max_points : int
        Cap on the sweep's grid (the spacing grows beyond it; the roots' frequencies stay in).
    roots : ctcr.roots.RootsResult, optional
        The rightmost roots at ``tau`` if already computed.

    Returns
    -------
    HinfResult
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    tau = tuple(float(t) for t in check_delays(tau, system.m))
    B = as_matrix(B_in, "B_in", rows=system.n)
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 100:
        raise InputError("max_points", max_points, "must be an integer >= 100")
    rr = roots if roots is not None else rightmost_roots(system, tau, count=6)
    dom = rr.dominant
    scale = max(1.0, abs(dom))
    if abs(dom.real) <= AXIS_TOL * scale:
        return HinfResult(
            tau,
            "infinite",
            None,
            None,
            None,
            0,
            dom,
            f"a characteristic root on the imaginary axis ({dom.real:.3g} "
            f"{dom.imag:+.4g}i): G has a pole at {abs(dom.imag):.4g} rad/s",
        )
    if dom.real > 0:
        return HinfResult(
            tau,
            "unstable",
            None,
            None,
            None,
            0,
            dom,
            f"unstable: rightmost root {dom.real:.4g} {dom.imag:+.4g}i, so G is "
            "not in H-infinity (the norm is infinite)",
        )
    c = float(np.linalg.norm(system.A0, 2) + sum(np.linalg.norm(Ak, 2) for Ak in system.A))
    bnorm = float(np.linalg.norm(B, 2))
    g0 = float(sigma_max(system, B, tau, [0.0])[0])
    evals = 1
    if g0 == 0.0 and bnorm == 0.0:
        return HinfResult(tau, "finite", 0.0, 0.0, 0.0, evals, dom, "B_in is zero")
    # an upper end from the best value known so far (at least the static gain)
    best = max(g0, float(sigma_max(system, B, tau, [c + 1.0])[0]))
    evals += 1
    w_max = c + bnorm / best
    sig = [-z.real for z in rr.roots if z.real < 0]
    spacing = max(0.25 * min(sig), w_max / max_points)
    grid = np.union1d(
        np.arange(0.0, w_max + spacing, spacing),
        [abs(z.imag) for z in rr.roots if abs(z.imag) <= w_max],
    )
    vals = sigma_max(system, B, tau, grid)
    evals += grid.size
    i = int(np.argmax(vals))
    best_w, best = float(grid[i]), float(vals[i])
    peaks = [
        j for j in range(1, grid.size - 1) if vals[j] >= vals[j - 1] and vals[j] >= vals[j + 1]
    ]
    if vals.size > 1 and vals[0] >= vals[1]:
        peaks.insert(0, 0)
    # refine the peaks that could beat the best one (at least within the grid's resolution)
    for j in sorted(peaks, key=lambda j: -vals[j])[:64]:
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
        res = minimize_scalar(
            lambda w: -float(sigma_max(system, B, tau, [w])[0]),
            bounds=(a, b),
            method="bounded",
            options={"xatol": _XTOL * max(1.0, b)},
        )
        evals += int(res.nfev)
        if -res.fun > best:
            best, best_w = float(-res.fun), float(res.x)
    w_max = c + bnorm / best
    return HinfResult(
        tau,
        "finite",
        best,
        best_w,
        float(w_max),
        evals,
        dom,
        "peak of sigma_max(G(i w)) over [0, omega_max]; beyond omega_max "
        "sigma_max < ||B|| / (w - ||A0|| - sum ||A_k||) <= the peak",
    )
