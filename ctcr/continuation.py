"""Chord checks and arc-length continuation of kernel curves in the spectral delay space.

A kernel curve is a regular level set {g(nu) = 0} of g = Re lambda(nu), lambda one eigenvalue
branch of M(nu) = A0 + sum_k A_k exp(-i nu_k). Its vertices carry a_k (see
:func:`ctcr.torus.branch_data`), from which the gradient grad g = Im a and the frequency gradient
grad omega = -Re a follow (first-order eigenvalue perturbation: d lambda / d nu_k = -i a_k).

Two defects of a polyline built from sparse samples are repaired here:

- A chord that does not follow the curve. Where a curve turns sharply inside one cell of the
  sweep grid, or passes near another branch, the points placed on a chord and projected onto
  {g = 0} may land on a neighbouring branch; the polyline then jumps between branches and the
  crossings found on it are wrong. A chord is accepted when both end tangents make an angle
  below :data:`MAX_TURN` with it; any other chord is replaced by a predictor-corrector
  continuation along the curve from one end to the other (Allgower & Georg, "Introduction to
  Numerical Continuation Methods", SIAM 2003, chapter 2), with the step halved whenever the
  corrector leaves the predicted neighbourhood or the tangent turns by more than MAX_TURN / 2.
- A curve whose frequency passes through zero. Where omega changes sign the delays
  tau_k = (nu_k + 2 pi j) / omega run off to infinity; the positive side is filled in towards
  omega = 0 until every offspring has left the box, so that the low-frequency end of the curve is
  not cut short (a missed crossing at a low frequency).
"""

from __future__ import annotations

import numpy as np

from .kernel import KernelCurve
from .offspring import DelayCurve
from .torus import branch_vectors, chord_reference, project_to_curve

__all__ = ["MAX_TURN", "bad_chords", "extend_low_frequency", "orientation", "repair_curve"]

TWO_PI = 2.0 * np.pi
# A chord is trusted when the curve's tangent at both ends is within this angle of it. After the
# usual refinement the chords of a smooth curve turn by a few degrees at most (their angle to the
# tangent is half the turning angle), so 30 degrees flags only chords that cut across a bend or
# jump to another branch.
MAX_TURN = np.deg2rad(30.0)
_MAX_STEPS = 400


def _tangents(a):
    """Unit tangents J grad g (unoriented) and grad omega at vertices with sensitivities ``a``."""
    grad = np.asarray(a).imag
    t = np.column_stack([-grad[:, 1], grad[:, 0]])
    nrm = np.linalg.norm(t, axis=1)
    return t / np.where(nrm > 0, nrm, 1.0)[:, None], -np.asarray(a).real


def orientation(curve: KernelCurve) -> float:
    """+1 or -1: the sign with which the tangent J grad g runs along the vertex order."""
    t, _ = _tangents(curve.a)
    d = np.diff(curve.nu, axis=0)
    s = float(np.sum(np.sum(t[:-1] * d, axis=1)) + np.sum(np.sum(t[1:] * d, axis=1)))
    return 1.0 if s >= 0 else -1.0


def bad_chords(nu, omega, a, sign) -> np.ndarray:
    """Indices of chords (i, i + 1) whose end tangents are not within MAX_TURN of the chord."""
    t, gw = _tangents(a)
    t = sign * t
    d = np.diff(nu, axis=0)
    L = np.linalg.norm(d, axis=1)
    u = d / np.where(L > 0, L, 1.0)[:, None]
    c = np.cos(MAX_TURN)
    ok = (np.sum(t[:-1] * u, axis=1) >= c) & (np.sum(t[1:] * u, axis=1) >= c)
    # The frequency must change as its gradient predicts (first order, generous factor): a chord
    # between two branches at nearly the same phases jumps in omega.
    dw = np.abs(np.diff(omega))
    pred = 0.5 * np.abs(np.sum((gw[:-1] + gw[1:]) * d, axis=1))
    ok &= (
        dw
        <= 2.0 * pred
        + 0.5 * L * np.maximum(np.linalg.norm(gw[:-1], axis=1), np.linalg.norm(gw[1:], axis=1))
        + 1e-12
    )
    return np.nonzero(~ok & (L > 0))[0]


def _continue(A0, A, p, wp, ap, q, wq, aq, sign, scale):
    """Vertices strictly between p and q along the curve through both, or None on failure."""
    L = float(np.linalg.norm(q - p))
    h = L / 8.0
    h_min = L * 1e-6
    nu, w, a = p.copy(), float(wp), ap.copy()
    # the branch is kept by eigenvector continuity from step to step (ctcr.torus.BRANCH_WINDOW)
    vec = branch_vectors(A0, A, nu[None, :], w)
    out_nu, out_w, out_a = [], [], []
    for _ in range(_MAX_STEPS):
        t, gw = _tangents(a[None, :])
        t, gw = sign * t[0], gw[0]
        rest = q - nu
        if np.linalg.norm(rest) <= 1.5 * h:
            # Close enough: the last chord must itself be a good chord.
            chk = bad_chords(np.vstack([nu, q]), np.array([w, wq]), np.vstack([a, aq]), sign)
            if len(chk) == 0:
                return np.array(out_nu), np.array(out_w), np.array(out_a)
        pred = nu + h * t
        pn, pl, pa, ok = project_to_curve(
            A0, A, pred[None, :], [1j * (w + h * gw @ t)], scale, ref=vec
        )
        step_ok = bool(ok[0]) and pl[0].imag * w > 0
        if step_ok:
            tn, _ = _tangents(pa)
            moved = np.linalg.norm(pn[0] - pred)
            step_ok = moved <= 0.3 * h and sign * tn[0] @ t >= np.cos(0.5 * MAX_TURN)
        if step_ok:
            nu, w, a = pn[0], float(pl[0].imag), pa[0]
            vec = branch_vectors(A0, A, nu[None, :], w)
            out_nu.append(nu)
            out_w.append(w)
            out_a.append(a)
            h = min(1.5 * h, L / 4.0)
        else:
            h *= 0.5
            if h < h_min:
                return None
    return None


def repair_curve(A0, A, curve: KernelCurve, scale) -> tuple:
    """(curve, repaired, failed): bad chords replaced by continuation along the curve."""
    nu, w, a = curve.nu, curve.omega, curve.a
    sign = orientation(curve)
    bad = bad_chords(nu, w, a, sign)
    if len(bad) == 0:
        return curve, 0, 0
    pieces_nu, pieces_w, pieces_a = [], [], []
    start = 0
    failed = 0
    for i in bad:
        pieces_nu.append(nu[start : i + 1])
        pieces_w.append(w[start : i + 1])
        pieces_a.append(a[start : i + 1])
        got = _continue(A0, A, nu[i], w[i], a[i], nu[i + 1], w[i + 1], a[i + 1], sign, scale)
        if got is None:
            failed += 1
        elif len(got[0]):
            pieces_nu.append(got[0])
            pieces_w.append(got[1])
            pieces_a.append(got[2])
        start = i + 1
    pieces_nu.append(nu[start:])
    pieces_w.append(w[start:])
    pieces_a.append(a[start:])
    out = KernelCurve(
        np.vstack(pieces_nu), np.concatenate(pieces_w), np.vstack(pieces_a), curve.winding
    )
    return out, len(bad) - failed, failed


def _omega_stop(nu, H, margin):
    """Below this frequency every non-negative offspring of phases ``nu`` lies beyond the box.

    tau_k = (nu_k + 2 pi j) / omega >= (nu_k mod 2 pi) / omega for every j with tau_k >= 0, so
    the point has left [0, H + margin] in coordinate k once omega < (nu_k mod 2 pi) / (H + margin).
    """
    r = np.mod(nu, TWO_PI)
    return float(np.max(r / (H + margin)))


def extend_low_frequency(A0, A, curve: KernelCurve, scale, H, margin) -> KernelCurve:
    """Fill in the positive-frequency side of every chord on which omega changes sign.

    Vertices with omega halving at each step are placed between the last vertex with omega > 0
    and the sign change (each a Newton projection onto the curve), until omega is below
    :func:`_omega_stop`, so that the delay-plane curve leaves the box before it ends.
    """
    nu, w, a = curve.nu, curve.omega, curve.a
    idx = np.nonzero(w[:-1] * w[1:] <= 0)[0]
    if len(idx) == 0:
        return curve
    pieces = []
    start = 0
    for i in idx:
        pieces.append((nu[start : i + 1], w[start : i + 1], a[start : i + 1]))
        # p: the end with omega > 0, q: the other; the new points run from p towards q.
        if w[i] > 0:
            p, q, forward = i, i + 1, True
        elif w[i + 1] > 0:
            p, q, forward = i + 1, i, False
        else:
            start = i + 1
            continue
        stop = _omega_stop(nu[p], H, margin)
        e_nu, e_w = nu[p], w[p]
        vec = branch_vectors(A0, A, e_nu[None, :], e_w)
        new_nu, new_w, new_a = [], [], []
        for _ in range(60):
            if e_w < 0.5 * stop:
                break
            target = 0.5 * e_w
            t = (e_w - target) / (e_w - w[q]) if e_w != w[q] else 0.5
            guess = e_nu + t * (nu[q] - e_nu)
            pn, pl, pa, ok = project_to_curve(A0, A, guess[None, :], [1j * target], scale, ref=vec)
            if not ok[0] or not (0 < pl[0].imag < e_w):
                break
            e_nu, e_w = pn[0], float(pl[0].imag)
            vec = branch_vectors(A0, A, e_nu[None, :], e_w)
            new_nu.append(e_nu)
            new_w.append(e_w)
            new_a.append(pa[0])
        if new_nu:
            o = slice(None) if forward else slice(None, None, -1)
            pieces.append((np.array(new_nu)[o], np.array(new_w)[o], np.array(new_a)[o]))
        start = i + 1
    pieces.append((nu[start:], w[start:], a[start:]))
    return KernelCurve(
        np.vstack([p[0] for p in pieces]),
        np.concatenate([p[1] for p in pieces]),
        np.vstack([p[2] for p in pieces]),
        curve.winding,
    )


def _dtau(nu, omega, a, jk, c):
    """d tau_c along the (unoriented) tangent J grad g at delay-curve points."""
    t, gw = _tangents(a)
    dw = np.sum(gw * t, axis=1)
    tau_c = (nu[:, c] + TWO_PI * jk[c]) / omega
    return (t[:, c] - tau_c * dw) / omega


def insert_turning_points(A0, A, curves, scale, iters: int = 30) -> list:
    """The delay curves with their exact turning points (extremes of tau_1, tau_2) as vertices.

    A line tau_c = p close to a fold of a curve crosses it twice, near the tip; between two
    vertices the true curve bulges past the chord by the sagitta (~ chord^2 x curvature / 8), so
    a polyline whose tip is not the true extreme misses crossings of lines that pass inside the
    true tip. The extreme is where d tau_c vanishes along the curve; it is located by the
    Illinois variant of regula falsi on that derivative (the analytic tangent from the eigenvalue
    sensitivities) between the vertices where the polyline turns, each trial point a Newton
    projection onto the curve, all tips at once.
    """
    tips = []  # (curve index, c, lo, hi, orientation sign)
    for ci, cv in enumerate(curves):
        if len(cv.tau) < 3:
            continue
        jk = np.array(cv.jk, float)
        for c in range(2):
            d = np.diff(cv.tau[:, c])
            turn = np.nonzero(d[:-1] * d[1:] < 0)[0] + 1  # vertex i is a local extreme
            if len(turn) == 0:
                continue
            der = _dtau(cv.nu, cv.omega, cv.a, jk, c)
            for i in turn:
                # orient the analytic derivative like the polyline (sign of d[i - 1] at i - 1)
                s = (np.sign(d[i - 1]) * np.sign(der[i - 1])) or 1.0
                if s * der[i] * np.sign(d[i - 1]) > 0:
                    tips.append((ci, c, i, i + 1, s))
                else:
                    tips.append((ci, c, i - 1, i, s))
    if not tips:
        return list(curves)
    T = len(tips)
    nu_lo = np.array([curves[t[0]].nu[t[2]] for t in tips])
    nu_hi = np.array([curves[t[0]].nu[t[3]] for t in tips])
    w_lo = np.array([curves[t[0]].omega[t[2]] for t in tips])
    w_hi = np.array([curves[t[0]].omega[t[3]] for t in tips])
    sgn = np.array([t[4] for t in tips])
    cc = np.array([t[1] for t in tips])
    jk = np.array([curves[t[0]].jk for t in tips], float)
    f0 = np.array(
        [
            sgn[k]
            * _dtau(
                curves[t[0]].nu[t[2] : t[2] + 1],
                curves[t[0]].omega[t[2] : t[2] + 1],
                curves[t[0]].a[t[2] : t[2] + 1],
                jk[k],
                t[1],
            )[0]
            for k, t in enumerate(tips)
        ]
    )
    f1 = np.array(
        [
            sgn[k]
            * _dtau(
                curves[t[0]].nu[t[3] : t[3] + 1],
                curves[t[0]].omega[t[3] : t[3] + 1],
                curves[t[0]].a[t[3] : t[3] + 1],
                jk[k],
                t[1],
            )[0]
            for k, t in enumerate(tips)
        ]
    )
    v_lo = branch_vectors(A0, A, nu_lo, w_lo)
    v_hi = branch_vectors(A0, A, nu_hi, w_hi)
    t0, t1 = np.zeros(T), np.ones(T)
    good = f0 * f1 < 0
    side = np.zeros(T)
    pn = pl = pa = None
    tm = np.full(T, 0.5)
    for _ in range(iters):
        tm = np.where(good, (t0 * f1 - t1 * f0) / np.where(f1 != f0, f1 - f0, 1.0), 0.5)
        tm = np.clip(tm, t0 + 1e-3 * (t1 - t0), t1 - 1e-3 * (t1 - t0))
        g = nu_lo + tm[:, None] * (nu_hi - nu_lo)
        pn, pl, pa, ok = project_to_curve(
            A0, A, g, 1j * (w_lo + tm * (w_hi - w_lo)), scale, ref=chord_reference(v_lo, v_hi, tm)
        )
        good &= ok & (pl.imag > 0)
        fm = np.array(
            [
                sgn[k] * _dtau(pn[k : k + 1], pl.imag[k : k + 1], pa[k : k + 1], jk[k], cc[k])[0]
                for k in range(T)
            ]
        )
        left = fm * f0 > 0
        # Illinois: halve the retained end's value when the same end is kept twice
        f1 = np.where(left & (side == 1), 0.5 * f1, f1)
        f0 = np.where(~left & (side == -1), 0.5 * f0, f0)
        t0, f0 = np.where(left, tm, t0), np.where(left, fm, f0)
        t1, f1 = np.where(left, t1, tm), np.where(left, f1, fm)
        side = np.where(left, 1, -1)
        if np.all(~good | (t1 - t0 <= 1e-12) | (np.abs(fm) <= 1e-14)):
            break
    out = list(curves)
    by_curve: dict = {}
    for k, t in enumerate(tips):
        if good[k]:
            by_curve.setdefault(t[0], []).append((t[2] + tm[k], pn[k], float(pl[k].imag), pa[k]))
    for ci, new in by_curve.items():
        cv = curves[ci]
        key = np.concatenate([np.arange(len(cv.tau), dtype=float), [p[0] for p in new]])
        all_nu = np.vstack([cv.nu, np.array([p[1] for p in new])])
        all_w = np.concatenate([cv.omega, [p[2] for p in new]])
        all_a = np.vstack([cv.a, np.array([p[3] for p in new])])
        order = np.argsort(key, kind="stable")
        all_nu, all_w, all_a = all_nu[order], all_w[order], all_a[order]
        all_tau = (all_nu + TWO_PI * np.array(cv.jk, float)[None, :]) / all_w[:, None]
        out[ci] = DelayCurve(
            all_tau, all_w, all_nu, all_a, cv.jk, cv.mult, cv.fixed_change, cv.undecided
        )
    return out
