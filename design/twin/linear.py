"""The sampled-data linear twin of any feedback-form plant.

Plant
    ``X' = A X + B (u + d)`` with the zero-order hold on the sample grid ``t_k = k Ts``, discretised
    exactly: ``X_{k+1} = Ad X_k + Bd (u_k + d_k)`` with
    ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] Ts)``
    (Van Loan 1978; the same as ``scipy.signal.cont2discrete(..., method="zoh")``). ``d`` is the
    input disturbance (an impulse on a named input), unknown to the controller.

Controller (as a sampled-data rig runs it)
    At ``t_k`` every state is measured: ``Y_k = q(X_k + v_k)`` with seeded Gaussian noise ``v``
    and the per-state quantiser ``q`` (rounding to a multiple of the resolution), the error
    ``e_k = X_d(t_k) - Y_k`` is pushed into a buffer, and over ``[t_k, t_k+1)`` the input is held at

        u_k = u_d(t_k + Ts/2) + sum_lines G_line e_{k - n_line}              (eqs. (9), (10))

    with ``n_line = round(tau_line / Ts)`` the total delay of the line in samples (inherent loop
    delay plus hold buffer, :func:`design.twin.delays.realise_delays`). A measurement line ``k``
    delays the measured states ``lines[k]``: ``G_line = K S_k`` (the columns of K); an actuation
    line delays the inputs ``lines[k]``: ``G_line = R_k K`` (the rows of K); lines on no delay
    have ``n = 0``. Before the first sample the buffers hold ``e_0`` (the constant initial
    function of the delay equation). Compared with the delay equation
    ``e' = A0 e + sum A_k e(t - tau_k)`` of :class:`ctcr.system.DelaySystem` the hold adds on
    average half a sample to every line, so its decay rates agree up to ``O(Ts |s|)`` at the
    realised grid delays.

Feed-forward (eq. (7) generalised; :mod:`.feedforward`)
    A reference ``X_d,i = a_i sin(w_i t)`` fixes the referenced states; the other states and the
    feed-forward input follow from the model at each frequency ``w``: phasors ``Xh, Uh`` with
    ``(i w I - A) Xh = B Uh``, solved by least squares for the free states and ``Uh``. A zero
    residual (relative ``1e-8``: a consistent system solved by a backward-stable least-squares
    leaves ``~1e-16 cond``, an inconsistent one O(1)) makes ``X_d`` a trajectory of the plant and
    ``u_d`` its model inverse; for the cart-pendulum this is exactly eq. (7). Otherwise the
    reference is not a trajectory of the plant: the twin tracks by feedback only (``u_d = 0``),
    with the derivatives of referenced states that the kinematic rows of A demand
    (``x_i' = x_j`` when row i of A is e_j and row i of B is zero) and zero elsewhere, and says so.
    ``u_d`` is evaluated at mid-sample, which halves the hold's error on a held sine.

Divergence
    The run stops as ``"diverged"`` once an error leaves its limit (``simulation.limits`` or
    ``1e6`` times the run's scale: the largest reference, initial state or impulse-driven input
    step), or a state stops being finite; checked every 128 samples, so the run may go a little
    past the limit.

References
----------
C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978.
K. J. Astrom, B. Wittenmark, "Computer-Controlled Systems", 3rd ed., Prentice Hall, 1997, ch. 2.
The seed paper: eqs. (7), (9), (10), (14), (15) and section V.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ctcr.errors import InputError
from ctcr.system import check_number as _num

from design.twin.delays import DelayRealisation, realise_delays
from design.twin.feedforward import FeedForward, feedforward_plan
from design.twin.metrics import RunStatus
from design.twin.linear_metrics import impulse_metrics, tracking_metrics
from design.twin.linear_settings import (
    LinearTwinSettings,
    SineReference,
    as_array,
    linear_settings_from_problem,
    make_impulse,
)
from design.twin.simulation import Simulation, frozen, scenario_runs

__all__ = [
    "DEFAULT_DURATION",
    "FeedForward",
    "default_duration",
    "feedforward_plan",
    "gain_terms",
    "simulate_linear",
    "zoh",
]

STATUS_COMPLETED = RunStatus.COMPLETED
STATUS_DIVERGED = RunStatus.DIVERGED
_LIMIT_FACTOR = 1e6
_CHECK_EVERY = 128


def zoh(A, B, Ts: float):
    """``(Ad, Bd)``: the exact zero-order-hold discretisation (Van Loan's block exponential)."""
    n, p = B.shape
    M = np.zeros((n + p, n + p))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n:]


def gain_terms(problem, delays: DelayRealisation):
    """``[(G, n)]``: the gain acting on the error ``n`` samples old, one per distinct delay."""
    K = np.asarray(problem.K, dtype=float)
    p, n = K.shape
    by_delay = {}
    size = n if problem.line_kind == "measurement" else p
    assigned = np.zeros(size, dtype=int)
    for k, group in enumerate(problem.lines):
        for i in group:
            assigned[i] = delays.samples[k]
    for d in sorted(set(assigned.tolist())):
        sel = np.diag((assigned == d).astype(float))
        by_delay[d] = K @ sel if problem.line_kind == "measurement" else sel @ K
    return [(G, d) for d, G in by_delay.items() if np.any(G)]


@dataclass(frozen=True)
class _Run:
    status: RunStatus
    verdict: str
    diverged_at: float | None
    state: np.ndarray
    measured: np.ndarray
    inputs: np.ndarray
    error: np.ndarray


def _run(Ad, Bd, terms, Xd, Ud, dist, x0, settings, names, lim, ts, unit="s") -> _Run:
    N = Xd.shape[0] - 1
    n = Ad.shape[0]
    W = (Ud[:N] + dist[:N]) @ Bd.T
    F = [(Bd @ G, d) for G, d in terms]
    rng = np.random.default_rng(settings.seed)
    sig = as_array(settings.noise, names, 0.0)
    noise = rng.standard_normal((N + 1, n)) * sig if np.any(sig) else None
    res = as_array(settings.quantisation, names, 0.0)
    qmask = res > 0
    qres = np.where(qmask, res, 1.0)
    X = np.empty((N + 1, n))
    E = np.empty((N + 1, n))
    x = np.array(x0, dtype=float)
    status, verdict, t_div, last = STATUS_COMPLETED, "completed without divergence", None, N
    for k in range(N + 1):
        X[k] = x
        y = x if noise is None else x + noise[k]
        if qmask.any():
            y = np.where(qmask, qres * np.round(y / qres), y)
        E[k] = Xd[k] - y
        if k % _CHECK_EVERY == 0 or k == N:
            blk = np.abs(Xd[max(0, k - _CHECK_EVERY) : k + 1] - X[max(0, k - _CHECK_EVERY) : k + 1])
            bad = ~np.isfinite(blk) | (blk > lim)
            if bad.any():
                r, c = np.argwhere(bad)[0]
                last = max(0, k - _CHECK_EVERY) + int(r)
                status, t_div = STATUS_DIVERGED, last * ts
                why = (
                    "a state is no longer finite"
                    if not np.isfinite(blk[r, c])
                    else f"|error of {names[c]}| = {blk[r, c]:.3g} exceeds the limit {lim[c]:.3g}"
                )
                verdict = f"diverged at t = {t_div:.4g} {unit}: {why}"
                break
        if k == N:
            break
        xn = Ad @ x + W[k]
        for Fm, d in F:
            xn += Fm @ E[k - d if k >= d else 0]
        x = xn
    X, E = X[: last + 1], E[: last + 1]
    U = Ud[: last + 1].copy()
    idx = np.arange(last + 1)
    for G, d in terms:
        U += E[np.maximum(idx - d, 0)] @ G.T
    return _Run(
        status,
        verdict,
        t_div,
        frozen(X),
        frozen(Xd[: last + 1] - E),
        frozen(U),
        frozen(Xd[: last + 1] - X),
    )


#: Simulated time (s) of a run when neither the caller nor ``[simulation] duration`` gives one.
DEFAULT_DURATION = 10.0


def default_duration(problem) -> float:
    """The simulated time (s) of a linear-twin run of ``problem`` when the caller gives none:
    its ``[simulation] duration``, else :data:`DEFAULT_DURATION`. ``simulate`` and the design's
    tracking runs both use it, so a tracking bound is checked on the run ``simulate`` makes."""
    fdur = linear_settings_from_problem(problem)[1]
    return fdur if fdur is not None else DEFAULT_DURATION


def simulate_linear(
    problem,
    tau,
    scenario: str = "tracking",
    duration: float | None = None,
    *,
    settings: LinearTwinSettings | None = None,
    impulse=None,
    reference: SineReference | None = None,
    initial=None,
    tau_field: str = "tau",
) -> Simulation:
    """Simulate the linear twin of a feedback-form ``problem`` at the total delays ``tau``
    (callers go through :func:`design.twin.simulate`, which documents the arguments and picks
    this twin for every feedback-form plant but the cart-pendulum).

    ``settings`` is a :class:`LinearTwinSettings`, ``impulse`` an :class:`InputImpulse` or a
    dict of input, amplitude, width and time, ``reference`` a :class:`SineReference`, each
    replacing the problem's ``[simulation]`` entry.

    Returns
    -------
    Simulation
        ``measured`` is what the controller saw, ``inputs`` u as held over each sample
        (feed-forward plus feedback, without the disturbance); tracking metrics of every state;
        for the impulse scenario ``response`` (error minus the error of the undisturbed run)
        and its metrics.
    """
    if getattr(problem, "form", None) != "feedback":
        raise InputError(
            "problem",
            getattr(problem, "title", problem),
            "the linear twin needs a feedback-form problem (plant, K, lines)",
        )
    if scenario not in ("tracking", "impulse"):
        raise InputError("scenario", scenario, "unknown scenario; known: tracking, impulse")
    fs, fdur, fimp, fref = linear_settings_from_problem(problem)
    settings = fs if settings is None else settings
    if not isinstance(settings, LinearTwinSettings):
        raise InputError("settings", settings, "must be a LinearTwinSettings")
    settings.check_names(problem.state_names)
    ref = fref if reference is None else reference
    if duration is None:
        duration = fdur if fdur is not None else DEFAULT_DURATION
    duration = _num(duration, "duration", positive=True)
    imp = None
    if scenario == "impulse":
        imp = make_impulse(
            impulse if impulse is not None else (fimp or {}), problem.input_names, "impulse"
        )
    elif impulse is not None:
        raise InputError("impulse", impulse, "the tracking scenario has no impulse")
    names, inames = tuple(problem.state_names), tuple(problem.input_names)
    delays = realise_delays(problem, tau, tau_field)
    ts = delays.sample_period
    A, B = np.asarray(problem.plant_A, float), np.asarray(problem.plant_B, float)
    n, p = B.shape
    Ad, Bd = zoh(A, B, ts)
    N = round(duration / ts)
    t = np.arange(N + 1) * ts
    ff = feedforward_plan(A, B, names, ref)
    Xd, _ = ff.evaluate(t, n, p)
    _, Ud = ff.evaluate(t + 0.5 * ts, n, p)
    if initial is None:
        x0 = Xd[0].copy() if settings.start == "reference" else np.zeros(n)
    else:
        x0 = np.asarray(initial, dtype=float).reshape(-1)
        if x0.size != n or not np.all(np.isfinite(x0)):
            raise InputError("initial", initial, f"must be {n} finite numbers")
    dist = np.zeros((N + 1, p))
    k0 = kw = 0
    scale = max(float(np.abs(Xd).max()), float(np.abs(x0).max()), 1e-300)
    if imp is not None:
        k0 = round(imp.time / ts)
        kw = max(1, round(imp.width / ts))
        j = inames.index(imp.input)
        dist[k0 : k0 + kw, j] = imp.amplitude
        # the pulse's effect on an integrator chain over the run: a generous size of the response
        drift = abs(imp.amplitude) * kw * ts * float(np.abs(B[:, j]).max()) * max(1.0, duration)
        scale = max(scale, drift)
    lim = np.array([settings.limits.get(nm, _LIMIT_FACTOR * scale) for nm in names])
    terms = gain_terms(problem, delays)

    def one(i):  # the run with the impulse i, or without (None)
        d = dist if i is not None else np.zeros_like(dist)
        return _run(Ad, Bd, terms, Xd, Ud, d, x0, settings, names, lim, ts, problem.units.time)

    base, run, status, verdict, t_div = scenario_runs(one, imp, duration, problem.units.time)
    response = dist_m = None
    nrec = run.state.shape[0]
    tt = t[:nrec]
    tracking = None
    if base.status != STATUS_DIVERGED:
        tracking = tracking_metrics(t, base.error, names, min(settings.transient, 0.5 * duration))
    if imp is not None:
        m = min(nrec, base.state.shape[0])
        response = frozen(run.error[:m] - base.error[:m])
        if status != STATUS_DIVERGED:
            dist_m = impulse_metrics(
                tt,
                response,
                names,
                k0 * ts,
                kw * ts,
                settings.settle_band,
                settings.fit_start,
                settings.fit_floor,
                noisy=bool(settings.quantisation),
            )
    return Simulation(
        problem=problem.title,
        twin="linear",
        scenario=scenario,
        duration=duration,
        status=status,
        verdict=verdict,
        diverged_at=t_div,
        delays=delays,
        settings=settings,
        state_names=names,
        input_names=inames,
        state_units=problem.units.state_units(names),
        input_units=problem.units.input_units(inames),
        tracked=ref.names,
        reference_spec=ref,
        impulse=imp,
        feedforward=ff.mode,
        feedforward_note=ff.note,
        t=frozen(tt),
        state=run.state,
        measured=run.measured,
        reference=frozen(Xd[:nrec]),
        inputs=run.inputs,
        error=run.error,
        response=response,
        tracking=tracking,
        disturbance=dist_m,
        time_unit=problem.units.time,
    )
