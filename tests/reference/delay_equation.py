"""Linear continuous-time simulation of the delayed error dynamics: an independent check of the
twin.

    e'(t) = A0 e(t) + sum_k A_k e(t - tau_k) + f(t),    e(t) = phi(t) for t <= 0

(seed paper eq. (10) with the sign of docs/theory.md, section 2: A_k = -B K_k), solved by the
method of steps. The time axis is cut into segments no longer than the smallest positive delay, so
every delayed argument ``t - tau_k`` of a segment falls into the history or into segments already
solved; each segment is integrated by ``scipy.integrate.solve_ivp`` (DOP853, tight tolerances)
with dense output, and the dense outputs are kept as the history (a continuous extension of
eighth order, so the delayed terms are as accurate as the solution itself).

Segment ends also sit on the breakpoints where the solution loses smoothness: the initial jump of
e' at t = 0 (a constant initial function has e'(0-) = 0 but e'(0+) = A0 e0 + sum A_k e0) and the
jumps of the forcing reappear at ``t + j1 tau_1 + ... `` (each passage through a delay raises the
order of the discontinuity by one, so sums of up to ``breakpoint_order`` delays are enough for an
eighth-order method). This is how the well-kept DDE codes (MATLAB's dde23, Shampine & Thompson
2001) track discontinuities; no DDE solver is added as a dependency.

References
----------
L. F. Shampine, S. Thompson, "Solving DDEs in MATLAB", Appl. Numer. Math. 37, 2001 (method of
steps with dense history and discontinuity tracking).
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ctcr.errors import InputError
from ctcr.system import DelaySystem, check_delays

__all__ = ["DelayedResponse", "simulate_delay_system", "pulse_forcing"]


@dataclass(frozen=True)
class DelayedResponse:
    """The solution on ``t``: ``e`` of shape (len(t), n); ``segments`` integrated, RHS calls."""

    t: np.ndarray
    e: np.ndarray
    tau: tuple
    segments: int
    nfev: int
    rtol: float
    atol: float


def pulse_forcing(vector, t_start: float, width: float):
    """A rectangular forcing ``f(t) = vector`` on ``[t_start, t_start + width)``, and its breaks.

    Returns ``(f, breaks)`` for :func:`simulate_delay_system`.
    """
    vec = np.asarray(vector, dtype=float).reshape(-1)
    zero = np.zeros_like(vec)
    t1 = float(t_start) + float(width)

    def f(t):
        return vec if t_start <= t < t1 else zero

    return f, (float(t_start), t1)


def simulate_delay_system(
    system: DelaySystem,
    tau,
    t_end: float,
    *,
    history=None,
    forcing=None,
    forcing_breaks=(),
    t_eval=None,
    rtol: float = 1e-10,
    atol: float = 1e-13,
    breakpoint_order: int = 3,
) -> DelayedResponse:
    """Solve ``e' = A0 e + sum A_k e(t - tau_k) + f(t)`` on ``[0, t_end]`` by the method of steps.

    Parameters
    ----------
    system : DelaySystem
    tau : sequence of float
        The delays (s), non-negative; zero delays are folded into A0.
    t_end : float
        End time (s), positive.
    history : array of n or callable, optional
        The initial function phi on t <= 0: a constant vector (default zeros) or ``phi(t)``.
    forcing : callable, optional
        ``f(t) -> array of n``, smooth between the times listed in ``forcing_breaks``.
    t_eval : array, optional
        Output times in [0, t_end] (default 1 ms steps).
    rtol, atol : float
        Tolerances of each segment's DOP853 integration; atol is scaled by the largest of
        |history|, the forcing's peak and 1e-300 (the problem is linear, so this makes the
        tolerance relative to the solution's size).
    breakpoint_order : int
        Largest number of delays summed when propagating discontinuities.

    Returns
    -------
    DelayedResponse
    """
    if not isinstance(system, DelaySystem):
        raise InputError("system", system, "must be a DelaySystem")
    tau = check_delays(tau, system.m)
    if not (isinstance(t_end, (int, float)) and np.isfinite(t_end) and t_end > 0):
        raise InputError("t_end", t_end, "must be a positive finite number")
    n = system.n
    A0 = np.array(system.A0)
    mats, delays = [], []
    for Ak, tk in zip(system.A, tau):
        if tk == 0.0:
            A0 = A0 + Ak
        else:
            mats.append(np.array(Ak))
            delays.append(float(tk))
    if callable(history):
        phi = history
        scale = float(np.max(np.abs(np.asarray(phi(0.0), dtype=float))))
    else:
        h0 = np.zeros(n) if history is None else np.asarray(history, dtype=float).reshape(-1)
        if h0.size != n or not np.all(np.isfinite(h0)):
            raise InputError("history", history, f"must be {n} finite numbers or a function")
        phi = lambda t, h0=h0: h0
        scale = float(np.max(np.abs(h0))) if h0.size else 0.0
    f = forcing if forcing is not None else (lambda t, z=np.zeros(n): z)
    if forcing is not None:
        probe = [float(np.max(np.abs(f(b)))) for b in forcing_breaks] or [0.0]
        scale = max(scale, max(probe))
    atol_abs = atol * max(scale, 1e-300)
    if t_eval is None:
        t_eval = np.linspace(0.0, t_end, int(round(t_end / 1e-3)) + 1)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.size and (t_eval.min() < 0 or t_eval.max() > t_end * (1 + 1e-12)):
        raise InputError("t_eval", t_eval, f"must lie in [0, {t_end:g}]")

    # breakpoints: 0 and the forcing's jumps, propagated through sums of up to `order` delays
    roots = [0.0] + [float(b) for b in forcing_breaks if 0.0 <= b <= t_end]
    shifts = {0.0}
    for r in range(1, breakpoint_order + 1):
        for combo in itertools.combinations_with_replacement(delays, r):
            shifts.add(float(sum(combo)))
    bps = sorted({b + s for b in roots for s in shifts if b + s < t_end} | {float(t_end)})
    hmax = min(delays) if delays else t_end
    edges = [bps[0]]
    for b in bps[1:]:
        a = edges[-1]
        if b - a <= 1e-12:
            continue
        k = int(np.ceil((b - a) / hmax - 1e-12))
        edges.extend(a + (b - a) * np.arange(1, k + 1) / k)
    starts: list[float] = []
    sols: list = []

    def past(s):
        if s <= 0.0:
            return phi(s)
        i = bisect.bisect_right(starts, s) - 1
        return sols[i](s)

    window = [0.0, 0.0]  # the segment being solved: the forcing is read strictly inside it

    def rhs(t, y):
        d = A0 @ y + f(min(max(t, window[0]), window[1]))
        for Ak, tk in zip(mats, delays):
            d = d + Ak @ past(t - tk)
        return d

    y = np.asarray(phi(0.0), dtype=float).reshape(n).copy()
    out = np.empty((t_eval.size, n))
    nfev = 0
    for a, b in zip(edges[:-1], edges[1:]):
        # a jump of the forcing at a segment end must not leak into it (RK stages touch both ends)
        delta = 1e-9 * (b - a)
        window[0], window[1] = a + delta, b - delta
        sol = solve_ivp(
            rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol_abs, dense_output=True
        )
        if sol.status != 0:
            raise RuntimeError(f"segment [{a:g}, {b:g}] failed: {sol.message}")
        nfev += sol.nfev
        starts.append(a)
        sols.append(sol.sol)
        y = sol.y[:, -1]
        sel = (t_eval >= a) & (t_eval <= b)
        if sel.any():
            out[sel] = sol.sol(t_eval[sel]).T
    return DelayedResponse(
        t=t_eval,
        e=out,
        tau=tuple(float(t) for t in tau),
        segments=len(sols),
        nfev=nfev,
        rtol=rtol,
        atol=atol_abs,
    )
