"""The fully actuated cart-pendulum of the seed paper (section II), from its physical parameters.

Linear model (paper eqs. (3)-(5), with the misprint of eq. (4) corrected: the coupling term is
m l x'', see DOMAIN.md section 1):

    (M + m) x'' + m l theta'' + b x' = F = K_T1 I1 / r
    (I + m l^2) theta'' + c theta' + m l x'' + m g l theta = T = K_T2 I2,    I = m l^2 / 3

State X = [x, theta, x', theta'], input [I1, I2]. A and B come from inverting the mass matrix; the
test suite checks them against the printed closed forms of eq. (6).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = ["CartPendulumParameters", "linear_model", "STATE_NAMES", "INPUT_NAMES"]

STATE_NAMES = ("x", "theta", "x_dot", "theta_dot")
INPUT_NAMES = ("I1", "I2")
STATE_UNITS = ("m", "rad", "m/s", "rad/s")


@dataclass(frozen=True)
class CartPendulumParameters:
    """Physical parameters, SI units; defaults as printed in the paper's table (section II)."""

    M: float = 0.911        # cart mass, kg
    m: float = 0.231        # pendulum mass, kg
    l: float = 0.32         # pendulum half length, m
    b: float = 4.55         # viscous friction on the cart, N s/m
    b0: float = 0.25        # Coulomb friction on the cart, N
    c: float = 0.0011       # viscous friction on the hub, N m s/rad
    c0: float = 0.0023      # Coulomb friction on the hub, N m
    K_T1: float = 0.045     # cart motor torque constant, N m/A (the table's single K_t)
    K_T2: float = 0.045     # pendulum motor torque constant, N m/A
    r: float = 0.0068       # pinion radius, m (0.68 cm)
    g: float = 9.8          # gravity, m/s^2

    def __post_init__(self):
        from ctcr.errors import InputError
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
        return self.m * self.l ** 2 / 3.0

    def mass_matrix(self) -> np.ndarray:
        I = self.inertia
        return np.array([[self.M + self.m, self.m * self.l],
                         [self.m * self.l, I + self.m * self.l ** 2]])

    def as_dict(self) -> dict:
        return asdict(self)


def linear_model(p: CartPendulumParameters = CartPendulumParameters()):
    """(A, B) of X' = A X + B I_in for the linearised plant, derived from the parameters."""
    Minv = np.linalg.inv(p.mass_matrix())
    # Generalised forces, linear part: [F - b x', T - c theta' - m g l theta].
    stiffness = np.array([[0.0, 0.0], [0.0, p.m * p.g * p.l]])     # on [x, theta]
    damping = np.array([[p.b, 0.0], [0.0, p.c]])                   # on [x', theta']
    actuation = np.diag([p.K_T1 / p.r, p.K_T2])                    # [I1, I2] -> [F, T]
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ stiffness
    A[2:, 2:] = -Minv @ damping
    B = np.zeros((4, 2))
    B[2:, :] = Minv @ actuation
    return A, B
