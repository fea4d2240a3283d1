"""Settings, references and the impulse of the linear twin (the ``[simulation]`` table of any
feedback-form plant other than the cart-pendulum, whose nonlinear twin has its own settings).

    [simulation]
    duration = 20.0                              # s
    reference = { angle = [0.5, 0.5] }           # state = [amplitude, frequency in Hz]
    impulse = { input = "torque", amplitude = 1.0, width = 0.01, time = 1.0 }
    quantisation = { angle = 1e-3 }              # resolution per measured state
    noise = { angle = 1e-4 }                     # sensor noise standard deviation per state
    seed = 0                                     # of the sensor noise
    limits = { angle = 2.0 }                     # divergence thresholds on the error
    transient = 2.0                              # s left out of the tracking metrics
    settle_band = 0.05                           # settling: within 5 % of the peak
    fit_start = 1.0                              # s after the impulse before the decay fit
    fit_floor = 1e-4                             # decay fit: samples above this x the peak
    start = "reference"                          # or "rest"
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number as _num
from problems.schema import SIMULATION_KEYS
from problems.performance import parse_reference, parse_state_table

from design.twin.settings import check_metric_settings, simulation_table

__all__ = ["InputImpulse", "LinearTwinSettings", "SineReference", "linear_settings_from_problem"]


@dataclass(frozen=True)
class LinearTwinSettings:
    """How the linear twin measures and how its metrics are taken.

    Parameters
    ----------
    quantisation : dict
        ``{state name: resolution}``: the measurement of that state is rounded to the nearest
        multiple of the resolution (an encoder or an ADC); states not listed are exact.
    noise : dict
        ``{state name: standard deviation}`` of white Gaussian sensor noise, added before the
        quantisation, drawn from ``numpy.random.default_rng(seed)``.
    seed : int
        Seed of the noise (the undisturbed and the disturbed runs see the same noise).
    limits : dict
        ``{state name: bound}`` on ``|X_d - X|``; beyond it the run stops as diverged. Every
        state also has a bound of ``1e6`` times the run's own scale (see :mod:`.linear`).
    transient : float
        Start-up time (s) excluded from the tracking metrics.
    settle_band : float
        Settling: the impulse response stays within this fraction of its peak.
    fit_start : float
        The decay fit starts this long (s) after the end of the impulse.
    fit_floor : float
        The decay fit uses the part of the response above this fraction of its largest value
        after ``fit_start``. The linear twin without noise has a floor of rounding only (1e-16
        relative), so 1e-4 leaves the fit nine decades above it while spanning 9.2 time
        constants of the dominant mode; raise it when noise or quantisation are on.
    start : str
        ``"reference"``: the plant starts on the reference trajectory; ``"rest"``: at 0.
    """

    quantisation: dict = field(default_factory=dict)
    noise: dict = field(default_factory=dict)
    seed: int = 0
    limits: dict = field(default_factory=dict)
    transient: float = 2.0
    settle_band: float = 0.05
    fit_start: float = 1.0
    fit_floor: float = 1e-4
    start: str = "reference"

    def __post_init__(self):
        pre = "simulation."
        for name in ("quantisation", "noise", "limits"):
            if not isinstance(getattr(self, name), dict):
                raise InputError(pre + name, getattr(self, name), "must be a table state = number")
            object.__setattr__(self, name, dict(getattr(self, name)))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(pre + "seed", self.seed, "must be a whole number >= 0")
        check_metric_settings(self, pre)
        if self.start not in ("reference", "rest"):
            raise InputError(pre + "start", self.start, "must be 'reference' or 'rest'")

    def check_names(self, state_names) -> None:
        """Every per-state table names existing states, with positive numbers."""
        for name in ("quantisation", "noise", "limits"):
            parse_state_table(getattr(self, name), state_names, f"simulation.{name}")

    def to_dict(self) -> dict:
        return {
            f.name: (
                dict(getattr(self, f.name))
                if isinstance(getattr(self, f.name), dict)
                else getattr(self, f.name)
            )
            for f in fields(self)
        }


@dataclass(frozen=True)
class SineReference:
    """References ``X_d,i(t) = a_i sin(2 pi f_i t)`` on the named states (eq. (14) generalised).

    ``targets`` is ``{state name: (amplitude, frequency in Hz)}``; an empty table means
    regulation at the origin.
    """

    targets: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(
            self,
            "targets",
            {str(k): (float(a), float(f)) for k, (a, f) in dict(self.targets).items()},
        )

    @property
    def names(self) -> tuple:
        return tuple(self.targets)

    def to_dict(self) -> dict:
        return {k: {"amplitude": a, "frequency_hz": f} for k, (a, f) in self.targets.items()}


@dataclass(frozen=True)
class InputImpulse:
    """A rectangular pulse ``amplitude`` on the named plant input over ``[time, time + width)``,
    unknown to the controller (an input disturbance); realised as whole samples (at least one).
    """

    input: str
    amplitude: float = 1.0
    width: float = 0.01
    time: float = 1.0

    def __post_init__(self):
        _num(self.amplitude, "impulse.amplitude")
        _num(self.width, "impulse.width", positive=True)
        _num(self.time, "impulse.time", nonneg=True)

    def to_dict(self) -> dict:
        return {
            "input": self.input,
            "amplitude": self.amplitude,
            "width_s": self.width,
            "time_s": self.time,
        }


_SIM_KEYS = SIMULATION_KEYS["linear"]  # the schema (problems.schema); test_schema checks


def make_impulse(raw, input_names, field_name: str = "simulation.impulse") -> InputImpulse:
    """An :class:`InputImpulse` from a dict (``input`` defaults to the first input)."""
    if isinstance(raw, InputImpulse):
        raw = {"input": raw.input, "amplitude": raw.amplitude, "width": raw.width, "time": raw.time}
    if not isinstance(raw, dict):
        raise InputError(field_name, raw, "must be a table of input, amplitude, width, time")
    for k in raw:
        if k not in ("input", "amplitude", "width", "time"):
            raise InputError(
                f"{field_name}.{k}", raw[k], "unknown key; known: amplitude, input, time, width"
            )
    d = dict(raw)
    name = d.pop("input", input_names[0])
    if name not in tuple(input_names):
        raise InputError(
            f"{field_name}.input", name, f"no input of that name; inputs: {', '.join(input_names)}"
        )
    try:
        return InputImpulse(name, **d)
    except InputError as exc:
        raise InputError(f"simulation.{exc.field}", exc.value, exc.reason) from None


def linear_settings_from_problem(problem, **overrides):
    """``(settings, duration or None, impulse or None, reference)`` from ``[simulation]``.

    An unknown key or a bad value is an :class:`InputError` naming ``simulation.KEY``.
    """
    raw, duration = simulation_table(problem, _SIM_KEYS)
    imp = raw.pop("impulse", None)
    impulse = None if imp is None else make_impulse(imp, problem.input_names)
    reference = SineReference(parse_reference(raw.pop("reference", {}), problem.state_names))
    raw.update(overrides)
    settings = LinearTwinSettings(**raw)
    settings.check_names(problem.state_names)
    return settings, duration, impulse, reference


def omega(reference: SineReference) -> dict:
    """``{state name: angular frequency (rad/s)}``."""
    return {k: 2.0 * math.pi * f for k, (_, f) in reference.targets.items()}


def as_array(d: dict, state_names, fill: float) -> np.ndarray:
    """A per-state vector from ``{name: value}``, ``fill`` where a state is not listed."""
    return np.array([float(d.get(n, fill)) for n in state_names])
