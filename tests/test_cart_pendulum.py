"""The paper's plant: A and B from the parameters against the printed closed forms of eq. (6)."""

import numpy as np
import pytest

from problems.cart_pendulum import CartPendulumParameters, linear_model


def printed_eq6(p):
    """The closed forms printed in the seed paper, eq. (6) (these are correct as printed)."""
    M, m, l, b, c, g, r = p.M, p.m, p.l, p.b, p.c, p.g, p.r
    D = 4 * M + m
    A = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, 3 * m * g / D, -4 * b / D, 3 * c / (l * D)],
            [0, -3 * g * (m + M) / (l * D), 3 * b / (l * D), -3 * c * (M + m) / (m * l * l * D)],
        ]
    )
    B = np.array(
        [
            [0, 0],
            [0, 0],
            [4 * p.K_T1 / (r * D), -3 * p.K_T2 / (l * D)],
            [-3 * p.K_T1 / (l * r * D), 3 * (M + m) * p.K_T2 / (m * l * l * D)],
        ]
    )
    return A, B


@pytest.mark.parametrize(
    "params",
    [
        CartPendulumParameters(),
        CartPendulumParameters(M=1.7, m=0.4, l=0.5, b=2.0, c=0.01, K_T1=0.07, K_T2=0.03, r=0.01),
    ],
)
def test_linear_model_matches_eq6(params):
    A, B = linear_model(params)
    A6, B6 = printed_eq6(params)
    np.testing.assert_allclose(A, A6, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(B, B6, rtol=1e-13, atol=1e-13)


def test_open_loop_has_the_cart_integrator_and_is_marginally_stable():
    A, _ = linear_model(CartPendulumParameters())
    lam = np.linalg.eigvals(A)
    assert np.sum(np.abs(lam) < 1e-12) == 1
    assert np.all(lam.real <= 1e-12)


def test_paper_inertia_is_m_l2_over_3():
    assert CartPendulumParameters().inertia == pytest.approx(0.00788, rel=1e-3)


def test_case_gains_stabilise_the_delay_free_plant(case_i, case_ii):
    for prob in (case_i, case_ii):
        lam = np.linalg.eigvals(prob.plant_A - prob.plant_B @ prob.K)
        assert np.all(lam.real < 0)
        np.testing.assert_allclose(
            prob.system.delay_free, prob.plant_A - prob.plant_B @ prob.K, atol=1e-12
        )
