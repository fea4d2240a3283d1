"""The steady-state tracking error of a sine reference, exact from the closed loop's frequency
response: per state, its RMS and peak over the twin's window, smooth in the gain with an analytic
gradient, so that a tracking bound can be imposed inside the gradient-based searches.

(About 550 lines, above the project's usual 400: the error model, its window measures, its
gradient and the re-check on the twin that tightens a bound share one derivation, kept with it.)

The error and its forcing
    With the reference ``X_d(t) = Re(Xh e^{i w t})`` and the feed-forward ``u_d = Re(Uh e^{i w t})``
    of :func:`design.twin.feedforward.feedforward_plan` (model-inverting where the reference is a
    trajectory of the plant, zero otherwise), the error ``e = X_d - X`` of the loop obeys

        e' = A0 e + sum_m A_m e(t - tau_m) + f(t),   f = X_d' - A X_d - B u_d,

    the closed loop's delay equation (``A0, A_m`` of :meth:`ctcr.system.DelaySystem.from_feedback`)
    driven by what the feed-forward leaves unexplained: ``F = (i w I - A) Xh - B Uh``. Its
    steady state is the sine ``Re(E e^{i w t})`` with ``Delta(i w) E = F``,
    ``Delta(s) = s I - A0 - sum_m A_m e^{-s tau_m}`` (``loop = "continuous"``). Where there is no
    feed-forward, ``E = Xh - G_cl(i w) Xh``; where the feed-forward inverts the model exactly,
    ``F = 0`` and the delay equation tracks without error.

The loop that runs (``loop = "sampled"``, the default on the linear twin)
    The linear twin (:mod:`design.twin.linear`) holds the input over each sample and reads the
    error at the samples, with whole-sample delays ``n_m``. Its error samples obey
    ``e_{k+1} = Ad e_k - sum_d Bd G_d e_{k-d} + r_k`` exactly, ``r_k`` the part of the reference's
    step the held feed-forward (taken at mid-sample) does not explain, so the steady state is
    ``e_k = Re(E z^k)``, ``z = e^{i w Ts}``, with

        (z I - Ad + sum_d Bd G_d z^{-d}) E = (z I - Ad) Xh - Bd Uh e^{i w Ts / 2}.

    This is the twin's own error at its samples, with nothing neglected but the transient (and
    the sensors' noise and quantisation, which the reference does not drive). The continuous
    loop differs from it by the hold: about half a sample of extra delay on every line, a
    relative change of order ``w Ts / 2`` in ``Delta(i w)``, and the mid-sample feed-forward's
    residual ``O((w Ts)^2)`` that ``F = 0`` neglects.

The measures, as the twin takes them
    The twin's tracking metrics (:func:`design.twin.metrics.tracking_metrics`) are the RMS and
    the peak of the sampled error over ``t >= min(transient, duration / 2)``. For
    ``e_k = sum_w Re(E_w z_w^k)`` the mean square over those samples is exact in closed form,

        ms = 1/2 sum_{w, v} Re(E_w E_v S(z_w z_v) + E_w conj(E_v) S(z_w / z_v)),

    ``S(q)`` the mean of ``q^k`` over the window's samples (``S(1) = 1``: over whole periods of a
    single sine, ``ms = |E|^2 / 2``). The peak is taken as the amplitude bound ``sum_w |E_w|``:
    the steady state's largest value over a window of half a period or more, to within the
    sampling (a relative ``(w Ts)^2 / 8``). Neither holds the transient; the twin's window starts
    after ``transient`` seconds, when the start-up has decayed by ``exp(Re s_dom transient)``,
    and what remains of it is the gap the searches' re-check on the twin measures
    (:func:`twin_gap`).

Gradient
    ``Delta`` (or its sampled counterpart ``M``) is affine in the gain's free entries, so with
    ``dM`` its derivative in one entry, ``dE = -M^{-1} dM E`` (``d M^{-1} = -M^{-1} dM M^{-1}``)
    and the measures' derivatives follow by the chain rule from the formulas above.

The cart-pendulum runs on a nonlinear twin whose feed-forward (eq. (7)) inverts the linear model
exactly: its frequency-response error is zero and the twin's error comes from what the linear
loop lacks (Coulomb friction, the encoders' quantisation, the velocity filter), so a tracking
bound there cannot be imposed this way and stays a check on the twin (:func:`imposable`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from design.twin import realise_delays, twin_of
from design.twin.feedforward import feedforward_plan
from design.twin.linear import gain_terms, zoh
from design.twin.linear_settings import linear_settings_from_problem

__all__ = [
    "LOOPS",
    "RECHECK_TOL",
    "TrackingModel",
    "MAX_RECHECKS",
    "frequency_filter",
    "imposable",
    "imposed_bounds",
    "mark_imposed",
    "recheck",
    "TrackingSetup",
    "tracking_model",
    "tracking_options",
    "tracking_setup",
    "twin_gap",
]

#: The loops the error is computed for (module docstring).
LOOPS = ("sampled", "continuous")

#: How closely the frequency response and the twin are expected to agree (relative). On the
#: linear twin without noise the sampled formula is the twin's steady state exactly; what it
#: leaves out is the start-up transient inside the twin's window, of relative size about
#: ``exp(Re s_dom transient)`` where the window opens (1e-3 for a design that has decayed by
#: seven time constants), less in the RMS over the window; the continuous loop adds the hold's
#: half sample, a relative ``w Ts / 2`` (0.2 % at 1 Hz and 1 kHz). A re-check within it is the
#: expected gap; beyond it the round record says so.
RECHECK_TOL = 0.02

#: The bound the descent sees is the bound less this (relative), and after a re-check the
#: bound tightened by the twin's ratio and this much more. On the test plant of
#: tests/test_tracking_constraint.py (window opening 5 s after the start, designs with
#: Re s_dom ~ -0.9 1/s) the transient's share measured 3e-4 of the RMS of x2, 1.4e-3 of that of
#: x1 and 2.7e-3 of the peak of x2, and changed by ~1e-5 between the close gains of two rounds:
#: a share below the margin costs no re-check, one above it one re-check round.
TIGHTEN_MARGIN = 1e-3

#: A twin measure more than this many times the frequency-response value is not the reference's
#: response (noise, quantisation or a nonlinearity dominate it): tightening the bound by the ratio
#: would chase what the gain cannot shape, so the re-check stops there and says so.
EXPLAINED_RATIO = 2.0


def imposable(problem) -> str:
    """ "" when a tracking bound of ``problem`` can be imposed by the frequency response, else
    the one-line reason it cannot (module docstring)."""
    if getattr(problem, "form", None) != "feedback":
        return "a raw delay system has no reference to track"
    if twin_of(problem) == "cart_pendulum":
        return (
            "the cart-pendulum's feed-forward (eq. (7)) inverts the linear model exactly: its "
            "tracking error is friction, quantisation and the velocity filter, checked on the twin"
        )
    if not linear_settings_from_problem(problem)[3].targets:
        return "the problem has no reference (simulation.reference)"
    return ""


def imposed_bounds(constraints: dict) -> dict:
    """``{(measure, state): bound}`` of the tracking bounds in ``constraints`` (the design's
    ``[design.constraints]``), ``measure`` ``"rms"`` or ``"peak"``."""
    out = {}
    for key, what in (("tracking_rms", "rms"), ("tracking_peak", "peak")):
        for name, b in (constraints.get(key) or {}).items():
            out[(what, name)] = float(b)
    return out


def _window_samples(duration: float, transient: float, ts: float) -> np.ndarray:
    """The sample indices the twin's tracking metrics average over (as the twin selects them)."""
    N = round(duration / ts)
    t = np.arange(N + 1) * ts
    return np.nonzero(t >= min(transient, 0.5 * duration))[0]


def _mean_power(q: complex, ks: np.ndarray) -> complex:
    """Mean of ``q**k`` over the consecutive indices ``ks`` (geometric sum, exact)."""
    k0, cnt = int(ks[0]), len(ks)
    if abs(q - 1.0) < 1e-12:
        return complex(q**k0)
    return complex(q**k0 * (1.0 - q**cnt) / ((1.0 - q) * cnt))


@dataclass(frozen=True)
class TrackingModel:
    """The steady-state tracking error of one problem at one delay point, affine in the gain's
    free entries around ``k0`` (module docstring).

    ``M0[w]`` is the loop's matrix at ``k0`` for the reference's ``w``-th frequency
    (``Delta(i w)`` or ``z I - Ad + sum_d Bd G_d z^{-d}``), ``dM[w][e]`` its derivative in the
    ``e``-th free entry, ``F[w]`` the forcing; ``P``, ``Q`` the window's means ``S(z_w z_v)`` and
    ``S(z_w / z_v)``.
    """

    loop: str
    names: tuple
    entries: tuple
    k0: np.ndarray
    omegas: np.ndarray
    M0: np.ndarray  # (W, n, n) complex
    dM: np.ndarray  # (W, d, n, n) complex
    F: np.ndarray  # (W, n) complex
    P: np.ndarray  # (W, W) complex
    Q: np.ndarray  # (W, W) complex
    window: tuple  # (t_from, t_to) s
    feedforward: str

    def index(self, name: str) -> int:
        return self.names.index(name)

    def matrices(self, k=None) -> np.ndarray:
        """The loop's matrices at the free entries ``k`` (default ``k0``)."""
        if k is None or not len(self.entries):
            return self.M0
        dk = np.asarray(k, float) - self.k0
        return self.M0 + np.einsum("e,wenm->wnm", dk, self.dM)

    def phasors(self, k=None) -> np.ndarray:
        """``E[w]``: the steady-state error phasor per frequency (W, n)."""
        M = self.matrices(k)
        return np.stack([np.linalg.solve(M[w], self.F[w]) for w in range(len(self.omegas))])

    def mean_square(self, E: np.ndarray) -> np.ndarray:
        """Per state, the mean square over the window of ``sum_w Re(E_w z_w^k)`` (exact)."""
        a = np.einsum("wv,wi,vi->i", self.P, E, E)
        b = np.einsum("wv,wi,vi->i", self.Q, E, E.conj())
        return 0.5 * (a.real + b.real)

    def measures(self, k=None) -> dict:
        """``{"rms": {state: value}, "peak": {state: value}}`` at the free entries ``k``."""
        E = self.phasors(k)
        ms = np.maximum(self.mean_square(E), 0.0)
        pk = np.abs(E).sum(axis=0)
        return {
            "rms": {n: float(math.sqrt(ms[i])) for i, n in enumerate(self.names)},
            "peak": {n: float(pk[i]) for i, n in enumerate(self.names)},
        }

    def value(self, what: str, name: str, k=None) -> float:
        """One measure (``"rms"`` or ``"peak"``) of state ``name``."""
        return self.measures(k)[what][name]

    def gradient(self, what: str, name: str, k=None) -> np.ndarray:
        """The derivative of one measure in the free entries (``dE = -M^{-1} dM E``)."""
        i = self.index(name)
        M = self.matrices(k)
        W, d = len(self.omegas), len(self.entries)
        E = np.stack([np.linalg.solve(M[w], self.F[w]) for w in range(W)])
        dE = np.empty((d, W), complex)  # the i-th component of dE_w per entry
        for w in range(W):
            Minv_rows = np.linalg.solve(M[w].T, np.eye(M.shape[1])[i])  # row i of M^-1
            for e in range(d):
                dE[e, w] = -Minv_rows @ (self.dM[w, e] @ E[w])
        Ei = E[:, i]
        if what == "peak":
            mag = np.abs(Ei)
            safe = np.where(mag > 0, mag, 1.0)
            return np.array([float(np.sum((Ei.conj() * dE[e]).real / safe)) for e in range(d)])
        dms = np.empty(d)
        for e in range(d):
            a = self.P * (np.outer(dE[e], Ei) + np.outer(Ei, dE[e]))
            b = self.Q * (np.outer(dE[e], Ei.conj()) + np.outer(Ei, dE[e].conj()))
            dms[e] = 0.5 * float(a.sum().real + b.sum().real)
        ms = float(self.mean_square(E)[i])
        return dms / (2.0 * math.sqrt(ms)) if ms > 0 else np.zeros(d)


@dataclass(frozen=True)
class TrackingSetup:
    """What the tracking error at one delay point depends on besides the gain: the loop's matrix
    is affine in every entry of K, ``M_w(K) = M_w(0) + sum_ij K_ij U_w,ij``, so it is built once
    per point and :meth:`model` gives the :class:`TrackingModel` of any gain."""

    loop: str
    names: tuple
    omegas: np.ndarray
    M_zero: np.ndarray  # (W, n, n) complex: the loop's matrix with K = 0
    units: np.ndarray  # (W, p, n, n, n) complex: its derivative in K_ij
    F: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    window: tuple
    feedforward: str

    def model(self, K, entries=()) -> TrackingModel:
        """The :class:`TrackingModel` of gain ``K``, affine in its free ``entries``."""
        K = np.asarray(K, float)
        entries = tuple(tuple(int(x) for x in e) for e in entries)
        M0 = self.M_zero + np.einsum("ij,wijnm->wnm", K, self.units)
        dM = np.stack([self.units[:, i, j] for i, j in entries], axis=1) if entries else None
        W, n = self.F.shape
        return TrackingModel(
            loop=self.loop,
            names=self.names,
            entries=entries,
            k0=np.array([K[i, j] for i, j in entries], float),
            omegas=self.omegas,
            M0=M0,
            dM=np.zeros((W, 0, n, n), complex) if dM is None else dM,
            F=self.F,
            P=self.P,
            Q=self.Q,
            window=self.window,
            feedforward=self.feedforward,
        )


def tracking_setup(problem, tau, duration: float, loop: str | None = None) -> TrackingSetup:
    """The :class:`TrackingSetup` of ``problem`` at the delays ``tau`` over the twin's window of
    a run of ``duration`` s.

    ``loop`` is ``"sampled"`` (the linear twin's loop, the default) or ``"continuous"`` (the
    delay equation at ``tau``). A problem whose bound cannot be imposed this way
    (:func:`imposable`) raises ValueError with the reason.
    """
    why = imposable(problem)
    if why:
        raise ValueError(why)
    loop = loop or "sampled"
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {', '.join(LOOPS)}, not {loop!r}")
    settings, _, _, ref = linear_settings_from_problem(problem)
    A, B = np.asarray(problem.plant_A, float), np.asarray(problem.plant_B, float)
    n, p = B.shape
    names = tuple(problem.state_names)
    ff = feedforward_plan(A, B, names, ref)
    if problem.inherent is not None:
        # a point shorter than a line's own delay runs on the twin as that line's own delay
        # (as design.grading.grader.grade runs it)
        own = tuple(min(a, float(b)) for a, b in zip(problem.inherent, tau))
        if own != tuple(problem.inherent):
            problem = replace(problem, inherent=own)
    delays = realise_delays(problem, tau)
    ts = delays.sample_period
    omegas = np.array(ff.omegas, float)
    W = len(omegas)
    units = np.zeros((W, p, n, n, n), complex)
    M_zero, F = [], []
    if loop == "sampled":
        Ad, Bd = zoh(A, B, ts)
        for q, (w, xh, uh) in enumerate(zip(ff.omegas, ff.Xh, ff.Uh)):
            z = complex(np.exp(1j * w * ts))
            M_zero.append(z * np.eye(n) - Ad)
            F.append((z * np.eye(n) - Ad) @ xh - Bd @ uh * np.exp(0.5j * w * ts))
        for i in range(p):
            for j in range(n):
                U = np.zeros((p, n))
                U[i, j] = 1.0
                for G, d in gain_terms(problem.with_gain(U, 1.0), delays):
                    for q, w in enumerate(ff.omegas):
                        units[q, i, j] += Bd @ G * np.exp(-1j * w * ts * d)
    else:
        tau_arr = np.asarray(delays.requested, float)
        zero = problem.with_gain(np.zeros((p, n)), 1.0).system
        for w, xh, uh in zip(ff.omegas, ff.Xh, ff.Uh):
            M_zero.append(zero.delta(1j * w, tau_arr))
            F.append((1j * w * np.eye(n) - A) @ xh - B @ uh)
        for i in range(p):
            for j in range(n):
                U = np.zeros((p, n))
                U[i, j] = 1.0
                su = problem.with_gain(U, 1.0).system
                for q, w in enumerate(ff.omegas):
                    units[q, i, j] = su.delta(1j * w, tau_arr) - M_zero[q]
    ks = _window_samples(duration, settings.transient, ts)
    zs = np.exp(1j * omegas * ts)
    P = np.array([[_mean_power(zs[a] * zs[b], ks) for b in range(W)] for a in range(W)])
    Q = np.array([[_mean_power(zs[a] / zs[b], ks) for b in range(W)] for a in range(W)])
    return TrackingSetup(
        loop=loop,
        names=names,
        omegas=omegas,
        M_zero=np.array(M_zero, complex).reshape(W, n, n),
        units=units,
        F=np.array(F, complex).reshape(W, n),
        P=P,
        Q=Q,
        window=(float(ks[0] * ts), float(round(duration / ts) * ts)),
        feedforward=ff.mode,
    )


def tracking_model(problem, K, tau, duration: float, entries=(), loop: str | None = None):
    """The :class:`TrackingModel` of gain ``K`` at the delays ``tau`` over the twin's window of a
    run of ``duration`` s, affine in the free ``entries`` of K (:func:`tracking_setup`, whose
    ``loop`` and errors it shares)."""
    return tracking_setup(problem, tau, duration, loop).model(K, entries)


def twin_gap(predicted: dict, measured: dict, bounds: dict) -> dict:
    """The re-check of the imposed ``bounds`` (``{(measure, state): bound}``) against the twin.

    ``predicted`` and ``measured`` are ``{"rms": {state: value}, "peak": {...}}`` (the
    frequency response's and the twin's). Returns ``{"ratios": {"rms.x": twin / bound, ...},
    "agreement": {"rms.x": twin / frequency response - 1, ...}, "beyond_tolerance": [...],
    "violated": [...], "unexplained": [...]}``: violated where the twin exceeds the bound (the
    grade's own test), beyond tolerance where the two disagree by more than
    :data:`RECHECK_TOL`, unexplained where the twin's value is more than
    :data:`EXPLAINED_RATIO` times the frequency response's (not the reference's response).
    """
    ratios, agree, beyond, violated, unexplained = {}, {}, [], [], []
    for (what, name), b in bounds.items():
        key = f"{what}.{name}"
        tw = (measured.get(what) or {}).get(name)
        fr = (predicted.get(what) or {}).get(name)
        if tw is None:
            violated.append(key)
            unexplained.append(key)
            continue
        ratios[key] = tw / b
        if fr is not None and fr > 0:
            agree[key] = tw / fr - 1.0
            if abs(agree[key]) > RECHECK_TOL:
                beyond.append(key)
        if tw > b:
            violated.append(key)
            if fr is None or tw > EXPLAINED_RATIO * max(fr, 1e-300):
                unexplained.append(key)
    return {
        "ratios": ratios,
        "agreement": agree,
        "beyond_tolerance": beyond,
        "violated": violated,
        "unexplained": unexplained,
    }


#: Re-solves after the first solve when the twin disagrees (the brief's "a few rounds").
MAX_RECHECKS = 3


def tracking_options(problem, constraints: dict, duration: float, loop: str = "sampled"):
    """``(options, reason)``: the tracking bounds of ``constraints`` as the descents take them
    (``{"bounds": {"rms.x": b, ...}, "duration": s, "loop": loop}``; None when there are none
    or they cannot be imposed), and the one-line reason when they cannot ("" otherwise)."""
    bounds = imposed_bounds(constraints)
    if not bounds:
        return None, ""
    why = imposable(problem)
    if why:
        return None, why
    opts = {
        "bounds": {f"{w}.{n}": b for (w, n), b in bounds.items()},
        "duration": float(duration),
        "loop": loop,
    }
    return opts, ""


def recheck(options: dict, solve, measure, max_rechecks: int = MAX_RECHECKS):
    """Impose the tracking bounds of ``options``, re-check on the twin, tighten and re-solve.

    ``solve(options)`` returns ``(result, predicted)`` (the search's result under those bounds
    and, per delay point, the frequency-response measures at its gain); ``measure(result)``
    returns ``(graded, measured)`` (whatever the search keeps of the twin's grading and, per
    point, the twin's ``{"rms": ..., "peak": ...}`` or None). Where the twin exceeds a bound and
    the excess is the reference's response (within :data:`EXPLAINED_RATIO` of the frequency
    response), the bound the descent sees is scaled by ``(1 - TIGHTEN_MARGIN) bound / twin``
    and the search re-solved, at most ``max_rechecks`` times; each round records the twin's
    agreement with the frequency response against :data:`RECHECK_TOL`.

    Returns ``(result, graded, rounds)``, ``rounds`` one plain-data record per solve: the
    bounds imposed, the frequency response's and the twin's measures, the ratios twin / bound,
    and why the rounds stopped.
    """
    target = {tuple(k.split(".", 1)): float(b) for k, b in options["bounds"].items()}
    # the first solve already leaves the margin the transient is expected to take
    imposed = {k: b * (1.0 - TIGHTEN_MARGIN) for k, b in options["bounds"].items()}
    rounds = []
    for rnd in range(max_rechecks + 1):
        result, predicted = solve(options | {"bounds": dict(imposed)})
        graded, measured = measure(result)
        worst: dict = {}
        gaps = [twin_gap(pr or {}, ms or {}, target) for pr, ms in zip(predicted, measured)]
        for gap in gaps:
            for key, r in gap["ratios"].items():
                worst[key] = max(worst.get(key, 0.0), r)
        violated = sorted({k for g in gaps for k in g["violated"]})
        unexplained = sorted({k for g in gaps for k in g["unexplained"]})
        unmet = sorted(
            {
                f"{w}.{n}"
                for pr in predicted
                for (w, n) in target
                if (pr or {}).get(w, {}).get(n, np.inf) > imposed[f"{w}.{n}"] * (1 + 1e-6)
            }
        )
        rec = {
            "round": rnd,
            "imposed": dict(imposed),
            "frequency_response": [_pick(pr, target) for pr in predicted],
            "twin": [_pick(ms, target) for ms in measured],
            "twin_over_bound": worst,
            "twin_over_frequency_response_minus_1": [g["agreement"] for g in gaps],
            "beyond_tolerance": sorted({k for g in gaps for k in g["beyond_tolerance"]}),
            "tolerance": RECHECK_TOL,
            "violated": violated,
        }
        rounds.append(rec)
        if not violated:
            rec["stop"] = "the twin meets every bound"
            break
        if unmet:
            rec["stop"] = (
                "the descents found no gain whose frequency-response error meets "
                + ", ".join(unmet)
                + " (within the gain's bounds, from these starts)"
            )
            break
        if unexplained:
            rec["stop"] = (
                "the twin's error on " + ", ".join(unexplained) + " is not the reference's "
                "steady-state response (noise, quantisation or the transient dominate it): "
                "tightening the frequency-response bound cannot meet it"
            )
            break
        if rnd == max_rechecks:
            rec["stop"] = f"still violated after {max_rechecks} re-solves"
            break
        for key in violated:
            if worst.get(key):
                imposed[key] = imposed[key] / worst[key] * (1.0 - TIGHTEN_MARGIN)
        rec["stop"] = "tightened by the twin's ratio and re-solved"
    return result, graded, rounds


def _pick(measures, target) -> dict | None:
    """The bounded entries of ``measures`` as ``{"rms.x": value}``."""
    if measures is None:
        return None
    return {f"{w}.{n}": (measures.get(w) or {}).get(n) for (w, n) in target}


def mark_imposed(candidate, options: dict | None, reason: str = ""):
    """``candidate`` with its tracking constraint records saying how each bound was treated:
    ``imposed`` True (in the search, from the frequency response, re-checked on the twin) or
    False with ``reason``."""
    keys = set()
    if options is not None:
        keys = {"tracking_" + k for k in options["bounds"]}
    recs = []
    for c in candidate.constraints:
        if c["name"].startswith("tracking_"):
            c = dict(c, imposed=c["name"] in keys)
            if not c["imposed"] and reason:
                c["not_imposed_because"] = reason
        recs.append(c)
    return replace(candidate, constraints=recs)


def frequency_filter(problem, tau, constraints: dict, duration: float) -> dict | None:
    """The filter before the twin: the tracking entry of a candidate's performance when its
    frequency-response error at the delays ``tau`` already exceeds a tracking bound of
    ``constraints`` by more than :data:`RECHECK_TOL` (the twin's error differs from it by the
    transient's share, less than that: the twin would miss the bound too), else None.

    The entry says why the twin was not run (``status`` ``"filtered"``, ``verdict``) and holds
    the frequency response's measures; it has no ``rms`` or ``peak`` of the twin, so the
    constraint records of those bounds have no value and the candidate is infeasible.
    """
    bounds = imposed_bounds(constraints)
    if not bounds or imposable(problem):
        return None
    try:
        got = tracking_model(problem, problem.K, tau, duration).measures()
    except np.linalg.LinAlgError:  # a loop root on the reference's frequency: let the twin say
        return None
    over = [
        f"{w}.{n} = {got[w][n]:.4g} > {b:.4g}"
        for (w, n), b in bounds.items()
        if got[w][n] > b * (1.0 + RECHECK_TOL)
    ]
    if not over:
        return None
    return {
        "status": "filtered",
        "verdict": "not run on the twin: the steady-state error from the loop's frequency "
        "response already exceeds the bound (" + "; ".join(over) + ")",
        "frequency_response": {w: {n: got[w][n] for (ww, n) in bounds if ww == w} for w in got},
    }
