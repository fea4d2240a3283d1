"""Dominant-root maps: the rightmost characteristic root at every point of a delay grid.

The analogue of the seed paper's Figs. 7 and 8 (Re s_dom over the delay plane). A certified
per-point computation (:func:`ctcr.roots.rightmost_roots`: collocation eigenproblem, Newton
polish, argument-principle count) costs ~7-15 ms; here most points are reached by continuation
(200 x 200 points in ~2-2.5 s of CPU time on the paper's case II and on the three plants of
tests/dominant_plants.py, instead of ~6 minutes; tests/benchmarks/bench_dominant_plants.py).

The scheme
----------
(The sweep itself is :class:`ctcr.sweep.DominantSweep`; the operations on tracked root sets are in
:mod:`ctcr.rootsets`, the shared collocation and Newton primitives in :mod:`ctcr.collocation`.)

* The grid is swept line by line (tau2 = const, one column ``[:, j]`` of the arrays). Every line
  starts from the tracked roots of the previous line (with a linear predictor where the previous
  two lines carry the same branches) and all its points x tracked roots are Newton-polished in one
  vectorised batch (:func:`ctcr.roots.newton_roots`). The tracked set at a point is ``track``
  upper-half-plane roots, followed as branches; every member is a genuine root (Newton-converged,
  relative residual <= :data:`ctcr.roots.RESIDUAL_TOL`), a member that fails is an empty slot.
* A *certified computation* is :func:`certified_batch` (the computation of
  :func:`ctcr.roots.rightmost_roots` for many points, eigenproblems and Newton iterations
  batched), with the collocation size certified at the far corner and scaled with each point's
  largest delay: collocation eigenvalues, Newton polish, and an argument-principle count showing
  that no root right of its cut is missing (:func:`ctcr.roots.rightmost_roots` with automatic
  growth of N where that count fails). It asks for the 2 ``track`` rightmost roots, but
  certifies only as deep as the count stays cheap (:data:`ctcr.rootsets.SAMPLE_BUDGET`; at small
  delays the roots beyond the first few lie near Re s ~ -1 / tau, where the count is not made),
  and never fewer than the CTCR count plus one, every root found right of the axis and the next
  one: the dominant root and every unstable root are always certified; deeper members of the
  set are genuine roots, not certified complete. They are made

  (a) where the number of tracked roots with Re s > 0 differs from the exact CTCR count of the
      point (Olgac & Sipahi 2002; :func:`ctcr_grid_counts`, one line-crossing computation per grid
      line). The set is replaced by the certified one; if that still disagrees,
      :class:`ctcr.errors.ConsistencyError` names the point. Points that CTCR or a root within
      AXIS_TOL of the axis put on a boundary are not compared. The saturated case (every tracked
      root in the right half-plane, CTCR counting more) is not a disagreement, but the point is
      verified as in (b), since an untracked unstable root could be rightmost there;
  (b) where the dominant root switches between tracked branches (verification: the certified
      rightmost root must equal the continued dominant root; run in batches, through the
      ``submit`` the caller hands in, e.g. in a background process while the sweep goes on). A
      verification is first one argument-principle count right of a cut just below the continued
      dominant root (:func:`ctcr.rootsets.verify_batch`): the members are distinct genuine
      roots, so a count equal to the roots they represent right of the cut certifies the
      continued dominant root (``stats["verified_by_count"]``; the point is ``certified``, not
      ``full``); only where it is not, the certified computation is made. Also where a tracked
      root in the competitive band may have jumped: a root whose gap below the dominant one is
      within :data:`ctcr.sweep.BAND_STEPS` times the distance the two moved in the step (and
      within 1 + |s_dom|), i.e. that could reach it in a few steps; Newton failure or large
      residual, two tracked roots merging, or Newton's correction from the prediction above a
      quarter of the distance to the nearest other tracked root (or conjugate); the set is then
      replaced. Far roots (below the band) that jump or merge just leave the set weaker (they
      are no longer branches; see (c));
  (c) on a coarse sub-lattice (every ``lattice``-th point in each direction, plus the last row
      and column; about 9 x 9 points by default). There the set is replaced by the certified one
      and carried along the whole lattice line by continuation (union with each point's own set,
      the ``track`` rightmost distinct roots kept), so that every point of a lattice line is
      re-seeded.

  Wherever a certified computation or a re-seed shows a root right of the continued dominant
  root (a miss), the neighbourhood is recomputed: the corrected set is carried by continuation to
  the neighbouring grid points already computed (both directions, earlier lines included), each
  keeping the union with its own set, and the repair spreads for as long as it moves some
  point's dominant root to the right; repaired points are checked against CTCR again. A
  continued root right of a certified rightmost root raises ConsistencyError. ``stats`` counts
  every kind of event ("missed_roots_found", "neighbourhood_fixed", ...).

What is guaranteed
------------------
* Every value in the map is a genuine characteristic root at its point (Newton-converged, relative
  residual <= RESIDUAL_TOL), so Re s_dom in the map is never above the true value.
* At every point of ``DominantMap.certified`` (``full`` points: lattice, jumps, CTCR rechecks,
  switch and saturated points whose count did not suffice; and switch and saturated points
  certified by one count) the value is the certified rightmost root.
* At every non-boundary point the tracked roots give the exact CTCR number of roots with
  Re s > 0, or saturate and are certified: the stability verdict of every point is exact, and at
  an unstable point no unstable root that could be rightmost is missing.
* A root that rises from below the tracked set and becomes rightmost is caught where it enters
  the right half-plane (CTCR), and at the next lattice line if it is still rightmost there (the
  re-seed carries the certified sets along the whole line); every catch repairs the points
  around it that the corrected set reaches by continuation.

What is not guaranteed
----------------------
* At stable (Re s_dom < 0) points between lattice lines: an untracked root that overtakes the
  tracked dominant root without crossing the imaginary axis, and falls back below it before the
  next lattice line (or is rightmost only in a region that no catch reaches by continuation), is
  not seen; the map then shows the tracked root, a genuine root with a smaller real part. The
  tests and the benchmark find no such point on the paper's cases (equal to per-point certified
  computations to ~1e-14 at hundreds of random points), but that is evidence, not proof. A finer
  ``lattice`` (``lattice=1``: a certified computation at every point) or ``strict=True`` narrows
  it.
* ``strict=True`` adds the argument-principle recount of the earlier scheme: a floor below which
  all untracked roots lie is carried from every certified computation, raised per step by
  ``speed_factor`` times the largest move of a tracked root (a heuristic: untracked roots lie
  further out, where |ds/dtau| is larger), and wherever it reaches the lowest tracked root the
  point is re-certified by a count on a line below the tracked set
  (:func:`ctcr.roots.count_right_of`), with a full computation if the count shows a root that is
  not tracked. It is many times slower and its floor is a heuristic bound, not a proof either.

References
----------
D. Breda, S. Maset, R. Vermiglio, SIAM J. Sci. Comput. 27(2), 2005 (the collocation).
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems", 2nd
ed., SIAM, 2014 (continuity of the rightmost roots in the delays, Newton correction).
N. Olgac, R. Sipahi, IEEE TAC 47(5), 2002 (the exact counts used as a check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .counting import line_crossings
from .display import dominant_html, plot_dominant
from .errors import ConsistencyError, InputError
from .protocol import BOUNDARY_TOL
from .rootsets import certified_batch, near_axis
from .stability_map import stability_map
from .sweep import DominantSweep
from .system import DelaySystem

__all__ = ["DominantMap", "certified_batch", "ctcr_grid_counts", "dominant_map"]


@dataclass(frozen=True)
class DominantMap:
    """Re and Im of the rightmost root over the grid ``tau1 x tau2``.

    Attributes
    ----------
    tau1, tau2 : ndarray
        The grid axes; arrays below are indexed [i, j] for (tau1[i], tau2[j]).
    real, imag : ndarray
        Re s_dom and |Im s_dom| (the frequency of the dominant pair).
    unstable_roots : ndarray of int
        The exact CTCR count of roots with Re s > 0.
    boundary : ndarray of bool
        Points that CTCR (or a root within AXIS_TOL of the axis) puts on a stability boundary.
    full : ndarray of bool
        Points where a certified computation was made (the lattice, jumps and CTCR rechecks,
        switch and saturated points whose one-count verification did not suffice); there the
        value is the certified rightmost root.
    certified : ndarray of bool
        Points where the rightmost root is certified: full points, switch and saturated points
        verified by one argument-principle count, and (strict mode) points where a count
        confirmed the tracked set.
    N : int
        The collocation size certified at the far corner (full computations scale it down with
        the largest delay of their point and grow it when their certificate fails).
    track : int
        Roots tracked (upper half-plane members).
    stats : tuple of (str, int)
        Counts: full computations and their reasons, certificates, lattice misses, saturations.
    notes : tuple of str
    """

    tau1: np.ndarray
    tau2: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    unstable_roots: np.ndarray
    boundary: np.ndarray
    full: np.ndarray
    certified: np.ndarray
    N: int
    track: int
    stats: tuple
    notes: tuple

    def stat(self, name: str) -> int:
        return dict(self.stats)[name]

    def to_dict(self) -> dict:
        """Plain data (JSON-ready); NaN entries (no root computed) become None."""

        def arr(a):
            a = np.asarray(a)
            if a.dtype.kind == "f":
                return [[None if not np.isfinite(x) else float(x) for x in row] for row in a]
            return a.tolist()

        return {
            "tau1": self.tau1.tolist(),
            "tau2": self.tau2.tolist(),
            "real": arr(self.real),
            "imag": arr(self.imag),
            "unstable_roots": arr(self.unstable_roots),
            "boundary": arr(self.boundary),
            "full": arr(self.full),
            "certified": arr(self.certified),
            "N": int(self.N),
            "track": int(self.track),
            "stats": dict(self.stats),
            "notes": list(self.notes),
        }

    def __repr__(self) -> str:
        with np.errstate(all="ignore"):
            lo = float(np.nanmin(self.real)) if np.isfinite(self.real).any() else float("nan")
        return (
            f"DominantMap({self.tau1.size} x {self.tau2.size} grid, min Re s_dom {lo:.4g} "
            f"1/s, {int(self.full.sum())} certified computations)"
        )

    def _repr_html_(self) -> str:
        """The map as a table for notebooks (:func:`ctcr.display.dominant_html`)."""
        return dominant_html(self)

    def plot(self, ax=None, points=None):
        """Draw Re s_dom over the grid into ``ax`` and return it (a new Figure without one):
        :func:`ctcr.display.plot_dominant`; ``points`` is ``{name: (tau1, tau2)}`` to mark."""
        return plot_dominant(self, ax, points)


def ctcr_grid_counts(stab, tau1, tau2):
    """Exact CTCR counts and boundary flags on a grid, one polished line per tau2 value.

    The same count as ``StabilityMap.count(tau, path=1)`` (along the tau2 axis, then parallel to
    tau1), but with the crossings of each line tau2 = const found once for all its points.
    """
    tau1 = np.asarray(tau1, float)
    sysm = stab.system
    sc = sysm.scale()
    counts = np.zeros((tau1.size, len(tau2)), int)
    bnd = np.zeros((tau1.size, len(tau2)), bool)
    tol = BOUNDARY_TOL * np.maximum(1.0, tau1)
    for j, p in enumerate(tau2):
        nu, on = stab.axis[1].unstable_roots(float(p), BOUNDARY_TOL)
        col = np.full(tau1.size, nu, int)
        b = np.zeros(tau1.size, bool)
        b |= on & (np.abs(tau1) <= tol)
        if np.any(tau1 > 0):
            lc = line_crossings(sysm.A0, sysm.A, stab.segments, 1, float(p), sc)
            if not lc.converged:
                raise ConsistencyError(f"crossing polish did not converge on the line tau2 = {p!r}")
            for pos, ds in zip(lc.position, lc.ds):
                near = np.abs(pos - tau1) <= tol
                b |= near
                col += np.where(~near & (pos > 0) & (pos < tau1), int(2 * np.sign(ds[0].real)), 0)
        col[tau1 == 0] = nu
        counts[:, j] = col
        bnd[:, j] = b | stab.zero_root
    return counts, bnd


def dominant_map(
    system: DelaySystem,
    tau1,
    tau2,
    *,
    track: int = 4,
    stability=None,
    speed_factor: float = 4.0,
    strict: bool = False,
    lattice: int | None = None,
    submit=None,
) -> DominantMap:
    """The rightmost root at every point of the grid ``tau1 x tau2`` (two delays).

    See the module docstring for the scheme and for exactly what it guarantees.

    Parameters
    ----------
    system : DelaySystem with two delays.
    tau1, tau2 : 1-D arrays of non-negative, increasing delays.
    track : int
        Upper-half-plane roots tracked from point to point (default 4, i.e. up to 8 roots).
    stability : StabilityMap, optional
        A CTCR map whose box contains the grid (built over [0, max] if not given).
    speed_factor : float
        Strict mode only: the floor of the untracked roots rises per step by this factor times
        the largest move of a tracked root.
    strict : bool
        Also re-certify by an argument-principle count wherever the floor of the untracked
        roots reaches the lowest tracked root (the earlier default; 20-40 times slower).
    lattice : int, optional
        Spacing (in grid steps, both directions) of the sub-lattice of full computations that
        re-seed the tracked set and check the continued values; default about 8 cells per
        direction. ``lattice=1`` makes a full computation at every point.
    submit : callable, optional
        Where the certified computations at the switch points run: ``submit(fn, *args)`` starts
        ``fn(*args)`` and returns an object whose ``result()`` gives its value (the ``submit``
        of a one-process ``concurrent.futures`` pool, so that they run in a background process
        while the sweep goes on). None (default): in this process, each batch when it is sent.
        The map is the same either way.

    Returns
    -------
    DominantMap

    Raises
    ------
    ConsistencyError
        A full computation that cannot be certified, or that disagrees with the CTCR count at a
        non-boundary point, or a continued root right of a certified rightmost root.
    """
    if not isinstance(system, DelaySystem) or system.m != 2:
        raise InputError("system", system, "the dominant-root map is for a two-delay DelaySystem")
    t1 = np.asarray(tau1, dtype=float).reshape(-1)
    t2 = np.asarray(tau2, dtype=float).reshape(-1)
    for name, t in (("tau1", t1), ("tau2", t2)):
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) <= 0):
            raise InputError(name, t, "must be finite, non-negative and increasing")
    if isinstance(track, bool) or not isinstance(track, (int, np.integer)) or track < 1:
        raise InputError("track", track, "must be an integer >= 1")
    if lattice is not None and (
        isinstance(lattice, bool) or not isinstance(lattice, (int, np.integer)) or lattice < 1
    ):
        raise InputError("lattice", lattice, "must be an integer >= 1")
    if submit is not None and not callable(submit):
        raise InputError("submit", submit, "must be a callable submit(fn, *args) or None")
    if stability is None:
        stability = stability_map(system, [[0.0, max(t1[-1], 1e-6)], [0.0, max(t2[-1], 1e-6)]])
    counts, bnd = ctcr_grid_counts(stability, t1, t2)
    sweep = DominantSweep(system, t1, t2, counts, bnd, track, lattice, strict, speed_factor, submit)
    dom = sweep.run()
    real = np.ascontiguousarray(dom.real)
    imag = np.abs(dom.imag)
    for a in (real, imag):
        a.setflags(write=False)
    return DominantMap(
        t1,
        t2,
        real,
        imag,
        counts,
        bnd | near_axis(sweep.R),
        sweep.isfull,
        sweep.iscert,
        sweep.N_map,
        sweep.L,
        tuple(sweep.stats.items()),
        tuple(sweep.notes),
    )
