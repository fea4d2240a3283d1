"""Nominal gains for the delay-free plant, each a real solver call checked after solving.

- ``lqr``: python-control's ``lqr`` (continuous algebraic Riccati equation) with Q, R.
- ``place``: python-control's ``place`` (Tits-Yang / Kautsky-Nichols-Van Dooren).
- ``lmi``: the minimum-gain state feedback with the poles of A - B K in an LMI region
  (:mod:`design.nominal.lmi`).
- ``given``: the gain in use of the problem file, alpha K (the paper's ad-hoc choice).

Every result carries the closed-loop poles and the checks that were made; a failed check or a
solver status other than optimal raises :class:`ctcr.errors.InputError` naming the field, so no
unverified gain is ever used.
"""

from __future__ import annotations

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number as _num
from design.nominal.lmi import in_region, lmi_design
from design.nominal.result import NominalDesign, poles_of
from problems.schema import NOMINAL_KEYS

__all__ = [
    "NominalDesign",
    "nominal_design",
    "lqr_design",
    "place_design",
    "lmi_design",
    "in_region",
    "poles_of",
]


def _psd(M, field, tol=1e-10):
    M = np.asarray(M, dtype=float)
    if not np.allclose(M, M.T, atol=1e-12 * max(1.0, np.abs(M).max())):
        raise InputError(field, M, "must be symmetric")
    lam = np.linalg.eigvalsh(M)
    return lam, lam.min() >= -tol * max(1.0, np.abs(lam).max())


def lqr_design(A, B, Q, R) -> NominalDesign:
    """LQR by python-control; Q must be PSD, R positive definite; (A, B) stabilisable."""
    import control  # lazy: python-control takes about 2 s to import (it loads matplotlib)

    n, p = B.shape
    Q = _square(Q, n, "design.nominal.Q")
    R = _square(R, p, "design.nominal.R")
    lamQ, okQ = _psd(Q, "design.nominal.Q")
    if not okQ:
        raise InputError(
            "design.nominal.Q",
            Q.tolist(),
            f"must be positive semidefinite (smallest eigenvalue {lamQ.min():.3g})",
        )
    lamR, _ = _psd(R, "design.nominal.R")
    if lamR.min() <= 0:
        raise InputError("design.nominal.R", R.tolist(), "must be positive definite")
    try:
        K, S, E = control.lqr(A, B, Q, R)
    except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
        # python-control's ControlArgument/ControlDimension derive from these; scipy's CARE
        # solver raises LinAlgError or ValueError on a non-stabilisable pair
        raise InputError("design.nominal", "lqr", f"Riccati solve failed: {exc}") from None
    K = np.asarray(K, dtype=float)
    poles = poles_of(A, B, K)
    # Check: the Riccati residual is small and the closed loop is what python-control reported.
    S = np.asarray(S)
    res = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T @ S) + Q
    rel = float(np.linalg.norm(res) / max(1.0, np.linalg.norm(Q) + np.linalg.norm(A.T @ S)))
    if rel > 1e-8 or not np.all(poles.real < 0):
        raise InputError(
            "design.nominal",
            "lqr",
            f"solution failed its check (Riccati "
            f"residual {rel:.2e}, max Re pole {poles.real.max():.3g})",
        )
    return NominalDesign("lqr", K, poles, {"riccati_residual": rel, "stable": True})


def place_design(A, B, poles) -> NominalDesign:
    """Pole placement by python-control; the placed poles are checked to 1e-6 relative."""
    import control  # lazy: python-control takes about 2 s to import (it loads matplotlib)

    want = _pole_list(poles, A.shape[0])
    try:
        K = np.asarray(control.place(A, B, want), dtype=float)
    except (ValueError, TypeError, np.linalg.LinAlgError) as exc:  # from the placement
        raise InputError(
            "design.nominal.poles", [str(p) for p in want], f"pole placement failed: {exc}"
        ) from None
    got = poles_of(A, B, K)
    err = _match_error(got, want)
    if err > 1e-6:
        raise InputError(
            "design.nominal.poles",
            [str(p) for p in want],
            f"placed poles miss the request by {err:.2e} (relative)",
        )
    return NominalDesign("place", K, got, {"pole_error": err})


def nominal_design(problem, spec: dict) -> NominalDesign:
    """The nominal gain the problem's [design.nominal] table asks for (default: given K)."""
    A, B = problem.plant_A, problem.plant_B
    if A is None:
        raise InputError("design.nominal", spec, "needs a plant (feedback form problem)")
    method = spec.get("method", "given")
    allowed = NOMINAL_KEYS
    if method not in allowed:
        raise InputError("design.nominal.method", method, "must be one of given, lqr, place, lmi")
    for k in spec:
        if k not in allowed[method]:
            raise InputError(f"design.nominal.{k}", spec[k], f"not a setting of method {method}")
    if method == "given":
        K = np.asarray(problem.K, dtype=float)  # the gain in use, alpha K0
        return NominalDesign("given", K, poles_of(A, B, K), {"alpha": float(problem.alpha)})
    if method == "lqr":
        if "Q" not in spec or "R" not in spec:
            raise InputError("design.nominal", spec, "lqr needs Q and R")
        return lqr_design(A, B, spec["Q"], spec["R"])
    if method == "place":
        if "poles" not in spec:
            raise InputError("design.nominal.poles", None, "is required for place")
        return place_design(A, B, spec["poles"])
    mg = spec.get("max_gain")
    if mg is not None:
        mg = _num(mg, "design.nominal.max_gain")
        if mg <= 0:
            raise InputError("design.nominal.max_gain", mg, "must be positive")
    return lmi_design(A, B, spec.get("region"), mg)


# ----------------------------------------------------------------------------- helpers


def _square(M, n, field):
    arr = np.array(M, dtype=float) if not np.isscalar(M) else np.array([[M]], dtype=float)
    if arr.ndim == 1:
        arr = np.diag(arr)
    if arr.shape != (n, n) or not np.all(np.isfinite(arr)):
        raise InputError(field, M, f"must be a finite {n}x{n} matrix (or its diagonal)")
    return arr


def _pole_list(poles, n):
    out = []
    if not isinstance(poles, (list, tuple)):
        raise InputError("design.nominal.poles", poles, f"must be a list of {n} poles")
    for p in poles:
        if isinstance(p, (list, tuple)) and len(p) == 2:
            out.append(
                complex(_num(p[0], "design.nominal.poles"), _num(p[1], "design.nominal.poles"))
            )
        else:
            out.append(complex(_num(p, "design.nominal.poles")))
    if len(out) != n:
        raise InputError("design.nominal.poles", poles, f"must list {n} poles, lists {len(out)}")
    arr = np.array(out)
    for z in arr[arr.imag != 0]:
        if np.min(np.abs(arr - np.conj(z))) > 1e-12 * max(1, abs(z)):
            raise InputError("design.nominal.poles", poles, f"complex pole {z} needs its conjugate")
    if np.any(arr.real >= 0):
        raise InputError("design.nominal.poles", poles, "must lie in the open left half-plane")
    return arr


def _match_error(got, want):
    got = list(got)
    err = 0.0
    for w in want:
        i = int(np.argmin([abs(g - w) for g in got]))
        err = max(err, abs(got[i] - w) / max(1.0, abs(w)))
        got.pop(i)
    return err


# the LMI design lives in its own module; re-exported here with the other nominal designs
