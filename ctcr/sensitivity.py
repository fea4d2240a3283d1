"""Sensitivities of characteristic roots with respect to parameters and delays.

(Longer than the project's usual 400 lines: the root sensitivities, their conditioning and
the spectral abscissa's active set share one null-vector computation and are kept together.)

For x'(t) = A0 x(t) + sum_k A_k x(t - tau_k) the characteristic matrix is
Delta(s) = s I - A0 - sum_k A_k exp(-s tau_k). At a simple root s with right and left null
vectors v, w (Delta(s) v = 0, w^H Delta(s) = 0), the implicit function theorem applied to
det Delta = 0 gives, for any parameter p on which the matrices depend smoothly,

    ds/dp = -(w^H dDelta/dp v) / (w^H Delta'(s) v),
    dDelta/dp     = -dA0/dp - sum_k dA_k/dp exp(-s tau_k),
    dDelta/dtau_k = s A_k exp(-s tau_k),
    Delta'(s)     = I + sum_k tau_k A_k exp(-s tau_k).

The null vectors are the singular vectors of the smallest singular value of Delta(s). The
formula is only valid at a simple root; a root of geometric multiplicity two shows as a second
small singular value, a defective (Jordan) root as a vanishing w^H Delta'(s) v. Both make the
derivative undefined (the root is not differentiable, only its symmetric functions are), and
this module reports them as not simple instead of returning a number.

The spectral abscissa alpha = max Re s is not differentiable where two roots (other than a
conjugate pair) share the maximum real part, nor at a multiple root. :func:`abscissa_gradient`
returns the active set (the roots within a tie tolerance of the maximum) with the gradient of
each, which is the information a nonsmooth method needs: the convex hull of the active gradients
approximates the Clarke subdifferential (gradient sampling, Burke, Lewis & Overton 2005), and the
active roots are the constraints of an epigraph formulation min t s.t. Re s_i(p) <= t
(Michiels & Niculescu 2014, ch. 10; Vanbiervliet et al. 2009 for the smoothed alternative).

References
----------
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems. An
Eigenvalue-Based Approach", 2nd ed., SIAM, 2014 (root sensitivities from null vectors; the
chapter on stabilisation by optimising the spectral abscissa).
J. Vanbiervliet, B. Vandereycken, W. Michiels, S. Vandewalle, M. Diehl, "The smoothed spectral
abscissa for robust stability optimization", SIAM J. Optim. 20(1), 2009.
J. V. Burke, A. S. Lewis, M. L. Overton, "A robust gradient sampling algorithm for nonsmooth,
nonconvex optimization", SIAM J. Optim. 15(3), 2005.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .roots import RESIDUAL_TOL, RootsResult, newton_roots, rightmost_roots
from .system import DelaySystem, as_matrix, check_delays

__all__ = [
    "SIMPLE_TOL",
    "TIE_TOL",
    "AbscissaGradient",
    "RootSensitivity",
    "abscissa_gradient",
    "batched_sensitivities",
    "check_parameters",
    "gain_derivatives",
    "null_triplets",
    "root_sensitivities",
    "root_sensitivity",
    "stacked_matrices",
]

_EPS = np.finfo(float).eps
# A root counts as simple when eps * condition <= SIMPLE_TOL, where ``condition`` (see
# RootSensitivity) bounds the amplification of rounding errors in Delta(s) into the relative
# error of ds/dp. 1e-9 means the derivatives returned as "simple" are good to about nine digits;
# an exact double root (second singular value at rounding level, condition ~ 1e16) and a
# defective root computed in floating point (|w^H Delta' v| ~ sqrt(eps), condition >~ 1e8) both
# fail it by orders of magnitude.
SIMPLE_TOL = 1e-9
# Two roots closer than this (relative to 1 + |s|) cannot be told apart by the root engine
# (ctcr.roots.DUPLICATE_TOL is 1e-8): a root with such a neighbour is not reported as simple.
_GAP_TOL = 1e-8
# Default tie tolerance of the active set of the spectral abscissa, relative to 1 + |alpha|.
# The roots are accurate to ~1e-12 relative, so anything above ~1e-10 is a genuine tie or
# near-tie, not rounding; 1e-6 includes the near-ties across which a step of an optimiser
# of relative size ~1e-6 would already switch the dominant root, where a single gradient misleads.
TIE_TOL = 1e-6


@dataclass(frozen=True)
class RootSensitivity:
    """First-order sensitivities of one characteristic root.

    Attributes
    ----------
    root : complex
        The root s.
    tau : tuple of float
        The delay point.
    d_params : ndarray of complex, shape (P,)
        ds/dp for each parameter (NaN when the root is not simple).
    d_tau : ndarray of complex, shape (m,)
        ds/dtau_k for each delay (NaN when the root is not simple). At tau_k = 0 this is the
        one-sided derivative for tau_k >= 0.
    simple : bool
        The root is simple and the derivatives are accurate (see ``condition``).
    condition : float
        (|Delta| / sigma_{n-1}) * (|Delta'| / |w^H Delta'(s) v|), with |Delta| the size of the
        terms of Delta(s) (|s| + |A0| + sum |A_k| |exp(-s tau_k)|) and unit v, w: rounding of
        relative size eps in Delta(s) perturbs the null vectors by eps |Delta| / sigma_{n-1}
        and the quotient by a further factor |Delta'| / |w^H Delta' v|. eps * condition
        estimates the relative error of the derivatives.
    sigma_ratio : float
        sigma_{n-1}(Delta(s)) / |Delta|: near 0 for a root of geometric multiplicity >= 2.
    residual : float
        sigma_min(Delta(s)) / |Delta|, the relative backward error of s as a root.
    gap : float
        Distance to the nearest other root among those supplied (inf when none was).
    notes : tuple of str
        Why the root is not simple, when it is not.
    """

    root: complex
    tau: tuple
    d_params: np.ndarray
    d_tau: np.ndarray
    simple: bool
    condition: float
    sigma_ratio: float
    residual: float
    gap: float
    notes: tuple = ()


@dataclass(frozen=True)
class AbscissaGradient:
    """Generalised-gradient information of the spectral abscissa alpha = max Re s.

    Attributes
    ----------
    alpha : float
        The spectral abscissa (real part of the rightmost root).
    active : tuple of RootSensitivity
        The roots with Re s >= alpha - tie_tol * (1 + |alpha|), one per conjugate pair (the member
        with Im s >= 0; its conjugate has the same real part and, for real parameters and
        delays, the same real gradient).
    grad_params : ndarray of float, shape (len(active), P)
        Re(ds/dp) of each active root: the gradients of the active pieces of alpha.
    grad_tau : ndarray of float, shape (len(active), m)
        Re(ds/dtau) of each active root.
    smooth : bool
        One active root (or pair), and it is simple: alpha is differentiable and its gradient is
        ``grad_params[0]`` (resp. ``grad_tau[0]``).
    certified : bool
        The rightmost roots were certified (no root right of the cut is missing): otherwise alpha
        itself may be wrong.
    tie_tol : float
        The tie tolerance used (relative to 1 + |alpha|).
    roots : RootsResult
        The rightmost-root computation the active set was taken from.
    """

    alpha: float
    active: tuple
    grad_params: np.ndarray
    grad_tau: np.ndarray
    smooth: bool
    certified: bool
    tie_tol: float
    roots: RootsResult

    @property
    def gradient(self) -> np.ndarray:
        """d alpha / dp where alpha is smooth; NaN otherwise (use the active set)."""
        if not self.smooth:
            return np.full(self.grad_params.shape[1], np.nan)
        return self.grad_params[0].copy()


# ---------------------------------------------------------------------------------- inputs
def check_parameters(params, n: int, m: int, field: str = "params") -> tuple:
    """Parameter derivatives as a tuple of (dA0, (dA_1, ..., dA_m)) of (n, n) float arrays.

    ``params`` is a sequence with one entry per parameter; each entry is a pair
    ``(dA0, [dA_1, ..., dA_m])`` of the derivatives of A0 and of the delayed matrices.
    """
    if isinstance(params, (np.ndarray, str, bytes)):
        raise InputError(field, params, "must be a sequence of (dA0, [dA_1, ..., dA_m]) pairs")
    try:
        items = list(params)
    except TypeError:
        raise InputError(
            field, params, "must be a sequence of (dA0, [dA_1, ..., dA_m]) pairs"
        ) from None
    out = []
    for i, item in enumerate(items):
        try:
            dA0, dAk = item
            dAk = list(dAk)
        except (TypeError, ValueError):
            raise InputError(
                f"{field}[{i}]", item, "must be a pair (dA0, [dA_1, ..., dA_m])"
            ) from None
        if len(dAk) != m:
            raise InputError(
                f"{field}[{i}]",
                item,
                f"needs one delayed-matrix derivative per delay ({m}), has {len(dAk)}",
            )
        d0 = as_matrix(dA0, f"{field}[{i}].dA0", rows=n, cols=n)
        dk = tuple(as_matrix(a, f"{field}[{i}].dA[{k}]", rows=n, cols=n) for k, a in enumerate(dAk))
        out.append((d0, dk))
    return tuple(out)


def gain_derivatives(plant_B, lines: Sequence[Sequence[int]], kind: str, entries) -> tuple:
    """d(A0, A_k)/dK_ij for the closed loop of :meth:`DelaySystem.from_feedback`.

    ``from_feedback`` builds A0 = A - B K (I - sum S_k), A_k = -B K S_k (measurement lines) or
    A0 = A - B (I - sum R_k) K, A_k = -B R_k K (actuation lines): affine in K, with the plant
    matrix A only in the constant term. So the derivative with respect to the entry K[i, j] is
    the same construction with A = 0 and K = E_ij (the unit matrix of that entry), independent
    of K and of A.

    Parameters
    ----------
    plant_B : (n, p) array
        The input matrix.
    lines, kind
        The delay lines and their kind, exactly as given to ``from_feedback``.
    entries : sequence of (i, j)
        Entries of K (row = input, column = state).

    Returns
    -------
    tuple of (dA0, (dA_1, ..., dA_m))
        One parameter derivative per entry, in the form :func:`root_sensitivity` takes.
    """
    B = as_matrix(plant_B, "plant.B")
    n, p = B.shape
    try:
        pairs = [tuple(int(x) for x in e) for e in entries]
    except (TypeError, ValueError):
        raise InputError("entries", entries, "must be a list of (row, column) pairs") from None
    if not pairs:
        raise InputError("entries", entries, "must name at least one gain entry")
    out = []
    for q, e in enumerate(pairs):
        if len(e) != 2:
            raise InputError(f"entries[{q}]", list(e), "must be a (row, column) pair")
        i, j = e
        if not (0 <= i < p and 0 <= j < n):
            raise InputError(
                f"entries[{q}]",
                [i, j],
                f"is outside the {p}x{n} gain (rows 0..{p - 1}, columns 0..{n - 1})",
            )
        E = np.zeros((p, n))
        E[i, j] = 1.0
        d = DelaySystem.from_feedback(np.zeros((n, n)), B, E, lines, kind)
        out.append((d.A0, d.A))
    return tuple(out)


# ---------------------------------------------------------------------------------- core
def _delta_parts(A0, Astack, taus, s):
    """Delta(s), Delta'(s), exp(-s tau) and the term size |Delta| for a batch of (s, tau)."""
    n = A0.shape[0]
    E = np.exp(-s[:, None] * taus)  # (c, m)
    eye = np.eye(n)
    D = s[:, None, None] * eye - A0 - np.einsum("ck,kij->cij", E, Astack)
    Dp = eye + np.einsum("ck,kij->cij", taus * E, Astack)
    nA0 = np.linalg.norm(A0, 2)
    nAk = np.array([np.linalg.norm(Ak, 2) for Ak in Astack])
    size = np.abs(s) + nA0 + np.abs(E) @ nAk
    return D, Dp, E, np.maximum(size, np.finfo(float).tiny)


def null_triplets(D):
    """Smallest singular triplets of a batch of matrices D (c, n, n).

    Returns (v, w, sigma) with D v = sigma_min w and w^H D = sigma_min v^H (unit v, w), and
    sigma (c, n) all singular values, decreasing.
    """
    U, S, Vh = np.linalg.svd(D)
    v = np.conj(Vh[:, -1, :])
    w = U[:, :, -1]
    return v, w, S


def batched_sensitivities(A0, Astack, taus, s, params):
    """First-order sensitivities of a batch of simple characteristic roots, no checks.

    The kernel of :func:`root_sensitivities`, for callers that hold checked arrays already
    (:mod:`ctcr.area_gradient` calls it once per batch of curve points).

    Parameters
    ----------
    A0 : (n, n) float array
    Astack : (m, n, n) float array
        The delayed matrices, stacked (:func:`stacked_matrices`).
    taus : (c, m) array
        The delay point of each root.
    s : (c,) complex array
        The roots.
    params : sequence of (dA0, (dA_1, ..., dA_m))
        Parameter derivatives (:func:`check_parameters`); may be empty.

    Returns
    -------
    tuple
        ``(ds/dp (c, P), ds/dtau (c, m), condition (c,), sigma_ratio (c,), residual (c,))``,
        the last three as the fields of the same names of :class:`RootSensitivity`.
    """
    D, Dp, E, size = _delta_parts(A0, Astack, taus, s)
    v, w, S = null_triplets(D)
    n = A0.shape[0]
    wc = np.conj(w)
    den = np.einsum("ci,cij,cj->c", wc, Dp, v)
    nDp = np.linalg.norm(Dp, 2, axis=(1, 2))
    sigma2 = S[:, -2] if n > 1 else np.full(len(s), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        condition = (size / sigma2) * (nDp / np.abs(den))
    # dDelta/dtau_k = s A_k exp(-s tau_k)
    Av = np.einsum("kij,cj->cki", Astack, v)  # (c, m, n)
    wAv = np.einsum("ci,cki->ck", wc, Av)
    with np.errstate(divide="ignore", invalid="ignore"):
        d_tau = -(s[:, None] * E * wAv) / den[:, None]
    d_par = np.zeros((len(s), len(params)), complex)
    for q, (d0, dk) in enumerate(params):
        M = np.broadcast_to(d0, D.shape).astype(complex)
        if len(dk):
            M = M + np.einsum("ck,kij->cij", E, np.array(dk).reshape(len(dk), n, n))
        with np.errstate(divide="ignore", invalid="ignore"):
            d_par[:, q] = np.einsum("ci,cij,cj->c", wc, M, v) / den  # -(w^H (-M) v) / den
    return d_par, d_tau, condition, sigma2 / size, S[:, -1] / size


def stacked_matrices(system: DelaySystem):
    """``(A0, A)`` of ``system`` as float arrays, the delay matrices stacked as ``(m, n, n)``."""
    n = system.n
    return np.array(system.A0, float), np.array(system.A, float).reshape(system.m, n, n)


def _gap(z, others) -> float:
    """Distance from z to the nearest of ``others``, z itself (once, to rounding) excluded."""
    d = np.abs(others - z)
    if d.size:
        i = int(np.argmin(d))
        if d[i] <= 1e-13 * (1.0 + abs(z)):  # z itself, to rounding
            d = np.delete(d, i)
    return float(d.min()) if d.size else np.inf


def root_sensitivities(
    system: DelaySystem, tau, roots, params=(), *, polish: bool = True, neighbours=None
) -> tuple:
    """Sensitivities of several roots at one delay point.

    Parameters
    ----------
    system : DelaySystem
    tau : sequence of float
        The delay point.
    roots : sequence of complex, or RootsResult
        Approximate roots (a :class:`ctcr.roots.RootsResult` gives its ``roots``).
    params : sequence of (dA0, [dA_1, ..., dA_m])
        Parameter derivatives (see :func:`check_parameters`, :func:`gain_derivatives`).
    polish : bool
        Refine each root by Newton's method first (a no-op for roots from ``rightmost_roots``).
    neighbours : sequence of complex, optional
        The known roots, for the gap (an entry equal to the root itself is skipped); by default
        the supplied roots themselves.

    Returns
    -------
    tuple of RootSensitivity
        One per root, in the order given.
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    tau = check_delays(tau, system.m)
    if isinstance(roots, RootsResult):
        roots = roots.roots
    s = np.array(roots, dtype=complex).reshape(-1)
    if not np.all(np.isfinite(s)):
        raise InputError("roots", roots, "has NaN or infinite entries")
    params = check_parameters(params, system.n, system.m)
    A0, Astack = stacked_matrices(system)
    taus = np.broadcast_to(tau, (s.size, system.m))
    notes_all = [[] for _ in range(s.size)]
    if polish and s.size:
        s_new, ok = newton_roots(A0, tuple(Astack), taus, s)
        for i in np.nonzero(~ok)[0]:
            notes_all[i].append("Newton polish did not converge; the given value was used")
        s = np.where(ok, s_new, s)
    if s.size == 0:
        return ()
    d_par, d_tau, cond, ratio, resid = batched_sensitivities(A0, Astack, taus, s, params)
    others = s if neighbours is None else np.array(neighbours, dtype=complex).reshape(-1)
    out = []
    for i in range(s.size):
        gap = _gap(s[i], others)
        notes, why = notes_all[i], []
        if not np.isfinite(cond[i]) or _EPS * cond[i] > SIMPLE_TOL:
            if ratio[i] <= np.sqrt(SIMPLE_TOL):
                why.append(
                    f"second singular value {ratio[i]:.2e} relative: a root of "
                    f"geometric multiplicity >= 2"
                )
            else:
                why.append(
                    f"condition {cond[i]:.2e}: a multiple (defective) or nearly multiple "
                    f"root, the derivative is not defined or not accurate"
                )
        if gap <= _GAP_TOL * (1.0 + abs(s[i])):
            why.append(f"another root at distance {gap:.2e}: not resolvable from this one")
        if resid[i] > RESIDUAL_TOL:
            why.append(f"relative residual {resid[i]:.2e}: not a root to working accuracy")
        simple = not why
        dp, dt = d_par[i].copy(), d_tau[i].copy()
        if not simple:
            dp[:] = np.nan
            dt[:] = np.nan
        dp.setflags(write=False)
        dt.setflags(write=False)
        out.append(
            RootSensitivity(
                complex(s[i]),
                tuple(float(t) for t in tau),
                dp,
                dt,
                bool(simple),
                float(cond[i]),
                float(ratio[i]),
                float(resid[i]),
                gap,
                tuple(notes + why),
            )
        )
    return tuple(out)


def root_sensitivity(
    system: DelaySystem, tau, s: complex, params=(), *, polish: bool = True, neighbours=None
) -> RootSensitivity:
    """Sensitivities ds/dp and ds/dtau of the root near ``s`` at the delay point ``tau``.

    ds/dp = -(w^H dDelta/dp v) / (w^H Delta'(s) v) with v, w the right and left singular
    vectors of the smallest singular value of Delta(s) (Michiels & Niculescu 2014). See
    :func:`root_sensitivities` for the parameters and :class:`RootSensitivity` for the result;
    a multiple or nearly multiple root is returned with ``simple = False`` and NaN derivatives.

    Examples
    --------
    >>> import numpy as np
    >>> from ctcr import DelaySystem
    >>> sys1 = DelaySystem(np.array([[0.0]]), (np.array([[-1.0]]),))   # x' = -x(t - tau)
    >>> r = root_sensitivity(sys1, [0.0], -1.0)
    >>> bool(r.simple), round(float(r.d_tau[0].real), 12)    # ds/dtau = -s^2 / (1 + s tau)
    (True, -1.0)
    """
    return root_sensitivities(system, tau, [s], params, polish=polish, neighbours=neighbours)[0]


def abscissa_gradient(
    system: DelaySystem,
    tau,
    params=(),
    *,
    roots: RootsResult | None = None,
    count: int = 6,
    tie_tol: float = TIE_TOL,
) -> AbscissaGradient:
    """The spectral abscissa at ``tau`` with the gradients of its active roots.

    Parameters
    ----------
    system : DelaySystem
    tau : sequence of float
    params : sequence of (dA0, [dA_1, ..., dA_m])
    roots : RootsResult, optional
        Rightmost roots already computed at ``tau`` (else :func:`ctcr.rightmost_roots` with
        ``count``).
    count : int
        How many rightmost roots to compute when ``roots`` is not given.
    tie_tol : float
        Roots with Re s >= alpha - tie_tol * (1 + |alpha|) are active (see ``TIE_TOL``).

    Returns
    -------
    AbscissaGradient

    Notes
    -----
    Where ``smooth`` is True, alpha is differentiable and its gradient is Re(ds/dp) of the
    rightmost root. Elsewhere the gradients of the active roots span the generalised gradient
    (Burke, Lewis & Overton 2005): a gradient-sampling method takes the least-norm element of
    their convex hull (over nearby samples), an epigraph formulation makes each active root a
    constraint Re s_i <= t (Michiels & Niculescu 2014, ch. 10). A non-simple active root has NaN
    gradients: alpha is then not Lipschitz there (a defective root splits like a square root).
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    tau = check_delays(tau, system.m)
    if (
        isinstance(tie_tol, bool)
        or not isinstance(tie_tol, (int, float))
        or not tie_tol >= 0
        or not np.isfinite(tie_tol)
    ):
        raise InputError("tie_tol", tie_tol, "must be a finite number >= 0")
    params = check_parameters(params, system.n, system.m)
    if roots is None:
        roots = rightmost_roots(system, tau, count)
    elif not isinstance(roots, RootsResult):
        raise InputError("roots", roots, "must be a ctcr.roots.RootsResult")
    elif not np.allclose(roots.tau, tau, rtol=0, atol=0):
        raise InputError(
            "roots", roots.tau, f"were computed at another delay point than {list(tau)}"
        )
    r = np.asarray(roots.roots)
    if r.size == 0:
        raise InputError("roots", roots, "holds no root")
    alpha = float(r.real.max())
    upper = r[r.imag >= 0]
    act = upper[upper.real >= alpha - tie_tol * (1.0 + abs(alpha))]
    sens = root_sensitivities(system, tau, act, params, polish=False, neighbours=r)
    gp = np.array([z.d_params.real for z in sens]).reshape(len(sens), len(params))
    gt = np.array([z.d_tau.real for z in sens]).reshape(len(sens), system.m)
    smooth = len(sens) == 1 and sens[0].simple
    return AbscissaGradient(
        alpha, sens, gp, gt, bool(smooth), bool(roots.certified), float(tie_tol), roots
    )
