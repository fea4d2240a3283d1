"""Three feedback plants for the dominant-root map (other than the paper's cart-pendulum).

Used by tests/test_dominant_plants.py (small grids) and the benchmark
tests/benchmarks/bench_dominant_plants.py (200 x 200). Each plant is closed by an LQR gain
(Q = I, R = I, u = -K x) split over two delays, and comes with the box it is mapped on.

- ``two_mass``: two masses m1 = m2 = 1 kg coupled by a spring k = 1 N/m and a damper
  c = 0.02 Ns/m, a force actuator on each mass, one delay per actuator (rows of K); the
  benchmark problem of Wie & Bernstein (J. Guidance 15(5), 1992) with a second actuator.
  Box [0, 0.6]^2 s: stable everywhere, real roots colliding below the dominant pair.
- ``quadruple_tank``: the quadruple-tank process of Johansson (IEEE TCST 8(3), 2000), minimum
  phase setting P-: tank areas 28, 32, 28, 32 cm^2, time constants 62, 90, 23, 30 s, pump gains
  3.33, 3.35 cm^3/Vs, valve splits 0.7, 0.6; one delay per pump (rows of K). Box [0, 40]^2 s:
  a slow process (|s| ~ 0.01-0.1 1/s), unstable beyond a curve.
- ``flexible_joint``: a single-link flexible-joint arm (Spong, J. Dyn. Syst. Meas. Control
  109, 1987) with link and motor inertias 0.1 and 0.05 kg m^2, joint stiffness 20 Nm/rad,
  damping 0.05 and 0.2 Nms/rad, one torque input; the link sensors (q1, q1') and the motor
  sensors (q2, q2') each with their own delay (columns of K). Box [0, 0.3]^2 s, 80 % unstable
  with many unstable roots competing (the dominant branch switches often); at small delays the
  roots beyond the first four lie near Re s ~ -1 / tau.
- ``mass_chain`` (benchmark only, in ``BENCH_PLANTS``): ten states, five unit masses in a row
  joined by springs k = 1 N/m and dampers c = 0.05 Ns/m (and the first to a wall), force
  actuators on the first and the last mass, one delay per actuator (rows of K). Box [0, 0.8]^2 s.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ctcr.system import DelaySystem

__all__ = [
    "BENCH_PLANTS",
    "PLANTS",
    "flexible_joint",
    "lqr",
    "mass_chain",
    "quadruple_tank",
    "two_mass",
]


def lqr(A, B):
    """The LQR gain K (u = -K x) for Q = I, R = I."""
    P = sla.solve_continuous_are(A, B, np.eye(A.shape[0]), np.eye(B.shape[1]))
    return B.T @ P


def two_mass():
    """(system, (tau1_max, tau2_max)) of the two-mass-spring plant, actuator delays."""
    k, c = 1.0, 0.02
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-k, k, -c, c], [k, -k, c, -c]], float)
    B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
    sysm = DelaySystem.from_feedback(A, B, lqr(A, B), [[0], [1]], kind="actuation")
    return sysm, (0.6, 0.6)


def quadruple_tank():
    """(system, (tau1_max, tau2_max)) of the quadruple tank, pump delays."""
    a_t = np.array([28.0, 32.0, 28.0, 32.0])
    T = np.array([62.0, 90.0, 23.0, 30.0])
    k1, k2, g1, g2 = 3.33, 3.35, 0.7, 0.6
    A = np.diag(-1.0 / T)
    A[0, 2] = a_t[2] / (a_t[0] * T[2])
    A[1, 3] = a_t[3] / (a_t[1] * T[3])
    B = np.array(
        [
            [g1 * k1 / a_t[0], 0],
            [0, g2 * k2 / a_t[1]],
            [0, (1 - g2) * k2 / a_t[2]],
            [(1 - g1) * k1 / a_t[3], 0],
        ]
    )
    sysm = DelaySystem.from_feedback(A, B, lqr(A, B), [[0], [1]], kind="actuation")
    return sysm, (40.0, 40.0)


def flexible_joint():
    """(system, (tau1_max, tau2_max)) of the flexible-joint arm, measurement delays."""
    J1, J2, ks, c1, c2 = 0.1, 0.05, 20.0, 0.05, 0.2
    # states q1, q2, q1', q2' (link, motor)
    A = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-ks / J1, ks / J1, -c1 / J1, 0],
            [ks / J2, -ks / J2, 0, -c2 / J2],
        ]
    )
    B = np.array([[0.0], [0.0], [0.0], [1.0 / J2]])
    sysm = DelaySystem.from_feedback(A, B, lqr(A, B), [[0, 2], [1, 3]], kind="measurement")
    return sysm, (0.3, 0.3)


PLANTS = {"two_mass": two_mass, "quadruple_tank": quadruple_tank, "flexible_joint": flexible_joint}


def mass_chain():
    """(system, (tau1_max, tau2_max)) of the five-mass chain (10 states), actuator delays."""
    m, k, c = 5, 1.0, 0.05
    L = np.zeros((m, m))
    for i in range(m):
        L[i, i] = 2.0 if i < m - 1 else 1.0  # the first mass tied to a wall, the last free
        if i + 1 < m:
            L[i, i + 1] = L[i + 1, i] = -1.0
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-k * L, -c * L]])
    B = np.zeros((2 * m, 2))
    B[m, 0] = B[2 * m - 1, 1] = 1.0
    sysm = DelaySystem.from_feedback(A, B, lqr(A, B), [[0], [1]], kind="actuation")
    return sysm, (0.8, 0.8)


BENCH_PLANTS = dict(PLANTS, mass_chain=mass_chain)
