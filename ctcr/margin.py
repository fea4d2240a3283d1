"""The delay margin of a one- or two-delay system at an operating point, exact, with its gradient.

The delay margin at a stable operating point tau0 is the half-width r of the largest box of the
delay plane centred on tau0 (max-norm) on which the system stays stable,

    r(tau0) = sup { r : every tau >= 0 with ||tau - tau0||_inf <= r is stable }.

The box is clipped at delay 0 (a negative delay is not a delay): its side i is
[max(0, tau0_i - r), tau0_i + r], so that once r passes tau0_i the box grows on the far side
only. Stability is lost only where a root crosses the imaginary axis, that is on the CTCR
crossing curves (the root at s = 0, which does not depend on the delays, cannot appear at a
stable tau0). So r is the max-norm distance from tau0 to the nearest crossing point with
non-negative delays, exactly: the curves of the exact map (:func:`ctcr.stability_map`) give the
nearest vertex, and the point is then polished on the characteristic equation itself.

For two delays the nearest crossing point tau* is one of three kinds, and each is solved by
Newton's method on Re s(tau) = 0 for the root s = i omega that sits there:

- ``face``: the curve touches the face tau_i = tau0_i +- r from inside (|tau*_j - tau0_j| < r):
  tau*_j is the minimiser of +-tau_i along the curve, found by a bounded scalar minimisation
  over tau_j with tau_i(tau_j) solved at each step;
- ``corner``: the curve crosses the diagonal tau0 + r sigma (sigma in {-1, 1}^2): solved for r;
- ``edge``: the curve ends on the edge tau_j = 0 of the orthant inside the face: tau_j = 0 fixed.

For one delay the crossing delays are isolated and r = min |tau_c - tau0| (kind ``face``).

The gradient in any parameter p of the matrices follows from the implicit function theorem
applied to the root on the axis, g(tau, p) = Re s(tau, p) = 0, at the nearest point (its
location's first-order change does not change the distance, the envelope theorem): with
sigma_i the signs of tau*_i - tau0_i on the active coordinates I (the faces the point touches),

    face, edge:  dr/dp = -sigma_i Re(ds/dp) / Re(ds/dtau_i)
    corner:      dr/dp = -Re(ds/dp) / sum_{i in I} sigma_i Re(ds/dtau_i),

with ds/dp, ds/dtau from :func:`ctcr.sensitivity.root_sensitivity`. The margin is the minimum
over the crossing points; where two of them tie (within ``tie``) it is not differentiable and
every tied point is returned with its gradient (the active set, as for the spectral abscissa).

Only crossing points within ``reach`` of tau0 are looked for (the map is computed on the box
[0, tau0 + reach]); with none there the margin is at least ``reach``, reported as
``value = reach`` with ``capped`` set.

References
----------
N. Olgac, R. Sipahi, IEEE Trans. Autom. Control 47(5), 2002 (the cluster treatment of
characteristic roots, CTCR). W. Michiels, S.-I. Niculescu, Stability, Control, and Computation
for Time-Delay Systems, 2nd ed., SIAM, 2014 (root sensitivities; delay margins).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .errors import InputError
from .protocol import Verdict
from .sensitivity import check_parameters, root_sensitivity
from .stability_map import stability_map
from .system import DelaySystem, check_delays, check_number

__all__ = ["DelayMargin", "MarginPiece", "delay_margin"]

#: A point is on the axis when |Re s| <= AXIS_TOL (1 + |s|): the polished roots of the engine
#: are good to ~1e-12 relative (ctcr.roots), and Newton's method on Re s(tau) converges
#: quadratically, so 1e-12 is reached in a few steps wherever the crossing is transversal.
AXIS_TOL = 1e-12
#: Crossing points whose distances agree within TIE (relative to 1 + r) are both active.
TIE = 1e-7
#: Local minima of the polyline distance polished at most, in units of 4 (nearest first; only
#: those that can be within the tie of the margin are).
CANDIDATES = 6


@dataclass(frozen=True)
class MarginPiece:
    """One crossing point at (or near) the margin's distance.

    Attributes
    ----------
    tau : tuple of float
        The crossing point (a root at +-i omega there).
    omega : float
        The crossing frequency.
    distance : float
        ||tau - tau0||_inf (s).
    kind : str
        ``"face"``, ``"corner"`` or ``"edge"`` (module docstring).
    active : tuple of int
        The coordinates at the distance (one for a face or an edge, two for a corner).
    signs : tuple of int
        The sign of tau_i - tau0_i on each active coordinate.
    gradient : ndarray or None
        d distance / d p for the parameters given (None when none were, or the root there is
        not simple).
    """

    tau: tuple
    omega: float
    distance: float
    kind: str
    active: tuple
    signs: tuple
    gradient: np.ndarray | None = None

    def to_dict(self) -> dict:
        return {
            "tau": list(self.tau),
            "omega": self.omega,
            "distance": self.distance,
            "kind": self.kind,
            "active": list(self.active),
            "signs": list(self.signs),
            "gradient": None if self.gradient is None else [float(g) for g in self.gradient],
        }


@dataclass(frozen=True)
class DelayMargin:
    """The delay margin at ``tau0`` (module docstring).

    Attributes
    ----------
    tau0 : tuple of float
        The operating point.
    value : float
        The margin (s): 0 where tau0 is not stable, ``reach`` where no crossing point lies
        within reach (``capped``).
    verdict : str
        The map's verdict at tau0 (:class:`ctcr.protocol.Verdict`).
    capped : bool
        No crossing point within ``reach``: the margin is at least ``value``.
    reach : float
        How far (max-norm) crossing points were looked for.
    pieces : tuple of MarginPiece
        The crossing points within :data:`TIE` of the margin, nearest first (empty when
        capped or unstable).
    notes : tuple of str
        Anything the polish could not do (the vertex distance was then used).
    """

    tau0: tuple
    value: float
    verdict: str
    capped: bool
    reach: float
    pieces: tuple = ()
    notes: tuple = ()

    @property
    def stable(self) -> bool:
        """Whether tau0 itself is stable."""
        return self.verdict == Verdict.STABLE

    @property
    def gradient(self) -> np.ndarray | None:
        """The gradient of the nearest piece (None when unstable, capped or not simple); at a
        tie this is one element of the generalised gradient (see :attr:`pieces`)."""
        if not self.pieces:
            return None
        return self.pieces[0].gradient

    def to_dict(self) -> dict:
        return {
            "tau0": list(self.tau0),
            "value": self.value,
            "verdict": str(self.verdict),
            "capped": self.capped,
            "reach": self.reach,
            "pieces": [p.to_dict() for p in self.pieces],
            "notes": list(self.notes),
        }


class _NoPoint(Exception):
    """The root on the axis could not be followed to a parameter value (a polish gave up)."""


# ------------------------------------------------------------------------ the root on the axis
def _on_axis(system, tau, s, direction, maxit: int = 40, with_slopes: bool = False):
    """Move ``tau`` along ``direction`` until the root near ``s`` is on the imaginary axis:
    Newton's method on g(h) = Re s(tau + h direction). Returns (tau, s) or None; with
    ``with_slopes`` (tau, s, ds/dtau) at the point reached."""
    tau = np.array(tau, float)
    d = np.asarray(direction, float)
    for _ in range(maxit):
        if np.any(tau < -1e-14):
            return None
        tau = np.maximum(tau, 0.0)
        r = root_sensitivity(system, tau, s)
        s = r.root
        if not r.simple:
            return None
        if abs(s.real) <= AXIS_TOL * (1.0 + abs(s)):
            return (tau, s, r.d_tau) if with_slopes else (tau, s)
        slope = float(np.dot(r.d_tau.real, d))
        if slope == 0.0 or not np.isfinite(slope):
            return None
        h = -s.real / slope
        tau = tau + h * d
        s = s + complex(np.dot(r.d_tau, d)) * h
    return None


def _gradient(system, tau, s, params, active, signs):
    """d distance / d p at the crossing point (module docstring), or None."""
    if not params:
        return None
    r = root_sensitivity(system, tau, s, params)
    if not r.simple:
        return None
    den = sum(sg * r.d_tau[i].real for i, sg in zip(active, signs))
    if den == 0.0:
        return None
    # face / edge: -sigma_i Re(ds/dp) / Re(ds/dtau_i) = -Re(ds/dp) / (sigma_i Re(ds/dtau_i))
    return -r.d_params.real / den


def _piece(system, tau0, tau, s, kind, params, active=None):
    tau0 = np.asarray(tau0, float)
    d = np.asarray(tau, float) - tau0
    dist = float(np.max(np.abs(d)))
    if active is None:
        active = (int(np.argmax(np.abs(d))),)
    signs = tuple(1 if d[i] >= 0 else -1 for i in active)
    return MarginPiece(
        tuple(float(t) for t in tau),
        float(abs(s.imag)),
        dist,
        kind,
        tuple(active),
        signs,
        _gradient(system, tau, s, params, active, signs),
    )


# ----------------------------------------------------------------------------- one delay
def _one_delay(system, tau0, smap, params):
    out = []
    for c in smap.crossings:
        if c.change == 0:
            continue  # a tangential contact: the root returns; it is still on the axis there
        got = _on_axis(system, [c.tau], 1j * c.omega, [1.0])
        if got is None:
            continue
        tau, s = got
        out.append(_piece(system, tau0, tau, s, "face", params))
    # tangential contacts are crossing points too (a root on the axis): add them at their
    # tabulated delay (no gradient: Re ds/dtau vanishes there)
    for c in smap.crossings:
        if c.change == 0:
            d = float(c.tau) - float(tau0[0])
            out.append(
                MarginPiece(
                    (float(c.tau),), float(c.omega), abs(d), "face", (0,), (1 if d >= 0 else -1,)
                )
            )
    return out


# ---------------------------------------------------------------------------- two delays
def _local_minima(curves, tau0, reach):
    """(distance, curve index, vertex index) of the local minima of the vertex distance along
    every curve within ``reach``, nearest first."""
    out = []
    for ci, c in enumerate(curves):
        T = np.asarray(c.tau, float)
        if len(T) == 0:
            continue
        D = np.max(np.abs(T - tau0), axis=1)
        D[np.any(T < 0, axis=1)] = np.inf  # a drawn chord may overshoot the orthant's edge
        P = len(D)
        for k in range(P):
            if D[k] > reach * (1 + 1e-12):
                continue
            left = D[k - 1] if k > 0 else np.inf
            right = D[k + 1] if k + 1 < P else np.inf
            if D[k] <= left and D[k] <= right:
                out.append((float(D[k]), ci, k))
    out.sort()
    return out


def _face(system, tau0, T, W, k, i, params):
    """The minimiser of sigma_i (tau_i - tau0_i) along the curve near vertex k, over
    t = tau_j in the bracket of the neighbouring vertices (module docstring)."""
    j = 1 - i
    sig = 1.0 if T[k, i] >= tau0[i] else -1.0
    lo_k, hi_k = max(k - 2, 0), min(k + 2, len(T) - 1)
    seg = T[lo_k : hi_k + 1, j]
    if len(seg) < 2 or not (np.all(np.diff(seg) > 0) or np.all(np.diff(seg) < 0)):
        lo_k, hi_k = max(k - 1, 0), min(k + 1, len(T) - 1)
        seg = T[lo_k : hi_k + 1, j]
        if len(seg) < 2 or not (np.all(np.diff(seg) > 0) or np.all(np.diff(seg) < 0)):
            return None
    order = np.argsort(seg)
    ts = seg[order]
    ti = T[lo_k : hi_k + 1, i][order]
    ws = W[lo_k : hi_k + 1][order]
    a, b = max(float(ts[0]), 0.0), float(ts[-1])
    if b <= a:
        return None
    memo = {}

    def solve(t):
        if t not in memo:
            guess = np.empty(2)
            guess[j] = t
            guess[i] = np.interp(t, ts, ti)
            w = float(np.interp(t, ts, ws))
            e = np.zeros(2)
            e[i] = 1.0
            memo[t] = _on_axis(system, guess, 1j * w, e, with_slopes=True)
        if memo[t] is None:
            raise _NoPoint
        return memo[t]

    def slope(t):
        # d/dt of sigma_i tau_i(t) along the curve, tau_j = t: the implicit function theorem
        # on Re s(tau) = 0 gives dtau_i/dtau_j = -Re(ds/dtau_j) / Re(ds/dtau_i)
        _, _, dt = solve(t)
        return -sig * dt[j].real / dt[i].real

    scale = max(b - a, 1e-300)
    try:
        fa, fb = slope(a), slope(b)
        if fa < 0 < fb:  # a minimum inside: the root of the slope (Brent's method)
            t = brentq(slope, a, b, xtol=1e-14 * max(1.0, b), rtol=4 * np.finfo(float).eps)
            kind = "face"
        elif fa >= 0 and a == 0.0 and ts[0] <= 0.0:  # rising from the orthant's edge
            t, kind = a, "edge"
        else:
            return None  # the minimum along the piece is not inside it: a corner or elsewhere
        tau, s, _ = solve(t)
    except _NoPoint:
        return None
    if kind == "edge" and abs(tau[j]) > 1e-14 * (1 + scale):
        return None
    if abs(tau[j] - tau0[j]) > abs(tau[i] - tau0[i]) * (1 + 1e-9):
        return None  # not on face i: the nearest point of this stretch is a corner
    return _piece(system, tau0, tau, s, kind, params, (i,))


def _corner(system, tau0, T, W, k, params):
    """The crossing of the curve near vertex k with the diagonal tau0 + r sigma."""
    d = T[k] - tau0
    sig = np.where(d >= 0, 1.0, -1.0)
    r = float(np.max(np.abs(d)))
    got = _on_axis(system, tau0 + r * sig, 1j * float(W[k]), sig)
    if got is None:
        return None
    tau, s = got
    dd = tau - tau0
    if np.any(np.sign(dd) != sig) or abs(abs(dd[0]) - abs(dd[1])) > 1e-9 * (1 + abs(dd[0])):
        return None
    return _piece(system, tau0, tau, s, "corner", params, (0, 1))


def _two_delays(system, tau0, smap, reach, params, notes, tie):
    curves = [c for c in smap.curves if len(c.tau)]
    mins = _local_minima(curves, tau0, reach)
    if not mins:
        return []
    out = []
    # a vertex is within half a chord of the curve's nearest point: local minima whose vertex
    # is farther than the nearest vertex by more than two chords (plus the tie) cannot be
    # within the tie of the margin
    chord = max(
        float(np.max(np.abs(np.diff(np.asarray(c.tau, float), axis=0)))) if len(c.tau) > 1 else 0
        for c in curves
    )
    cut = mins[0][0] + 2.0 * chord + tie * (1.0 + mins[0][0])
    for dist, ci, k in mins:
        if dist > cut or len(out) >= 4 * CANDIDATES:
            break
        c = curves[ci]
        T, W = np.asarray(c.tau, float), np.asarray(c.omega, float)
        i = int(np.argmax(np.abs(T[k] - tau0)))
        got = [_face(system, tau0, T, W, k, i, params), _corner(system, tau0, T, W, k, params)]
        got = [g for g in got if g is not None]
        if not got:
            notes.append(
                f"the crossing point near ({T[k, 0]:.6g}, {T[k, 1]:.6g}) could not be polished; "
                "its curve vertex was used"
            )
            got = [
                MarginPiece(
                    tuple(float(x) for x in T[k]),
                    float(W[k]),
                    dist,
                    "vertex",
                    (i,),
                    (1 if T[k, i] >= tau0[i] else -1,),
                )
            ]
        out.extend(got)
    return out


# ------------------------------------------------------------------------------ the margin
def delay_margin(
    system: DelaySystem,
    tau0,
    *,
    reach: float,
    params=(),
    resolution: int = 400,
    tie: float = TIE,
) -> DelayMargin:
    """The delay margin of ``system`` at ``tau0`` and its gradient (module docstring).

    Parameters
    ----------
    system : DelaySystem
        One or two delays (the CTCR map is exact for those).
    tau0 : sequence of float
        The operating point, one non-negative delay per delayed matrix.
    reach : float
        Crossing points are looked for within this max-norm distance of tau0 (s).
    params : sequence of (dA0, [dA_1, ..., dA_m])
        Parameter derivatives (:func:`ctcr.sensitivity.gain_derivatives`); the gradient of
        every piece is taken with respect to them.
    resolution : int
        Chord resolution of the map's curves (their vertices are exact whatever it is; it
        only decides how close the vertex nearest tau0 is before the polish).
    tie : float
        Crossing points whose distances agree within ``tie (1 + r)`` are all active.

    Returns
    -------
    DelayMargin
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    if system.m not in (1, 2):
        raise InputError(
            "tau0", list(np.ravel(tau0)), "the delay margin is exact for one or two delays only"
        )
    tau0 = check_delays(tau0, system.m, "tau0")
    reach = check_number(reach, "reach", positive=True)
    params = check_parameters(params, system.n, system.m)
    box = [[0.0, float(t) + reach] for t in tau0]
    smap = stability_map(system, box, resolution=resolution, faces=False)
    t0 = tuple(float(t) for t in tau0)
    v = smap.query(tau0 if system.m == 2 else float(tau0[0]))
    if v.verdict != Verdict.STABLE:
        return DelayMargin(t0, 0.0, str(v.verdict), False, reach)
    notes: list = []
    if system.m == 1:
        pieces = _one_delay(system, tau0, smap, params)
    else:
        pieces = _two_delays(system, tau0, smap, reach, params, notes, tie)
    pieces = [p for p in pieces if p.distance <= reach * (1 + 1e-12)]
    if not pieces:
        return DelayMargin(t0, reach, str(v.verdict), True, reach, (), tuple(notes))
    pieces.sort(key=lambda p: p.distance)
    r = pieces[0].distance
    # distinct crossing points only (a face and a corner polish may find the same point)
    act = []
    for p in pieces:
        if p.distance > r + tie * (1 + r):
            break
        if all(np.max(np.abs(np.subtract(p.tau, q.tau))) > 1e-9 * (1 + r) for q in act):
            act.append(p)
    return DelayMargin(t0, r, str(v.verdict), False, reach, tuple(act), tuple(notes))
