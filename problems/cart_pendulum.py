"""The fully actuated cart-pendulum of the seed paper (section II), from its physical parameters.

Linear model (paper eqs. (3)-(5), with the misprint of eq. (4) corrected: the coupling term is
m l x'', see docs/theory.md, section 1):

    (M + m) x'' + m l theta'' + b x' = F = K_T1 I1 / r
    (I + m l^2) theta'' + c theta' + m l x'' + m g l theta = T = K_T2 I2,    I = m l^2 / 3

State X = [x, theta, x', theta'], input [I1, I2]. A and B come from inverting the mass matrix; the
test suite checks them against the printed closed forms of eq. (6).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from ctcr.errors import InputError

__all__ = [
    "CartPendulumParameters",
    "linear_model",
    "nonlinear_dynamics",
    "STATE_NAMES",
    "INPUT_NAMES",
    "STATE_UNITS",
    "PARAMETER_UNITS",
    "PARAMETER_MEANINGS",
]

STATE_NAMES = ("x", "theta", "x_dot", "theta_dot")
INPUT_NAMES = ("I1", "I2")
STATE_UNITS = ("m", "rad", "m/s", "rad/s")

#: The unit and meaning of each physical parameter (the paper's table in section II).
PARAMETER_UNITS = {
    "M": "kg",
    "m": "kg",
    "l": "m",
    "b": "N s/m",
    "b0": "N",
    "c": "N m s/rad",
    "c0": "N m",
    "K_T1": "N m/A",
    "K_T2": "N m/A",
    "r": "m",
    "g": "m/s^2",
}
PARAMETER_MEANINGS = {
    "M": "cart mass",
    "m": "pendulum mass",
    "l": "pendulum half length",
    "b": "viscous friction, cart",
    "b0": "Coulomb friction, cart",
    "c": "viscous friction, hub",
    "c0": "Coulomb friction, hub",
    "K_T1": "torque constant, cart motor",
    "K_T2": "torque constant, hub motor",
    "r": "pinion radius",
    "g": "gravity",
}


@dataclass(frozen=True)
class CartPendulumParameters:
    """Physical parameters, SI units; defaults as printed in the paper's table (section II)."""

    M: float = 0.911  # cart mass, kg
    m: float = 0.231  # pendulum mass, kg
    l: float = 0.32  # pendulum half length, m
    b: float = 4.55  # viscous friction on the cart, N s/m
    b0: float = 0.25  # Coulomb friction on the cart, N
    c: float = 0.0011  # viscous friction on the hub, N m s/rad
    c0: float = 0.0023  # Coulomb friction on the hub, N m
    K_T1: float = 0.045  # cart motor torque constant, N m/A (the table's single K_t)
    K_T2: float = 0.045  # pendulum motor torque constant, N m/A
    r: float = 0.0068  # pinion radius, m (0.68 cm)
    g: float = 9.8  # gravity, m/s^2

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
                raise InputError(f"plant.parameters.{f.name}", v, "must be a finite number")
            if f.name in ("M", "m", "l", "K_T1", "K_T2", "r") and v <= 0:
                raise InputError(f"plant.parameters.{f.name}", v, "must be positive")
            if v < 0:
                raise InputError(f"plant.parameters.{f.name}", v, "must not be negative")

    @property
    def inertia(self) -> float:
        """I = m l^2 / 3, the pendulum's moment of inertia about its centre of gravity."""
        return self.m * self.l**2 / 3.0

    def mass_matrix(self) -> np.ndarray:
        I = self.inertia
        return np.array(
            [[self.M + self.m, self.m * self.l], [self.m * self.l, I + self.m * self.l**2]]
        )

    def to_dict(self) -> dict:
        return asdict(self)


def linear_model(p: CartPendulumParameters = CartPendulumParameters()):
    """(A, B) of X' = A X + B I_in for the linearised plant, derived from the parameters."""
    Minv = np.linalg.inv(p.mass_matrix())
    # Generalised forces, linear part: [F - b x', T - c theta' - m g l theta].
    stiffness = np.array([[0.0, 0.0], [0.0, p.m * p.g * p.l]])  # on [x, theta]
    damping = np.array([[p.b, 0.0], [0.0, p.c]])  # on [x', theta']
    actuation = np.diag([p.K_T1 / p.r, p.K_T2])  # [I1, I2] -> [F, T]
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ stiffness
    A[2:, 2:] = -Minv @ damping
    B = np.zeros((4, 2))
    B[2:, :] = Minv @ actuation
    return A, B


def nonlinear_dynamics(
    p: CartPendulumParameters = CartPendulumParameters(),
    *,
    coulomb: bool = True,
    velocity_scale=(1e-3, 1e-3),
):
    """The right-hand side of the nonlinear model, paper eqs. (1)-(2), as a fast scalar function.

    .. math::

        (M + m) x'' + m l \\cos\\theta\\, \\theta'' - m l \\theta'^2 \\sin\\theta + F_{fric} = F
        = K_{T1} I_1 / r

        (I + m l^2) \\theta'' + T_{fric} + m l \\cos\\theta\\, x'' + m g l \\sin\\theta = T
        = K_{T2} I_2

    with ``F_fric = b x' + b0 sgn(x')`` and ``T_fric = c theta' + c0 sgn(theta')`` (eq. (5) for
    F and T, with the misprinted K_r read as K_T; docs/theory.md, section 1). The 2x2 mass matrix is
    inverted in closed form; its determinant ``(M+m)(I+ml^2) - (ml cos theta)^2`` is positive
    for every theta because ``I > 0``.

    Coulomb friction: ``sgn(v)`` is replaced by ``tanh(v / v_s)`` with the velocity scale
    ``velocity_scale = (v_s for x' in m/s, v_s for theta' in rad/s)``. The regularised force is
    smooth, so a fixed-step integrator keeps its order across velocity reversals; the price is a
    creep velocity of at most about ``3 v_s`` while the force is below the breakaway level
    (``atanh(0.995) = 3``). The default 1e-3 is far below what the rig can observe: the x encoder
    resolves 23 um per 1 ms sample (0.023 m/s) and the theta encoder 1.5e-3 rad per sample
    (1.5 rad/s). The stiffest linearised rate it introduces is ``b0 / v_s`` divided by the
    effective cart mass, about 260 1/s for the printed parameters.

    Parameters
    ----------
    p : CartPendulumParameters
    coulomb : bool
        ``False`` drops the Coulomb terms (b0, c0); the viscous terms b, c always stay (they are
        part of the linear model's A).
    velocity_scale : (float, float)
        Regularisation scales ``v_s`` of ``sgn(x')`` and ``sgn(theta')``.

    Returns
    -------
    callable
        ``f(x, theta, x_dot, theta_dot, I1, I2) -> (x_dot, theta_dot, x_ddot, theta_ddot)``,
        plain floats in and out.
    """
    vs1, vs2 = (float(v) for v in velocity_scale)
    if not (vs1 > 0 and vs2 > 0 and math.isfinite(vs1) and math.isfinite(vs2)):
        raise InputError("velocity_scale", velocity_scale, "must be two positive numbers")
    M11 = p.M + p.m
    M22 = p.inertia + p.m * p.l**2
    ml = p.m * p.l
    mgl = p.m * p.g * p.l
    b, c = p.b, p.c
    b0, c0 = (p.b0, p.c0) if coulomb else (0.0, 0.0)
    kF, kT = p.K_T1 / p.r, p.K_T2
    cos, sin, tanh = math.cos, math.sin, math.tanh

    def f(x, th, v, w, I1, I2):
        ct, st = cos(th), sin(th)
        r1 = kF * I1 - b * v - b0 * tanh(v / vs1) + ml * w * w * st
        r2 = kT * I2 - c * w - c0 * tanh(w / vs2) - mgl * st
        m12 = ml * ct
        det = M11 * M22 - m12 * m12
        return v, w, (M22 * r1 - m12 * r2) / det, (M11 * r2 - m12 * r1) / det

    return f
