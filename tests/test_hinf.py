"""ctcr.hinf: the H-infinity norm of delayed closed loops, exactly in the frequency domain.

Checked against a dense frequency sweep (400,001 points up to the proven frequency bound) at two
delay points of each plant of problems/, against python-control's Hamiltonian bisection
(control.norm(..., "inf", method="scipy")) for the delay-free loops, and against closed forms.
"""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

from ctcr.errors import InputError
from ctcr.hinf import hinf_norm, sigma_max
from ctcr.system import DelaySystem
from problems.load import load_problem

ROOT = Path(__file__).resolve().parents[1]
PLANTS = ("two_mass_spring", "quadruple_tank", "quarter_car_sensors")


@pytest.fixture(scope="module", params=PLANTS)
def plant(request):
    return load_problem(ROOT / "problems" / f"{request.param}.toml")


@pytest.mark.parametrize("point", ["A", "B"])
def test_hinf_against_a_dense_sweep(plant, point):
    """No sweep point exceeds the norm (beyond rounding: 1e-12 relative), and the sweep's best
    point is within its own resolution of it: at a grid spacing h around a peak of curvature
    kappa the sweep misses at most kappa h^2 / 8; measured 4e-11 to 3e-9 relative, bound 1e-6."""
    tau = plant.points[point]
    h = hinf_norm(plant.system, plant.plant_B, tau)
    assert h.status == "finite" and h.value > 0
    w = np.linspace(0.0, h.omega_max, 400_001)
    s = sigma_max(plant.system, plant.plant_B, tau, w)
    assert s.max() <= h.value * (1 + 1e-12)
    assert s.max() >= h.value * (1 - 1e-6)
    # beyond omega_max the proven bound holds on a sample of frequencies
    c = np.linalg.norm(plant.system.A0, 2) + sum(np.linalg.norm(A, 2) for A in plant.system.A)
    far = h.omega_max * np.array([1.0, 1.5, 3.0, 10.0])
    assert np.all(
        sigma_max(plant.system, plant.plant_B, tau, far)
        <= np.linalg.norm(plant.plant_B, 2) / (far - c) * (1 + 1e-12)
    )
    json.dumps(h.to_dict(), allow_nan=False)


def test_delay_free_against_python_control(plant):
    """At zero delay G = (sI - (A - BK))^-1 B, a rational matrix: python-control's bisection on
    the Hamiltonian (tol 1e-10) is the independent reference. Its scipy method needs a square
    system, so B is padded with zero columns (which leaves sigma_max unchanged); agreement
    measured 1e-12 relative, bound 1e-8."""
    tau = [0.0] * plant.system.m
    h = hinf_norm(plant.system, plant.plant_B, tau)
    n, p = plant.plant_B.shape
    Bp = np.hstack([plant.plant_B, np.zeros((n, n - p))])
    ref = control.norm(
        control.ss(plant.system.delay_free, Bp, np.eye(n), np.zeros((n, n))),
        "inf",
        tol=1e-10,
        method="scipy",
    )
    assert h.value == pytest.approx(ref, rel=1e-8)


def test_scalar_closed_forms():
    """x' = -a x - b x(t - tau) + w: at tau = 0 ||G|| = 1/(a + b) at omega = 0; with a > b > 0
    the peak of 1/|i w + a + b e^{-i w tau}| is found and is at least the static 1/(a+b)."""
    s = DelaySystem([[-2.0]], [[[-1.0]]])
    h0 = hinf_norm(s, [[1.0]], [0.0])
    assert h0.value == pytest.approx(1 / 3, rel=1e-12) and h0.frequency == pytest.approx(0.0)
    h = hinf_norm(s, [[1.0]], [1.0])
    w = np.linspace(0, h.omega_max, 200_001)
    exact = 1 / np.abs(1j * w + 2 + np.exp(-1j * w))
    assert h.value == pytest.approx(exact.max(), rel=1e-8)


def test_unstable_and_on_axis_say_so():
    s = DelaySystem([[0.5]], [[[-0.1]]])
    h = hinf_norm(s, [[1.0]], [0.1])
    assert h.status == "unstable" and h.value is None and "not in H-infinity" in h.reason
    d = h.to_dict()
    assert d["value"] is None and d["reason"]
    json.dumps(d, allow_nan=False)
    # x' = -x(t - pi/2): roots +-i on the axis
    s2 = DelaySystem([[0.0]], [[[-1.0]]])
    h2 = hinf_norm(s2, [[1.0]], [np.pi / 2])
    assert h2.status == "infinite" and h2.value is None


def test_bad_input_names_the_field():
    s = DelaySystem([[-1.0]], [[[-0.1]]])
    with pytest.raises(InputError) as exc:
        hinf_norm(s, [[1.0], [2.0]], [0.1])
    assert exc.value.field == "B_in"
    with pytest.raises(InputError) as exc:
        hinf_norm(s, [[1.0]], [-0.1])
    assert exc.value.field == "tau"
