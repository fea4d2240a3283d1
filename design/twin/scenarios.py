"""Scenarios of the experiment (seed paper, section V): references and the impulsive disturbance.

``tracking``: the references of eq. (14), ``x_d = 10 sin(0.8 pi t) cm`` and
``theta_d = 10 sin(1.2 pi t) degrees``. ``impulse``: the same tracking with an impulsive torque
put through the cart's motor (Fig. 9's disturbance test): a rectangular pulse of motor torque
``amplitude`` (N m) lasting ``width`` seconds from ``time``, i.e. an extra current
``amplitude / K_T1`` on I1 that the controller does not know about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number as _finite

__all__ = ["Reference", "Impulse", "Scenario", "make_scenario", "SCENARIOS", "PAPER_REFERENCE"]

SCENARIOS = ("tracking", "impulse")


@dataclass(frozen=True)
class Reference:
    """Sinusoidal references ``x_d = a_x sin(w_x t)``, ``theta_d = a_theta sin(w_theta t)``.

    SI units: amplitudes in m and rad, frequencies in rad/s. The defaults are eq. (14).
    """

    x_amplitude: float = 0.10
    x_omega: float = 0.8 * math.pi
    theta_amplitude: float = math.radians(10.0)
    theta_omega: float = 1.2 * math.pi

    def __post_init__(self):
        _finite(self.x_amplitude, "reference.x_amplitude")
        _finite(self.theta_amplitude, "reference.theta_amplitude")
        _finite(self.x_omega, "reference.x_omega", nonneg=True)
        _finite(self.theta_omega, "reference.theta_omega", nonneg=True)

    def states(self, t) -> tuple:
        """``(X_d, acc_d)`` at times ``t``: X_d = [x_d, theta_d, x_d', theta_d'] (len(t), 4) and
        the accelerations [x_d'', theta_d''] (len(t), 2), analytic derivatives."""
        t = np.asarray(t, dtype=float)
        ax, wx, at, wt = self.x_amplitude, self.x_omega, self.theta_amplitude, self.theta_omega
        sx, cx = np.sin(wx * t), np.cos(wx * t)
        st, ct = np.sin(wt * t), np.cos(wt * t)
        X = np.stack([ax * sx, at * st, ax * wx * cx, at * wt * ct], axis=-1)
        acc = np.stack([-ax * wx**2 * sx, -at * wt**2 * st], axis=-1)
        return X, acc

    def to_dict(self) -> dict:
        return {
            "x_amplitude_m": self.x_amplitude,
            "x_omega_rad_s": self.x_omega,
            "theta_amplitude_rad": self.theta_amplitude,
            "theta_omega_rad_s": self.theta_omega,
        }


PAPER_REFERENCE = Reference()
STILL = Reference(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Impulse:
    """A rectangular torque pulse through the cart's motor.

    Parameters
    ----------
    amplitude : float
        Motor torque in N m (the cart feels ``amplitude / r`` newtons); default 0.05 N m, i.e.
        7.4 N on the cart, 1.1 A of extra current, inside the motor's linear range.
    width : float
        Duration in s; realised on the 1 kHz grid as a whole number of samples (at least one).
    time : float
        Start time in s.
    """

    amplitude: float = 0.05
    width: float = 0.02
    time: float = 2.0

    def __post_init__(self):
        _finite(self.amplitude, "impulse.amplitude")
        _finite(self.width, "impulse.width", positive=True)
        _finite(self.time, "impulse.time", nonneg=True)

    def to_dict(self) -> dict:
        return {"amplitude_Nm": self.amplitude, "width_s": self.width, "time_s": self.time}


@dataclass(frozen=True)
class Scenario:
    """A named experiment: references and an optional impulse."""

    name: str
    reference: Reference = PAPER_REFERENCE
    impulse: Impulse | None = None

    def __post_init__(self):
        if self.name not in SCENARIOS:
            raise InputError(
                "scenario", self.name, f"unknown scenario; known: {', '.join(SCENARIOS)}"
            )
        if self.name == "impulse" and self.impulse is None:
            raise InputError("impulse", None, "the impulse scenario needs an impulse")
        if self.name == "tracking" and self.impulse is not None:
            raise InputError("impulse", self.impulse, "the tracking scenario has no impulse")

    def to_dict(self) -> dict:
        d = {"name": self.name, "reference": self.reference.to_dict()}
        if self.impulse is not None:
            d["impulse"] = self.impulse.to_dict()
        return d


def make_scenario(
    name, *, reference: Reference | None = None, impulse: Impulse | dict | None = None
) -> Scenario:
    """The scenario ``name`` ('tracking' or 'impulse'); an impulse may be given as a dict of
    ``amplitude``, ``width``, ``time`` (the impulse scenario defaults to :class:`Impulse()`)."""
    ref = PAPER_REFERENCE if reference is None else reference
    if name != "impulse":  # Scenario refuses an unknown name and a tracking run's impulse
        return Scenario(name, ref, impulse)
    if impulse is None:
        impulse = Impulse()
    elif isinstance(impulse, dict):
        unknown = set(impulse) - {"amplitude", "width", "time"}
        if unknown:
            key = sorted(unknown)[0]
            raise InputError(
                f"impulse.{key}", impulse[key], "unknown key; known: amplitude, time, width"
            )
        impulse = Impulse(**impulse)
    elif not isinstance(impulse, Impulse):
        raise InputError("impulse", impulse, "must be an Impulse or a dict")
    return Scenario(name, ref, impulse)
