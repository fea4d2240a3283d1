"""Rightmost roots: closed forms, zero delay, random systems against CTCR, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import lambertw

from ctcr.errors import ConsistencyError, InputError
from ctcr.point import point_stability
from ctcr.roots import (
    RESIDUAL_TOL,
    RootsResult,
    check_against_ctcr,
    count_right_of,
    rightmost_roots,
)
from ctcr.single import single_delay_map
from ctcr.stability_map import stability_map
from design.jobs.stages import point_roots
from ctcr.system import DelaySystem
from tests.conftest import run_cli

# x' = -x(t - 1): the rightmost pair is W_0(-1) (the issue's closed form, 16 digits).
LAMBERT_TAU1 = complex(-0.3181315052047642, 1.3372357014306893)


def lambert_roots(a: float, tau: float, branches: int = 6):
    """Roots of s + a exp(-s tau) = 0: s = W_k(-a tau) / tau, rightmost first (independent
    route)."""
    vals = [lambertw(-a * tau, k) / tau for k in range(-branches, branches + 1)]
    return np.array(sorted(vals, key=lambda z: (-z.real, -z.imag)))


def test_lambert_w_rightmost_pair():
    r = rightmost_roots(DelaySystem([[0.0]], [[[-1.0]]]), [1.0], 2)
    assert r.status == "certified"
    assert abs(r.roots[0] - LAMBERT_TAU1) < 1e-14
    assert abs(r.roots[1] - LAMBERT_TAU1.conjugate()) < 1e-14


@pytest.mark.parametrize("a,tau", [(1.0, 1.0), (1.0, 0.3), (2.5, 1.7), (-0.5, 2.0)])
def test_lambert_w_six_rightmost(a, tau):
    r = rightmost_roots(DelaySystem([[0.0]], [[[-a]]]), [tau], 6)
    ref = lambert_roots(a, tau)
    assert r.certified
    assert np.max(np.abs(r.roots - ref[: r.roots.size])) < 1e-11 * (1 + np.abs(ref[0]))
    assert np.all(r.residuals < 1e-14)
    # independent count: Lambert roots right of the cut
    all_ref = lambert_roots(a, tau, 60)
    assert r.counted == int(np.sum(all_ref.real > r.cut))


def test_count_right_of_matches_lambert():
    a, tau = 1.0, 1.0
    ref = lambert_roots(a, tau, 60)
    for sigma in (0.5, -0.2, -1.0, -2.3, -2.9):
        k = count_right_of(np.array([[0.0]]), (np.array([[-a]]),), np.array([tau]), sigma)
        assert k == int(np.sum(ref.real > sigma))


def test_zero_delay_gives_eigenvalues():
    rng = np.random.default_rng(7)
    A0 = rng.standard_normal((5, 5))
    A = [rng.standard_normal((5, 5)) for _ in range(2)]
    sys_ = DelaySystem(A0, A)
    r = rightmost_roots(sys_, [0.0, 0.0], 5)
    ev = np.linalg.eigvals(A0 + A[0] + A[1])
    ev = np.array(sorted(ev, key=lambda z: (-z.real, -z.imag)))
    assert r.status == "exact" and r.N == 0
    assert np.allclose(r.roots, ev[: r.roots.size], atol=1e-12)
    # one zero delay is folded into A0 exactly: same roots as the one-delay system
    r2 = rightmost_roots(sys_, [0.0, 0.4], 6)
    r1 = rightmost_roots(DelaySystem(A0 + A[0], [A[1]]), [0.4], 6)
    assert np.allclose(r2.roots, r1.roots, atol=1e-12)


def _random_system(rng, n, m, rank_one):
    A0 = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    mats = []
    for _ in range(m):
        if rank_one:
            mats.append(np.outer(rng.standard_normal(n), rng.standard_normal(n)))
        else:
            mats.append(0.7 * rng.standard_normal((n, n)))
    return DelaySystem(A0, mats)


@pytest.mark.parametrize("seed", range(12))
def test_random_systems_residuals_and_ctcr_count(seed):
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(2, 7))
    m = 1 + seed % 2
    rank_one = seed % 4 >= 2
    sys_ = _random_system(rng, n, m, rank_one)
    tau = rng.uniform(0.05, 2.0, m)
    r = rightmost_roots(sys_, tau, 6)
    assert r.certified, r.notes
    assert np.all(r.residuals <= RESIDUAL_TOL)
    # residuals recomputed independently from the characteristic matrix
    for z in r.roots:
        D = sys_.delta(z, tau)
        size = (
            abs(z)
            + sum(np.linalg.norm(M, 2) * abs(np.exp(-z * t)) for M, t in zip(sys_.A, tau))
            + np.linalg.norm(sys_.A0, 2)
        )
        assert np.linalg.svd(D, compute_uv=False)[-1] / size < RESIDUAL_TOL
    out = check_against_ctcr(sys_, tau)
    assert out["verdict"] == "boundary" or out["ctcr"] == out["roots"]


def test_ctcr_disagreement_raises():
    sys_ = DelaySystem([[0.0]], [[[-1.0]]])
    # at tau = 2 the pair W_0(-2)/2 is unstable (tau > pi/2): a result that claims none
    fake = RootsResult(
        (2.0,), np.array([-0.1 + 1j, -0.1 - 1j]), np.zeros(2), 20, "certified", -0.5, 2, ()
    )
    with pytest.raises(ConsistencyError, match=r"tau = \[2.0\]"):
        check_against_ctcr(sys_, [2.0], fake)
    assert check_against_ctcr(sys_, [2.0])["ctcr"] == 2


def test_cap_is_reported_not_silent():
    r = rightmost_roots(DelaySystem([[0.0]], [[[-1.0]]]), [30.0], 6, N_max=16)
    assert r.status == "cap" and not r.certified
    assert any("cap" in note for note in r.notes)


def test_input_errors():
    sys_ = DelaySystem([[0.0]], [[[-1.0]]])
    with pytest.raises(InputError, match="count"):
        rightmost_roots(sys_, [1.0], 0)
    with pytest.raises(InputError, match="one value per delay"):
        rightmost_roots(sys_, [1.0, 2.0])
    with pytest.raises(InputError, match="non-negative"):
        rightmost_roots(sys_, [-1.0])


def test_three_delays_point_stability():
    rng = np.random.default_rng(3)
    n = 3
    A0 = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
    A = [0.8 * rng.standard_normal((n, n)) for _ in range(3)]
    sys3 = DelaySystem(A0, A)
    # equal delays: the one-delay system with A1 + A2 + A3, whose CTCR map is exact
    single = single_delay_map(A0, sum(A), 0.0, 3.0)
    for t in (0.2, 0.9, 2.5):
        got = point_stability(sys3, [[t, t, t]])[0]
        nu, on = single.unstable_roots(t)
        if not on:
            assert got["unstable_roots"] == nu
            assert got["verdict"] == ("stable" if nu == 0 else "unstable")
    # third delay zero: the two-delay system with A3 folded into A0
    sys2 = DelaySystem(A0 + A[2], A[:2])
    smap = stability_map(sys2, [[0.0, 2.0], [0.0, 2.0]])
    for p in ([0.3, 1.1], [1.7, 0.4], [1.9, 1.9]):
        got = point_stability(sys3, [p + [0.0]])[0]
        v = smap.query(p)
        if v.verdict != "boundary":
            assert (got["unstable_roots"], got["verdict"]) == (v.unstable_roots, v.verdict)


def test_paper_points_agree_with_ctcr(case_ii, map_case_ii):
    for name, tau in case_ii.points.items():
        r = rightmost_roots(case_ii.system, tau, 4)
        assert r.certified, (name, r.notes)
        check_against_ctcr(case_ii.system, tau, None, map_case_ii)


def test_point_roots_typed_and_plain_data(case_ii):
    by = point_roots(case_ii.system, {"P4": case_ii.points["P4"], "P6": case_ii.points["P6"]})
    json.dumps({n: r.entry() for n, r in by.items()})
    p4, p6 = by["P4"], by["P6"]
    # the sign of Re s_dom agrees with the exact map's count at both points
    assert p4.real < 0 and p4.ctcr_unstable_roots == 0 and p4.unstable_roots == 0 and p4.agree
    assert p6.real > 0 and p6.ctcr_unstable_roots > 0 and p6.agree
    assert p4.time_constant == pytest.approx(1 / abs(p4.real))
    assert p4.entry()["tau"] == list(case_ii.points["P4"])


def test_cli_roots_json():
    code, out, err = run_cli(
        "roots", "case_ii", "--at", "0.025,1.06", "--at", "0.03,0.5", "--count", "3", "--json"
    )
    assert code == 0, err
    data = json.loads(out)
    assert [p["tau"] for p in data["points"]] == [[0.025, 1.06], [0.03, 0.5]]
    for p in data["points"]:
        roots = [complex(a, b) for a, b in p["roots"]]
        assert len(roots) >= 3 and len(p["residuals"]) == len(roots)
        assert all(roots[i].real >= roots[i + 1].real - 1e-12 for i in range(len(roots) - 1))
        assert roots[1] == roots[0].conjugate()
    assert data["points"][0]["roots"][0][0] < 0 < data["points"][1]["roots"][0][0]


@pytest.mark.parametrize(
    "argv,field",
    [
        (["--at", "0.1"], "--at"),
        (["--at", "0.1,-0.2"], "--at"),
        (["--at", "0.1,0.2", "--count", "0"], "--count"),
        (["--at", "0.1,0.2", "--count", "two"], "--count"),
    ],
)
def test_cli_roots_bad_input(argv, field):
    code, out, err = run_cli("roots", "case_ii", *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"delaysched: error: {field}")


def test_count_with_a_root_close_to_the_line_on_case_ii():
    # Regression: at this point a root lies 0.0015 left of the cut 0.0884 and the smooth part of
    # the phase cancelled its half-turn between coarse samples; the count said 4 instead of 2.
    # Independent route: the phase summed on a uniform grid of step 1e-4 (below the distance).
    from ctcr.collocation import delta_batch
    from ctcr.roots import count_right_of, rightmost_roots
    from problems.load import load_problem

    sysm = load_problem("case_ii").system
    tau = np.array((0.2984924623115578, 1.0326633165829144))
    r = rightmost_roots(sysm, tau, count=2)
    assert r.certified and r.roots.size == 2
    near = rightmost_roots(sysm, tau, count=6).roots
    assert count_right_of(sysm.A0, sysm.A, tau, 0.0884, hints=near) == 2
    w = np.linspace(0.0, 47.0, 470001)
    D, _ = delta_batch(sysm.A0, np.array(sysm.A), tau, 0.0884 + 1j * w)
    sign, _ = np.linalg.slogdet(D)
    total = np.angle(sign[1:] / sign[:-1]).sum()
    sW = 0.0884 + 1j * 47.0
    M = sW * np.eye(4) - sysm.delta(sW, tau)
    tail = 4 * (np.pi / 2 - np.angle(sW)) - np.angle(np.linalg.det(np.eye(4) - M / sW))
    assert round(4 / 2 - (total + tail) / np.pi) == 2


# Gains re-tuned by the abscissa design at the paper's P5 and P6 (case II plant): at these
# minimisers of the spectral abscissa three root pairs tie for the rightmost place (within
# ~1e-8 of each other in real part, ~3e-3 apart in frequency), where Newton on det Delta stalls.
TIED = [
    (
        [
            [6.459023884160884, 0.0, 0.4346097822304744, 0.0],
            [0.0, 0.5568396358918902, 0.0, -0.6058695352347284],
        ],
        (0.01, 0.8),
    ),
    (
        [
            [9.529942026970039, 0.0, 1.2834118156593042, 0.0],
            [0.0, -5.752708651283094, 0.0, -0.9705484609158812],
        ],
        (0.03, 0.5),
    ),
]


@pytest.mark.parametrize("K, tau", TIED)
@pytest.mark.parametrize("count", [2, 6])
def test_tied_rightmost_roots_are_all_found_and_certified(case_ii, K, tau, count):
    """Every member of the tied cluster is listed, and the argument principle agrees."""
    sysK = case_ii.with_gain(np.array(K), 1.0).system
    r = rightmost_roots(sysK, tau, count=count)
    assert r.certified, r.notes
    top = r.roots[np.abs(r.roots.real - r.dominant.real) <= 1e-6 * (1 + abs(r.dominant.real))]
    # independent of every root finder: no root right of alpha + eps, six right of alpha - eps
    a, eps = r.dominant.real, 1e-6 * (1 + abs(r.dominant.real))
    A0, mats = sysK.A0, sysK.A
    assert count_right_of(A0, mats, np.array(tau), a + eps, hints=r.roots) == 0
    assert count_right_of(A0, mats, np.array(tau), a - eps, hints=r.roots) == top.size == 6
    # distinct members, each a root to the relative-residual tolerance
    freqs = np.sort(top[top.imag > 0].imag)
    assert freqs.size == 3 and np.all(np.diff(freqs) > 1e-4)
    assert np.all(r.residuals <= RESIDUAL_TOL)
