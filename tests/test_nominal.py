"""Nominal designs: every solve is checked after solving, failures are reported, never used."""

import numpy as np
import pytest

from ctcr.errors import InputError
from design.nominal.gains import in_region, lmi_design, lqr_design, place_design
from design.nominal.lmi import real_axis_stretch


@pytest.fixture(scope="module")
def plant(case_ii):
    return case_ii.plant_A, case_ii.plant_B


def test_lqr_poles_and_riccati(plant):
    A, B = plant
    Q, R = np.diag([100.0, 100.0, 1.0, 1.0]), np.eye(2)
    d = lqr_design(A, B, Q, R)
    np.testing.assert_allclose(
        np.sort_complex(d.poles), np.sort_complex(np.linalg.eigvals(A - B @ d.K)), rtol=1e-10
    )
    assert np.all(d.poles.real < 0)
    assert d.checks["riccati_residual"] < 1e-8
    # Independent route: scipy's CARE gives the same gain K = R^-1 B^T P.
    from scipy.linalg import solve_continuous_are

    P = solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(d.K, np.linalg.solve(R, B.T @ P), rtol=1e-7, atol=1e-9)


def test_place_puts_the_poles_where_asked(plant):
    A, B = plant
    want = [-1.0, -2.0, [-3.0, 1.0], [-3.0, -1.0]]
    d = place_design(A, B, want)
    got = np.sort_complex(np.linalg.eigvals(A - B @ d.K))
    np.testing.assert_allclose(got, np.sort_complex([-1, -2, -3 + 1j, -3 - 1j]), atol=1e-8)


@pytest.mark.parametrize(
    "region",
    [{"decay": 0.5}, {"disk": {"center": -5.0, "radius": 4.0}}, {"decay": 0.5, "cone": 60.0}],
)
def test_lmi_region_certificate_holds(plant, region):
    A, B = plant
    d = lmi_design(A, B, region)
    assert d.checks["lmi_max_eig"] < 0 and d.checks["X_min_eig"] > 0
    poles = np.linalg.eigvals(A - B @ d.K)
    assert in_region(poles, region, tol=0.0)


def test_lmi_infeasible_region_is_reported(plant):
    A, B = plant
    with pytest.raises(InputError, match="infeasible"):
        lmi_design(A, B, {"decay": 50.0}, max_gain=1.0)


def test_q_not_psd_is_refused(plant):
    A, B = plant
    with pytest.raises(InputError, match="design.nominal.Q"):
        lqr_design(A, B, np.diag([1.0, -1.0, 1.0, 1.0]), np.eye(2))


def test_bad_poles_are_refused(plant):
    A, B = plant
    with pytest.raises(InputError, match="conjugate"):
        place_design(A, B, [-1.0, -2.0, [-3.0, 1.0], [-4.0, -1.0]])
    with pytest.raises(InputError, match="left half-plane"):
        place_design(A, B, [1.0, -2.0, -3.0, -4.0])


# ------------------------------------------------------------------ LMI regions on three plants
#
# The LMI design must be feasible for every region that pole placement reaches (Chilali &
# Gahinet 1996, Thm 2.2: for a fixed closed loop the region LMIs are necessary and sufficient, and
# Y = K X loses nothing), and its gain is compared with the pole-placement gain of the same region.


def _two_mass_spring():
    """Two unit masses, unit spring, force on mass 1; x = [x1, x2, v1, v2]. Controllable, with a
    double pole at 0 (rigid-body mode) and an undamped pair at +-i sqrt(2): the plant of issue 9."""
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-1, 1, 0, 0], [1, -1, 0, 0]], dtype=float)
    return A, np.array([[0.0], [0.0], [1.0], [0.0]])


def _dc_motor_position():
    """DC-motor position servo, x = [theta, omega, i], input the armature voltage (Messner &
    Tilbury, Control Tutorials for MATLAB and Simulink, "DC Motor Position": J = 3.2284e-6
    kg m^2, b = 3.5077e-6 N m s, K = 0.0274 N m/A, R = 4 ohm, L = 2.75e-6 H). Its poles are 0,
    -59.2 and -1.45e6 and the entries of A span eleven orders of magnitude: a scaling test."""
    J, b, K, R, L = 3.2284e-6, 3.5077e-6, 0.0274, 4.0, 2.75e-6
    A = np.array([[0, 1, 0], [0, -b / J, K / J], [0, -K / L, -R / L]])
    return A, np.array([[0.0], [0.0], [1.0 / L]])


def _cart_pendulum():
    from problems.load import load_problem

    p = load_problem("case_ii")
    return p.plant_A, p.plant_B


PLANTS = {
    "two_mass_spring": _two_mass_spring,
    "cart_pendulum": _cart_pendulum,
    "dc_motor_position": _dc_motor_position,
}
DISK = {"center": -3.0, "radius": 2.5}
REGIONS = [
    {"cone": 45.0},
    {"cone": 20.0},
    {"decay": 0.3},
    {"decay": 2.0},
    {"disk": DISK},
    {"decay": 0.3, "cone": 60.0},
    {"cone": 45.0, "disk": DISK},
    {"decay": 1.0, "disk": DISK},
    {"decay": 1.0, "cone": 30.0, "disk": DISK},
]


def _poles_inside(region, n):
    """n distinct poles well inside the region: one complex pair at mid-depth (for n >= 3), the
    rest real, spread over the inner half of the region's stretch of the real axis."""
    lo, hi = real_axis_stretch(region)  # the real axis inside the region: [lo, hi]
    a, b = lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)
    x = 0.5 * (a + b)
    ymax = np.inf
    if "cone" in region:
        ymax = min(ymax, -x * np.tan(np.deg2rad(region["cone"])))
    if "disk" in region:
        c, r = region["disk"]["center"], region["disk"]["radius"]
        ymax = min(ymax, np.sqrt(r**2 - (x - c) ** 2))
    ymax = min(ymax, abs(x))
    poles = [[x, 0.5 * ymax], [x, -0.5 * ymax]] if n >= 3 else []
    reals = np.linspace(a, b, n - len(poles) + 2)[1:-1] if n - len(poles) > 0 else []
    poles += [float(v) for v in reals]
    assert in_region([complex(*q) if isinstance(q, list) else q for q in poles], region)
    return poles


def _best_bound_for(A, B, K, region, eps):
    """min lambda_max(K X K^T) over certificates X >= I of the fixed gain K (an SDP in X):
    the LMI design's optimum can be no larger when this certificate is inside its cap."""
    import cvxpy as cp

    from design.nominal.lmi import region_blocks

    n = A.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    M = (A - B @ K) @ X
    cons = [X >> np.eye(n), K @ X @ K.T << t * np.eye(K.shape[0])]
    cons += [0.5 * (L + L.T) << 0 for L in region_blocks(M, X, region, eps, cp.bmat).values()]
    prob = cp.Problem(cp.Minimize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    assert prob.status in ("optimal", "optimal_inaccurate")
    return float(t.value), float(np.linalg.cond(X.value))


@pytest.mark.parametrize("plant_name", sorted(PLANTS))
@pytest.mark.parametrize("region", REGIONS, ids=lambda r: "+".join(sorted(r)))
def test_lmi_feasible_wherever_place_reaches(plant_name, region, record_property):
    A, B = PLANTS[plant_name]()
    want = _poles_inside(region, A.shape[0])
    Kp = place_design(A, B, want).K  # the region is reachable: a witness
    assert in_region(np.linalg.eigvals(A - B @ Kp), region, tol=0.0)
    d = lmi_design(A, B, region)
    poles = np.linalg.eigvals(A - B @ d.K)
    assert in_region(poles, region, tol=0.0)
    assert d.checks["lmi_max_eig"] < 0 and d.checks["X_min_eig"] > 0
    gain, bound = np.linalg.norm(d.K, 2), d.checks["gain_bound"]
    # ||K||_2 <= sqrt(lambda_max(K X K^T) / lambda_min(X)): a theorem, re-checked on numbers.
    assert gain <= bound * (1 + 1e-9)
    t_place, cond_place = _best_bound_for(A, B, Kp, region, d.checks["margin_eps"])
    ratio = gain / np.linalg.norm(Kp, 2)
    record_property("gain_lmi", float(gain))
    record_property("gain_place", float(np.linalg.norm(Kp, 2)))
    print(
        f"{plant_name} {region}: ||K_lmi|| {gain:.4g} (bound {bound:.4g}), ||K_place|| "
        f"{np.linalg.norm(Kp, 2):.4g}, ratio {ratio:.3g}; place's best bound "
        f"{np.sqrt(t_place):.4g} (cond X {cond_place:.3g}), LMI cap active "
        f"{d.checks['kappa_cap_active']}"
    )
    # What the LMI minimises is the certified bound (nominal.lmi_design, Notes), and the
    # pole-placement gain with its best certificate is a feasible point of that problem, so
    # bound <= sqrt(t_place) whenever that certificate is inside the conditioning cap. The 1e-4
    # relative slack is Clarabel's reduced-accuracy level (tol_gap_rel 1e-8 relaxed to 5e-5,
    # "optimal_inaccurate" accepted after our own check). Certificates with condition number
    # beyond 1e6 are not resolved that well by a 1e-8 interior-point solve (the error in the
    # ill-conditioned direction grows with the condition number), which is the DC motor's case
    # for the disk regions (any certificate has cond X > 1e7 in its physical units); there only
    # the weaker, still exact consequence ||K_lmi|| <= bound_min <= sqrt(t_place) is asserted.
    well_posed = max(cond_place, d.checks["X_condition"]) < 1e6
    if d.checks["kappa_cap_active"] is False and well_posed:
        assert bound <= np.sqrt(t_place) * (1 + 1e-4)
    else:
        assert gain <= np.sqrt(t_place) * (1 + 1e-4)


@pytest.mark.parametrize("region", [{"cone": 45.0}, {"decay": 0.3, "cone": 60.0}])
def test_issue_9_two_mass_spring_regions_are_feasible(region):
    """Issue 9: reported infeasible with I <= X <= 10 I although placing the poles at
    -1 +- 0.5i, -2 +- i puts them inside both regions."""
    A, B = _two_mass_spring()
    Kp = place_design(A, B, [[-1.0, 0.5], [-1.0, -0.5], [-2.0, 1.0], [-2.0, -1.0]]).K
    assert in_region(np.linalg.eigvals(A - B @ Kp), region, tol=0.0)
    d = lmi_design(A, B, region)
    assert in_region(np.linalg.eigvals(A - B @ d.K), region, tol=0.0)
    assert np.linalg.norm(d.K, 2) < np.linalg.norm(Kp, 2)


def test_uncontrollable_mode_outside_region_is_infeasible():
    """A mode feedback cannot move (PBH) outside the region: infeasible, said with the mode."""
    A = np.diag([-0.1, 1.0])
    B = np.array([[0.0], [1.0]])  # the -0.1 mode is uncontrollable
    with pytest.raises(InputError, match=r"infeasible: uncontrollable mode\(s\) -0\.1"):
        lmi_design(A, B, {"decay": 0.5})
    d = lmi_design(A, B, {"decay": 0.05})  # inside the region: feasible
    assert in_region(d.poles, {"decay": 0.05}, tol=0.0)
