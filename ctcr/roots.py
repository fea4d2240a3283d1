"""Rightmost characteristic roots of a delay system at one delay point, certified.

(About 450 lines, above the project's usual 400: the engine, its re-polish of tied clusters and
the cross-check against CTCR share the result type and the certification rule.)

For x'(t) = A0 x(t) + sum_k A_k x(t - tau_k) the characteristic roots are the zeros of
f(s) = det Delta(s), Delta(s) = s I - A0 - sum_k A_k exp(-s tau_k). They are found in three steps:

1. Approximation: the eigenvalues of the Chebyshev collocation of the infinitesimal generator
   (:mod:`ctcr.spectral`; Breda, Maset & Vermiglio 2005), for a growing discretisation size N.
2. Polishing: every candidate is refined by Newton's method on f, whose step is
   ``s -= 1 / trace(Delta(s)^-1 Delta'(s))`` (Jacobi's formula: f'/f = trace(Delta^-1 Delta')).
   Candidates that do not converge, that end with a large residual, or that duplicate another
   root are dropped: spurious eigenvalues of the discretisation never reach the caller.
3. Certification: N grows until the requested rightmost roots stop moving, and then the number
   of roots to the right of a cut sigma (placed in the gap below the last returned root) is
   counted independently by the argument principle on the line Re s = sigma. For a retarded
   system every root with Re s >= sigma satisfies |s| <= ||A0|| + sum ||A_k|| exp(-sigma tau_k)
   (take norms in s v = A0 v + sum_k A_k exp(-s tau_k) v), so the line integral can be closed
   exactly beyond a finite frequency W (Michiels & Niculescu 2014, section 1.1 on the spectrum
   of retarded equations; Stepan's formula for the count on a vertical line). When the count
   equals the number of roots returned, no root to the right of the cut has been missed.

References
----------
D. Breda, S. Maset, R. Vermiglio, "Pseudospectral differencing methods for characteristic roots
of delay differential equations", SIAM J. Sci. Comput. 27(2), 2005.
W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for Time-Delay Systems. An
Eigenvalue-Based Approach", 2nd ed., SIAM, 2014 (chapters 1-2: spectral properties, the bound on
the roots in a right half-plane, spectral discretisation and Newton correction).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from .argument import count_right_of, multiplicities
from .balance import axis_test, describe_root
from .collocation import (
    AXIS_TOL,
    RESIDUAL_TOL,
    active_terms,
    collocation_candidates,
    cut_below,
    expand_pairs,
    newton_roots,
    polish_bordered,
    relative_residuals,
    select_rightmost,
    upper_unique,
)
from .display import plot_roots, roots_html
from .errors import ConsistencyError, InputError
from .protocol import Verdict
from .spectral import generator_matrix
from .stability_map import stability_map
from .system import DelaySystem, check_delays

__all__ = [
    "AXIS_TOL",
    "RESIDUAL_TOL",
    "RootsResult",
    "RootsStatus",
    "check_against_ctcr",
    "roots_verdict",
    "count_right_of",
    "newton_roots",
    "relative_residuals",
    "rightmost_roots",
]


class RootsStatus(StrEnum):
    """How far a set of rightmost roots is certified (see :class:`RootsResult`)."""

    EXACT = "exact"  # no delay active: plain eigenvalues
    CERTIFIED = "certified"  # settled, and the argument principle counts them all
    CONVERGED = "converged"  # settled, but the count could not be made
    CAP = "cap"  # N reached its cap first: roots may be missing to their right


@dataclass(frozen=True)
class RootsResult:
    """Rightmost characteristic roots at one delay point.

    Attributes
    ----------
    tau : tuple of float
        The delay point.
    roots : ndarray of complex
        The roots, rightmost first; both members of every conjugate pair are listed (the one
        with positive imaginary part first). Every entry is a Newton-polished root.
    residuals : ndarray of float
        sigma_min(Delta(s)) / (|s| + ||A0|| + sum ||A_k|| |exp(-s tau_k)|) for each root.
    N : int
        The discretisation size (Chebyshev nodes N + 1) of the last collocation used; 0 when
        no delay is active (the roots are then the eigenvalues of A0 + sum A_k).
    status : RootsStatus
        ``"exact"`` (no delay active: plain eigenvalues), ``"certified"`` (the roots stopped moving
        and the argument principle counts exactly ``len(roots)`` roots right of ``cut``),
        ``"converged"`` (stopped moving, but the count could not be made), ``"cap"`` (N reached
        its cap before the roots settled or before the count agreed: the returned roots are
        genuine roots, but roots may be missing to their right).
    cut : float
        Every root with Re s > cut is in ``roots`` (when status is exact or certified).
    counted : int or None
        The argument-principle count of roots with Re s > cut (None when not made).
    notes : tuple of str
        What happened on the way (growth of N, dropped candidates, cap).
    axis_near, axis_right : ndarray of bool or None
        Per root, the side of the imaginary axis judged on the characteristic function
        (:func:`ctcr.balance.axis_test` on the balanced terms, as :func:`roots_verdict`):
        ``axis_near`` when the nearest axis point i Im s is a root to rounding (its relative
        backward error at rounding level), ``axis_right`` when the root is certainly right of
        the axis (Re s > 0 and not near). Set by :func:`rightmost_roots`; None for a result
        built by hand or read from plain data without them, which :meth:`unstable_count` and
        :meth:`on_axis` then judge by the relative band :data:`AXIS_TOL`.
    """

    tau: tuple
    roots: np.ndarray
    residuals: np.ndarray
    N: int
    status: RootsStatus
    cut: float
    counted: int | None
    notes: tuple
    axis_near: np.ndarray | None = None
    axis_right: np.ndarray | None = None

    @property
    def certified(self) -> bool:
        """True when no root to the right of ``cut`` can be missing."""
        return self.status in (RootsStatus.EXACT, RootsStatus.CERTIFIED)

    @property
    def dominant(self) -> complex:
        """The rightmost root (positive imaginary part of a pair)."""
        return complex(self.roots[0])

    def _judged(self) -> bool:
        n = self.roots.shape
        return (
            self.axis_near is not None
            and self.axis_right is not None
            and np.shape(self.axis_near) == n
            and np.shape(self.axis_right) == n
        )

    def unstable_count(self) -> int:
        """Roots certainly right of the imaginary axis (only a full count when cut < 0).

        A root counts when Re s > 0 and the nearest axis point is not a root to rounding
        (``axis_right``), whatever other roots sit near the axis: a root within 1e-11 of the
        axis does not hide one clearly to its right, and a root 1e-12 right of the axis whose
        axis point has a backward error far above rounding is right of it. Without the axis
        test (a result built by hand): roots with Re s > AXIS_TOL * max(1, |s|).
        """
        if self._judged():
            return int(np.sum(self.axis_right))
        r = self.roots
        return int(np.sum(r.real > AXIS_TOL * np.maximum(1.0, np.abs(r))))

    def on_axis(self) -> bool:
        """Some root is within its error of the imaginary axis (``axis_near``).

        That is, the axis point i Im s nearest to it is a root of the characteristic function
        to rounding: no side can be decided for that root. A verdict is still "unstable" when
        :meth:`unstable_count` is positive; "boundary" only when this holds and no root is
        certainly right. Without the axis test: |Re s| <= AXIS_TOL * max(1, |s|).
        """
        if self._judged():
            return bool(np.any(self.axis_near))
        r = self.roots
        return bool(np.any(np.abs(r.real) <= AXIS_TOL * np.maximum(1.0, np.abs(r))))

    def __repr__(self) -> str:
        d = self.dominant if self.roots.size else complex("nan")
        return (
            f"RootsResult(tau={[round(t, 6) for t in self.tau]}, {self.roots.size} root(s), "
            f"s_dom = {d.real:.4g}{d.imag:+.4g}i, {self.status}, N={self.N})"
        )

    def _repr_html_(self) -> str:
        """The roots as a table for notebooks (:func:`ctcr.display.roots_html`)."""
        return roots_html(self)

    def plot(self, ax=None):
        """Draw the roots in the complex plane into ``ax`` and return it (a new Figure
        without one): :func:`ctcr.display.plot_roots`."""
        return plot_roots(self, ax)

    def to_dict(self) -> dict:
        """Plain data: tau, roots as [re, im] pairs, residuals, N, status, cut, counted, notes."""
        return {
            "tau": list(self.tau),
            "roots": [[float(z.real), float(z.imag)] for z in self.roots],
            "residuals": [float(r) for r in self.residuals],
            "N": int(self.N),
            "status": self.status,
            "cut": float(self.cut),
            "counted": None if self.counted is None else int(self.counted),
            "notes": list(self.notes),
            **(
                {
                    "axis_near": [bool(x) for x in self.axis_near],
                    "axis_right": [bool(x) for x in self.axis_right],
                }
                if self._judged()
                else {}
            ),
        }

    @classmethod
    def from_dict(cls, d: dict) -> RootsResult:
        """The result of plain data ``d`` (as :meth:`to_dict` writes)."""
        return cls(
            tau=tuple(float(x) for x in d["tau"]),
            roots=np.array([complex(a, b) for a, b in d["roots"]], dtype=complex),
            residuals=np.array(d["residuals"], dtype=float),
            N=int(d["N"]),
            status=RootsStatus(d["status"]),
            cut=float(d["cut"]),
            counted=None if d.get("counted") is None else int(d["counted"]),
            notes=tuple(d.get("notes", ())),
            axis_near=_mask(d.get("axis_near"), len(d["roots"])),
            axis_right=_mask(d.get("axis_right"), len(d["roots"])),
        )


def _mask(x, n: int):
    """A read-only boolean array of ``x`` when it is a list of n booleans, else None."""
    if not isinstance(x, (list, tuple)) or len(x) != n or not all(isinstance(b, bool) for b in x):
        return None
    return _ro(np.array(x, dtype=bool).reshape(n))


def _same(a, b) -> bool:
    # polished roots of two discretisations are the same roots to Newton accuracy; 1e-9
    # relative is far above that (DUPLICATE_TOL reasoning) and far below any real movement.
    # Compared as sets: members of a cluster of tied roots may swap places in the order by real
    # part from one discretisation to the next.
    if a.shape != b.shape:
        return False
    d = np.abs(a[:, None] - b[None, :])
    return bool(
        np.all(d.min(axis=1) <= 1e-9 * (1.0 + np.abs(a)))
        and np.all(d.min(axis=0) <= 1e-9 * (1.0 + np.abs(b)))
    )


def rightmost_roots(
    system: DelaySystem,
    tau,
    count: int = 6,
    *,
    N: int | None = None,
    N_max: int | None = None,
    certify: bool = True,
) -> RootsResult:
    """The ``count`` rightmost characteristic roots at the delay point ``tau``.

    Parameters
    ----------
    system : DelaySystem
        x' = A0 x + sum_k A_k x(t - tau_k), any number of delays.
    tau : sequence of float
        One non-negative delay per delayed matrix.
    count : int
        How many roots to return (both members of a conjugate pair are returned, so one more
        may come back when the count splits a pair).
    N : int, optional
        Use this discretisation size only (no growth); the roots are still polished and, with
        ``certify``, counted.
    N_max : int, optional
        Cap on N; default so that the collocation matrix has at most ~1600 rows.
    certify : bool
        Count the roots right of the cut by the argument principle (see :func:`count_right_of`).

    Returns
    -------
    RootsResult

    Notes
    -----
    N starts at 16 and grows by a factor 1.5 until the polished rightmost roots are the same
    for two consecutive sizes and the argument-principle count agrees; Chebyshev collocation
    converges spectrally for roots with |s| tau_max small against N (Breda, Maset & Vermiglio
    2005, section 4), and the count closes the remaining gap: a root the discretisation has not
    resolved yet shows up as a count larger than the number of roots found, and N grows. When the
    count is larger, the multiplicity of each root found is measured by the winding number of
    det Delta on a small circle around it; a root of multiplicity m is then listed m times (and
    counted so), and the result is certified only if the total matches the count.

    References
    ----------
    Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27(2), 2005; Michiels & Niculescu 2014,
    sections 1.1 and 2.2.
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a ctcr.DelaySystem")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError("count", count, "must be an integer >= 1")
    tau = check_delays(tau, system.m)
    A0, mats, taus = active_terms(system, tau)
    n = A0.shape[0]
    tpl = tuple(float(t) for t in tau)
    notes = []
    if not mats:
        lam = np.linalg.eigvals(A0)
        ok = np.ones(lam.size, bool)
        res = relative_residuals(A0, (), np.zeros(0), lam)
        up, ur = upper_unique(lam, res, ok)
        k, _ = select_rightmost(up, ur, count)
        roots, rr = expand_pairs(up[:k], ur[:k])
        if len(up) and (2 * np.sum(up.imag != 0) + np.sum(up.imag == 0)) < n:
            notes.append("a multiple eigenvalue is listed once")
        return _with_axis(
            RootsResult(
                tpl,
                _ro(roots),
                _ro(rr),
                0,
                RootsStatus.EXACT,
                -np.inf,
                None,
                ("no delay active: eigenvalues of A0 + sum A_k",) + tuple(notes),
            ),
            A0,
            mats,
            taus,
        )
    tmax = float(taus.max())
    if N_max is None:
        N_max = max(40, 1600 // n)
    fixed = N is not None
    if fixed and (isinstance(N, bool) or int(N) != N or N < 2):
        raise InputError("N", N, "must be an integer >= 2")
    Nc = int(N) if fixed else 16
    prev = None
    status, counted, cut = RootsStatus.CAP, None, -np.inf
    best = None
    while True:
        G = generator_matrix(A0, mats, taus, Nc)
        ev = np.linalg.eigvals(G)
        cand = collocation_candidates(ev, Nc, tmax, count)
        s, conv = newton_roots(A0, mats, taus, cand)
        res = np.full(s.size, np.inf)
        if conv.any():
            res[conv] = relative_residuals(A0, mats, taus, s[conv])
        ok = conv & (res <= RESIDUAL_TOL)
        _repolish(A0, mats, taus, cand, s, res, ok)
        up, ur = upper_unique(s, res, ok)
        if up.size == 0:
            notes.append(f"N={Nc}: no candidate converged")
        else:
            k, nxt = select_rightmost(up, ur, count)
            sel, sel_r = up[:k], ur[:k]
            best = (sel, sel_r, Nc, nxt)
            settled = fixed or (prev is not None and _same(sel, prev))
            if settled:
                cut = cut_below(float(sel[-1].real), nxt)
                if not certify:
                    status = RootsStatus.CONVERGED
                    break
                full, _ = expand_pairs(sel, sel_r)
                counted = count_right_of(A0, mats, taus, cut, hints=up)
                if counted is None:
                    notes.append(f"N={Nc}: argument-principle count right of {cut:.6g} not made")
                    status = RootsStatus.CONVERGED
                    break
                if counted == full.size:
                    status = RootsStatus.CERTIFIED
                    break
                if counted > full.size:
                    # Coincident roots are merged into one entry above; a root of multiplicity
                    # m > 1 is listed m times once a winding number around it says so.
                    mult = multiplicities(A0, mats, taus, sel)
                    if (
                        mult is not None
                        and int(np.sum(np.where(sel.imag != 0, 2, 1) * mult)) == counted
                    ):
                        sel = np.repeat(sel, mult)
                        sel_r = np.repeat(sel_r, mult)
                        best = (sel, sel_r, Nc, nxt)
                        notes.append(
                            f"roots of multiplicity {int(mult.max())} listed with "
                            f"their multiplicity (winding number around each)"
                        )
                        status = RootsStatus.CERTIFIED
                        break
                notes.append(
                    f"N={Nc}: {counted} roots right of {cut:.6g} by the argument "
                    f"principle, {full.size} found"
                )
            prev = sel
        if fixed:
            break
        Nn = int(np.ceil(1.5 * Nc))
        if Nc >= N_max:
            notes.append(
                f"N reached its cap {N_max} before the rightmost roots were certified; "
                f"roots may be missing to the right of those returned"
            )
            status = RootsStatus.CAP
            break
        Nc = min(Nn, N_max)
    if best is None:
        return _with_axis(
            RootsResult(
                tpl,
                _ro(np.zeros(0, complex)),
                _ro(np.zeros(0)),
                Nc,
                RootsStatus.CAP,
                np.inf,
                None,
                tuple(notes) + ("no root found",),
            ),
            A0,
            mats,
            taus,
        )
    sel, sel_r, Nused, nxt = best
    if status == RootsStatus.CAP and fixed:
        status = RootsStatus.CONVERGED if counted is None else RootsStatus.CAP
    if not np.isfinite(cut):
        cut = cut_below(float(sel[-1].real), nxt)
    roots, rr = expand_pairs(sel, sel_r)
    res = RootsResult(tpl, _ro(roots), _ro(rr), Nused, status, float(cut), counted, tuple(notes))
    return _with_axis(res, A0, mats, taus)


def _with_axis(result: RootsResult, A0, mats, taus) -> RootsResult:
    """``result`` with its roots' sides of the axis (:func:`ctcr.balance.axis_test`)."""
    test = axis_test(A0, mats, taus, result.roots)
    return replace(result, axis_near=_ro(test.near), axis_right=_ro(test.right))


def _repolish(A0, mats, taus, cand, s, res, ok) -> None:
    """Candidates Newton on det Delta left unconverged, polished by bordered Newton (in place).

    Inside a cluster of nearly coincident roots (at a nonsmooth minimiser of the spectral
    abscissa several roots tie, Burke, Lewis & Overton 2005) the det-Newton step stalls or sends
    several candidates to one member of the cluster; the bordered iteration
    (:func:`ctcr.collocation.polish_bordered`) is quadratic at each member. Only iterates that
    converged and whose relative residual passes :data:`RESIDUAL_TOL` are kept.
    """
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return
    cand = np.asarray(cand, dtype=complex).reshape(-1)
    polished = [polish_bordered(A0, mats, taus, z) for z in cand[bad]]
    sb = np.array([z for z, _ in polished], dtype=complex)
    conv = np.array([c for _, c in polished], dtype=bool)
    rb = relative_residuals(A0, mats, taus, sb)
    good = conv & np.isfinite(rb) & (rb <= RESIDUAL_TOL)
    s[bad[good]] = sb[good]
    res[bad[good]] = rb[good]
    ok[bad[good]] = True


def _ro(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


def _judge(system: DelaySystem, tau, result: RootsResult) -> tuple:
    """(verdict, roots certainly right, roots on the axis (upper half), reason) at ``tau``."""
    A0, mats, taus = active_terms(system, np.asarray(tau, dtype=float))
    test = axis_test(A0, mats, taus, result.roots)
    right = test.certainly_right
    near = [complex(z) for z in test.near_roots() if z.imag >= 0]
    where = "; ".join(f"a root at {describe_root(z)}" for z in near)
    whole = result.certified and result.cut < 0
    if right:
        why = f"{right} root(s) certainly right of the axis"
        if not whole:
            why += " (at least: the rightmost roots are not certified)"
        return Verdict.UNSTABLE, right, near, why + (f"; on the axis: {where}" if near else "")
    if near:
        return Verdict.BOUNDARY, 0, near, f"on the axis (within its error): {where}"
    if not whole:
        return Verdict.INCONCLUSIVE, 0, near, "the rightmost roots could not be certified"
    return Verdict.STABLE, 0, near, ""


def roots_verdict(system: DelaySystem, tau, result: RootsResult) -> tuple:
    """(verdict, unstable roots, reason) at ``tau`` from its rightmost roots ``result``.

    Each root is judged by :func:`ctcr.balance.axis_test` on the balanced terms: "unstable"
    whenever a root is certainly right of the axis (a genuine polished root, whether or not
    the set is certified: it exists), whatever sits near the axis, with the number of roots
    certainly right; "boundary" when a root is within its error of the axis and none is
    certainly right, the reason naming it; "inconclusive" when the set is not certified to
    hold every root right of the axis; else "stable".
    """
    verdict, right, _, why = _judge(system, tau, result)
    return verdict, right, why


# ---------------------------------------------------------------------------------- cross-checks
def check_against_ctcr(
    system: DelaySystem, tau, result: RootsResult | None = None, stability=None, box_hi=None
) -> dict:
    """Compare the count of roots with Re s > 0 against CTCR at ``tau`` (one or two delays).

    The rightmost roots are computed (if ``result`` is not given) until the cut lies left of the
    axis, so that every root in the right half-plane is listed; their number must equal the
    exact CTCR count (Olgac & Sipahi 2002) at the same point, taken from ``stability`` (a map
    whose box contains ``tau``) or from a map built over [0, max(tau, box_hi)].

    Returns
    -------
    dict
        {"tau", "ctcr": count, "roots": count, "verdict"}. The verdict is "unstable" when
        either route has a root certainly right of the axis, whatever sits on it; else
        "boundary" when either route puts a root on the axis (the map within BOUNDARY_TOL of
        a crossing, the roots within their backward error: :func:`roots_verdict`). Counts are
        compared only where neither route has a root on the axis. When the map leaves the
        count undecided (INCONCLUSIVE, or a boundary point past an undecided crossing), "ctcr"
        is None and the roots alone give the verdict ("inconclusive" if they are not
        certified and none is certainly right).

    Raises
    ------
    ConsistencyError
        When the counts differ at a point where neither route has a root on the axis.
    """
    if system.m > 2:
        raise InputError("delays", system.m, "CTCR counts exist for one or two delays")
    tau = check_delays(tau, system.m)
    if result is None or not (result.cut < 0 and result.certified):
        result = rhp_roots(system, tau)
    if stability is None:
        hi = np.maximum(tau, 1e-6) if box_hi is None else np.maximum(tau, np.asarray(box_hi, float))
        stability = stability_map(system, [[0.0, float(h)] for h in hi])
    v = stability.query(tau)
    verdict_r, mine, near_r, _ = _judge(system, tau, result)
    near = bool(near_r) or bool(v.on_axis) or v.verdict == Verdict.BOUNDARY
    if Verdict.UNSTABLE in (verdict_r, v.verdict):
        verdict = Verdict.UNSTABLE
    elif near:
        verdict = Verdict.BOUNDARY
    elif v.unstable_roots is None:
        verdict = verdict_r  # the map's count undecided: the roots alone
    else:
        verdict = Verdict.of_count(v.unstable_roots)
    nu = None if v.unstable_roots is None else int(v.unstable_roots)
    out = {"tau": list(result.tau), "ctcr": nu, "roots": int(mine), "verdict": verdict}
    if nu is not None and not near:
        if not result.certified:
            raise ConsistencyError(
                f"rightmost roots at tau = {list(result.tau)} could not be "
                f"certified ({result.status}): {'; '.join(result.notes)}"
            )
        if mine != nu:
            raise ConsistencyError(
                f"unstable-root count at tau = {list(result.tau)}: CTCR gives "
                f"{nu}, the rightmost-root engine {mine}"
            )
    return out


def rhp_roots(system: DelaySystem, tau, **kw) -> RootsResult:
    """Rightmost roots with enough of them that the certified cut lies left of the axis.

    The requested count doubles until the cut is negative: then every root with Re s >= 0
    is in the result (when it is certified).
    """
    count = 4
    while True:
        r = rightmost_roots(system, tau, count, **kw)
        if r.cut < 0 or r.roots.size < count or count >= 256:
            return r
        count *= 2
