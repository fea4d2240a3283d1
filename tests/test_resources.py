"""Bounded work: estimates before it, refusals in one line, answers far out in the delay plane."""

from __future__ import annotations

import numpy as np
import pytest

from ctcr import cost
from ctcr.cost import CostError, Limits
from ctcr.point import point_stability
from ctcr.roots import rhp_roots
from ctcr.system import DelaySystem
from tests.conftest import ROOT, run_cli

AXIS = """
[system]
A0 = [[1.0, 1.0], [-1.0, 1.0]]
A = [ [[-0.5, 0.0], [0.0, -0.5]], [[-0.5, 0.2], [0.0, -0.5]] ]
[analysis]
box = [[0.0, 2.0], [0.0, 2.0]]
"""


def one_line(err: str) -> bool:
    return err.count("\n") == 1 and "Traceback" not in err


def _json_points(out):
    import json

    return json.loads(out)["points"]


def test_far_point_is_answered_and_agrees_with_the_roots(case_ii):
    code, out, err = run_cli("stability", "case_ii", "--at", "20,20", "--json")
    assert code == 0, err
    (p,) = _json_points(out)
    r = rhp_roots(case_ii.system, [20.0, 20.0])
    assert r.certified and r.cut < 0
    assert p["verdict"] == "unstable" and p["unstable_roots"] == r.unstable_count()


def test_roots_on_the_axis_at_zero_do_not_stop_other_points(tmp_path):
    f = tmp_path / "axis.toml"
    f.write_text(AXIS)
    sysm = DelaySystem(
        np.array([[1.0, 1.0], [-1.0, 1.0]]),
        (np.array([[-0.5, 0.0], [0.0, -0.5]]), np.array([[-0.5, 0.2], [0.0, -0.5]])),
    )
    assert np.allclose(np.abs(np.linalg.eigvals(sysm.delay_free).real), 0)  # +-i at tau = 0
    for at in ("0.5,0.5", "1,0.2", "0,1"):
        code, out, err = run_cli("stability", str(f), "--at", at, "--json")
        assert code == 0, err
        (p,) = _json_points(out)
        r = rhp_roots(sysm, [float(v) for v in at.split(",")])
        assert r.certified and p["unstable_roots"] == r.unstable_count()
        assert p["verdict"] == ("stable" if r.unstable_count() == 0 else "unstable")
    code, out, err = run_cli("stability", str(f), "--at", "0,0", "--json")
    assert code == 0 and _json_points(out)[0]["verdict"] == "boundary"


@pytest.mark.parametrize(
    "argv, field",
    [
        (("stability", "case_ii", "--at", "1e308,1"), "--at"),
        (("stability", "case_ii", "--at", "1000,1000"), "--at"),
        (("roots", "case_ii", "--at", "1e308,1"), "--at"),
        (("map", "case_ii", "--box", "0,1000,0,1000", "--json", "-"), "--box"),
        (("simulate", "case_ii", "--at", "0.02,0.01", "--duration", "1e9"), "--duration"),
        (("map", "case_ii", "--max-memory", "lots"), "--max-memory"),
        (("map", "case_ii", "--max-seconds", "-3"), "--max-seconds"),
    ],
)
def test_out_of_reach_is_refused_in_one_line(argv, field, tmp_path):
    code, out, err = run_cli(*argv)
    assert code == 2 and one_line(err) and field in err and out == ""


def test_long_sample_period_is_refused(tmp_path):
    from pathlib import Path

    text = (Path(__file__).parents[1] / "problems" / "case_ii.toml").read_text()
    f = tmp_path / "slow.toml"
    f.write_text(text.replace("sample_period = 0.001", "sample_period = 10"))
    j = tmp_path / "s.json"
    code, out, err = run_cli("simulate", str(f), "--at", "0.02,0.01", "--json", str(j))
    assert code == 2 and one_line(err) and "delays.sample_period" in err
    assert list(tmp_path.iterdir()) == [f]


def test_time_bound_stops_with_one_line():
    code, out, err = run_cli(
        "roots",
        "case_ii",
        "--at",
        "20,20",
        "--at",
        "20,21",
        "--count",
        "40",
        "--max-seconds",
        "0.3",
    )
    assert code == 1 and one_line(err) and "time bound" in err and "0 of 2 points" in err
    assert out == ""


def test_report_time_bound_leaves_nothing_half_written(tmp_path):
    """The report under a time bound: one line, exit 1; no report, figure or temporary file is
    left, only the candidate store's finished grades (complete JSON files a rerun reuses), and
    no output folder at all when nothing was finished."""
    import json

    out = tmp_path / "rep"
    code, _, err = run_cli(
        "report",
        str(ROOT / "problems" / "two_mass_spring.toml"),
        "--quick",
        "--out",
        str(out),
        "--max-seconds",
        "2",
    )
    last = err.strip().splitlines()[-1]
    assert code == 1 and last.startswith("delaysched: time bound:") and "Traceback" not in err
    left = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*"))
    for name in left:
        assert name in ("rep", "rep/.candidates") or (
            name.startswith("rep/.candidates/") and name.endswith(".json")
        ), left
        if name.endswith(".json"):
            json.loads((tmp_path / name).read_text())
    if out.exists():
        assert (out / ".candidates").is_dir()


def test_time_up_is_not_swallowed_by_except_exception():
    import time
    from design.execution import budget

    with pytest.raises(budget.TimeUp):
        with budget.enforced(Limits(0.2, None)):
            try:
                time.sleep(5)
            except Exception:  # noqa: BLE001 - the point of the test
                pass


def test_bounds_are_restored_after_a_command():
    import resource
    import signal

    before = resource.getrlimit(resource.RLIMIT_AS)
    code, _, err = run_cli("stability", "case_ii", "--at", "0.02,0.01")
    assert code == 0, err
    assert resource.getrlimit(resource.RLIMIT_AS) == before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_memory_bound_is_a_hard_limit():
    """A command whose allocation passes the bound ends with the one-line out-of-memory error."""
    import subprocess
    import sys

    code = (
        "import numpy, sys\n"
        "from design.execution import budget\n"
        "from ctcr.cost import Limits\n"
        "with budget.enforced(Limits(None, 2e8)):\n"
        "    try:\n"
        "        numpy.ones(int(1e9))\n"
        "    except MemoryError:\n"
        "        sys.exit(7)\n"
    )
    from tests.conftest import ROOT

    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, timeout=60)
    assert r.returncode == 7, r.stderr


def test_cost_model_orders_and_refuses_large_systems():
    rng = np.random.default_rng(3)
    small = DelaySystem(
        -3 * np.eye(4) + rng.standard_normal((4, 4)),
        tuple(rng.standard_normal((4, 4)) for _ in range(2)),
    )
    big = DelaySystem(
        -30 * np.eye(60) + rng.standard_normal((60, 60)),
        tuple(rng.standard_normal((60, 60)) for _ in range(2)),
    )
    lim = Limits(60.0, 4e9)
    assert lim.fits(cost.kernel_cost(small))
    assert not lim.fits(cost.kernel_cost(big))  # 2 n^2 = 7200 Kronecker pencils
    assert cost.roots_cost(60).seconds < cost.roots_cost(150).seconds
    with pytest.raises(CostError) as exc:
        lim.check(cost.kernel_cost(big), "analysis.box", [[0, 1], [0, 1]], "a smaller box")
    assert exc.value.field == "analysis.box" and "a smaller box" in str(exc.value)
    # a point query of the large system is answered by the roots, the map being refused
    got = point_stability(big, [[0.01, 0.02]], limits=lim)[0]
    assert got["method"] == "roots" and got["verdict"] in ("stable", "unstable")


def test_frequency_bound_holds(case_ii, map_case_ii):
    top = max(float(np.max(c.omega)) for c in map_case_ii.curves)
    assert cost.frequency_bound(case_ii.system) >= top
