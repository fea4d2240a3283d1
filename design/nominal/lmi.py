"""The ``lmi`` nominal design: the minimum-gain state feedback that puts the poles of A - B K in
an LMI region (decay rate, damping cone, disk and their intersections; M. Chilali, P. Gahinet,
"H-infinity design with pole placement constraints: an LMI approach", IEEE TAC 41(3), 1996),
solved by cvxpy with Clarabel.

(About 470 lines, above the project's usual 400: the region blocks, the solver's coordinates and
the two Clarabel stages with their acceptance checks are one solve and are kept together.)

With Y = K X the region conditions are linear in (X, Y) and exactly as permissive as the region
itself (a common X for intersections), so "infeasible" is said only with a certificate: a mode
that feedback cannot move (PBH test) lies outside the region. What is minimised is the certified
bound ||K||_2^2 <= lambda_max(K X K^T) with X >= I (see :func:`lmi_design`); every solution is
re-checked on the returned numbers.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import matrix_balance

from ctcr.errors import InputError
from ctcr.system import check_number as _num

from design.nominal.result import NominalDesign, poles_of

__all__ = [
    "lmi_design",
    "in_region",
    "check_region",
    "uncontrollable_modes",
    "region_blocks",
    "real_axis_stretch",
]


def in_region(poles, region: dict, tol: float = 1e-7) -> bool:
    """Whether every pole lies in the region (decay, cone in degrees, disk)."""
    p = np.asarray(poles)
    ok = np.ones(len(p), bool)
    if "decay" in region:
        ok &= p.real <= -region["decay"] + tol
    if "cone" in region:
        th = np.deg2rad(region["cone"])
        ok &= np.abs(p.imag) * np.cos(th) <= -p.real * np.sin(th) + tol
    if "disk" in region:
        c, r = region["disk"]["center"], region["disk"]["radius"]
        ok &= np.abs(p - c) <= r + tol
    return bool(ok.all())


def check_region(region) -> dict:
    if not isinstance(region, dict) or not region:
        raise InputError(
            "design.nominal.region", region, "must be a table with decay, cone and/or disk"
        )
    out = {}
    for k, v in region.items():
        if k == "decay":
            out[k] = _num(v, "design.nominal.region.decay")
            if out[k] <= 0:
                raise InputError("design.nominal.region.decay", v, "must be positive")
        elif k == "cone":
            out[k] = _num(v, "design.nominal.region.cone")
            if not 0 < out[k] < 90:
                raise InputError(
                    "design.nominal.region.cone", v, "half-angle must be between 0 and 90 degrees"
                )
        elif k == "disk":
            if not isinstance(v, dict) or set(v) != {"center", "radius"}:
                raise InputError(
                    "design.nominal.region.disk", v, "must be { center = ..., radius = ... }"
                )
            c = _num(v["center"], "design.nominal.region.disk.center")
            r = _num(v["radius"], "design.nominal.region.disk.radius")
            if r <= 0:
                raise InputError("design.nominal.region.disk.radius", r, "must be positive")
            if c + r >= 0:
                raise InputError(
                    "design.nominal.region.disk",
                    v,
                    "must lie in the open left half-plane (center + radius < 0)",
                )
            out[k] = {"center": c, "radius": r}
        else:
            raise InputError(
                f"design.nominal.region.{k}", v, "unknown region; known: decay, cone, disk"
            )
    return out


def region_blocks(M, X, region, eps, bmat):
    """The blocks of M_D(A_cl, X) + eps (I (x) X) for each region, M = A_cl X.

    Chilali & Gahinet 1996, eq. (2.2)/Table I: M_D(A, X) = L (x) X + M (x) (A X) + M^T (x) (A X)^T
    for the characteristic function f_D(z) = L + z M + conj(z) M^T; adding eps (I (x) X) is the
    same as asking f_D(z) <= -eps I, a slightly shrunk LMI region.
    """
    out = {}
    if "decay" in region:
        out["decay"] = M + M.T + (2 * region["decay"] + eps) * X
    if "cone" in region:
        th = np.deg2rad(region["cone"])
        s, c = np.sin(th), np.cos(th)
        out["cone"] = bmat(
            [[s * (M + M.T) + eps * X, c * (M - M.T)], [c * (M.T - M), s * (M + M.T) + eps * X]]
        )
    if "disk" in region:
        q, r = region["disk"]["center"], region["disk"]["radius"]
        out["disk"] = bmat([[(eps - r) * X, M - q * X], [(M - q * X).T, (eps - r) * X]])
    return out


def uncontrollable_modes(A, B, rtol: float = 1e-9) -> np.ndarray:
    """Eigenvalues of A that state feedback cannot move (PBH test).

    lambda is uncontrollable iff rank [A - lambda I, B] < n (Popov-Belevitch-Hautus); the rank is
    read off the smallest singular value against ``rtol`` times the norm of [A, B] (backward
    error of the eigenvalue computation is about machine epsilon times that norm; 1e-9 leaves
    seven orders of margin while still flagging exact structural zeros).
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n = A.shape[0]
    scale = max(np.linalg.norm(np.hstack([A, B]), 2), 1e-300)
    out = [
        lam
        for lam in np.linalg.eigvals(A)
        if np.linalg.svd(np.hstack([A - lam * np.eye(n), B.astype(complex)]), compute_uv=False)[-1]
        <= rtol * scale
    ]
    return np.array(out, dtype=complex)


def _solve(prob, cp):
    """Clarabel solve; the status, never an exception for a numerical breakdown."""
    try:
        with warnings.catch_warnings():  # "may be inaccurate": read from the status instead
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:  # Clarabel's NumericalError/InsufficientProgress
        return "solver_error"
    return prob.status


def _coordinates(A, B, region):
    """State coordinates x = T z to try, best-conditioned first.

    Each comes with a reference gain K_w and an input scaling S: the solver's unknowns are
    X_s = T^-1 X T^-T and Z with Y_s = K_w T X_s + S Z, so M = A_c X_s - B_c Z with
    A_c = T^-1 (A - B K_w) T and B_c = T^-1 B S, all linear changes of variables.

    1. ``balanced``: K_w = 0, T = diag(d), d powers of two from LAPACK's gebal on A (exact in
       floating point; scipy.linalg.matrix_balance).

    2. ``witness``: T = the real eigenvector basis of A - B K_w, K_w a pole-placement gain with
       poles inside the region. There the closed loop is normal, and for a normal matrix with
       eigenvalues in D, X_s = I is a certificate (M_D(A_s, I) is unitarily block-diagonal with
       blocks f_D(lambda_i) < 0), so stage 1 starts from a perfectly conditioned point. Used when
       balancing is not enough (plants whose poles span many decades).
    """
    _, (d, _) = matrix_balance(A, permute=False, separate=True)
    T = np.diag(np.asarray(d, dtype=float))
    yield "balanced", T, np.zeros((B.shape[1], A.shape[0])), _input_scale(B / d[:, None])
    import control  # lazy: python-control takes about 2 s to import (it loads matplotlib)

    try:
        Kw = np.asarray(control.place(A, B, _interior_poles(region, A.shape[0])), dtype=float)
    except (ValueError, TypeError, np.linalg.LinAlgError):
        return
    lam, V = np.linalg.eig(A - B @ Kw)
    cols, done = [], set()
    for i, z in enumerate(lam):
        if i in done:
            continue
        if abs(z.imag) > 0:
            j = min(
                (k for k in range(len(lam)) if k not in done and k != i),
                key=lambda k: abs(lam[k] - np.conj(z)),
            )
            done.add(j)
            cols += [V[:, i].real, V[:, i].imag]
        else:
            cols.append(V[:, i].real)
        done.add(i)
    T = np.column_stack(cols)
    T = T / np.linalg.norm(T, axis=0)
    if np.linalg.cond(T) < 1e12:  # invertible to ~4 digits in double precision
        yield "witness", T, Kw, _input_scale(np.linalg.solve(T, B))


def _input_scale(Bs):
    """Diagonal S, powers of two, giving the columns of B_s S unit size (exact scaling)."""
    nrm = np.linalg.norm(Bs, axis=0)
    nrm[nrm == 0] = 1.0
    return np.diag(2.0 ** -np.round(np.log2(nrm)))


def real_axis_stretch(region) -> tuple[float, float]:
    """The stretch [lo, hi] of the negative real axis inside ``region`` (decay, cone, disk).

    A region without a disk reaches to -inf; it is cut at ``hi - 4 max(1, |hi|)`` rad/s so that
    poles spread over it stay finite (a cone alone: [-4, 0]).
    """
    lo, hi = -np.inf, 0.0
    if "decay" in region:
        hi = -region["decay"]
    if "disk" in region:
        c, r = region["disk"]["center"], region["disk"]["radius"]
        lo, hi = max(lo, c - r), min(hi, c + r)
    if not np.isfinite(lo):
        lo = hi - 4.0 * max(1.0, abs(hi))
    return float(lo), float(hi)


def _interior_poles(region, n):
    """n distinct real poles inside the region, spread over the middle half of its stretch of
    the negative real axis (:func:`real_axis_stretch`; a cone alone: [-3, -1] rad/s)."""
    lo, hi = real_axis_stretch(region)
    a, b = lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)
    return list(np.linspace(a, b, n)) if n > 1 else [0.5 * (a + b)]


def _stage(cp, Ac, Bc, Kws, S, region, eps, stage, N=None, cap=None, max_gain=None):
    """One Clarabel solve in the solver's coordinates; (status, X_s, Y_s, objective).

    Stage 1: min kappa, I <= X_s <= kappa I. Stage 2: min t, [[t I, Y_s], [Y_s^T, X_s]] >= 0,
    N <= X_s <= cap I (and t <= max_gain^2). Both with the region LMIs on M = A_c X_s - B_c Z,
    Y_s = K_ws X_s + S Z (see :func:`_coordinates`).
    """
    n, p = Bc.shape
    X = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((p, n))
    M = Ac @ X - Bc @ Z
    Y = Kws @ X + S @ Z
    cons = [0.5 * (L + L.T) << 0 for L in region_blocks(M, X, region, eps, cp.bmat).values()]
    v = cp.Variable()
    if stage == 1:
        cons += [X >> np.eye(n), X << v * np.eye(n)]
    else:
        cons += [
            X >> 0.5 * (N + N.T),
            X << cap * np.eye(n),
            cp.bmat([[v * np.eye(p), Y], [Y.T, X]]) >> 0,
        ]
        if max_gain is not None:
            cons.append(v <= max_gain**2)
    st = _solve(cp.Problem(cp.Minimize(v), cons), cp)
    val = None if v.value is None else float(v.value)
    return st, X.value, (None if X.value is None or Z.value is None else Y.value), val


def _accept(A, B, region, T, Xs, Ys):
    """The a-posteriori check on the returned numbers, in the original coordinates: X > 0,
    M_D(A - B K, X) < 0 for the asked (unshrunk) region and the poles in the region."""
    if Xs is None or Ys is None or not (np.all(np.isfinite(Xs)) and np.all(np.isfinite(Ys))):
        return None
    Xs = 0.5 * (Xs + Xs.T)
    try:
        K = Ys @ np.linalg.solve(Xs, np.linalg.inv(T))  # K = K_s T^-1, K_s = Y_s X_s^-1
    except np.linalg.LinAlgError:
        return None
    X = T @ Xs @ T.T
    X = 0.5 * (X + X.T)
    X_min = float(np.linalg.eigvalsh(X).min())
    Mv = (A - B @ K) @ X
    lmi = {
        k: float(np.linalg.eigvalsh(0.5 * (L + L.T)).max())
        for k, L in region_blocks(Mv, X, region, 0.0, np.block).items()
    }
    poles = poles_of(A, B, K)
    if X_min <= 0 or max(lmi.values()) >= 0 or not in_region(poles, region, tol=0.0):
        return None
    return {"K": K, "X": X, "poles": poles, "X_min_eig": X_min, "lmi_max_eig": lmi}


def lmi_design(
    A,
    B,
    region: dict,
    max_gain: float | None = None,
    margin: float = 1e-3,
    kappa_factor: float = 100.0,
) -> NominalDesign:
    """Minimum-gain K placing eig(A - B K) in an LMI region; cvxpy with Clarabel.

    Parameters
    ----------
    A, B : array_like
        The delay-free plant, n x n and n x p; u = -K x.
    region : dict
        Any of ``decay`` (Re s <= -decay), ``cone`` (half-angle in degrees about the negative
        real axis) and ``disk`` (``{center, radius}``); several keys mean their intersection.
    max_gain : float, optional
        Ceiling on the certified bound on ||K||_2 (not on ||K||_2 itself, see Notes).
    margin : float
        Relative strictness: the design region is {z : f_D(z) <= -eps I} with
        eps = margin * w, w the region's own frequency scale (decay rate, disk radius; 1 rad/s
        for a cone alone), so the poles lie strictly inside the asked region.
    kappa_factor : float
        The gain stage may use a certificate X with condition number up to kappa_factor times
        the best condition number the region admits (stage 1); see Notes.

    Returns
    -------
    NominalDesign
        ``checks`` holds the certificate (numerically re-checked on the returned values), the
        certified gain bound, ||K||_2, both solver statuses and whether the conditioning cap is
        active.

    Raises
    ------
    InputError
        ``design.nominal.region`` when the region is infeasible (an uncontrollable mode of
        (A, B) outside it: PBH test, a certificate independent of the solver), when no
        certificate with the gain bound ``max_gain`` exists, or when the solver fails on a
        region that is reachable (said so, with the statuses; never called infeasible).

    Notes
    -----
    Chilali & Gahinet (IEEE TAC 41(3), 1996, Thm 2.2): the eigenvalues of A_cl lie in the LMI
    region D iff M_D(A_cl, X) < 0 for some X > 0, and an intersection of LMI regions is the LMI
    region of the block-diagonal characteristic function, so a common X is exact for
    intersections too. With Y = K X the conditions are linear in (X, Y); the change of variables
    loses nothing, so the LMIs are feasible iff some K puts the poles in D, i.e. iff every
    uncontrollable mode lies in D. The conditions are homogeneous in (X, Y): only the condition
    number of X matters, and no fixed cap on it (the former I <= X <= 10 I) is justified.

    Two stages:

    1. min kappa s.t. I <= X <= kappa I and the region LMIs: the best-conditioned certificate
       kappa*. This is feasible iff the region is reachable.
    2. min t s.t. [[t I, Y], [Y^T, X]] >= 0, X >= I, X <= kappa_factor kappa* I and the region
       LMIs. By the Schur complement the first LMI is K X K^T <= t I, and with X >= I,
       ||K||_2^2 = lambda_max(K K^T) <= lambda_max(K X K^T) <= t: t is a certified bound on the
       squared gain, tighter than ||Y||_2 = ||K X||_2 (X^2 >= X when X >= I). What is minimised
       is that bound over all certificates, not ||K||_2 itself (nonconvex in K); for any
       D-placing gain K_0 with certificate X_0 (scaled to lambda_min(X_0) = 1, inside the cap),
       the result obeys ||K||_2^2 <= t <= lambda_max(K_0 X_0 K_0^T) <= cond(X_0) ||K_0||_2^2.

    The cap keeps Clarabel accurate (the minimum-gain certificate drifts towards singular X when
    the infimum sits on the region's boundary, e.g. a cone alone, whose apex is the origin); when
    a stage-2 solve does not pass the a-posteriori check, the cap is cut by 10 and the solve
    repeated, down to the stage-1 certificate itself. Every accepted solution is re-checked on
    the returned numbers: X > 0, M_D(A - B K, X) < 0 for the asked (unshrunk) region, and the
    poles in the region; "optimal_inaccurate" is accepted only through that check.

    References
    ----------
    M. Chilali, P. Gahinet, "H-infinity design with pole placement constraints: an LMI
    approach", IEEE TAC 41(3), 1996. S. Boyd, L. El Ghaoui, E. Feron, V. Balakrishnan, "Linear
    Matrix Inequalities in System and Control Theory", SIAM, 1994, sec. 7.2 (bounds on the gain).
    """
    import cvxpy as cp  # lazy: CVXPY is slow to import; only the LMI design needs it

    region = check_region(region)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    for name, v in (("margin", margin), ("kappa_factor", kappa_factor)):
        if not np.isfinite(v) or v <= 0 or (name == "kappa_factor" and v < 1):
            raise InputError(
                f"design.nominal.{name}",
                v,
                "must be positive" + (" and >= 1" if name == "kappa_factor" else ""),
            )
    # Structural feasibility, independent of any solver (PBH).
    fixed = uncontrollable_modes(A, B)
    bad = [z for z in fixed if not in_region([z], region, tol=0.0)]
    if bad:
        raise InputError(
            "design.nominal.region",
            region,
            "LMI problem is infeasible: uncontrollable mode(s) "
            + ", ".join(f"{z:.4g}" for z in bad)
            + " lie outside the region",
        )
    scales = ([region["decay"]] if "decay" in region else []) + (
        [region["disk"]["radius"]] if "disk" in region else []
    )
    w = min(scales) if scales else 1.0
    eps = margin * w
    attempts, found = [], []
    for coords, T, Kw, S in _coordinates(A, B, region):
        Ti = np.linalg.inv(T)
        Ac, Bc, Kws = Ti @ (A - B @ Kw) @ T, Ti @ B @ S, Kw @ T
        st1, Xs, Ys, kappa_star = _stage(cp, Ac, Bc, Kws, S, region, eps, 1)
        got1 = (
            _accept(A, B, region, T, Xs, Ys) if st1 in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else None
        )
        attempts.append(f"{coords}: stage 1 {st1}" + ("" if got1 else ", check failed"))
        if got1 is None:
            continue
        # Normalisation X >= I in the original coordinates is X_s >= N = T^-1 T^-T here.
        N = Ti @ Ti.T
        factor, got = kappa_factor, None
        while got is None and factor >= 1:
            cap = factor * kappa_star * float(np.linalg.eigvalsh(N).max())
            st2, Xs, Ys, _ = _stage(cp, Ac, Bc, Kws, S, region, eps, 2, N, cap, max_gain)
            if st2 in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) and max_gain is not None:
                raise InputError(
                    "design.nominal.region",
                    region,
                    f"LMI problem is {st2} with max_gain {max_gain}: no certificate "
                    f"gives ||K||_2 <= {max_gain} (Clarabel; the certified bound "
                    "is sufficient, not necessary)",
                )
            if st2 in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                got = _accept(A, B, region, T, Xs, Ys)
            if got is not None:
                got |= {
                    "status_stage2": st2,
                    "kappa_cap": factor,
                    "kappa_cap_active": bool(np.linalg.eigvalsh(Xs).max() >= 0.99 * cap),
                }
            factor = factor / 10 if factor > 1 else 0
        if got is None:
            if max_gain is not None:
                raise InputError(
                    "design.nominal.region",
                    region,
                    f"LMI solve with max_gain {max_gain} failed numerically "
                    f"(Clarabel status {st2})",
                )
            # stage 1's certificate is a verified design too; the cap is not what limits it
            got = got1 | {
                "status_stage2": f"{st2}; stage 1 certificate used",
                "kappa_cap": None,
                "kappa_cap_active": None,
            }
        got |= {"coordinates": coords, "status_stage1": st1, "kappa_star": kappa_star}
        found.append(got)
    if not found:
        # The region is reachable (PBH above), so the LMIs are feasible: a failure here is the
        # solver's, and is said to be one.
        raise InputError(
            "design.nominal.region",
            region,
            f"LMI solve failed numerically ({'; '.join(attempts)}; Clarabel) "
            "although the region is reachable (every uncontrollable mode lies in it)",
        )
    for g in found:  # the certified bound on the returned numbers
        lamX = np.linalg.eigvalsh(g["X"])
        g["bound"] = float(
            np.sqrt(np.linalg.eigvalsh(g["K"] @ g["X"] @ g["K"].T).max() / lamX.min())
        )
        g["cond"] = float(lamX.max() / lamX.min())
    got = min(found, key=lambda g: g["bound"])
    K = got["K"]
    checks = {
        "X_min_eig": got["X_min_eig"],
        "lmi_max_eig": max(got["lmi_max_eig"].values()),
        "lmi_max_eig_by_region": got["lmi_max_eig"],
        "poles_in_region": True,
        "gain_norm": float(np.linalg.norm(K, 2)),
        "gain_bound": got["bound"],
        "X_condition": got["cond"],
        **{k: got[k] for k in ("kappa_star", "kappa_cap", "kappa_cap_active", "coordinates")},
        "tried": attempts,
        "margin_eps": eps,
        "status_stage1": got["status_stage1"],
        "status_stage2": got["status_stage2"],
        "uncontrollable_modes": [[float(z.real), float(z.imag)] for z in fixed],
        "solver": "CLARABEL",
    }
    if max_gain is not None and checks["gain_bound"] > max_gain * (1 + 1e-6):
        raise InputError(
            "design.nominal.region",
            region,
            f"LMI solution's gain bound {checks['gain_bound']:.6g} exceeds max_gain {max_gain}",
        )
    return NominalDesign("lmi", K, got["poles"], checks)
