"""Quick seeded fuzz: CTCR verdicts and counts against certified rightmost roots.

A small subset of the campaign in tests/benchmarks/bench_ctcr_fuzz.py (same generator,
tests/fuzz_cases.py, different seeds): one system per structural class, six points each. The
reference is the certified rightmost roots (collocation, Newton, argument principle); points
within :data:`tests.fuzz_cases.NEAR_AXIS` of a boundary are skipped.
"""

import pytest

from tests.fuzz_cases import CLASSES, Tally, make_case, run_case

QUICK_SEED = 7


@pytest.mark.parametrize("kind", CLASSES)
def test_fuzz_quick(kind):
    tally, failures = Tally(), []
    run_case(make_case(kind, QUICK_SEED), tally, failures)
    assert not failures, failures
    assert tally.wrong_verdicts == tally.wrong_counts == tally.consistency_errors == 0
    assert tally.compared + tally.boundary + tally.ill_posed * 6 >= 3, tally.line()


# Campaign cases (bench_ctcr_fuzz.py, seeds 1000 + i) that once failed, with their causes:
# - offset_box 1001: a low-frequency curve crossing the tau1 axis near the box corner, between
#   two vertices outside the box; the chord was never subdivided (its relevance was judged at
#   its lowest frequency) nor kept (no vertex inside the box), so the path along tau1 missed it.
# - symmetric 1008, 1010: A_k = -k I with nearly equal eigenvalues of A0: branches side by side
#   at the same omega, paired across in the kernel sweep (and 300 s spent doubling the grid).
@pytest.mark.parametrize(
    "kind,seed", [("offset_box", 1001), ("symmetric", 1008), ("symmetric", 1010)]
)
def test_fuzz_regressions(kind, seed):
    tally, failures = Tally(), []
    run_case(make_case(kind, seed), tally, failures)
    assert not failures, failures
    assert tally.compared >= 4, tally.line()


def test_kernel_branches_of_nearly_equal_eigenvalues_stay_apart():
    # symmetric 1008: A0 symmetric with eigenvalues -0.5313 and -0.5199, A_k = -k_k I, so the
    # branch of eigenvalue mu is mu - k1 cos nu1 - k2 cos nu2 = 0: each curve keeps one mu.
    import numpy as np

    from ctcr.kernel import trace_kernel

    sysm = make_case("symmetric", 1008).system
    k1, k2 = -sysm.A[0][0, 0], -sysm.A[1][0, 0]
    kern = trace_kernel(sysm.A0, *sysm.A)
    assert kern.grid == 48 and not kern.remarks
    mus = np.linalg.eigvalsh(sysm.A0)
    seen = []
    for cv in kern.curves:
        mu = k1 * np.cos(cv.nu[:, 0]) + k2 * np.cos(cv.nu[:, 1])
        assert np.ptp(mu) < 1e-9
        seen.append(mus[np.argmin(np.abs(mus - mu[0]))])
    assert len(set(np.round(seen, 6))) == 3  # the three eigenvalues with |mu| < k1 + k2
