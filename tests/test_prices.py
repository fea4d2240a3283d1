"""Prices of costly commands against measurement (ctcr.cost, design.execution.budget).

The plants are mass-spring chains (n / 2 unit masses, unit springs, a force on the first mass,
an LQR gain, two measurement delays: positions and velocities, so each delayed matrix has rank
one), the plants on which a map's price was once off by 100-200 times. Small chains are mapped
in full and the price must be within 3 x of the time measured (the constants were fitted on the
same family within 1.5 x; the rest is room for a shared machine). The 60- and 200-state maps are
too long for a test: the command line must price them and refuse them under a 10 s bound,
which also shows that the price came within those 10 s (else the time bound would have ended
the run with exit status 1 instead of the refusal's 2). A point query on the 60-state chain must
be answered by the rightmost roots, not by a map that would never finish.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from ctcr.cost import kernel_cost, map_cost
from ctcr.point import point_stability
from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem
from problems.load import parse_problem
from tests.benchmarks.bench_linear_twin import chain as chain_text
from tests.cluster import ENV
from tests.conftest import ROOT


def _chain(n):
    return parse_problem(chain_text(n))


def test_the_price_grows_with_the_states_and_the_rank():
    prices = [map_cost(_chain(n).system, [0.1, 0.1]).seconds for n in (6, 10, 20)]
    assert prices[0] < prices[1] < prices[2]
    p = _chain(10)
    s = p.system
    # the same plant with full-rank delayed matrices: the Kronecker route, 2 n^2 = 200 per line
    full = DelaySystem(s.A0, [A + 0.1 * np.eye(10) for A in s.A], names=s.names)
    low, high = kernel_cost(s), kernel_cost(full)
    assert "low-rank" in low.what and "Kronecker" in high.what
    assert high.seconds > 3 * low.seconds
    assert low.seconds_max >= 15 * low.seconds * 0.999  # grid doubled to 384 at most


@pytest.mark.slow
@pytest.mark.parametrize("n", [10, 14])
def test_a_chain_map_is_priced_within_3x_of_its_measured_time(n):
    p = _chain(n)
    hi = [b[1] for b in p.box_list]
    price = map_cost(p.system, hi)
    t0 = time.perf_counter()
    m = stability_map(p.system, p.box_list)
    measured = time.perf_counter() - t0
    # the price is of one sweep at grid 48; each doubling (to 96, 192, 384) sweeps again at
    # twice the lines: priced as the sweeps the trace did
    sweeps = sum(2**k for k in range(int(round(np.log2(m.kernel_grid / 48))) + 1))
    priced = price.seconds * sweeps
    print(
        f"\n{n} states: priced {priced:.3g} s ({sweeps} sweep(s) to grid {m.kernel_grid}), "
        f"measured {measured:.3g} s ({price.what})"
    )
    assert m.kernel_grid >= 48  # the kernel was traced: the work priced was done
    assert priced / 3 <= measured <= 3 * priced


@pytest.mark.slow
@pytest.mark.parametrize("n", [60, 200])
def test_a_large_chain_map_is_priced_and_refused_within_10_s(tmp_path, n):
    path = tmp_path / f"chain{n}.toml"
    path.write_text(chain_text(n))
    r = subprocess.run(
        [sys.executable, "-m", "design.cli", "map", str(path), "--max-seconds", "10"],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    print(f"\n{r.stderr!r}")
    assert r.returncode == 2, "not refused (exit 1 would be the 10 s bound running out)"
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert r.stderr.startswith("delaysched: error: analysis.box: would need ~")
    assert f"kernel points of {n} states" in r.stderr
    assert "beyond the time bound 10 s" in r.stderr


@pytest.mark.slow
def test_a_point_of_the_60_state_chain_is_answered_by_the_roots():
    s = _chain(60).system
    tau = [0.005, 0.008]
    (row,) = point_stability(s, [tau], [0.1, 0.1])
    assert row["method"] == "roots"  # the map is priced far above the point's cheap bound
    # independently: the rightmost roots (uncertified, the plain collocation), left of the axis
    r = rightmost_roots(s, np.array(tau), 2, certify=False)
    assert row["verdict"].value == "stable" and row["unstable_roots"] == 0
    assert np.max(np.real(r.roots)) < 0


def _main(argv, capsys):
    from design.cli import main

    code = main(argv)
    return code, capsys.readouterr().err


def test_a_whatif_of_a_million_steps_is_priced_and_refused_at_once(capsys, tmp_path):
    code, err = _main(
        ["whatif", str(ROOT / "problems" / "dc_servo.toml"), "--vary", "alpha=0.5:1.5:1000000"]
        + ["--max-seconds", "60", "--store", str(tmp_path / "store")],
        capsys,
    )
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("delaysched: error: --vary: would need ~")
    assert "1e+06 grades" in err and "beyond the time bound 1 min" in err
    assert not (tmp_path / "store").exists()  # refused before any work


def test_a_schedule_is_priced_before_it_starts(capsys, tmp_path):
    path = tmp_path / "chain60.toml"
    path.write_text(chain_text(60))
    code, err = _main(["schedule", str(path), "--max-seconds", "20"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("delaysched: error: analysis.box: would need ~")
    assert "kernel points of 60 states" in err
