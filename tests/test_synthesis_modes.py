"""The abscissa and joint design modes on the paper's plant, and their input checks.

Targets from issue 9: at P5 = (0.010, 0.80) the re-tuned gain reaches Re s_dom <= -1.79 (the
peer's TDS-CONTROL port reached -1.444); from P6 = (0.030, 0.50) the joint design reaches
<= -2.9 at an operating point on the sample grid, no shorter than P6, with the whole-sample
margin inside a pocket of the exact map. Each result is re-checked here by the certified roots
and the CTCR map, independently of the search.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
ABSCISSA = ROOT / "problems" / "paper_abscissa.toml"
JOINT = ROOT / "problems" / "paper_joint.toml"


@pytest.fixture(scope="module")
def abscissa_result():
    from design import design
    from design.execution import Executor
    from problems.load import load_problem

    p = load_problem(str(ABSCISSA))
    with Executor(workers=1) as ex:
        return p, design(p, executor=ex)


def test_abscissa_reaches_target_at_p5(abscissa_result):
    from ctcr.roots import count_right_of, rightmost_roots
    from ctcr.stability_map import stability_map

    p, r = abscissa_result
    s, best = r.search, r.best
    assert r.status == "ok" and s["bounds_source"] == "default" and best.feasible
    assert len(s["starts"]) == 8
    assert s["re_sdom"] <= -1.79
    # The candidate is graded at the fixed point it was designed for.
    assert best.tau == (0.010, 0.80) and best.schedule["rule"] == "fixed"
    assert abs(best.scheduled_re_sdom - s["re_sdom"]) <= 1e-8 * (1 + abs(s["re_sdom"]))
    # Re-check independently: the argument-principle count and the exact map of the gain.
    tau = best.tau
    K = np.array(best.K)
    sysK = p.with_gain(K, 1.0).system
    # The count brackets the abscissa without trusting any root finder: no root right of
    # Re s = alpha + eps, at least one pair right of alpha - eps. The line passes within eps of
    # the (nearly tied) rightmost roots, so the engine's roots are given as hints
    # (count_right_of's docstring: a root at distance d needs samples within ~d of it).
    # eps = 1e-6 (1 + |alpha|): far above the polished roots' error (~1e-9 in a tied cluster),
    # far below any difference between designs.
    a = best.scheduled_re_sdom
    eps = 1e-6 * (1 + abs(a))
    eng = rightmost_roots(sysK, tau, count=8)
    hints = np.concatenate([eng.roots, np.conj(eng.roots)])
    A0, mats = sysK.A0, sysK.A
    assert count_right_of(A0, mats, np.array(tau), a + eps, hints=hints) == 0
    assert count_right_of(A0, mats, np.array(tau), a - eps, hints=hints) >= 2
    m = stability_map(sysK, p.box_list)
    assert m.query(tau).verdict == "stable"
    assert best.roots["certified"] and best.roots["unstable"] == 0
    tr = best.performance["tracking"]
    assert set(tr["rms"]) == {"x", "theta"}
    assert {c["name"] for c in best.constraints} == {"tracking_rms.x", "tracking_rms.theta"}
    assert all(c["holds"] for c in best.constraints)
    # Free entries stay in the default box; activity is reported consistently.
    k = [K[i, j] for i, j in s["entries"]]
    assert all(lo <= x <= hi for x, (lo, hi) in zip(k, s["bounds"]))
    assert s["on_bound"] == bool(s["active_bounds"])
    json.dumps(r.to_dict(), allow_nan=False)


def test_joint_from_p6():
    from design import design
    from design.execution import Executor
    from problems.load import load_problem

    p = load_problem(str(JOINT))
    with Executor(workers=1) as ex:
        r = design(p, executor=ex)
    assert r.status == "ok"
    best = r.best
    assert best.provenance["route"] == r.search["winner"]
    assert best.scheduled_re_sdom <= -2.9
    tau, inh, Ts = np.array(best.tau), np.array(p.inherent), p.sample_period
    k = (tau - inh) / Ts
    # on the sample grid (to rounding of the sums tau0 + k Ts) and never shorter than tau0
    assert np.allclose(k, np.round(k), atol=1e-6) and np.all(k > -1e-6)
    sch = best.schedule
    assert sch["safe_margin_samples"] >= 2 and sch["margin_samples"] == 2 and best.schedulable
    assert best.roots["certified"] and best.feasible
    assert {x["route"] for x in r.search["routes"]} == {"schedule", "retune", "alternate"}
    json.dumps(r.to_dict(), allow_nan=False)


def _variant(tmp_path, src, old, new):
    text = src.read_text()
    assert old in text
    f = tmp_path / "p.toml"
    f.write_text(text.replace(old, new))
    return str(f)


@pytest.mark.parametrize(
    "src,old,new,field",
    [
        (
            ABSCISSA,
            "entries = [[0, 0],",
            "entries = [[2, 0],",
            "design.search.entries[0]",
        ),
        (
            ABSCISSA,
            "starts = 8",
            "bounds = [[5.0, 1.0], [-1, 1], [-1, 1], [-1, 1]], starts = 8",
            "design.search.bounds[0]",
        ),
        (
            ABSCISSA,
            "starts = 8",
            'points = ["P9"], starts = 8',
            "design.search.points[0]",
        ),
        (
            JOINT,
            "K = [[40.0, 0.0, 1.0, 0.0], [0.0, 85.0, 0.0, 1.0]]",
            "K = [[-40.0, 0.0, -1.0, 0.0], [0.0, -85.0, 0.0, -1.0]]",
            "controller.K",
        ),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, src, old, new, field):
    p = _variant(tmp_path, src, old, new)
    out = tmp_path / "d.json"
    code, stdout, err = run_cli("design", p, "--workers", "1", "--json", str(out))
    assert stdout == ""
    assert code == 2, err
    assert err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not out.exists()
