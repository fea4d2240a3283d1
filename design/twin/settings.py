"""Settings of the cart-pendulum twin (``[simulation]`` table of a problem file)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ctcr.errors import InputError
from ctcr.system import check_number as _num
from problems.schema import SIMULATION_KEYS

__all__ = ["TwinSettings", "settings_from_problem", "check_metric_settings", "simulation_table"]


def check_metric_settings(settings, pre: str = "simulation.") -> None:
    """The metric settings both twins share: ``transient``, ``settle_band``, ``fit_start`` and
    ``fit_floor`` (:class:`InputError` naming ``pre + name``)."""
    _num(settings.transient, pre + "transient", nonneg=True)
    band = _num(settings.settle_band, pre + "settle_band", positive=True)
    if band >= 1:
        raise InputError(pre + "settle_band", band, "must be below 1")
    _num(settings.fit_start, pre + "fit_start", nonneg=True)
    fl = _num(settings.fit_floor, pre + "fit_floor", positive=True)
    if fl >= 1:
        raise InputError(pre + "fit_floor", fl, "must be below 1")


@dataclass(frozen=True)
class TwinSettings:
    """How faithful the twin is, and how its metrics are taken.

    Parameters
    ----------
    friction : bool
        Coulomb friction (b0, c0) on; viscous friction (b, c) is always in (it is in A).
    quantisation : bool
        Encoder quantisation on.
    x_resolution : float
        Cart encoder resolution, m (23 um, section V).
    theta_counts : int
        Pendulum encoder counts per revolution (4096, i.e. 0.088 degrees).
    differentiator_bandwidth : float
        Bandwidth of the filtered differentiator, Hz. The default 50 Hz is about twenty times
        the fastest closed-loop mode of case I at zero delay (|s| = 17.6 rad/s = 2.8 Hz), "much
        larger than the bandwidth of the system" as the paper asks, while one theta count
        (1.5e-3 rad) in one sample makes a velocity spike of only 0.4 rad/s after the filter.
    friction_velocity_scale : (float, float)
        ``v_s`` of the ``tanh`` regularisation of ``sgn`` (m/s, rad/s).
    substeps : int
        RK4 steps per sample.
    transient : float
        Start-up time (s) excluded from the tracking metrics.
    settle_band : float
        Settling: the disturbance response stays within this fraction of its peak.
    fit_start : float
        The envelope fit of the decay starts this long (s) after the end of the impulse, so that
        modes faster than the dominant one have died out.
    fit_floor : float
        Envelope peaks below this fraction (default 1e-2, 40 dB) of the largest one are left
        out. The response is taken on the true plant state, where quantisation and friction
        leave a noise floor near 1e-3 of the peak (measured at P3 and P4 of case II; a floor
        flattens the fitted envelope), so 40 dB keeps a decade of margin; on the rig the
        encoders would end the fit at a few counts instead.
    limit_x, limit_theta : float
        Divergence thresholds on the tracking errors (m, rad).
    start : str
        ``"reference"``: the plant starts on the reference (position and velocity);
        ``"rest"``: at rest at the origin.
    """

    friction: bool = True
    quantisation: bool = True
    x_resolution: float = 23e-6
    theta_counts: int = 4096
    differentiator_bandwidth: float = 50.0
    friction_velocity_scale: tuple = (1e-3, 1e-3)
    substeps: int = 4
    transient: float = 2.0
    settle_band: float = 0.05
    fit_start: float = 1.0
    fit_floor: float = 1e-2
    limit_x: float = 0.5
    limit_theta: float = 1.0
    start: str = "reference"

    def __post_init__(self):
        pre = "simulation."
        for name in ("friction", "quantisation"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(pre + name, getattr(self, name), "must be true or false")
        _num(self.x_resolution, pre + "x_resolution", positive=True)
        tc = self.theta_counts
        if isinstance(tc, bool) or not isinstance(tc, int) or tc <= 0:
            raise InputError(pre + "theta_counts", tc, "must be a positive integer")
        _num(self.differentiator_bandwidth, pre + "differentiator_bandwidth", positive=True)
        vs = self.friction_velocity_scale
        if not isinstance(vs, (tuple, list)) or len(vs) != 2:
            raise InputError(pre + "friction_velocity_scale", vs, "must be two positive numbers")
        object.__setattr__(
            self,
            "friction_velocity_scale",
            tuple(_num(v, pre + "friction_velocity_scale", positive=True) for v in vs),
        )
        ss = self.substeps
        if isinstance(ss, bool) or not isinstance(ss, int) or not 1 <= ss <= 1000:
            raise InputError(pre + "substeps", ss, "must be an integer in 1..1000")
        check_metric_settings(self, pre)
        _num(self.limit_x, pre + "limit_x", positive=True)
        _num(self.limit_theta, pre + "limit_theta", positive=True)
        if self.start not in ("reference", "rest"):
            raise InputError(pre + "start", self.start, "must be 'reference' or 'rest'")

    @property
    def theta_resolution(self) -> float:
        return 2.0 * math.pi / self.theta_counts

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["friction_velocity_scale"] = list(self.friction_velocity_scale)
        return d


def simulation_table(problem, known) -> tuple:
    """``(table, duration or None)``: the problem's ``[simulation]`` table without its checked
    ``duration`` (s); a key not in ``known`` is an :class:`InputError` naming it."""
    raw = dict(getattr(problem, "simulation", {}) or {})
    for key, value in raw.items():
        if key not in known:
            raise InputError(
                f"simulation.{key}", value, f"unknown key; known: {', '.join(sorted(known))}"
            )
    duration = raw.pop("duration", None)
    return raw, None if duration is None else _num(duration, "simulation.duration", positive=True)


_SIM_KEYS = SIMULATION_KEYS["cart_pendulum"]  # the schema (problems.schema); test_schema


def settings_from_problem(problem, **overrides):
    """Settings from the problem's optional ``[simulation]`` table, then ``overrides``.

    Keys: every :class:`TwinSettings` field, ``duration`` (s) and an ``impulse`` table
    (``amplitude``, ``width``, ``time``). Returns ``(settings, duration or None, impulse dict or
    None)``; an unknown key or a bad value is an :class:`InputError` naming ``simulation.KEY``.
    """
    raw, duration = simulation_table(problem, _SIM_KEYS)
    impulse = raw.pop("impulse", None)
    if impulse is not None and not isinstance(impulse, dict):
        raise InputError("simulation.impulse", impulse, "must be a table")
    if "friction_velocity_scale" in raw and isinstance(raw["friction_velocity_scale"], list):
        raw["friction_velocity_scale"] = tuple(raw["friction_velocity_scale"])
    raw.update(overrides)
    return TwinSettings(**raw), duration, impulse
