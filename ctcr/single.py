"""One delay: the crossing delays, their frequencies and directions, and the stable intervals.

(About 450 lines, above the project's usual 400: the kernel crossings, the decision of
their direction at degenerate points and the map built on them read the same zero clusters.)

For x' = A0 x + A1 x(t - tau) the roots on the imaginary axis are found exactly from the
quadratic eigenvalue problem in z = exp(-i omega tau) (:mod:`ctcr.torus`); each kernel crossing
(omega, nu) with nu in [0, 2 pi) repeats at tau_j = (nu + 2 pi j) / omega with the same root
tendency sign (Olgac & Sipahi, IEEE TAC 2002, Propositions 1 and 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from .balance import backward_tol, balance_terms, delay_free_roots, describe_root, zero_root_error
from .display import map_html, plot_map
from .errors import ConsistencyError, InputError
from .protocol import BOUNDARY_TOL, PointVerdict, Verdict
from .system import check_delays
from .torus import project_to_curve, unimodular_solutions

__all__ = [
    "Crossing",
    "KernelCrossing",
    "SingleDelayMap",
    "kernel_crossings",
    "single_delay_map",
]

TWO_PI = 2.0 * np.pi


# Raw kernel zeros closer than this in phase (radians) and in frequency (relative to max(1, omega))
# are one cluster, analysed together. A zero of g(nu) = Re lambda(nu) of order p is resolved only
# to (eps |A| / |g^(p)|)^(1/p): ~1e-8 at a double zero (tangential contact), ~5e-6 at a triple
# one; 1e-4 holds both with margin, and distinct simple zeros that close are still counted
# exactly (the analysis below telescopes over the whole cluster).
CLUSTER_NU = 1e-4
# Eigenvalues of M(nu) within this distance (relative to |A|) of i omega are one multiple
# eigenvalue: a semisimple multiple eigenvalue is computed to ~1e-15 |A|, a Jordan block of size
# two to ~sqrt(eps) |A| ~ 1e-8 |A|; 1e-6 keeps both, two orders above the latter.
MULTIPLE_TOL = 1e-6
# |Re lambda| below this (relative to |A|) does not decide a side: the eigenvalues of a matrix of
# norm |A| carry absolute errors ~ eps |A| times their condition number, and 1e-10 leaves six
# orders for that condition number.
SIGN_TOL = 1e-10


@dataclass(frozen=True)
class KernelCrossing:
    """A kernel crossing of one delay: i omega is a root at tau_j = (nu + 2 pi j) / omega.

    Attributes
    ----------
    nu, omega : float
        Phase in [0, 2 pi) and frequency (> 0).
    a : complex
        Eigenvalue sensitivity at the crossing (:func:`ctcr.torus.branch_data`), from which the
        root tendency follows; for a cluster, that of its central zero.
    change : int or None
        Change of the number of unstable roots when tau increases through any offspring (the
        invariant root tendency, Olgac & Sipahi 2002, Proposition 2, applied to the whole
        cluster). None when floating point cannot decide it.
    multiplicity : int
        Number of roots on the axis at i omega there (algebraic multiplicity).
    width : float
        Half-width in phase of the cluster of numerically found zeros (0 for a simple crossing):
        offspring within width / omega of tau_j are on the boundary.
    kind : str
        ``"simple"``, ``"tangential"`` (the root touches the axis and returns: change 0),
        ``"multiple"``, ``"higher-order"`` (a crossing with zero speed that still crosses) or
        ``"undecided"``.
    reason : str
        For anything but simple, how the change was decided, or why it could not be.
    """

    nu: float
    omega: float
    a: complex
    change: int | None
    multiplicity: int = 1
    width: float = 0.0
    kind: str = "simple"
    reason: str = ""


@dataclass(frozen=True)
class Crossing:
    """A root s = i omega at delay tau; ``direction`` is sign Re(ds/dtau) (+1 destabilising).

    ``change`` is the change of the unstable-root count across the crossing (2 * direction for a
    simple crossing; 0 at a tangential contact; 2 * multiplicity * direction for coincident roots;
    None when undecided), ``kind`` as in :class:`KernelCrossing`.
    """

    tau: float
    omega: float
    direction: int
    ds_dtau: complex
    change: int | None = None
    multiplicity: int = 1
    kind: str = "simple"
    width: float = 0.0


@dataclass(frozen=True)
class SingleDelayMap:
    """Stability of x' = A0 x + A1 x(t - tau) over tau in [lo, hi].

    ``intervals`` are (start, end, unstable_roots) pieces covering [lo, hi] (unstable_roots None
    beyond a crossing whose effect could not be decided); ``stable_intervals`` the ones with no
    unstable root. ``remarks`` names any degenerate case met; ``zero_root`` is True when s = 0
    is a root for every delay (det(A0 + A1) = 0). Satisfies :class:`ctcr.protocol.DelayMap`
    (with :meth:`query`, :attr:`stable_measure`).
    """

    lo: float
    hi: float
    kernel: tuple  # KernelCrossing, sorted by (omega, nu)
    crossings: tuple  # Crossing, sorted by tau, lo <= tau <= hi
    unstable_roots_at_origin: int
    intervals: tuple
    stable_intervals: tuple
    remarks: tuple
    zero_root: bool

    @property
    def delays(self) -> int:
        """Number of delays: 1."""
        return 1

    @property
    def stable_length(self) -> float:
        """Total length (s) of the stable intervals."""
        return float(sum(b - a for a, b in self.stable_intervals))

    @property
    def stable_measure(self) -> float:
        """Measure of the stable set in the box: :attr:`stable_length` (s)."""
        return self.stable_length

    @property
    def measure_unit(self) -> str:
        """Unit of :attr:`stable_measure`: ``"s"``."""
        return "s"

    def to_dict(self) -> dict:
        """Plain data (JSON-ready), the documented JSON of ``delaysched map`` for one delay."""
        return {
            "delays": 1,
            "box": [[self.lo, self.hi]],
            "unstable_roots_at_origin": self.unstable_roots_at_origin,
            "crossings": [
                {"tau": c.tau, "omega": c.omega, "direction": c.direction} for c in self.crossings
            ],
            "intervals": [
                {"start": a, "end": b, "unstable_roots": n} for a, b, n in self.intervals
            ],
            "stable_intervals": [[a, b] for a, b in self.stable_intervals],
            "stable_length": float(sum(b - a for a, b in self.stable_intervals)),
            "remarks": list(self.remarks),
        }

    def __repr__(self) -> str:
        iv = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in self.stable_intervals) or "none"
        return (
            f"SingleDelayMap(tau in [{self.lo:.4g}, {self.hi:.4g}]: stable {iv}, "
            f"{len(self.crossings)} crossing(s))"
        )

    def _repr_html_(self) -> str:
        """The map as a table for notebooks (:func:`ctcr.display.map_html`)."""
        return map_html(self)

    def plot(self, ax=None, points=None):
        """Draw the map into ``ax`` and return it (a new Figure without one):
        :func:`ctcr.display.plot_map`; ``points`` is ``{name: tau}`` to mark."""
        return plot_map(self, ax, points)

    def unstable_roots(self, tau: float, tol: float = 1e-9):
        """(count, on_boundary) at ``tau``; the count is carried from tau = 0.

        The count is None when a crossing below ``tau`` could not be decided.
        """
        nu, near, _ = self.band(tau, tol)
        return nu, bool(near)

    def band(self, tau: float, tol: float):
        """(count below the band, crossings in the band, roots certainly right in the band).

        The band is ``tol * max(1, tau)`` either side of ``tau`` (widened by a cluster's width);
        the count is carried over the crossings below it. The roots certainly right of the axis
        within the band are the least of the running counts over the band's crossings, in order:
        a root counted on every side of every crossing there stays right of the axis.
        """
        nu = self.unstable_roots_at_origin
        near = []
        band = tol * max(1.0, tau)  # relative beyond 1 s, on both sides of ``tau``
        for c in _all_crossings(self.kernel, tau + band + _max_width(self.kernel)):
            if abs(c.tau - tau) <= band + c.width / c.omega:
                near.append(c)
            elif c.tau < tau:
                nu = None if (nu is None or c.change is None) else nu + c.change
        certain = nu
        run = nu
        for c in near:
            run = None if (run is None or c.change is None) else run + c.change
            certain = None if (certain is None or run is None) else min(certain, run)
        return nu, near, certain

    def query(self, tau) -> PointVerdict:
        """Stable, unstable, boundary or inconclusive at the delay ``tau``.

        The count is carried from tau = 0 over the crossings below ``tau``
        (:meth:`unstable_roots`); the crossings are offspring of the kernel, so any
        non-negative delay can be queried, inside the box [lo, hi] or beyond it.

        Parameters
        ----------
        tau : float or sequence of one float
            The delay (s), non-negative.

        Returns
        -------
        PointVerdict
            ``tau`` as a 1-tuple. "unstable" whenever a root is certainly right of the axis,
            whatever sits on it (then ``unstable_roots`` counts the roots certainly right and
            ``reason`` names the root on the axis). Otherwise "boundary" within
            :data:`ctcr.protocol.BOUNDARY_TOL` (relative to max(1, tau)) of a crossing, or
            everywhere when :attr:`zero_root`, with ``reason`` naming the root on the axis;
            "inconclusive" with ``unstable_roots`` None and a ``reason`` when a crossing below
            ``tau`` could not be decided in floating point; else "stable" (no root with
            Re s > 0) or "unstable", with the count.

        Raises
        ------
        InputError
            ``tau`` is not one finite non-negative number.
        ConsistencyError
            The carried count went negative.
        """
        t = float(check_delays(tau, 1)[0])
        n, near, certain = self.band(t, BOUNDARY_TOL)
        pt = (t,)
        if near or self.zero_root:
            what = [
                f"a root at s = +-{c.omega:.10g}i (the crossing at tau = {c.tau:.10g})"
                for c in near
            ]
            if self.zero_root:
                what.append("a root at s = 0 for every delay")
            why = "; ".join(what)
            if certain is not None and certain < 0:
                raise ConsistencyError(f"unstable-root count went negative at tau = {t!r}")
            if certain:
                return PointVerdict(
                    pt,
                    certain,
                    Verdict.UNSTABLE,
                    f"{certain} root(s) certainly right of the axis; on the axis: {why}",
                    tuple(what),
                )
            return PointVerdict(pt, n, Verdict.BOUNDARY, f"on the axis: {why}", tuple(what))
        if n is None:
            c = next(c for c in _all_crossings(self.kernel, t) if c.change is None)
            return PointVerdict(
                pt,
                None,
                Verdict.INCONCLUSIVE,
                f"the crossing at tau = {c.tau:.10g} (omega = {c.omega:.10g}) "
                f"could not be decided in floating point",
            )
        if n < 0:
            raise ConsistencyError(f"unstable-root count went negative at tau = {t!r}")
        return PointVerdict(pt, n, Verdict.of_count(n))


def _upper(roots):
    """One member of each conjugate pair (Im >= 0)."""
    return [z for z in roots if z.imag >= 0]


def _max_width(kernel):
    return max((k.width / k.omega for k in kernel), default=0.0)


def _raw_zeros(A0, A1, scale):
    """All zeros (nu, omega, a) found by the pencil test and Newton, duplicates included."""
    out = []
    for z in unimodular_solutions(A1, A0.astype(complex)):
        lam = np.linalg.eigvals(A0 + A1 * z)
        for lm in lam[(np.abs(lam.real) < 1e-6 * scale) & (lam.imag > 1e-9 * scale)]:
            nu0 = (-np.angle(z)) % TWO_PI
            nu, lp, a, ok = project_to_curve(A0, (A1,), [[nu0]], [1j * lm.imag], scale)
            if ok[0] and lp[0].imag > 0:
                out.append((float(nu[0, 0] % TWO_PI), float(lp[0].imag), complex(a[0, 0])))
    return out


def _components(zeros):
    """Groups of indices of zeros linked by |d nu| <= CLUSTER_NU and close frequencies."""
    n = len(zeros)
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            dn = abs(np.angle(np.exp(1j * (zeros[i][0] - zeros[j][0]))))
            dw = abs(zeros[i][1] - zeros[j][1])
            if dn <= CLUSTER_NU and dw <= CLUSTER_NU * max(1.0, zeros[i][1]):
                parent[root(i)] = root(j)
    groups = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


# Raw zeros this close (radians in phase; relative to max(1, omega) in frequency) are one zero
# found twice (several pencil solutions, or several eigenvalues near the axis, polish onto it):
# Newton leaves a simple zero exact to ~1e-13, four orders below.
DUPLICATE_NU = 1e-9


def _split_resolved(A0, A1, zeros, group, scale):
    """A cluster of distinct simple zeros of simple eigenvalues, as one group per zero.

    Two nearly equal subsystems (two almost equal motors) give zeros of two eigenvalue branches
    closer than CLUSTER_NU. Once duplicates are merged (DUPLICATE_NU), a cluster whose zeros all
    cross transversally (|Im a| > 1e-6 |a|, the threshold of :func:`_analyse`) with the
    eigenvalue i omega simple (no other eigenvalue of M within MULTIPLE_TOL * scale of it) holds
    only simple crossings, each decided by its own sensitivity: they are kept apart, at their
    own delays. Any other cluster (a tangency, a multiple root, a higher-order zero) stays whole
    and is analysed together.
    """
    if len(group) < 2:
        return [group]
    distinct = []
    for i in group:
        nu_i, w_i, _ = zeros[i]
        if not any(
            abs(np.angle(np.exp(1j * (nu_i - zeros[j][0])))) <= DUPLICATE_NU
            and abs(w_i - zeros[j][1]) <= DUPLICATE_NU * max(1.0, w_i)
            for j in distinct
        ):
            distinct.append(i)
    if len(distinct) < 2:
        return [group]
    for i in distinct:
        nu_i, w_i, a_i = zeros[i]
        if abs(a_i.imag) <= 1e-6 * abs(a_i):
            return [group]
        lam = np.linalg.eigvals(A0 + A1 * np.exp(-1j * nu_i))
        if np.sum(np.abs(lam - 1j * w_i) <= MULTIPLE_TOL * scale) != 1:
            return [group]
    return [[i] for i in distinct]


def _disk(A0, A1, nu, center, radius):
    lam = np.linalg.eigvals(A0 + A1 * np.exp(-1j * nu))
    return lam[np.abs(lam - center) < radius]


def _analyse(A0, A1, zeros, group, others, scale):
    """The KernelCrossing of one cluster of zeros.

    Along the phase, the zeros of g = Re lambda alternate the sign of g, and the root tendency of
    each simple zero is sign(dg/dnu) (omega > 0). Summed over all zeros of a cluster, the change
    therefore telescopes: it is twice the change, from nu_c - h to nu_c + h, of the number of
    eigenvalues of M(nu) near i omega_c with Re > 0, for any h that leaves the cluster's
    numerical noise and reaches no other zero. Counting eigenvalues either side this way
    decides a tangential contact (g keeps its sign: no change), a multiple root (each copy is
    counted) and a higher-order crossing alike.
    """
    nus = np.array([zeros[i][0] for i in group])
    ref = nus[0]
    d = np.angle(np.exp(1j * (nus - ref)))
    nu_c = float((ref + np.mean(d)) % TWO_PI)
    span = float(np.max(np.abs(np.angle(np.exp(1j * (nus - nu_c))))))
    w_c = float(np.mean([zeros[i][1] for i in group]))
    k_mid = int(np.argmin(np.abs(np.angle(np.exp(1j * (nus - nu_c))))))
    a_c = zeros[group[k_mid]][2]
    center = 1j * w_c
    lam = np.linalg.eigvals(A0 + A1 * np.exp(-1j * nu_c))
    dist = np.abs(lam - center)
    mult = int(np.sum(dist <= MULTIPLE_TOL * scale)) or 1
    rest = np.sort(dist)[mult:] if len(dist) > mult else np.array([np.inf])
    rho = 0.5 * float(rest[0]) if np.isfinite(rest[0]) else scale
    if len(group) == 1 and mult == 1 and abs(a_c.imag) > 1e-6 * abs(a_c):
        return KernelCrossing(nu_c, w_c, a_c, int(2 * np.sign(a_c.imag)))
    # Other zeros of eigenvalues in the disk bound h from above.
    h_max = 0.1
    for nu_o, w_o in others:
        if abs(w_o - w_c) < rho:
            h_max = min(h_max, 0.5 * abs(np.angle(np.exp(1j * (nu_o - nu_c)))))
    h = max(4.0 * span, 1e-7)
    while h <= h_max:
        lo = _disk(A0, A1, nu_c - h, center, rho)
        hi = _disk(A0, A1, nu_c + h, center, rho)
        if (
            len(lo) == len(hi) == mult
            and np.all(np.abs(lo.real) > SIGN_TOL * scale)
            and np.all(np.abs(hi.real) > SIGN_TOL * scale)
        ):
            change = 2 * int(np.sum(hi.real > 0) - np.sum(lo.real > 0))
            if mult > 1:
                kind = "multiple"
            elif change == 0:
                kind = "tangential"
            else:
                kind = "higher-order" if abs(a_c.imag) <= 1e-6 * abs(a_c) else "simple"
            reason = (
                f"{mult} root(s) at i*{w_c:.6g}; eigenvalues of M with Re > 0 near it: "
                f"{int(np.sum(lo.real > 0))} at phase -{h:.1e}, "
                f"{int(np.sum(hi.real > 0))} at +{h:.1e}"
            )
            return KernelCrossing(nu_c, w_c, a_c, change, mult, span, kind, reason)
        h *= 10.0
    return KernelCrossing(
        nu_c,
        w_c,
        a_c,
        None,
        mult,
        max(span, h_max),
        "undecided",
        f"the sign of Re lambda either side of i*{w_c:.6g} is below rounding "
        f"within phase {h_max:.1e}",
    )


def kernel_crossings(A0, A1, scale=None):
    """The kernel crossings of x' = A0 x + A1 x(t - tau), omega > 0: KernelCrossing, sorted.

    Simple crossings take their direction from the eigenvalue sensitivity; clusters of zeros
    (tangential contact, multiple roots, zero crossing speed) are decided as a whole by counting
    eigenvalues of M either side (see :func:`_analyse`).
    """
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    if scale is None:
        scale = float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
    scale = max(scale, 1e-300)
    zeros = _raw_zeros(A0, A1, scale)
    out = []
    groups = [h for g in _components(zeros) for h in _split_resolved(A0, A1, zeros, g, scale)]
    for g in groups:
        others = [(zeros[i][0], zeros[i][1]) for i in range(len(zeros)) if i not in g]
        out.append(_analyse(A0, A1, zeros, g, others, scale))
    out.sort(key=lambda k: (k.omega, k.nu))
    return tuple(out)


def _all_crossings(kernel, hi):
    """Offspring Crossing with tau <= hi, sorted by tau."""
    res = []
    for k in kernel:
        j = 0
        while True:
            tau = (k.nu + TWO_PI * j) / k.omega
            if tau > hi:
                break
            ds = -1j * k.omega * k.a / (1.0 + tau * k.a)
            direction = 0 if k.change is None else int(np.sign(k.change))
            res.append(
                Crossing(
                    tau, k.omega, direction, ds, k.change, k.multiplicity, k.kind, k.width / k.omega
                )
            )
            j += 1
    res.sort(key=lambda c: c.tau)
    return res


def single_delay_map(A0, A1, lo: float = 0.0, hi: float = 1.0, scale=None) -> SingleDelayMap:
    """The exact stability map of x' = A0 x + A1 x(t - tau) over [lo, hi].

    The map is computed on the balanced terms (:func:`ctcr.balance.balance_terms`, the same
    characteristic function), so that a strong coupling or a badly scaled copy of a plant gives
    the map of the plant. The root at s = 0 for every delay and the delay-free roots on the
    axis are decided by backward errors (:func:`ctcr.balance.zero_root_error`,
    :func:`ctcr.balance.delay_free_roots`), not by a determinant against a norm.
    """
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo < 0:
        raise InputError("box", [lo, hi], "delay bounds must be finite and non-negative")
    if lo > hi:
        raise InputError("box", [lo, hi], "min is above max")
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    # The map is built on the balanced terms (same characteristic function, see ctcr.balance);
    # a given scale belongs to the matrices as given and is replaced when they are scaled.
    A0, (A1,), e = balance_terms(A0, (A1,))
    if scale is None or np.any(e):
        scale = float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2))
    remarks = []
    free = delay_free_roots(A0, (A1,))
    nu0, on_axis = free.certainly_right, int(np.sum(free.near))
    eta0 = zero_root_error(A0, (A1,))
    zero_root = bool(eta0 <= backward_tol(A0.shape[0]))
    if zero_root:
        remarks.append(
            f"root at s = 0 for every delay (A0 + A1 singular: backward error {eta0:.1e}): "
            f"no delay is asymptotically stable"
        )
    elif on_axis:
        near = ", ".join(describe_root(z) for z in _upper(free.near_roots()))
        remarks.append(f"delay-free system has roots on the imaginary axis ({near})")
    kernel = kernel_crossings(A0, A1, scale)
    for k in kernel:
        # A degenerate crossing first met beyond the box does not shape this map: not remarked
        # (near omega = 0 floating point also meets |z| = 1 at tau ~ pi / omega, far away).
        if k.kind != "simple" and k.nu / k.omega <= hi * (1 + BOUNDARY_TOL):
            what = {
                "tangential": "tangential contact: a root touches the axis and returns "
                "(no change in the count)",
                "multiple": f"{k.multiplicity} roots on the axis at once, counted with "
                f"multiplicity",
                "higher-order": "a crossing with zero speed (higher-order zero)",
                "undecided": "a crossing whose direction floating point cannot decide: "
                "counts beyond it are inconclusive",
            }[k.kind]
            remarks.append(
                f"{what} at omega = {k.omega:.10g}, tau = {k.nu / k.omega:.10g} "
                f"+ 2 pi j / omega ({k.reason})"
            )
    if not kernel:
        remarks.append(
            "no crossing at any delay: stability is delay-independent"
            if nu0 == 0 and not zero_root and not on_axis
            else "no crossing at any delay: instability is delay-independent"
        )
    crossings = tuple(c for c in _all_crossings(kernel, hi) if c.tau >= lo)
    # Counts on the pieces between crossings.
    edges = [lo] + [c.tau for c in crossings if lo < c.tau < hi] + [hi]
    intervals = []
    for a, b in pairwise(edges):
        if b <= a and not (a == b == lo == hi):
            continue
        count = nu0
        for c in _all_crossings(kernel, 0.5 * (a + b)):
            if c.tau < 0.5 * (a + b):
                count = None if (count is None or c.change is None) else count + c.change
        intervals.append((float(a), float(b), None if count is None else int(count)))
    if any(c[2] is not None and c[2] < 0 for c in intervals):
        raise ConsistencyError("unstable-root count went negative along the delay axis")
    stable = tuple((a, b) for a, b, c in intervals if c == 0 and not zero_root and not on_axis)
    return SingleDelayMap(
        float(lo),
        float(hi),
        kernel,
        crossings,
        nu0,
        tuple(intervals),
        stable,
        tuple(remarks),
        zero_root,
    )
