"""The one result type of a twin run, whichever twin ran it: :class:`Simulation`.

Both twins (the cart-pendulum's nonlinear sampled-data twin, :mod:`design.twin.cart_pendulum`,
and the sampled-data linear twin of any other feedback-form plant, :mod:`design.twin.linear`)
return it, and :func:`design.twin.simulate` is the entry that picks the twin. Time series are
per sample, one column per named state (or input), in the plant's own units; metrics are per
named state.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

import numpy as np

from ctcr.display import html_table
from ctcr.errors import InputError

from design.twin.delays import DelayRealisation
from design.twin.metrics import ImpulseMetrics, RunStatus, StateTracking

__all__ = ["Simulation", "TWIN_LABELS", "frozen", "scenario_runs"]

#: How each twin is named in text (reports, notes, the short repr).
TWIN_LABELS = {"cart_pendulum": "nonlinear cart-pendulum twin", "linear": "linear twin"}


def frozen(a) -> np.ndarray:
    """``a`` as a read-only float array (the time series of a :class:`Simulation`)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def scenario_runs(run, impulse, duration: float, unit: str = "s") -> tuple:
    """``(run(None), run(impulse) or the same, status, verdict, diverged_at)``: the disturbed
    run's divergence where the undisturbed one held; an impulse past the run is refused (the
    message in the problem's time ``unit``)."""
    if impulse is not None and impulse.time >= duration:
        raise InputError(
            "impulse.time", impulse.time, f"must be before the end of the run ({duration:g} {unit})"
        )
    base = run(None)
    if impulse is None:
        return base, base, base.status, base.verdict, base.diverged_at
    hit = run(impulse)
    if hit.status == RunStatus.DIVERGED and base.status != RunStatus.DIVERGED:
        return base, hit, hit.status, hit.verdict, hit.diverged_at
    already = " (already without the impulse)" if base.status == RunStatus.DIVERGED else ""
    return base, hit, base.status, base.verdict + already, base.diverged_at


def _column(name: str, unit: str) -> str:
    """A CSV column name: the signal, then its unit with ``/`` read as ``_`` (``x_dot_m_s``)."""
    return f"{name}_{unit.replace('/', '_')}" if unit else name


@dataclass(frozen=True, repr=False)
class Simulation:
    """One run of a twin: time series, the delays realised, status and metrics per named state.

    Attributes
    ----------
    problem : str
        Title of the problem simulated.
    twin : str
        ``"cart_pendulum"`` (the nonlinear twin of the seed paper's rig) or ``"linear"``.
    scenario : str
        ``"tracking"`` or ``"impulse"`` (tracking plus an input pulse unknown to the controller).
    duration : float
        Simulated time asked for (s); ``t[-1]`` is shorter when the run diverged.
    status : RunStatus
        ``completed`` or ``diverged``; ``verdict`` says why and when, ``diverged_at`` (s).
    delays : DelayRealisation
        The delay point as the sample grid realises it.
    settings : TwinSettings or LinearTwinSettings
        The twin's settings of this run (their ``to_dict()`` is in :meth:`to_dict`).
    state_names, input_names : tuple of str
        Column names of ``state`` (and ``measured``, ``reference``, ``error``, ``response``) and
        of ``inputs``.
    state_units, input_units : tuple of str
        Their units where the plant states them (the cart-pendulum: m, rad, m/s, rad/s and A),
        else empty strings.
    tracked : tuple of str
        The states the reference prescribes (eq. (14) on the cart-pendulum: x and theta).
    reference_spec, impulse
        The twin's reference (and impulse, None in the tracking scenario) as given, each with
        ``to_dict()``; ``impulse.time`` and ``impulse.width`` are in s.
    feedforward, feedforward_note : str
        How the reference is fed forward (``"model-inverting"``, ``"feedback-only"``,
        ``"none"``) and why.
    t : ndarray (samples,)
        Sample times (s).
    state, measured, reference, error : ndarray (samples, n)
        True state, what the controller measured, the reference X_d and ``X_d - state``.
    inputs : ndarray (samples, p)
        The inputs as held over each sample (feed-forward plus feedback).
    response : ndarray (samples, n) or None
        Impulse scenario: the error of the disturbed run minus that of the undisturbed one.
    tracking : StateTracking or None
        Peak and RMS tracking error per state of the undisturbed run (None if it diverged).
    disturbance : ImpulseMetrics or None
        Peak, settling and decay of the response per state (None without an impulse or when
        the run diverged).
    time_unit : str
        The problem's unit of time (:class:`problems.units.Units`), of ``t``, ``duration`` and
        every time and rate of the run; ``"s"`` unless the problem says otherwise. Plain data
        (:meth:`to_dict`) names its fields for seconds, as everywhere inside the program; the
        command line renames them for the problem's unit as it writes them.

    Notes
    -----
    ``t, y = sim`` unpacks as python-control's ``TimeResponseData`` does: ``y`` is the state
    trajectory with one row per state, time along the columns (python-control's convention
    for multi-signal data; ``y = sim.state.T``).
    """

    problem: str
    twin: str
    scenario: str
    duration: float
    status: RunStatus
    verdict: str
    diverged_at: float | None
    delays: DelayRealisation
    settings: Any
    state_names: tuple
    input_names: tuple
    state_units: tuple
    input_units: tuple
    tracked: tuple
    reference_spec: Any
    impulse: Any
    feedforward: str
    feedforward_note: str
    t: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    reference: np.ndarray
    inputs: np.ndarray
    error: np.ndarray
    response: np.ndarray | None = None
    tracking: StateTracking | None = None
    disturbance: ImpulseMetrics | None = None
    time_unit: str = "s"

    @property
    def diverged(self) -> bool:
        """Whether the run stopped because a tracking error left its limit."""
        return self.status == RunStatus.DIVERGED

    def __iter__(self):
        """``t, y = sim``: the sample times and the states, one row per state."""
        return iter((self.t, self.state.T))

    @property
    def metrics(self) -> dict:
        """``{state name: {metric: value}}`` of every state measured: ``tracking_rms`` and
        ``tracking_peak`` (state units), ``response_peak`` (state units), ``settling_s`` (s,
        None: not settled) and ``decay_rate_per_s`` (1/s, where the state's fit counts)."""
        out: dict = {}
        if self.tracking is not None:
            for n in self.tracking.rms:
                out.setdefault(n, {}).update(
                    tracking_rms=self.tracking.rms[n], tracking_peak=self.tracking.peak[n]
                )
        d = self.disturbance
        if d is not None:
            for n in d.peak:
                out.setdefault(n, {}).update(
                    response_peak=d.peak[n], settling_s=d.settling[n], decay_rate_per_s=d.rate_of(n)
                )
        return {n: out[n] for n in self.state_names if n in out}

    def to_dict(self) -> dict:
        """Plain data for JSON (no time series)."""
        return {
            "problem": self.problem,
            "twin": self.twin,
            "scenario": self.scenario,
            "duration_s": self.duration,
            "status": str(self.status),
            "verdict": self.verdict,
            "diverged_at_s": self.diverged_at,
            "delays": self.delays.to_dict(),
            "settings": self.settings.to_dict(),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "tracked": list(self.tracked),
            "reference": self.reference_spec.to_dict(),
            "impulse": None if self.impulse is None else self.impulse.to_dict(),
            "feedforward": {"mode": self.feedforward, "note": self.feedforward_note},
            "tracking": None if self.tracking is None else self.tracking.to_dict(),
            "disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
            "metrics": self.metrics,
            "samples": int(self.t.size),
        }

    def __repr__(self) -> str:
        extra = ""
        if self.disturbance is not None and self.disturbance.decay_rate is not None:
            extra = f", decay {self.disturbance.decay_rate:.4g} 1/{self.time_unit}"
        elif self.tracking is not None and self.tracked:
            extra = ", RMS " + ", ".join(
                f"{n} {self.tracking.rms[n]:.3g}" for n in self.tracked if n in self.tracking.rms
            )
        return (
            f"Simulation({self.problem!r}, {self.twin}, {self.scenario}, {self.status}, "
            f"{self.t.size} samples{extra})"
        )

    def _repr_html_(self) -> str:
        """The run as a table for notebooks: status, delays realised and every metric per
        state, in the states' units and the problem's unit of time (every text escaped)."""
        units = dict(zip(self.state_names, self.state_units or ()))
        t = self.time_unit
        rows = [
            ("twin", TWIN_LABELS.get(self.twin, self.twin)),
            ("scenario", self.scenario),
            ("status", f"{self.status}: {self.verdict}" if self.verdict else str(self.status)),
            (f"delays requested ({t})", list(self.delays.requested)),
            (f"delays realised ({t})", list(self.delays.realised)),
            ("hold buffers (samples)", list(self.delays.hold_samples)),
            ("samples", int(self.t.size)),
            ("feed-forward", self.feedforward),
        ]
        for name, ms in self.metrics.items():
            u = units.get(name) or ""
            for k, v in ms.items():
                unit = {"settling_s": t, "decay_rate_per_s": f"1/{t}"}.get(k, u)
                rows.append((f"{name}: {k.replace('_', ' ')}" + (f" ({unit})" if unit else ""), v))
        return html_table(f"Twin run of {self.problem}", rows)

    def csv_text(self) -> str:
        """The time series as CSV, one named column per signal (with its unit where known)."""
        su = self.state_units or ("",) * len(self.state_names)
        iu = self.input_units or ("",) * len(self.input_names)
        cols = [(f"t_{self.time_unit}", self.t)]
        for fmt, arr in (
            ("{}", self.state),
            ("{}_d", self.reference),
            ("e_{}", self.error),
            ("{}_meas", self.measured),
        ):
            cols += [
                (_column(fmt.format(n), u), arr[:, i])
                for i, (n, u) in enumerate(zip(self.state_names, su))
            ]
        cols += [
            (_column(n, u), self.inputs[:, j]) for j, (n, u) in enumerate(zip(self.input_names, iu))
        ]
        if self.response is not None:
            cols += [
                (_column(f"response_{n}", u), self.response[:, i])
                for i, (n, u) in enumerate(zip(self.state_names, su))
            ]
        buf = io.StringIO()
        buf.write(",".join(c for c, _ in cols) + "\n")
        np.savetxt(buf, np.column_stack([v for _, v in cols]), delimiter=",", fmt="%.10g")
        return buf.getvalue()

    def plot(self, ax=None, which: str | None = None, states=None):
        """Draw the run with matplotlib: into ``ax`` (returned), or into a new Figure (returned).

        ``which``: ``"tracking"`` (each state and its reference), ``"error"`` (``X_d - X``) or
        ``"response"`` (the impulse response, with the fitted decay rates); default
        ``"response"`` for the impulse scenario, ``"tracking"`` otherwise. ``states``: the
        names to draw (default the tracked states; every state for the response).

        The drawing is :func:`reports.sim_figures.twin_plot`, imported here and not at the top
        of the module: :mod:`reports` presents results and never imports :mod:`design`, and
        the twin needs matplotlib only when it draws.
        """
        from reports.sim_figures import twin_plot  # lazy: matplotlib, only when a run is drawn

        if which is None:
            which = "response" if self.response is not None else "tracking"
        return twin_plot(self, ax, which, states)
