"""Benchmark: the digital twin, 10 s of simulated time at 1 kHz.

Run: .venv/bin/python tests/benchmarks/bench_twin.py

Prints, measured side by side in one run, for the tracking scenario at P1 (case I, case II) and
at P4 of case II (the longest hold buffer, 1060 samples):
- the wall time of one run (best and median of repeated runs) and its ratio to real time,
- for comparison, the same run with the sample-by-sample integration done by scipy's solve_ivp
  (DOP853) instead of the twin's fixed-step RK4, timed on 1 s and scaled to 10 s.
Target (issue 4): 10 s simulated in 1 s or less, i.e. a real-time ratio of at least 10.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from scipy.integrate import solve_ivp  # noqa: E402

from design.twin import simulate  # noqa: E402
from problems.cart_pendulum import nonlinear_dynamics  # noqa: E402
from problems.load import load_problem  # noqa: E402

SIMULATED = 10.0


def time_twin(problem, tau, repeats=5):
    simulate(problem, at=tau, scenario="tracking", duration=1.0)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate(problem, at=tau, scenario="tracking", duration=SIMULATED)
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), res


def time_solve_ivp_per_sample(problem, res, seconds=1.0):
    """The plant integration alone, with solve_ivp restarted at every sample (the alternative
    the twin's docstring rejects), on the first ``seconds`` of a recorded run."""
    f = nonlinear_dynamics(problem.parameters)
    ts = res.delays.sample_period
    y = res.state[0].copy()
    n = int(round(seconds / ts))
    t0 = time.perf_counter()
    for k in range(n):
        I1, I2 = res.inputs[k]
        y = solve_ivp(
            lambda t, z: f(*z, I1, I2), (0.0, ts), y, method="DOP853", rtol=1e-9, atol=1e-12
        ).y[:, -1]
    return (time.perf_counter() - t0) * SIMULATED / seconds


def main():
    cases = [("case_i", "P1"), ("case_ii", "P1"), ("case_ii", "P4")]
    print(f"digital twin: {SIMULATED:g} s simulated at 1 kHz, tracking scenario (eq. 14)")
    print(
        f"{'case':8} {'point':5} {'best s':>8} {'median s':>9} {'x real time':>12} "
        f"{'solve_ivp/sample s':>19} {'ratio':>6}"
    )
    worst = 0.0
    for case, point in cases:
        prob = load_problem(case)
        best, med, res = time_twin(prob, prob.points[point])
        ivp = time_solve_ivp_per_sample(prob, res)
        worst = max(worst, best)
        print(
            f"{case:8} {point:5} {best:8.3f} {med:9.3f} {SIMULATED / best:12.1f} "
            f"{ivp:19.2f} {ivp / best:6.1f}"
        )
    verdict = "meets" if worst <= 1.0 else "MISSES"
    print(
        f"slowest best time {worst:.3f} s for {SIMULATED:g} s simulated: {verdict} the 1 s target"
    )


if __name__ == "__main__":
    main()
