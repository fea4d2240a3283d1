"""The digital twin of the seed paper's rig (section V): a sampled-data simulation.

Plant
    The nonlinear cart-pendulum of eqs. (1)-(2) with viscous and Coulomb friction on the cart and
    the hub, driven in current mode (eq. (5): F = K_T1 I1 / r, T = K_T2 I2); see
    :func:`problems.cart_pendulum.nonlinear_dynamics`. Coulomb friction's ``sgn(v)`` is
    regularised as ``tanh(v / v_s)`` with ``v_s = 1e-3`` (m/s on the cart, rad/s on the hub),
    twenty times below the smallest velocity the encoders can resolve in one sample (23 um/ms);
    the right-hand side is then smooth within each sample, which an event-based stick-slip model
    would buy at the price of root-finding on every reversal (four per second here) for a creep
    (< 3 v_s while stuck) the controller cannot see.

Integration
    Between two samples the current is held (zero-order hold), so the plant is an autonomous,
    smooth ODE over each 1 ms interval. It is integrated with the classical fourth-order
    Runge-Kutta method, ``substeps`` equal steps per sample (default 4, h = 0.25 ms), written on
    plain floats. Why not ``solve_ivp`` per sample: 10,000 calls of a few hundred microseconds
    each miss the 1 s budget for 10 s of simulated time; one call over the whole run is
    impossible because the input jumps at every sample. The fixed step is safe: the stiffest
    rate of the plant is the regularised Coulomb slope, about 260 1/s, so ``h lambda = 0.065``
    is far inside RK4's stability interval (2.78), and the local error O((h lambda)^5) is
    negligible; ``tests/test_twin.py`` checks the states against ``solve_ivp`` (DOP853,
    rtol 1e-11) restarted at every sample with the same held inputs.

Controller (as the rig runs it)
    At every sample ``t_k = k Ts`` (Ts = 1 ms) the encoders are read (quantised to 23 um on x and
    2 pi / 4096 rad on theta, rounding to the nearest count), velocities come from a filtered
    differentiator (backward difference through a first-order low-pass of bandwidth
    ``differentiator_bandwidth`` Hz, discretised exactly: ``v_k = v_{k-1} + a (dy/Ts - v_{k-1})``,
    ``a = 1 - exp(-2 pi f_c Ts)``), and the error ``e_k = X_d(t_k) - X_meas(t_k)`` (eq. (9)) is
    pushed into a buffer. The current applied over ``[t_j, t_j+1)`` is

        I_in(t_j) = I_d(t_j) + sum_lines K_line e_line(t_j - n_line Ts)          (eqs. (9), (10))

    with ``n_line = round(tau_line / Ts)`` the TOTAL delay of the line in samples: the inherent
    loop delay (5 samples, sensing to actuation) plus the hold buffer (``n_line - 5`` samples)
    that delay scheduling adds. The feedforward ``I_d = B_low^-1 (X_d''_low - A_low X_d)``
    (eq. (7), docs/theory.md, section 1) is known in advance and evaluated at the actuation instant,
    so the error dynamics are those of eq. (10) up to sampling: the zero-order hold adds on
    average half a sample of delay to every line, the differentiator about ``Ts/2 + 1/(2 pi f_c)``
    to the velocity lines. Before the first sample the buffers hold the first measured error
    (the constant initial function of the delay equation).

Divergence
    The run stops with status ``"diverged"`` as soon as a tracking error leaves the rig's range
    (|x_d - x| > ``limit_x``, default 0.5 m, the half-length of a typical track; |theta_d - theta|
    > ``limit_theta``, default 1 rad, far outside the small-angle range the linear analysis
    assumes) or a state stops being finite; the verdict names the time and the signal.

References
----------
N. Olgac, ..., "Full-state feedback control design with 'delay scheduling' for cart-and-pendulum
dynamics" (the seed paper): eqs. (1)-(2), (5), (7), (9), (10), (14), (15) and section V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number as _num
from problems.cart_pendulum import STATE_UNITS, nonlinear_dynamics

from design.twin.delays import DelayRealisation, realise_delays
from design.twin.metrics import (
    ImpulseMetrics,
    RunStatus,
    envelope_decay,
    settling,
    tracking_metrics,
)
from design.twin.scenarios import Impulse, Reference, Scenario, make_scenario
from design.twin.settings import TwinSettings, settings_from_problem
from design.twin.simulation import Simulation, frozen, scenario_runs

__all__ = [
    "simulate_cart_pendulum",
    "run_twin",
    "feedforward",
    "STATUS_COMPLETED",
    "STATUS_DIVERGED",
    "RunStatus",
    "TRACKED",
]

STATUS_COMPLETED = RunStatus.COMPLETED
STATUS_DIVERGED = RunStatus.DIVERGED


#: The states the references of eq. (14) prescribe (the cart's position and the pendulum's
#: angle; their velocities follow from the sines).
TRACKED = ("x", "theta")
#: The inputs are the motor currents I1, I2 (current mode, eq. (5)).
INPUT_UNITS = ("A", "A")
_FEEDFORWARD_NOTE = (
    "model-inverting feed-forward of eq. (7): I_d = B_low^-1 (X_d'' - A_low X_d), evaluated "
    "at the actuation instant"
)


@dataclass(frozen=True)
class _Run:
    status: RunStatus
    verdict: str
    diverged_at: float | None
    t: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    reference: np.ndarray
    current: np.ndarray
    impulse_samples: tuple = field(default=(0, 0))


def feedforward(problem, reference: Reference, t):
    """``(X_d, I_d)`` at times ``t``: the references and the feedforward currents of eq. (7).

    ``I_d = B_low^-1 (X_d''_low - A_low X_d)`` inverts the linear model on its lower two rows
    (docs/theory.md, section 1); for the cart-pendulum it equals the printed closed form of eq. (7)
    with the misprint ``m l x_d'`` read as ``m l x_d''``.
    """
    Xd, accd = reference.states(t)
    A, B = np.asarray(problem.plant_A), np.asarray(problem.plant_B)
    Id = np.linalg.solve(B[2:, :], (accd - Xd @ A[2:, :].T).T).T
    return Xd, Id


def _delay_terms(problem, delays: DelayRealisation):
    """The nonzero gain entries as (input row, state column, gain, delay in samples)."""
    K = np.asarray(problem.K, dtype=float)
    p, n = K.shape
    nd = np.zeros((p, n), dtype=int)
    for k, group in enumerate(problem.lines):
        for i in group:
            if problem.line_kind == "measurement":
                nd[:, i] = delays.samples[k]
            else:
                nd[i, :] = delays.samples[k]
    return [
        (r, i, float(K[r, i]), int(nd[r, i])) for r in range(p) for i in range(n) if K[r, i] != 0.0
    ]


def run_twin(
    problem,
    delays: DelayRealisation,
    reference: Reference,
    duration: float,
    settings: TwinSettings,
    impulse: Impulse | None = None,
    initial=None,
) -> _Run:
    """One closed-loop run of the sampled-data rig; see the module docstring for the model."""
    params = problem.parameters
    ts = delays.sample_period
    nsteps = int(round(duration / ts))
    tgrid = np.arange(nsteps + 1) * ts
    Xd, Id = feedforward(problem, reference, tgrid)
    dist = np.zeros(nsteps + 1)
    k0 = kw = 0
    if impulse is not None:
        k0 = int(round(impulse.time / ts))
        kw = max(1, int(round(impulse.width / ts)))
        dist[k0 : k0 + kw] = impulse.amplitude / params.K_T1  # extra current on I1
    Id[:, 0] += dist
    f = nonlinear_dynamics(
        params, coulomb=settings.friction, velocity_scale=settings.friction_velocity_scale
    )
    terms = _delay_terms(problem, delays)
    if initial is None:
        X0 = Xd[0] if settings.start == "reference" else np.zeros(4)
    else:
        try:
            X0 = np.asarray(initial, dtype=float).reshape(4)
        except (TypeError, ValueError):
            raise InputError(
                "initial", initial, "must be 4 numbers [x, theta, x', theta']"
            ) from None
        if not np.all(np.isfinite(X0)):
            raise InputError("initial", initial, "has NaN or infinite entries")
    x, th, v, w = (float(c) for c in X0)
    quant = settings.quantisation
    qx, qt = settings.x_resolution, settings.theta_resolution
    a = 1.0 - math.exp(-2.0 * math.pi * settings.differentiator_bandwidth * ts)
    lim_x, lim_t = settings.limit_x, settings.limit_theta
    nsub = settings.substeps
    h = ts / nsub
    hh, h6 = 0.5 * h, h / 6.0
    # the differentiator starts as if it had been running at the initial velocity
    xm = qx * round(x / qx) if quant else x
    tm = qt * round(th / qt) if quant else th
    xm_prev, tm_prev = xm - v * ts, tm - w * ts
    vm, wm = v, w
    xd_rows = Xd.tolist()
    id_rows = Id.tolist()
    hist = []
    e0 = None
    states, meas, cur = [], [], []
    status, verdict, t_div = STATUS_COMPLETED, "completed without divergence", None
    for k in range(nsteps + 1):
        xm = qx * round(x / qx) if quant else x
        tm = qt * round(th / qt) if quant else th
        vm += a * ((xm - xm_prev) / ts - vm)
        wm += a * ((tm - tm_prev) / ts - wm)
        xm_prev, tm_prev = xm, tm
        d0, d1, d2, d3 = xd_rows[k]
        e = (d0 - xm, d1 - tm, d2 - vm, d3 - wm)
        if e0 is None:
            e0 = e
        hist.append(e)
        states.append((x, th, v, w))
        meas.append((xm, tm, vm, wm))
        ex, et = d0 - x, d1 - th
        if not (abs(ex) <= lim_x and abs(et) <= lim_t and math.isfinite(v) and math.isfinite(w)):
            status, t_div = STATUS_DIVERGED, k * ts
            if not (
                math.isfinite(ex) and math.isfinite(et) and math.isfinite(v) and math.isfinite(w)
            ):
                why = "a state is no longer finite"
            elif abs(ex) > lim_x:
                why = f"|x_d - x| = {abs(ex):.3g} m exceeds the limit {lim_x:g} m"
            else:
                why = f"|theta_d - theta| = {abs(et):.3g} rad exceeds the limit {lim_t:g} rad"
            verdict = f"diverged at t = {t_div:.3f} s: {why}"
            cur.append(cur[-1] if cur else (0.0, 0.0))
            break
        u = id_rows[k]
        u0, u1 = u[0], u[1]
        for r, i, g, n in terms:
            j = k - n
            ei = hist[j][i] if j >= 0 else e0[i]
            if r == 0:
                u0 += g * ei
            else:
                u1 += g * ei
        cur.append((u0, u1))
        if k == nsteps:
            break
        for _ in range(nsub):
            a1, b1, c1, d1_ = f(x, th, v, w, u0, u1)
            a2, b2, c2, d2_ = f(x + hh * a1, th + hh * b1, v + hh * c1, w + hh * d1_, u0, u1)
            a3, b3, c3, d3_ = f(x + hh * a2, th + hh * b2, v + hh * c2, w + hh * d2_, u0, u1)
            a4, b4, c4, d4_ = f(x + h * a3, th + h * b3, v + h * c3, w + h * d3_, u0, u1)
            x += h6 * (a1 + 2.0 * (a2 + a3) + a4)
            th += h6 * (b1 + 2.0 * (b2 + b3) + b4)
            v += h6 * (c1 + 2.0 * (c2 + c3) + c4)
            w += h6 * (d1_ + 2.0 * (d2_ + d3_) + d4_)
    nrec = len(states)
    return _Run(
        status,
        verdict,
        t_div,
        frozen(tgrid[:nrec]),
        frozen(states),
        frozen(meas),
        frozen(Xd[:nrec]),
        frozen(cur),
        (k0, kw),
    )


def _check_problem(problem):
    if getattr(problem, "form", None) != "feedback" or problem.parameters is None:
        raise InputError(
            "plant.model",
            getattr(problem, "model", None),
            "the digital twin needs the cart_pendulum plant model",
        )
    if problem.K.shape != (2, 4):
        raise InputError("controller.K", problem.K.shape, "must be 2x4 for the cart-pendulum")


def simulate_cart_pendulum(
    problem,
    tau,
    scenario="tracking",
    duration: float | None = None,
    *,
    settings: TwinSettings | None = None,
    impulse: Impulse | dict | None = None,
    reference: Reference | None = None,
    initial=None,
    tau_field: str = "tau",
) -> Simulation:
    """Simulate the paper's experiment on the twin at the delay point ``tau`` (callers go
    through :func:`design.twin.simulate`, which documents the arguments and picks this twin for
    the cart-pendulum).

    ``scenario`` is a name or a :class:`Scenario`; ``settings`` a :class:`TwinSettings`,
    ``impulse`` an :class:`Impulse` or a dict, ``reference`` a :class:`Reference` (default
    eq. (14)), each replacing the problem's ``[simulation]`` entry
    (:func:`settings_from_problem`).

    Returns
    -------
    Simulation
        Tracking metrics of x and theta over ``[settings.transient, duration]`` of the
        undisturbed run (over the second half when the run is shorter than twice the
        transient); for the impulse scenario the disturbance metrics of the response (disturbed
        run minus the undisturbed one, which isolates the impulse from the friction-driven
        periodic error). ``inputs`` are the currents [I1, I2] as held over each sample (the
        last row repeats the one before).
    """
    _check_problem(problem)
    file_settings, file_duration, file_impulse = settings_from_problem(problem)
    settings = file_settings if settings is None else settings
    if not isinstance(settings, TwinSettings):
        raise InputError("settings", settings, "must be a TwinSettings")
    if duration is None:
        duration = file_duration if file_duration is not None else 10.0
    duration = _num(duration, "duration", positive=True)
    if isinstance(scenario, Scenario):
        scen = scenario
        if reference is not None or impulse is not None:
            raise InputError(
                "scenario", scenario.name, "give a Scenario or reference/impulse, not both"
            )
    else:
        if scenario == "impulse" and impulse is None:
            impulse = file_impulse
        scen = make_scenario(scenario, reference=reference, impulse=impulse)
    delays = realise_delays(problem, tau, tau_field)
    base, run, status, verdict, t_div = scenario_runs(
        lambda imp: run_twin(problem, delays, scen.reference, duration, settings, imp, initial),
        scen.impulse,
        duration,
    )
    response = dist = None
    error = run.reference - run.state
    tracking = None
    if base.status != STATUS_DIVERGED:
        e = base.reference - base.state
        # a run shorter than the transient is measured over its second half (window reported)
        t_from = min(settings.transient, 0.5 * duration)
        tracking = tracking_metrics(base.t, e[:, :2], TRACKED, t_from)
    if scen.impulse is not None:
        nrec = min(run.t.size, base.t.size)
        response = frozen(error[:nrec] - (base.reference - base.state)[:nrec])
        if status != STATUS_DIVERGED:
            k0, kw = run.impulse_samples
            ts = delays.sample_period
            t0, t1 = k0 * ts, (k0 + kw) * ts
            t = run.t
            peak, sett, decay = {}, {}, {}
            for i, name in enumerate(TRACKED):
                peak[name], sett[name] = settling(t, response[:, i], t0, settings.settle_band)
                decay[name] = envelope_decay(
                    t, response[:, i], t1 + settings.fit_start, floor=settings.fit_floor
                )
            # every envelope fit counts (r2_min 0): see ImpulseMetrics
            dist = ImpulseMetrics(t0, kw * ts, settings.settle_band, peak, sett, decay, 0.0)
    return Simulation(
        problem=problem.title,
        twin="cart_pendulum",
        scenario=scen.name,
        duration=duration,
        status=status,
        verdict=verdict,
        diverged_at=t_div,
        delays=delays,
        settings=settings,
        state_names=tuple(problem.state_names),
        input_names=tuple(problem.input_names),
        state_units=STATE_UNITS,
        input_units=INPUT_UNITS,
        tracked=TRACKED,
        reference_spec=scen.reference,
        impulse=scen.impulse,
        feedforward="model-inverting",
        feedforward_note=_FEEDFORWARD_NOTE,
        t=run.t,
        state=run.state,
        measured=run.measured,
        reference=run.reference,
        inputs=run.current,
        error=frozen(error),
        response=response,
        tracking=tracking,
        disturbance=dist,
    )
