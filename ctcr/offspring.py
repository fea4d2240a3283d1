"""Offspring of the kernel curves inside a delay box (Olgac & Sipahi 2002, Proposition 1).

A kernel point (nu1, nu2, omega), omega > 0, gives the delay points
tau = ((nu1 + 2 pi j) / omega, (nu2 + 2 pi k) / omega) for all integers j, k; the ones with
non-negative delays are the kernel (j = k = 0 for nu in [0, 2 pi)) and its offspring. A kernel curve
that winds around the torus continues, after one lap, into the offspring shifted by its winding:
those laps are chained so that each delay-plane curve is one continuous polyline.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .kernel import KernelCurve

__all__ = ["DelayCurve", "offspring_curves", "inside_runs"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class DelayCurve:
    """A curve in the delay plane on which a root sits at i omega.

    ``tau`` (P, 2) points, ``omega`` (P,), ``nu`` (P, 2) unwrapped phases and the integer shift
    ``jk`` with tau = (nu + 2 pi jk) / omega, ``a`` (P, 2) eigenvalue sensitivities.
    ``mult`` is the number of roots on the axis all along the curve (coincident curves, e.g.
    A_k = -k I). ``fixed_change``, when not NaN, is the change of the unstable-root count across
    the curve in the direction of increasing delay, decided once for the whole curve (a straight
    curve of a delay that does not enter: the single-delay analysis, tangential contacts
    included); ``undecided`` marks a curve whose crossing effect could not be decided.
    """

    tau: np.ndarray
    omega: np.ndarray
    nu: np.ndarray
    a: np.ndarray
    jk: tuple
    mult: int = 1
    fixed_change: float = float("nan")
    undecided: bool = False


def _arcs(curve: KernelCurve, omega_min: float):
    """Pieces of a kernel curve with omega > omega_min, as (nu, omega, a, winding or None)."""
    w = curve.omega
    pos = w > omega_min
    if np.all(pos):
        return [(curve.nu, w, curve.a, curve.winding)]
    out = []
    idx = np.nonzero(pos)[0]
    if len(idx) == 0:
        return out
    # Runs of consecutive positive vertices (the curve is closed: join the run across the end).
    breaks = np.nonzero(np.diff(idx) > 1)[0]
    runs = np.split(idx, breaks + 1)
    if len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == len(w) - 1:
        last, first = runs.pop(), runs.pop(0)
        lap = curve.nu[-1] - curve.nu[0]
        nu = np.vstack([curve.nu[last[:-1]] - lap, curve.nu[first]])
        out.append(
            (
                nu,
                np.concatenate([w[last[:-1]], w[first]]),
                np.vstack([curve.a[last[:-1]], curve.a[first]]),
                None,
            )
        )
    for r in runs:
        if len(r) >= 2:
            out.append((curve.nu[r], w[r], curve.a[r], None))
    return out


def _shift_range(nu, omega, lo, hi):
    """Integers J with (nu + 2 pi J)/omega in [lo, hi] for some vertex (a superset)."""
    jmin = np.floor(np.min((lo * omega - nu) / TWO_PI))
    jmax = np.ceil(np.max((hi * omega - nu) / TWO_PI))
    return int(jmin), int(jmax)


def _chords_meet_box(tau, lo, hi):
    """(P - 1,) bool: chord i (tau[i] to tau[i + 1]) meets the box [lo, hi] (Liang-Barsky)."""
    a, d = tau[:-1], np.diff(tau, axis=0)
    t0 = np.zeros(len(d))
    t1 = np.ones(len(d))
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(tau.shape[1]):
            ta = (lo[k] - a[:, k]) / d[:, k]
            tb = (hi[k] - a[:, k]) / d[:, k]
            flat = d[:, k] == 0
            out = flat & ((a[:, k] < lo[k]) | (a[:, k] > hi[k]))
            t0 = np.where(flat, np.where(out, 2.0, t0), np.maximum(t0, np.minimum(ta, tb)))
            t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    return t0 <= t1


def inside_runs(tau, lo, hi):
    """Index runs of vertices on chords that meet [lo, hi]^2, padded by one vertex each side.

    A chord with both ends outside the box may still cut through it (across a corner, or a
    curve that crosses an axis just inside the box between two vertices outside it): such a
    chord is kept, with its two ends, as if a vertex inside the box lay on it.
    """
    inside = np.all((tau >= lo) & (tau <= hi), axis=1)
    if len(tau) > 1:
        meet = _chords_meet_box(tau, lo, hi) & ~inside[:-1] & ~inside[1:]
        inside[:-1] |= meet
        inside[1:] |= meet
    if not inside.any():
        return []
    idx = np.nonzero(inside)[0]
    runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
    out = []
    for r in runs:
        a, b = max(r[0] - 1, 0), min(r[-1] + 1, len(tau) - 1)
        if b > a:
            out.append(slice(a, b + 1))
    return out


def offspring_curves(curves, lo, hi, omega_min: float = 1e-9, mult=None):
    """All delay-plane curves of the kernel inside the box [lo, hi] (arrays of shape (2,)).

    ``mult`` optionally gives the multiplicity of each kernel curve (default 1).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    result = []
    for ci, curve in enumerate(curves):
        m = 1 if mult is None else int(mult[ci])
        start = len(result)
        for nu, w, a, winding in _arcs(curve, omega_min):
            if winding is not None and winding != (0, 0):
                result.extend(_lapped(nu, w, a, np.array(winding), lo, hi))
                continue
            j0, j1 = _shift_range(nu[:, 0], w, lo[0], hi[0])
            k0, k1 = _shift_range(nu[:, 1], w, lo[1], hi[1])
            for j in range(j0, j1 + 1):
                t1 = (nu[:, 0] + TWO_PI * j) / w
                if t1.max() < lo[0] or t1.min() > hi[0]:
                    continue
                for k in range(k0, k1 + 1):
                    tau = np.column_stack([t1, (nu[:, 1] + TWO_PI * k) / w])
                    for sl in inside_runs(tau, lo, hi):
                        result.append(DelayCurve(tau[sl], w[sl], nu[sl], a[sl], (j, k)))
        if m != 1:
            result[start:] = [replace(c, mult=m) for c in result[start:]]
    return result


def _lapped(nu, w, a, wind, lo, hi):
    """Offspring of a closed kernel curve that winds: laps chained into continuous curves."""
    lap = TWO_PI * wind
    body = slice(0, len(nu) - 1)  # the last vertex repeats the first, one lap on
    out = []
    # Representatives of (j, k) modulo the winding: fix the shift along a winding component.
    c = 0 if wind[0] != 0 else 1
    reps_c = range(abs(int(wind[c])))
    o = 1 - c
    # Lap range: enough laps that component c runs out of the box on both sides.
    span_lo = np.min((lo[c] * w - nu[:, c]) / TWO_PI)
    span_hi = np.max((hi[c] * w - nu[:, c]) / TWO_PI)
    for rc in reps_c:
        l_a = (span_lo - rc) / wind[c]
        l_b = (span_hi - rc) / wind[c]
        l0, l1 = int(np.floor(min(l_a, l_b))) - 1, int(np.ceil(max(l_a, l_b))) + 1
        laps = np.arange(l0, l1 + 1)
        ext_nu = np.vstack([nu[body] + l * lap for l in laps] + [nu[-1:] + laps[-1] * lap])
        ext_w = np.concatenate([w[body]] * len(laps) + [w[-1:]])
        ext_a = np.vstack([a[body]] * len(laps) + [a[-1:]])
        t_c = (ext_nu[:, c] + TWO_PI * rc) / ext_w
        m0, m1 = _shift_range(ext_nu[:, o], ext_w, lo[o], hi[o])
        for mo in range(m0, m1 + 1):
            tau = np.empty((len(ext_nu), 2))
            tau[:, c] = t_c
            tau[:, o] = (ext_nu[:, o] + TWO_PI * mo) / ext_w
            jk = [0, 0]
            jk[c], jk[o] = rc, mo
            for sl in inside_runs(tau, lo, hi):
                out.append(DelayCurve(tau[sl], ext_w[sl], ext_nu[sl], ext_a[sl], tuple(jk)))
    return out
