"""H-infinity norm of a delayed transfer matrix with an output and a feedthrough, exactly.

    G(s) = C Delta(s)^-1 B_in + D,    Delta(s) = s I - A0 - sum_k A_k exp(-s tau_k),
    ||G||_inf = sup_{omega >= 0} sigma_max(G(i omega))

for a stable retarded system (real matrices, so omega < 0 mirrors omega > 0). The output is
``z = C x + D w`` for the disturbance ``w`` entering as ``B_in w``; without C and D it is the full
state (C = I, D = 0). No rational approximation of the delays is made: Delta(i omega) is
evaluated exactly.

The two ends of the frequency axis
    At omega = 0, G(0) = C (-A0 - sum A_k)^-1 B_in + D, the static gain of the delay-free loop
    (the delays drop out). As omega -> infinity, G(i omega) -> D: for a retarded system the
    delayed terms stay bounded (|exp(-i omega tau)| = 1) while i omega I grows, so
    ``||Delta(i omega)^-1|| <= 1 / (omega - c)`` for omega > c = ||A0|| + sum ||A_k|| (Weyl's
    inequality) and ``sigma_max(G(i omega)) <= sigma_max(D) + ||C|| ||B_in|| / (omega - c)``. There
    is no neutral part (no delayed derivative), so no term of G keeps oscillating at full size
    as omega grows: the tail tends to sigma_max(D), which is therefore a lower bound of the norm,
    and the norm itself when no finite frequency exceeds it (it is then approached, not attained).

Method
    1. Stability first: with a characteristic root in the closed right half-plane the norm is
       infinite (a root on the axis: a pole of G on the axis; to the right: G is not in H-inf).
       The rightmost roots come from :func:`ctcr.roots.rightmost_roots`.
    2. A frequency omega_max beyond which the tail bound above is below ``gamma (1 + rtol)``,
       gamma the best value known (at least the static gain and sigma_max(D)).
    3. A sweep of [0, omega_max] on a grid whose spacing resolves the narrowest resonance: a
       root s_j = -sigma_j + i w_j makes a peak of half-width about sigma_j around w_j, so the
       spacing is a quarter of the smallest sigma_j among the rightmost roots (capped to keep
       the grid at most ``max_points``), every w_j is added, and when omega_max is far beyond
       the roots (a feedthrough close to the norm) the grid continues geometrically.
    4. Each local maximum of the sweep (and w = 0 when the sweep rises from it) is refined by
       bounded Brent iteration on [w_{i-1}, w_{i+1}] to a relative frequency tolerance of 1e-10.
    5. Certification by branch and bound: on an interval [a, b] of the grid, sigma_min(Delta)
       and sigma_max(G) are Lipschitz in omega (``||d Delta / d omega|| <= L_D = 1 + sum tau_k
       ||A_k||``), so sigma_min(Delta) >= s_lo = (s_a + s_b - L_D h) / 2 on it and
       ``||dG/d omega|| <= ||C|| ||B_in|| L_D / s_lo^2``; with the end values the maximum of
       sigma_max(G) on the interval is below ``(v_a + v_b + L h) / 2`` (and below
       ``sigma_max(D) + ||C|| ||B_in|| / s_lo``). Intervals whose bound exceeds
       ``gamma (1 + rtol)`` are halved, and their midpoints evaluated (and, if one beats
       gamma, refined), until none does: the norm then lies in ``[value, upper]`` with
       ``upper <= value (1 + rtol)``, proved, not sampled.

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems",
SIAM, 2014, ch. 7 (the H-infinity norm of time-delay systems and the frequency bound).
S. Boyd, V. Balakrishnan, P. Kabamba, "A bisection method for computing the H-infinity norm of a
transfer matrix", Math. Control Signals Systems 2, 1989 (the delay-free Hamiltonian test that
python-control implements; used in the tests as the independent reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from .errors import InputError
from .roots import rightmost_roots
from .system import DelaySystem, as_matrix, check_delays

__all__ = ["HinfResult", "hinf_norm", "output_matrices", "sigma_max"]

_XTOL = 1e-10
#: Rounds of interval halving at most in the certification (each halves the widest offenders).
_MAX_ROUNDS = 80


@dataclass(frozen=True)
class HinfResult:
    """The H-infinity norm at one delay point.

    ``status`` is ``"finite"`` (``value`` at ``frequency`` rad/s; ``frequency`` is ``math.inf``
    when the norm is the limit sigma_max(D) as omega -> infinity, approached but not attained),
    ``"infinite"`` (a root on the imaginary axis) or ``"unstable"`` (a root in the right
    half-plane: G is not in H-inf); ``value`` and ``frequency`` are then None and ``reason``
    says why. ``upper`` is the proven upper bound of the norm (the norm lies in ``[value,
    upper]``); ``omega_max`` the frequency beyond which sigma_max is provably below ``upper``;
    ``evaluations`` counts frequencies evaluated; ``rightmost`` is the dominant root.
    """

    tau: tuple
    status: str
    value: float | None
    frequency: float | None
    omega_max: float | None
    evaluations: int
    rightmost: complex
    reason: str = ""
    upper: float | None = None

    @property
    def finite(self) -> bool:
        return self.status == "finite"

    def to_dict(self) -> dict:
        """Plain data (JSON without NaN or infinity: a norm at infinite frequency has
        ``frequency_rad_s`` None and ``at_infinity`` true)."""
        at_inf = self.frequency is not None and math.isinf(self.frequency)
        return {
            "tau": list(self.tau),
            "status": self.status,
            "value": self.value,
            "upper": self.upper,
            "frequency_rad_s": None if at_inf else self.frequency,
            "at_infinity": at_inf,
            "omega_max_rad_s": self.omega_max,
            "evaluations": self.evaluations,
            "rightmost": [self.rightmost.real, self.rightmost.imag],
            "reason": self.reason,
        }


def output_matrices(n: int, p: int, C=None, D=None) -> tuple[np.ndarray, np.ndarray]:
    """The checked output matrix ``C`` (q x n; default the identity) and feedthrough ``D``
    (q x p; default zero) of ``z = C x + D w`` for ``n`` states and ``p`` disturbance inputs.

    Raises
    ------
    InputError
        Naming ``C`` or ``D`` and the shapes when they do not fit.
    """
    Cm = np.eye(n) if C is None else as_matrix(C, "C")
    if Cm.shape[1] != n:
        raise InputError("C", C, f"must be q x {n} (one column per state), is {_shape(Cm)}")
    q = Cm.shape[0]
    Dm = np.zeros((q, p)) if D is None else as_matrix(D, "D")
    if Dm.shape != (q, p):
        raise InputError(
            "D",
            D,
            f"must be {q} x {p} (the rows of C by the columns of B_in), is {_shape(Dm)}",
        )
    return Cm, Dm


def _shape(M: np.ndarray) -> str:
    return f"{M.shape[0]} x {M.shape[1]}"


def _evaluate(system: DelaySystem, B, tau, omega, C, D, derivative: bool = False):
    """sigma_max(G(i w)) for an array of frequencies; with ``derivative`` the tuple of it,
    sigma_min(Delta), ||Delta^-1 B||, ||C Delta^-1||, ||Delta'||, G and dG/dw (``-C Delta^-1
    Delta' Delta^-1 B``) at each, Delta' = dDelta/dw = i (I + sum tau_k A_k exp(-i w tau_k))."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    n = system.n
    eye = np.eye(n)[None]
    Dl = 1j * w[:, None, None] * eye - system.A0[None]
    for Ak, tk in zip(system.A, tau):
        Dl = Dl - np.exp(-1j * w * tk)[:, None, None] * Ak[None]
    if not derivative:
        X = np.linalg.solve(Dl, np.broadcast_to(B.astype(complex), (w.size,) + B.shape))
        G = C[None] @ X + D[None] if C is not None else X
        return np.linalg.svd(G, compute_uv=False)[:, 0]
    inv = np.linalg.inv(Dl)
    X = inv @ B
    Y = C[None] @ inv
    G = C[None] @ X + D[None]
    dDl = 1j * eye + sum(
        (1j * tk * np.exp(-1j * w * tk))[:, None, None] * Ak[None] for Ak, tk in zip(system.A, tau)
    )
    Gp = -(Y @ dDl @ X)

    def norm(M):
        return np.linalg.svd(M, compute_uv=False)[:, 0]

    smin = np.linalg.svd(Dl, compute_uv=False)[:, -1]
    # r >= ||Delta^-1 Delta'||, r2 >= ||Delta^-1 Delta''||, from ||Delta^-1 A_k|| (often far
    # below ||A_k|| / sigma_min: A_k = -B K_k has the range of B)
    ia = [norm(inv @ Ak) for Ak in system.A]
    r = 1.0 / smin + sum(tk * q for tk, q in zip(tau, ia))
    r2 = sum(tk * tk * q for tk, q in zip(tau, ia))
    return norm(G), smin, norm(X), norm(Y), norm(dDl), G, Gp, r, r2


def sigma_max(system: DelaySystem, B_in, tau, omega, *, C=None, D=None) -> np.ndarray:
    """``sigma_max(G(i omega))`` for an array of frequencies (rad/s), vectorised.

    ``G = C Delta^-1 B_in + D``; without C and D the output is the full state.
    """
    B = np.asarray(B_in, dtype=float)
    if C is None and D is None:
        return _evaluate(system, B, tau, omega, None, None)
    Cm, Dm = output_matrices(system.n, B.shape[1], C, D)
    return _evaluate(system, B, tau, omega, Cm, Dm)


def hinf_norm(
    system: DelaySystem,
    B_in,
    tau,
    *,
    C=None,
    D=None,
    rtol: float = 1e-7,
    max_points: int = 200_000,
    roots=None,
) -> HinfResult:
    """``sup_omega sigma_max(G(i omega))`` of ``G(s) = C Delta(s)^-1 B_in + D`` at ``tau``.

    Parameters
    ----------
    system : DelaySystem
        x' = A0 x + sum A_k x(t - tau_k) + B_in w: a retarded system.
    B_in : (n, p) array
        Input matrix of the disturbance ``w``.
    tau : sequence of float
        The delay point.
    C : (q, n) array, optional
        Output matrix of the performance output ``z = C x + D w``; default the full state.
    D : (q, p) array, optional
        Feedthrough from ``w`` to ``z``; default zero.
    rtol : float
        Relative width of the proven enclosure ``[value, upper]`` of the norm.
    max_points : int
        Cap on the sweep's grid (the spacing grows beyond it; the roots' frequencies stay in,
        and the certification halves intervals wherever the bound asks for it).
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
    Cm, Dm = output_matrices(system.n, B.shape[1], C, D)
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 100:
        raise InputError("max_points", max_points, "must be an integer >= 100")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 1e-13 <= rtol <= 0.1:
        raise InputError("rtol", rtol, "must be a number in [1e-13, 0.1]")
    rr = roots if roots is not None else rightmost_roots(system, tau, count=6)
    dom = rr.dominant
    if rr.unstable_count() > 0:  # a root certainly right of the axis, whatever is near it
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
    if rr.on_axis():  # a root within its error of the axis (ctcr.balance's axis test)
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
    return _certified_peak(system, B, Cm, Dm, tau, rr, dom, rtol, max_points)


def _certified_peak(system, B, C, D, tau, rr, dom, rtol, max_points) -> HinfResult:
    """Steps 2 to 5 of the method for a stable system."""
    c = float(np.linalg.norm(system.A0, 2) + sum(np.linalg.norm(Ak, 2) for Ak in system.A))
    norms = [float(np.linalg.norm(Ak, 2)) for Ak in system.A]
    lip = 1.0 + sum(t * a for a, t in zip(norms, tau))
    lip2 = sum(t * t * a for a, t in zip(norms, tau))
    cb = float(np.linalg.norm(C, 2) * np.linalg.norm(B, 2))
    dn = float(np.linalg.norm(D, 2))
    consts = (c, cb, dn, lip, lip2, float(np.linalg.norm(C, 2)))

    def ev(w, derivative=False):
        return _evaluate(system, B, tau, w, C, D, derivative)

    if cb == 0.0:  # G is the constant D
        return HinfResult(tau, "finite", dn, 0.0, 0.0, 1, dom, "C B_in is zero: G = D", dn)
    v0 = ev([0.0, c + 1.0])
    evals = 2
    best_w, best = (0.0, float(v0[0])) if v0[0] >= v0[1] else (c + 1.0, float(v0[1]))

    def omega_max(best):
        gamma = max(best, dn)
        return c + cb / (gamma * (1.0 + rtol) - dn)

    w_max = omega_max(best)
    sig = [-z.real for z in rr.roots if z.real < 0]
    w_roots = [abs(z.imag) for z in rr.roots]
    w_fine = min(w_max, max(2.0 * (c + 1.0), 2.0 * max(w_roots)))
    spacing = max(0.25 * min(sig), w_fine / max_points)
    parts = [np.arange(0.0, w_fine + spacing, spacing), [w for w in w_roots if w <= w_max]]
    if w_max > w_fine + spacing:
        ratio = 1.0 + min(0.01, spacing / w_fine)
        count = min(max_points, int(math.log(w_max / w_fine) / math.log(ratio)) + 2)
        parts.append(np.geomspace(w_fine, w_max, count))
    grid = np.unique(np.concatenate([np.asarray(p, dtype=float) for p in parts]))
    data = ev(grid, True)
    vals = data[0]
    evals += grid.size
    i = int(np.argmax(vals))
    if vals[i] > best:
        best_w, best = float(grid[i]), float(vals[i])
    peaks = [
        j for j in range(1, grid.size - 1) if vals[j] >= vals[j - 1] and vals[j] >= vals[j + 1]
    ]
    if vals.size > 1 and vals[0] >= vals[1]:
        peaks.insert(0, 0)

    def refine(a, b):
        res = minimize_scalar(
            lambda w: -float(ev([w])[0]),
            bounds=(a, b),
            method="bounded",
            options={"xatol": _XTOL * max(1.0, b)},
        )
        return float(-res.fun), float(res.x), int(res.nfev)

    # refine the peaks that could beat the best one (at least within the grid's resolution)
    for j in sorted(peaks, key=lambda j: -vals[j])[:64]:
        val, w, nfev = refine(grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)])
        evals += nfev
        if val > best:
            best, best_w = val, w
    # branch and bound: keep the intervals whose proven bound could beat gamma (1 + rtol),
    # halve them, repeat; an interval once below the bound stays below (gamma only grows)
    lo = grid[:-1]
    hi = grid[1:]
    dlo = tuple(d[:-1] for d in data)
    dhi = tuple(d[1:] for d in data)
    ub = _interval_bounds(lo, hi, dlo, dhi, consts)
    upper = max(best, dn)
    for _ in range(_MAX_ROUNDS):
        target = max(best, dn) * (1.0 + rtol)
        keep = ub > target
        upper = max(upper, float(ub[~keep].max(initial=0.0)))
        if not keep.any():
            break
        lo, hi, ub = lo[keep], hi[keep], ub[keep]
        dlo = tuple(d[keep] for d in dlo)
        dhi = tuple(d[keep] for d in dhi)
        mids = 0.5 * (lo + hi)
        dm = ev(mids, True)
        evals += mids.size
        k = int(np.argmax(dm[0]))
        if dm[0][k] > best:
            val, w, nfev = refine(lo[k], hi[k])
            evals += nfev
            best, best_w = (val, w) if val > dm[0][k] else (float(dm[0][k]), float(mids[k]))
        lo, hi = np.concatenate([lo, mids]), np.concatenate([mids, hi])
        dlo = tuple(np.concatenate([x, y]) for x, y in zip(dlo, dm))
        dhi = tuple(np.concatenate([y, x]) for x, y in zip(dhi, dm))
        ub = _interval_bounds(lo, hi, dlo, dhi, consts)
    else:
        upper = max(upper, float(ub.max()))
    upper = max(upper, dn + cb / (omega_max(best) - c))
    w_max = omega_max(best)
    if dn > best:
        best, best_w = dn, math.inf
    certified = upper <= best * (1.0 + rtol) * (1.0 + 1e-12)
    where = (
        "the limit sigma_max(D) as w -> infinity (no finite frequency exceeds it)"
        if math.isinf(best_w)
        else "peak of sigma_max(G(i w))"
    )
    return HinfResult(
        tau,
        "finite",
        best,
        best_w,
        float(w_max),
        evals,
        dom,
        f"{where}; proven below {upper:.10g} on [0, omega_max] by Taylor and Lipschitz bounds, "
        "and beyond omega_max sigma_max <= sigma_max(D) + ||C|| ||B|| / (w - ||A0|| - "
        "sum ||A_k||)" + ("" if certified else f"; the enclosure did not close to rtol {rtol:g}"),
        upper,
    )


def _interval_bounds(lo, hi, dlo, dhi, consts) -> np.ndarray:
    """A proven upper bound of sigma_max(G) on each interval [a, b] = [lo_i, hi_i], from the
    data of :func:`_evaluate` at its ends (``dlo``, ``dhi``).

    From the end a (likewise from b), with h = b - a: ``||Delta'|| <= L = ||Delta'(a)|| + lip2 h``
    on the interval (``||Delta''|| <= lip2 = sum tau_k^2 ||A_k||``), so ``||Delta(w) -
    Delta(a)|| <= L h`` and, with rho = L h / sigma_min(Delta(a)) < 1, ``||Delta(w)^-1 B|| <=
    ||Delta(a)^-1 B|| / (1 - rho)`` and ``||C Delta(w)^-1|| <= ||C Delta(a)^-1|| / (1 - rho)``
    (a Neumann series). Then ``||G'|| <= L1 = y x L / (1 - rho)^2`` and ``||G''|| <= M2 = y x
    (2 L^2 / (s (1 - rho)) + lip2) / (1 - rho)^2`` on the interval. Taylor's theorem from a:
    ``G(a + t) = G(a) + t G'(a) + R``, ``||R|| <= M2 t^2 / 2``, and sigma_max of the affine part
    is convex in t, so below its larger end value: ``sigma_max(G) <= max(v_a, sigma_max(G(a) + h
    G'(a))) + M2 h^2 / 2``; the Lipschitz bound ``(v_a + v_b + L1 h) / 2`` holds too, and beyond
    w = c, ``sigma_max(G) <= dn + cb / (w - c)``. The same two bounds hold through
    ``Delta(w) = Delta(a) (I + E)``, ``||E|| <= rho = h r(a)``, with r(a) = ||Delta(a)^-1|| +
    sum tau_k ||Delta(a)^-1 A_k|| (a bound of ||Delta^-1 Delta'||; r2 = sum tau_k^2
    ||Delta^-1 A_k|| bounds ||Delta^-1 Delta''||): on the interval ``||Delta^-1 B|| <= x / (1 -
    rho)``, r and r2 grow by the same factor, ``G' = -C (Delta^-1 Delta') Delta^-1 B`` and
    ``G'' = C (2 (Delta^-1 Delta')^2 - Delta^-1 Delta'') Delta^-1 B``; the smallest bound is kept.
    """
    c, cb, dn, lip, lip2, cn = consts
    h = hi - lo
    hh = h[:, None, None]
    ends = (
        (dlo, np.linalg.svd(dlo[5] + hh * dlo[6], compute_uv=False)[:, 0]),
        (dhi, np.linalg.svd(dhi[5] - hh * dhi[6], compute_uv=False)[:, 0]),
    )
    bound = np.full(h.size, np.inf)
    for (vals, smin, x, y, dnorm, _, _, r, r2), far in ends:
        top = np.maximum(vals, far)
        L = dnorm + lip2 * h
        rho = L * h / smin
        ok = rho < 1.0
        q = np.where(ok, 1.0 - rho, 1.0)
        scale = x * y / q**2
        m2 = scale * (2.0 * L**2 / (smin * q) + lip2)
        first = 0.5 * (dlo[0] + dhi[0] + scale * L * h)
        bound = np.minimum(bound, np.where(ok, np.minimum(top + m2 * h**2 / 2, first), np.inf))
        # the same through Delta(w) = Delta(a) (I + E), ||E|| <= h r(a)
        rho = h * r
        ok = rho < 1.0
        q = np.where(ok, 1.0 - rho, 1.0)
        g1 = cn * x * r / q**2
        m2 = cn * x * (2.0 * r**2 / q**2 + r2 / q) / q
        first = 0.5 * (dlo[0] + dhi[0] + g1 * h)
        bound = np.minimum(bound, np.where(ok, np.minimum(top + m2 * h**2 / 2, first), np.inf))
    with np.errstate(divide="ignore"):
        tail = np.where(lo > c, dn + cb / (lo - c), np.inf)
    return np.minimum(bound, tail)
