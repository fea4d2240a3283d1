"""The exact stability map of a delay system over a box of one or two delays (CTCR).

(About 420 lines, just above the project's usual 400: the map object, its query along the axes
and the assembly of the two counting routes read the same fields and stay together.)

References
----------
N. Olgac, R. Sipahi, IEEE TAC 47(5), 2002 (clustering, invariant root tendency).
H. Fazelinia, R. Sipahi, N. Olgac, IEEE TAC 52(5), 2007 (building block, spectral delay space).
A. F. Ergenc, N. Olgac, H. Fazelinia, SIAM J. Control Optim. 46(1), 2007 (Kronecker summation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from .balance import backward_tol, balanced_system, delay_free_roots, describe_root, zero_root_error
from .continuation import extend_low_frequency, insert_turning_points, repair_curve
from .counting import Segments, line_crossings, segments_of
from .display import map_html, plot_map
from .degenerate import curve_crossings, curve_multiplicity, direction_changes
from .errors import ConsistencyError, InputError
from .kernel import refine, trace_kernel
from .offspring import DelayCurve, offspring_curves
from .pockets import faces_of
from .protocol import BOUNDARY_TOL, PointVerdict, Verdict
from .serialize import map_to_dict
from .single import single_delay_map
from .system import DelaySystem, check_delays

__all__ = ["Pocket", "PointVerdict", "Region", "StabilityMap", "check_box", "stability_map"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Pocket:
    """A stable region: ``polygon`` exterior vertices, ``holes`` interior rings, ``area``."""

    polygon: np.ndarray
    holes: tuple
    area: float
    point: tuple


@dataclass(frozen=True)
class Region:
    """A face of the map with its unstable-root count at the interior ``point``."""

    unstable_roots: int
    area: float
    point: tuple


def check_box(box, m: int) -> tuple:
    """(lo, hi) arrays from [[min, max], ...] with one pair per delay, or an InputError."""
    try:
        arr = np.array(box, dtype=float)
    except (TypeError, ValueError):
        raise InputError("box", box, "must be one [min, max] pair per delay") from None
    if arr.ndim != 2 or arr.shape != (m, 2):
        raise InputError("box", box, f"must be {m} [min, max] pair(s), one per delay")
    if not np.all(np.isfinite(arr)):
        raise InputError("box", box, "has NaN or infinite entries")
    if np.any(arr < 0):
        raise InputError("box", box, "delays must be non-negative")
    if np.any(arr[:, 0] > arr[:, 1]):
        raise InputError("box", box, "min is above max")
    return arr[:, 0].copy(), arr[:, 1].copy()


@dataclass(frozen=True)
class StabilityMap:
    """The map of a two-delay system over ``lo <= tau <= hi``.

    Satisfies :class:`ctcr.protocol.DelayMap` (with :meth:`query`, :attr:`stable_measure`).
    """

    system: DelaySystem
    lo: np.ndarray
    hi: np.ndarray
    unstable_roots_at_origin: int
    curves: tuple  # DelayCurve pieces over the counting box [0, hi]
    regions: tuple
    pockets: tuple
    stable_area: float
    remarks: tuple
    kernel_grid: int
    axis: tuple  # SingleDelayMap along tau1 (tau2 = 0) and along tau2 (tau1 = 0)
    zero_root: bool
    segments: Segments = field(repr=False)
    crossing_points: tuple = ()  # ((tau1, tau2), omega_a, omega_b): two roots on the axis
    direction_changes: tuple = ()  # ((tau1, tau2), omega): tangential contact or cusp
    # The diagonal similarity of ``system`` the map was computed on (ctcr.balance; None: the
    # system as given). Same characteristic function; used for the counts along lines.
    balanced: DelaySystem | None = field(default=None, repr=False)

    @property
    def delays(self) -> int:
        """Number of delays: 2."""
        return 2

    @property
    def stable_measure(self) -> float:
        """Measure of the stable set in the box: :attr:`stable_area` (s^2)."""
        return float(self.stable_area)

    @property
    def measure_unit(self) -> str:
        """Unit of :attr:`stable_measure`: ``"s^2"``."""
        return "s^2"

    def to_dict(self) -> dict:
        """Plain data (JSON-ready): :func:`ctcr.serialize.map_to_dict`."""
        return map_to_dict(self)

    def __repr__(self) -> str:
        box = [[float(a), float(b)] for a, b in zip(self.lo, self.hi)]
        return (
            f"StabilityMap({', '.join(self.system.names)} in {box}: {len(self.pockets)} "
            f"pocket(s), stable area {self.stable_area:.4g} s^2, {len(self.curves)} curve "
            f"piece(s), {self.unstable_roots_at_origin} unstable root(s) at zero delay)"
        )

    def _repr_html_(self) -> str:
        """The map as a table for notebooks (:func:`ctcr.display.map_html`)."""
        return map_html(self)

    def plot(self, ax=None, points=None):
        """Draw the map into ``ax`` and return it (a new Figure without one):
        :func:`ctcr.display.plot_map`; ``points`` is ``{name: tau}`` to mark."""
        return plot_map(self, ax, points)

    def count(self, tau, path: int = 0):
        """(unstable roots, on boundary) at ``tau``, carried along axis ``path`` first.

        The count is None when a crossing on the way could not be decided (see
        :class:`ctcr.single.KernelCrossing` and :func:`ctcr.counting.line_crossings`).
        """
        nu, near, _ = self._walk(tau, path)
        return nu, bool(near) or self.zero_root

    def _walk(self, tau, path: int):
        """(count below the boundary band, roots on the axis in words, roots certainly right).

        The walk goes along axis ``path`` to ``tau[path]`` and then parallel to the other axis;
        crossings within BOUNDARY_TOL of ``tau`` put roots on the axis there. The roots
        certainly right are the least of the running counts over those crossings (see
        :meth:`ctcr.single.SingleDelayMap.band`).
        """
        tau = check_delays(tau, 2)
        if np.any(tau > self.hi * (1 + 1e-12) + 1e-12):
            raise InputError("tau", tau.tolist(), "lies outside the mapped box")
        c = path  # walk along axis c first, then parallel to the other axis
        o = 1 - c
        nu, axis_near, axis_certain = self.axis[c].band(float(tau[c]), BOUNDARY_TOL)
        if tau[o] == 0:
            near = [_on_axis(x.omega, f"the crossing at {self._at(tau)}") for x in axis_near]
            return nu, near, axis_certain
        sys = self.balanced if self.balanced is not None else self.system
        sc = sys.scale()
        lc = line_crossings(sys.A0, sys.A, self.segments, c, float(tau[c]), sc)
        if not lc.converged:
            raise ConsistencyError(
                f"crossing polish did not converge on the line tau{c + 1} = {tau[c]!r}"
            )
        tol = BOUNDARY_TOL * max(1.0, float(tau[o]))
        near = []
        if axis_near and abs(tau[o]) <= tol:
            near = [_on_axis(x.omega, f"the crossing at {self._at(tau)}") for x in axis_near]
        band = []
        for pos, w, ch in zip(lc.position, lc.omega, lc.change):
            if abs(pos - tau[o]) <= tol:
                band.append((pos, w, ch))
            elif 0 < pos < tau[o]:
                nu = None if (nu is None or np.isnan(ch)) else nu + int(ch)
        certain = nu
        run = nu
        for pos, w, ch in sorted(band, key=lambda b: b[0]):
            near.append(_on_axis(w, f"a crossing curve through {self._at(tau)}"))
            run = None if (run is None or np.isnan(ch)) else run + int(ch)
            certain = None if (certain is None or run is None) else min(certain, run)
        return nu, near, certain

    def _at(self, tau) -> str:
        return (
            "(" + ", ".join(f"{n} = {float(t):.10g}" for n, t in zip(self.system.names, tau)) + ")"
        )

    def query(self, tau) -> PointVerdict:
        """Stable, unstable, boundary or inconclusive at ``tau``; both counting paths must agree.

        "unstable" whenever a root is certainly right of the axis (on every counting path
        that decides it), whatever sits on the axis: ``unstable_roots`` then counts the roots
        certainly right and ``reason`` names the root on the axis. "boundary" when a root is
        on the axis (within BOUNDARY_TOL of a crossing curve, or s = 0 for every delay) and
        none is certainly right, with ``reason`` naming it; "inconclusive" (with
        ``unstable_roots`` None and a ``reason``) when a crossing on a counting path could not
        be decided in floating point; never a guessed count.
        """
        n0, near0, c0 = self._walk(tau, 0)
        n1, near1, c1 = self._walk(tau, 1)
        t = tuple(float(x) for x in np.asarray(tau, float))
        if near0 or near1 or self.zero_root:
            what = list(dict.fromkeys(near0 + near1))
            if self.zero_root:
                what.append("a root at s = 0 for every delay")
            why = "; ".join(what)
            sure = [k for k in (c0, c1) if k is not None]
            if any(k < 0 for k in sure):
                raise ConsistencyError(f"unstable-root count went negative at tau = {list(t)}")
            if sure and min(sure) > 0:
                return PointVerdict(
                    t,
                    min(sure),
                    Verdict.UNSTABLE,
                    f"{min(sure)} root(s) certainly right of the axis; on the axis: {why}",
                    tuple(what),
                )
            known = [n for n in (n0, n1) if n is not None]
            return PointVerdict(
                t,
                min(known) if known else None,
                Verdict.BOUNDARY,
                f"on the axis: {why}",
                tuple(what),
            )
        if n0 is None or n1 is None:
            if n0 is None and n1 is None:
                return PointVerdict(
                    t,
                    None,
                    Verdict.INCONCLUSIVE,
                    "a crossing on both counting paths could not be decided",
                )
            # One path is decided: the other is undecided, not contradicting it.
            n = n0 if n1 is None else n1
            if n < 0:
                raise ConsistencyError(f"unstable-root count went negative at tau = {list(t)}")
            return PointVerdict(
                t, n, Verdict.of_count(n), "one counting path crosses an undecided crossing"
            )
        if n0 != n1:
            raise ConsistencyError(
                f"unstable-root counts at tau = {list(t)} differ between the "
                f"two counting paths ({n0} vs {n1})"
            )
        if n0 < 0:
            raise ConsistencyError(f"unstable-root count went negative at tau = {list(t)}")
        return PointVerdict(t, n0, Verdict.of_count(n0))


def _on_axis(omega, where) -> str:
    return f"a root at s = +-{float(omega):.10g}i ({where})"


def _refine_for_box(system, kernel, hi, margin, resolution):
    """Refine kernel curves until every chord is short in the delay plane of the box."""
    H = hi + margin
    h = np.maximum(H / resolution, 1e-9)
    sc = system.scale()

    def pieces(na, nb, wa, wb):
        wmin = np.minimum(wa, wb)
        wmax = np.maximum(wa, wb)
        good = wmin > 1e-9
        ws = np.where(good, wmin, 1.0)
        dnu = np.abs(nb - na)
        dw = np.abs(wb - wa)
        rel = np.ones(len(wa), bool)
        for k in range(2):
            # Relevant: some shift J puts nu_k + 2 pi J in [-margin_k omega, H_k omega] for some
            # phase and frequency of the chord. A superset over the chord's ranges of nu_k and
            # omega: the window is widest at the chord's highest frequency. (At its lowest, a
            # chord whose high-frequency end reaches into the box, e.g. one that crosses an axis
            # near the box corner, would be skipped and stay one long chord outside the box.)
            up = np.floor((H[k] * wmax - np.minimum(na[:, k], nb[:, k])) / TWO_PI)
            dn = np.ceil((-margin[k] * wmax - np.maximum(na[:, k], nb[:, k])) / TWO_PI)
            rel &= up >= dn
        step = np.max(
            (dnu / ws[:, None] + H[None, :] * dw[:, None] / ws[:, None]) / h[None, :], axis=1
        )
        return np.where(good & rel, np.minimum(np.ceil(step), 256), 1)

    out = []
    failed = 0
    for cv in kernel.curves:
        if np.all(cv.omega < 0):
            continue  # mirror image of an omega > 0 curve
        cv = extend_low_frequency(system.A0, system.A, cv, sc, H, margin)
        cv, _, f = repair_curve(system.A0, system.A, cv, sc)
        failed += f
        for _ in range(3):
            new = refine(system.A0, system.A, cv, pieces, sc)
            if new is cv:
                break
            cv = new
        # The subdivision projects chord points onto the curve; near a sharp bend or another
        # branch a point may land on the wrong branch: those chords are followed by continuation.
        cv, repaired, f = repair_curve(system.A0, system.A, cv, sc)
        failed += f
        if repaired:
            new = refine(system.A0, system.A, cv, pieces, sc)
            cv, _, f = repair_curve(system.A0, system.A, new, sc)
            failed += f
        out.append(cv)
    return out, failed


def stability_map(
    system: DelaySystem,
    box,
    resolution: int = 400,
    kernel_method: str = "auto",
    cost_check=None,
    faces: bool = True,
):
    """The exact CTCR map of a one- or two-delay system over ``box``.

    Returns a :class:`ctcr.single.SingleDelayMap` for one delay and a :class:`StabilityMap` for
    two. ``resolution`` sets the chord length of the drawn curves (box size / resolution); the
    vertices themselves are exact to Newton accuracy whatever it is. ``kernel_method`` picks the
    line eigenproblem of the kernel sweep (:func:`ctcr.pencil.line_solver`; ``"auto"`` by rank).
    ``cost_check(omegas, hi)``, if given, is called once the kernel is traced, with the largest
    frequency of each kernel curve, before the offspring and faces are built; it may raise to
    stop there (:func:`ctcr.cost.offspring_cost` prices that work). With ``faces=False`` the
    regions and pockets are not built (``regions``, ``pockets`` empty, ``stable_area`` 0): the
    map still counts unstable roots at any point (:meth:`StabilityMap.query`).

    The map is computed on the balanced system (:func:`ctcr.balance.balanced_system`: a
    diagonal similarity, the same characteristic function; kept as ``balanced``), so that its
    tolerances mean the same for a strongly coupled or badly scaled plant; the root at s = 0
    for every delay and the delay-free roots on the axis are decided by backward errors.
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    if system.m > 2:
        raise InputError(
            "delays",
            system.m,
            "the stability map is for one or two delays; "
            "query points of systems with more delays with the rightmost-root engine",
        )
    lo, hi = check_box(box, system.m)
    if system.m == 1:
        return single_delay_map(system.A0, system.A[0], lo[0], hi[0], system.scale())
    # Built on the balanced terms: the same characteristic function (ctcr.balance), numbers
    # that do not depend on how the states are scaled.
    work = balanced_system(system)
    A0, (A1, A2) = work.A0, work.A
    sc = work.scale()
    remarks = []
    free = delay_free_roots(A0, (A1, A2))
    nu0, on_axis = free.certainly_right, int(np.sum(free.near))
    eta0 = zero_root_error(A0, (A1, A2))
    zero_root = bool(eta0 <= backward_tol(system.n))
    if zero_root:
        remarks.append(
            f"root at s = 0 for every delay (A0 + A1 + A2 singular: backward error "
            f"{eta0:.1e}): no point is asymptotically stable"
        )
    elif on_axis:
        near = ", ".join(describe_root(z) for z in free.near_roots() if z.imag >= 0)
        remarks.append(f"the delay-free system has roots on the imaginary axis ({near})")
    axis = (
        single_delay_map(A0 + A2, A1, 0.0, hi[0], sc),
        single_delay_map(A0 + A1, A2, 0.0, hi[1], sc),
    )
    for k, ax in enumerate(axis):
        for r in ax.remarks:
            if "at omega" in r:
                remarks.append(f"along {system.names[k]} ({system.names[1 - k]} = 0): {r}")
    for k in range(2):
        if np.linalg.norm(system.A[k]) == 0:
            remarks.append(
                f"delay {system.names[k]} does not enter the system: its map is that "
                f"of a single delay"
            )
    margin = 1e-3 * np.maximum(hi - lo, 1e-6) + 1e-9
    if any(np.linalg.norm(Ak) == 0 for Ak in system.A):
        curves = _straight_curves(work, axis, hi, margin)
        grid = 0
    else:
        kernel = trace_kernel(A0, A1, A2, method=kernel_method)
        if kernel.odd_cells:
            # Unpaired points left at the finest grid mean curves the tracer could not close
            # (nearly coincident curves, ~1e-9 apart, are one way): a map built from the rest
            # would carry counts that are not exact, so there is none. (An ambiguous matching
            # alone is a choice between pairings that the two counting paths then check.)
            raise ConsistencyError(
                f"the kernel curves could not be traced completely ({kernel.remarks[-1]}; "
                f"nearly coincident curves or tangencies): no exact map"
            )
        remarks.extend(kernel.remarks)
        grid = kernel.grid
        if cost_check is not None:
            cost_check(
                [float(np.max(cv.omega)) for cv in kernel.curves if np.any(cv.omega > 0)], hi
            )
        refined, failed = _refine_for_box(work, kernel, hi, margin, resolution)
        if failed:
            remarks.append(
                f"{failed} chord(s) of the kernel curves could not be followed by "
                f"continuation: counts near them may be inconsistent"
            )
        mult = [curve_multiplicity(A0, work.A, cv, sc, others=refined) for cv in refined]
        if any(m > 1 for m in mult):
            remarks.append(
                f"coincident curves: {sum(m > 1 for m in mult)} kernel curve(s) carry "
                f"{max(mult)} roots on the axis at once, counted with multiplicity"
            )
        curves = offspring_curves(refined, -margin, hi + margin, mult=mult)
        curves = insert_turning_points(A0, work.A, curves, sc)
    segs = segments_of(curves)
    if not curves and nu0 == 0 and not zero_root and not on_axis:
        remarks.append("no curve in the box: stable over the whole box")
    bal = None if work is system else work
    partial = StabilityMap(
        system,
        lo,
        hi,
        nu0,
        tuple(curves),
        (),
        (),
        0.0,
        tuple(remarks),
        grid,
        axis,
        zero_root,
        segs,
        balanced=bal,
    )
    if not faces:
        return partial
    faces = faces_of(curves, lo, hi)
    regions, stable = [], []
    for f in faces:
        p = f.representative_point()
        v = partial.query((p.x, p.y))  # both counting paths, never negative
        n_r = None if v.unstable_roots is None else int(v.unstable_roots)
        regions.append(Region(n_r, float(f.area), (p.x, p.y)))
        if v.verdict == Verdict.STABLE and not on_axis:
            stable.append(f)
    pockets = []
    if stable:
        merged = shapely.get_parts(shapely.union_all(stable))
        for g in sorted(merged, key=lambda g: -g.area):
            rp = g.representative_point()
            pockets.append(
                Pocket(
                    np.asarray(g.exterior.coords),
                    tuple(np.asarray(r.coords) for r in g.interiors),
                    float(g.area),
                    (rp.x, rp.y),
                )
            )
    total = float(sum(p.area for p in pockets))
    cross = tuple(curve_crossings(curves, lo, hi))
    turns = tuple(direction_changes(curves, lo, hi))
    if cross:
        remarks.append(
            f"{len(cross)} point(s) where two curves cross: two roots on the "
            f"imaginary axis at once, at different frequencies"
        )
    if turns:
        remarks.append(
            f"{len(turns)} point(s) where a curve's crossing direction changes "
            f"(tangential contact of a root, or a cusp of the curve)"
        )
    return StabilityMap(
        system,
        lo,
        hi,
        nu0,
        tuple(curves),
        tuple(regions),
        tuple(pockets),
        total,
        tuple(remarks),
        grid,
        axis,
        zero_root,
        segs,
        cross,
        turns,
        bal,
    )


def _straight_curves(system, axis, hi, margin):
    """Curves of a system in which one delay does not appear: straight lines."""
    curves = []
    for k in range(2):
        if np.linalg.norm(system.A[1 - k]) != 0:
            continue
        for c in axis[k].crossings:
            tau = np.zeros((2, 2))
            tau[:, k] = c.tau
            tau[:, 1 - k] = [-margin[1 - k], hi[1 - k] + margin[1 - k]]
            a = np.zeros((2, 2), complex)
            nu = np.zeros((2, 2))
            nu[:, k] = c.omega * c.tau
            nu[:, 1 - k] = c.omega * tau[:, 1 - k]
            a[:, k] = -c.ds_dtau / (1j * c.omega + c.tau * c.ds_dtau)
            # The single-delay analysis decided the crossing (tangential contacts and multiple
            # roots included): the whole line carries that count change.
            fixed = float("nan") if c.change is None else float(c.change)
            curves.append(
                DelayCurve(
                    tau, np.full(2, c.omega), nu, a, (0, 0), c.multiplicity, fixed, c.change is None
                )
            )
    return curves
