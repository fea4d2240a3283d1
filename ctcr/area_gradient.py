"""The gradient of the stable area of a two-delay map with respect to parameters.

(Longer than the project's usual 400 lines: the boundary flux, the corner moves and the
report of the polygon area's own error are one computation on the same boundary points.)

The stable pockets of a :class:`ctcr.stability_map.StabilityMap` are the regions of the delay box
with no characteristic root in the closed right half-plane. Their boundary consists of pieces of
the box (which do not move) and of crossing curves, on which a root sits at s = i omega. Let
g(tau, p) = Re s(tau, p) for that root. On the curve g = 0, and g grows across it from the pocket
outwards (the pocket has no unstable root, the outside has that pair; Olgac & Sipahi 2002,
Proposition 2, for the invariance of the direction along a curve). Under a change of a parameter
p the curve moves along its outward normal n = grad_tau g / |grad_tau g| with speed

    v_n = -(dg/dp) / |grad_tau g|,    dg/dp = Re(ds/dp),  grad_tau g = Re(ds/dtau),

and the area of a region with a moving boundary changes by the flux of that speed (Reynolds'
transport theorem; the shape derivative of the area):

    d(area)/dp = integral over the curve parts of the pocket boundary of v_n dl.

Discretisation. The pocket polygons have Newton-polished vertices joined by chords. Over each
chord [a, b] of outward unit normal n_e, the true curve is the graph
x(t) = a + t (b - a) + delta(t) n_e,
t in [0, 1], with delta = O(L^2 kappa) for a chord of length L on a curve of curvature kappa. On
that graph the flux is exactly L * integral_0^1 d(delta)/dp dt, with
d(delta)/dp = -(dg/dp) / (grad_tau g . n_e) (differentiate g(x(t), p) = 0), which equals
v_n dl / (L dt). It is evaluated by Gauss-Legendre quadrature at points projected onto the true
curve along n_e (Newton on delta, with the root s tracked by Newton on det Delta at each step), so
the integrand is exact to Newton accuracy and smooth on each chord; the remaining errors are the
quadrature error, O(L^4) relative per chord with two points, and the vertices that are not on a
curve exactly (intersections of two chords, or of a chord with the box, off by O(L^2)). The same
offsets give the area between the chords and the curves, L * integral delta dt, i.e. the error of
the polygon area itself (reported as ``area_correction``).

References
----------
N. Olgac, R. Sipahi, "An exact method for the stability analysis of time-delayed LTI systems",
IEEE TAC 47(5), 2002 (crossing curves, root tendency).
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd ed.,
SIAM, 2014 (root sensitivities; stability regions in parameter space).
J. Sokolowski, J.-P. Zolesio, "Introduction to Shape Optimization", Springer, 1992 (the shape
derivative of a domain integral: the boundary flux of the normal speed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .errors import ConsistencyError, InputError
from .roots import newton_roots
from .sensitivity import batched_sensitivities, check_parameters, stacked_matrices
from .stability_map import StabilityMap

__all__ = ["AreaGradient", "area_gradient"]

# A polygon vertex this close (relative to the box diagonal) to a box side lies on it: the
# arrangement is noded on a snap grid of 1e-11 of the diagonal (ctcr.pockets), so 1e-9 leaves two
# orders of margin and is far below any chord length the maps use (>= diagonal / 1e4).
_ON_TOL = 1e-9
# Projection onto the curve: stop when |Re s| <= this, relative to 1 + |s|. The roots themselves
# are accurate to ~1e-13 relative (ctcr.roots), so asking for more only iterates in rounding.
_PROJ_TOL = 1e-12
_PROJ_MAXIT = 8
# The root found at a quadrature point must be the one of the curve: its frequency within this
# (relative to 1 + omega) of the frequency interpolated along the nearest chord. The chord is
# within O(L^2) of the curve, far below this; another root is typically O(1) away.
_OMEGA_TOL = 1e-3


@dataclass(frozen=True)
class AreaGradient:
    """d(stable area)/dp from the boundary flux, with the numbers that qualify it.

    Attributes
    ----------
    area : float
        The stable area of the map (sum of the pocket polygons' areas).
    gradient : ndarray of float, shape (P,)
        d(area)/dp for each parameter.
    pockets : ndarray of float, shape (n_pockets, P)
        The same per pocket (in the map's pocket order).
    corners : int
        Pocket vertices that were chord intersections (with the box or with another curve) and
        were moved onto the true corner before integrating.
    area_correction : float
        The area between the pocket boundary chords and the true curves (positive when the true
        pockets are larger): an estimate of the polygon area's own discretisation error.
    boundary_length : float
        Length of the moving (curve) part of the pocket boundaries.
    points : int
        Number of quadrature points on the curves.
    max_offset : float
        The largest distance from a chord to the curve, at the quadrature points.
    sign_mismatches : int
        Quadrature points at which the root does not move right across the boundary outwards
        (grad_tau Re s . n <= 0). Zero on a sound map: a positive count flags a tangency or a
        badly resolved chord there.
    notes : tuple of str
    """

    area: float
    gradient: np.ndarray
    pockets: np.ndarray
    corners: int
    area_correction: float
    boundary_length: float
    points: int
    max_offset: float
    sign_mismatches: int
    notes: tuple = ()


def _rings(smap: StabilityMap):
    """(pocket index, ring vertices (R, 2), +1 exterior / -1 hole) for every pocket ring."""
    for i, p in enumerate(smap.pockets):
        yield i, np.asarray(p.polygon, float), 1
        for h in p.holes:
            yield i, np.asarray(h, float), -1


def _signed_area(ring):
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def _nearest_brute(pts, ta, tb, chunk=128):
    """Nearest chord of each point by exhaustive search: (index, parameter, distance)."""
    d = tb - ta
    dd = np.maximum(np.einsum("sk,sk->s", d, d), np.finfo(float).tiny)
    idx = np.empty(len(pts), int)
    par = np.empty(len(pts))
    dist = np.empty(len(pts))
    for c0 in range(0, len(pts), chunk):
        P = pts[c0 : c0 + chunk]
        rel = P[:, None, :] - ta[None, :, :]
        t = np.clip(np.einsum("gsk,sk->gs", rel, d) / dd, 0.0, 1.0)
        off = rel - t[:, :, None] * d[None, :, :]
        r = np.einsum("gsk,gsk->gs", off, off)
        j = np.argmin(r, axis=1)
        g = np.arange(len(P))
        idx[c0 : c0 + chunk] = j
        par[c0 : c0 + chunk] = t[g, j]
        dist[c0 : c0 + chunk] = np.sqrt(r[g, j])
    return idx, par, dist


def _nearest_chords(pts, ta, tb, k: int = 16):
    """For each point, the nearest curve chord: (index, parameter t on it, distance).

    The chords are sampled at spacing h <= the median chord length and the samples put in a
    k-d tree; the chords of the ``k`` nearest samples are the candidates. The nearest chord has a
    sample within (best distance + h / 2) of the point, so the answer is exact whenever the k-th
    sample is farther than that; the few points for which it is not are searched exhaustively.
    """
    S = len(ta)
    if S <= 4 * k:
        return _nearest_brute(pts, ta, tb)
    d = tb - ta
    dd = np.maximum(np.einsum("sk,sk->s", d, d), np.finfo(float).tiny)
    L = np.sqrt(dd)
    h = max(float(np.median(L)), np.finfo(float).tiny)
    per = np.minimum(np.ceil(L / h).astype(int), 10_000)
    owner = np.repeat(np.arange(S), per)
    frac = (np.arange(owner.size) - np.repeat(np.cumsum(per) - per, per) + 0.5) / per[owner]
    h_eff = float(np.max(L / per))
    samples = ta[owner] + frac[:, None] * d[owner]
    rk, near = cKDTree(samples).query(pts, k=k)
    cand = owner[near]
    rel = pts[:, None, :] - ta[cand]
    t = np.clip(np.einsum("gck,gck->gc", rel, d[cand]) / dd[cand], 0.0, 1.0)
    off = rel - t[:, :, None] * d[cand]
    r = np.sqrt(np.einsum("gck,gck->gc", off, off))
    best = np.argmin(r, axis=1)
    g = np.arange(len(pts))
    idx, par, dist = cand[g, best], t[g, best], r[g, best]
    unsure = rk[:, -1] <= dist + 0.5 * h_eff
    if unsure.any():
        idx[unsure], par[unsure], dist[unsure] = _nearest_brute(pts[unsure], ta, tb)
    return idx, par, dist


def _box_edges(a, b, lo, hi, tol):
    """Edges [a_i, b_i] lying on a side of the box [lo, hi]."""
    on = np.zeros(len(a), bool)
    for k in range(2):
        for side in (lo[k], hi[k]):
            on |= (np.abs(a[:, k] - side) <= tol) & (np.abs(b[:, k] - side) <= tol)
    return on


class _Corners:
    """The roots of the map's curves near given points, and the true corners of a pocket.

    A pocket vertex where a curve leaves the box, or where two curves cross, is the intersection
    of chords: O(L^2) off the true corner. Such vertices are moved onto the true corner (Newton
    along the box side, or on the two curves' equations Re s_1 = Re s_2 = 0), so that the chords
    next to them start on the boundary and their flux is not cut short or overshot.
    """

    def __init__(self, A0, Astack, smap, tol):
        self.A0, self.Astack, self.seg, self.tol = A0, Astack, smap.segments, tol
        # the curve each chord belongs to (ctcr.counting.segments_of flattens them in order)
        ids = [np.full(len(c.tau) - 1, q) for q, c in enumerate(smap.curves) if len(c.tau) >= 2]
        self.curve_of = np.concatenate(ids) if ids else np.zeros(0, int)

    def omega(self, X, chords: bool = False, slack: float = 0.0):
        """Frequency of the nearest curve chord, interpolated, at each point of X (c, 2).

        A point farther than ``slack`` (and than 1e3 on-box tolerances) from every chord is on
        no curve of the map.
        """
        seg = self.seg
        if len(seg.ta) == 0:
            raise ConsistencyError("the map has pockets bounded by curves but no curve chords")
        j, t, dist = _nearest_chords(X, seg.ta, seg.tb)
        if np.any(dist > max(1e3 * self.tol, slack)):
            i = int(np.argmax(dist))
            raise ConsistencyError(
                f"a pocket edge at tau = {X[i].tolist()} lies neither on the "
                f"box nor on a curve of the map (distance {dist[i]:.3g})"
            )
        w = seg.wa[j] + t * (seg.wb[j] - seg.wa[j])
        return (w, j) if chords else w

    def track(self, tau, s0):
        """Roots near s0 at the points tau, and their ds/dtau."""
        s, ok = newton_roots(self.A0, tuple(self.Astack), tau, s0)
        _, d_tau, _, _, _ = batched_sensitivities(self.A0, self.Astack, tau, s, ())
        return s, ok, d_tau

    def correct(self, ring, lo, hi):
        """The closed ring with its chord-intersection vertices moved onto the true corners."""
        V = ring[:-1].copy()
        R = len(V)
        nxt = np.roll(V, -1, axis=0)
        box = _box_edges(V, nxt, lo, hi, self.tol)
        moved, self.shift = 0, getattr(self, "shift", 0.0)
        prev = np.roll(V, 1, axis=0)
        box_in = np.roll(box, 1)  # the edge arriving at vertex i
        # a point just inside each curve edge picks that edge's curve (and frequency)
        w_in, j_in = np.zeros(R), np.zeros(R, int)
        w_out, j_out = np.zeros(R), np.zeros(R, int)
        c_in, c_out = ~box_in, ~box
        if c_in.any():
            w_in[c_in], j_in[c_in] = self.omega((V + 1e-3 * (prev - V))[c_in], chords=True)
        if c_out.any():
            w_out[c_out], j_out[c_out] = self.omega((V + 1e-3 * (nxt - V))[c_out], chords=True)
        for i in range(R):
            if box_in[i] and box[i]:
                continue
            if box_in[i] != box[i]:
                k_sides = [
                    k
                    for k in range(2)
                    if min(abs(V[i, k] - lo[k]), abs(V[i, k] - hi[k])) <= self.tol
                ]
                if len(k_sides) != 1:
                    continue  # a box corner on a curve: nothing to slide along
                new = self._slide(V[i], 1 - k_sides[0], w_out[i] if box_in[i] else w_in[i])
            elif self._different((j_in[i], j_out[i]), (w_in[i], w_out[i])):
                new = self._cross(V[i], w_in[i], w_out[i])
            else:
                continue
            self.shift = max(self.shift, float(np.hypot(*(new - V[i]))))
            V[i] = new
            moved += 1
        return np.vstack([V, V[:1]]), moved

    def _different(self, chord, omega) -> bool:
        """Two edges meeting at a vertex lie on different curves (or different roots)."""
        j1, j2 = chord
        same_run = abs(int(j1) - int(j2)) <= 1 and self.curve_of[j1] == self.curve_of[j2]
        # one curve continued by another piece (same root) is not a corner either; 1e-6 relative
        # is far above the change of omega across a vertex (1e-3 of a chord each side) on the
        # maps' chords, and far below the separation of two roots on the axis at one point
        return not same_run and abs(omega[0] - omega[1]) > 1e-6 * (1.0 + max(omega))

    def _slide(self, tau, o, omega):
        """The point of the curve of frequency ~omega on the line through tau along axis o."""
        tau = tau.copy()
        s = np.array([1j * omega])
        for _ in range(_PROJ_MAXIT):
            s, ok, d_tau = self.track(tau[None, :], s)
            if not ok[0] or abs(s[0].imag - omega) > _OMEGA_TOL * (1.0 + omega):
                break
            if abs(s[0].real) <= _PROJ_TOL * (1.0 + abs(s[0])):
                return tau
            tau[o] -= s[0].real / d_tau[0, o].real
        raise ConsistencyError(
            f"the curve of omega ~ {omega:.6g} could not be followed to the "
            f"box side near tau = {tau.tolist()}"
        )

    def _cross(self, tau, w1, w2):
        """The crossing point, near tau, of the curves of frequencies ~w1 and ~w2."""
        tau = tau.copy()
        s = np.array([1j * w1, 1j * w2])
        for _ in range(_PROJ_MAXIT):
            s, ok, d_tau = self.track(np.vstack([tau, tau]), s)
            if (
                not ok.all()
                or abs(s[0].imag - w1) > _OMEGA_TOL * (1 + w1)
                or abs(s[1].imag - w2) > _OMEGA_TOL * (1 + w2)
            ):
                break
            if np.all(np.abs(s.real) <= _PROJ_TOL * (1.0 + np.abs(s))):
                return tau
            J = d_tau.real
            try:
                tau = tau - np.linalg.solve(J, s.real)
            except np.linalg.LinAlgError:
                break
        raise ConsistencyError(
            f"the crossing of the curves of omega ~ {w1:.6g} and {w2:.6g} "
            f"could not be located near tau = {tau.tolist()}"
        )


def area_gradient(smap: StabilityMap, params, *, gauss: int = 2) -> AreaGradient:
    """The gradient of ``smap.stable_area`` with respect to parameters of the system.

    Parameters
    ----------
    smap : StabilityMap
        A two-delay map from :func:`ctcr.stability_map`.
    params : sequence of (dA0, [dA_1, dA_2])
        Derivatives of the system matrices with respect to each parameter
        (:func:`ctcr.sensitivity.gain_derivatives` gives them for gain entries).
    gauss : int
        Gauss-Legendre points per boundary chord (1 to 8).

    Returns
    -------
    AreaGradient

    Raises
    ------
    ConsistencyError
        When a pocket edge lies neither on the box nor on a curve of the map, or the root of the
        curve cannot be followed onto it.

    Notes
    -----
    The derivative exists where the boundary moves smoothly: it is not defined where a pocket is
    born or vanishes, where a root sits at s = 0 for every delay, or where a curve touches the
    pocket tangentially from outside. Accuracy: the integrand is evaluated on the exact curve, so
    the error is the quadrature error over each chord plus the O(L^2) misplacement of the few
    vertices at chord intersections, which are moved onto the true corners first. Measured on the
    paper's case II (tests/test_sensitivity.py): the gradient changes by 4e-10 relative between
    curve resolutions 200 and 800, while the polygon area itself is in error by 3.3e-8 s^2
    (1e-6 relative) at the default resolution 400; central differences of the corrected area
    (polygon area + ``area_correction``) agree with it to 1e-9 - 1e-6 relative, limited by
    their truncation error.
    """
    if not isinstance(smap, StabilityMap):
        raise InputError("smap", smap, "must be a two-delay ctcr.stability_map.StabilityMap")
    if isinstance(gauss, bool) or not isinstance(gauss, (int, np.integer)) or not 1 <= gauss <= 8:
        raise InputError("gauss", gauss, "must be an integer from 1 to 8")
    system = smap.system
    params = check_parameters(params, system.n, system.m)
    P = len(params)
    npk = len(smap.pockets)
    notes = []
    if smap.zero_root:
        notes.append("a root at s = 0 for every delay: there is no stable area to differentiate")
    if npk == 0:
        return AreaGradient(
            float(smap.stable_area),
            np.zeros(P),
            np.zeros((0, P)),
            0,
            0.0,
            0.0,
            0,
            0.0,
            0,
            tuple(notes),
        )
    lo, hi = np.asarray(smap.lo, float), np.asarray(smap.hi, float)
    diag = float(np.hypot(*(hi - lo)))
    tol = _ON_TOL * max(diag, 1e-12)
    tg, wg = np.polynomial.legendre.leggauss(int(gauss))
    tg, wg = 0.5 * (tg + 1.0), 0.5 * wg

    A0, Astack = stacked_matrices(system)
    mats = tuple(Astack)
    corner = _Corners(A0, Astack, smap, tol)
    # curve edges of every ring, with outward normals
    pts, wts, nrm, owner = [], [], [], []
    moved, dA_corners = 0, 0.0
    for ip, ring, role in _rings(smap):
        if len(ring) < 4:
            continue
        ccw = 1.0 if _signed_area(ring) > 0 else -1.0
        fixed, nm = corner.correct(ring, lo, hi)
        moved += nm
        # moving the corners changes the polygon area too: part of the correction
        dA_corners += role * ccw * (_signed_area(fixed) - _signed_area(ring))
        ring = fixed
        a, b = ring[:-1], ring[1:]
        d = b - a
        L = np.hypot(d[:, 0], d[:, 1])
        keep = (L > tol) & ~_box_edges(a, b, lo, hi, tol)
        a, d, L = a[keep], d[keep], L[keep]
        # outward (from the pocket) normal: right of the direction of travel on a CCW exterior
        n = role * ccw * np.column_stack([d[:, 1], -d[:, 0]]) / L[:, None]
        for tq, wq in zip(tg, wg):
            pts.append(a + tq * d)
            wts.append(wq * L)
            nrm.append(n)
            owner.append(np.full(len(a), ip))
    if not pts:
        notes.append("the pockets are bounded by the box only: their area does not change")
        return AreaGradient(
            float(smap.stable_area),
            np.zeros(P),
            np.zeros((npk, P)),
            0,
            0.0,
            0.0,
            0,
            0.0,
            0,
            tuple(notes),
        )
    X = np.vstack(pts)
    W = np.concatenate(wts)
    Nn = np.vstack(nrm)
    own = np.concatenate(owner)
    # the edges next to a moved corner are off the polyline by at most the corner's shift
    omega0 = corner.omega(X, slack=2.0 * corner.shift)
    # project onto the curve along the chord normal: g(X + delta n) = 0
    s, ok = newton_roots(A0, mats, X, 1j * omega0)
    delta = np.zeros(len(X))
    done = np.zeros(len(X), bool)
    for _ in range(_PROJ_MAXIT):
        tau = X + delta[:, None] * Nn
        s, ok_s = newton_roots(A0, mats, tau, s)
        ok &= ok_s
        _, d_tau, _, _, _ = batched_sensitivities(A0, Astack, tau, s, ())
        slope = np.einsum("ck,ck->c", d_tau.real, Nn)
        done = np.abs(s.real) <= _PROJ_TOL * (1.0 + np.abs(s))
        if np.all(done | ~ok):
            break
        step = np.where(done, 0.0, s.real / np.where(slope != 0, slope, np.inf))
        delta = delta - step
    wrong = np.abs(s.imag - omega0) > _OMEGA_TOL * (1.0 + omega0)
    bad = ~ok | ~done | wrong
    if np.any(bad):
        i = int(np.nonzero(bad)[0][0])
        raise ConsistencyError(
            f"{int(bad.sum())} boundary point(s) could not be projected onto "
            f"their crossing curve (first at tau = {X[i].tolist()}, omega "
            f"~ {omega0[i]:.6g}, root {complex(s[i]):.6g})"
        )
    tau = X + delta[:, None] * Nn
    d_par, d_tau, _, _, _ = batched_sensitivities(A0, Astack, tau, s, params)
    slope = np.einsum("ck,ck->c", d_tau.real, Nn)
    mismatch = int(np.sum(slope <= 0))
    if mismatch:
        notes.append(
            f"{mismatch} boundary point(s) where the root does not cross outwards "
            f"to the right (tangency or a poorly resolved chord)"
        )
    flux = -d_par.real / slope[:, None] * W[:, None]  # (c, P)
    per = np.zeros((npk, P))
    np.add.at(per, own, flux)
    grad = per.sum(axis=0)
    grad.setflags(write=False)
    per.setflags(write=False)
    return AreaGradient(
        float(smap.stable_area),
        grad,
        per,
        moved,
        dA_corners + float(np.sum(delta * W)),
        float(np.sum(W)),
        len(X),
        float(np.max(np.abs(delta))),
        mismatch,
        tuple(notes),
    )
