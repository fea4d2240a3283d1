"""The reproduction table: one row per claim of the seed paper, agreement decided by rules.

Each rule reads typed values computed by the job (:class:`ClaimNumbers`: the verdicts and
rightmost roots at the points, the fastest point found, the maps, the schedules and the twin
runs) and compares them with the claim (:mod:`design.jobs.paper.claims` holds the claims and
the paper's printed numbers); the rule is stated in the row's note, and no row copies the
paper's number as its result. :func:`reproduction_rows` gives the main job's table (and a
reading's); :func:`case_rows` the rows of one case that the study of ``case_i.toml`` or
``case_ii.toml`` shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from problems.load import load_problem

from design.jobs.paper.claims import (
    PAPER_RE_SDOM,
    PAPER_VERDICTS,
    claim,
    matches_printed,
    printed_decimals,
    says,
)

__all__ = ["ClaimNumbers", "reproduction_rows", "case_rows"]


def _fmt(x, d=3):
    return "n/a" if x is None else f"{x:.{d}f}"


@dataclass(frozen=True)
class ClaimNumbers:
    """What the reproduction rules read, computed for the paper's two cases (or a reading).

    Attributes
    ----------
    verdicts : dict
        Case key ("case_i", "case_ii") -> {point name: the exact map's verdict there}.
    re_sdom : dict
        Case key -> {point name: certified Re s_dom (1/s)}, at least P2 of case I and P3, P4,
        P5 of case II.
    fastest : dict
        Case key -> :class:`design.jobs.stages.FastestPoint`, the fastest stable point found
        reachable from the inherent delays (its ``source`` says where it was searched).
    maps : tuple
        The exact maps (:class:`ctcr.stability_map.StabilityMap`) of case I and case II.
    schedules : dict
        :class:`design.scheduling.schedule.Schedule` by start ("inherent", "P5", "P6",
        "case_i inherent"), from :func:`design.jobs.paper.cases.case_schedules`.
    runs : design.jobs.paper.section_v.SectionV
        The twin runs (``tracking`` by case label, ``disturbance`` by point).
    """

    verdicts: dict
    re_sdom: dict
    fastest: dict
    maps: tuple
    schedules: dict
    runs: object

    def table(self) -> dict:
        """The key numbers the readings' table shows: Re s_dom at P2 (case I), P3, P4, P5
        (case II), the pocket counts and the stable areas of both maps."""
        m1, m2 = self.maps
        return {
            "re_sdom": {
                "case_i P2": self.re_sdom["case_i"]["P2"],
                **{f"case_ii {p}": self.re_sdom["case_ii"][p] for p in ("P3", "P4", "P5")},
            },
            "pockets": {"case_i": len(m1.pockets), "case_ii": len(m2.pockets)},
            "stable_area": {"case_i": float(m1.stable_area), "case_ii": float(m2.stable_area)},
        }


def _fastest(n: ClaimNumbers, case: str, sched, name: str) -> dict:
    """The 'fastest point' rule: ``name`` within 0.01 1/s of the fastest of the search and of the
    schedule from the inherent delays, or faster."""
    b = n.fastest[case]
    re = n.re_sdom[case][name]
    best_re = min(b.real, sched.re_sdom if sched is not None and sched.feasible else np.inf)
    where = b.tau if b.real <= best_re else list(sched.tau)
    shown = "none" if where is None else [round(t, 4) for t in where]
    return {
        "computed": f"fastest point found {shown}, Re s_dom "
        f"{_fmt(best_re)} 1/s ({name}: {_fmt(re)})",
        "agree": re <= best_re + 0.01,
        "note": f"fastest of {b.source} and of the schedule from "
        f"the inherent delays; agree = {name} within 0.01 1/s of it or faster",
    }


def reproduction_rows(n: ClaimNumbers) -> list:
    """One row per claim of the paper; the rule that decides agreement is in each row's note."""
    v1, v2 = n.verdicts["case_i"], n.verdicts["case_ii"]
    d1, d2 = n.re_sdom["case_i"], n.re_sdom["case_ii"]
    schedules = n.schedules
    rows = []
    rows.append(
        {
            **claim("p1_stable"),
            "computed": f"case I {v1['P1']}, case II {v2['P1']}",
            "agree": v1["P1"] == says("case_i", "P1") and v2["P1"] == says("case_ii", "P1"),
        }
    )
    rows.append(
        {
            **claim("p2_re"),
            "computed": f"{_fmt(d1['P2'])} 1/s",
            "agree": matches_printed("case_i", "P2", d1["P2"]),
            "note": "agree = equal when rounded to the paper's two decimals",
        }
    )
    rows.append(
        {**claim("p2_fastest"), **_fastest(n, "case_i", schedules.get("case_i inherent"), "P2")}
    )
    rows.append(
        {
            **claim("p3_re"),
            "computed": f"{_fmt(d2['P3'])} 1/s",
            "agree": matches_printed("case_ii", "P3", d2["P3"]),
            "note": "agree = equal when rounded to the paper's two decimals",
        }
    )
    rows.append({**claim("p3_fastest"), **_fastest(n, "case_ii", schedules.get("inherent"), "P3")})
    rows.append(
        {
            **claim("p4_stable_re"),
            "computed": f"{v2['P4']}, {_fmt(d2['P4'])} 1/s",
            "agree": v2["P4"] == says("case_ii", "P4")
            and matches_printed("case_ii", "P4", d2["P4"]) is True,
            "note": "agree = stable and equal to -0.8 at one decimal",
        }
    )
    same = schedules.get("P5")
    rows.append(
        {
            **claim("p5_stable"),
            "computed": f"{v2['P5']} (Re s_dom {_fmt(d2['P5'])} 1/s)",
            "agree": v2["P5"] == says("case_ii", "P5"),
        }
    )
    if same is not None and same.feasible:
        rows.append(
            {
                **claim("p5_schedule"),
                "computed": f"P5 -> {[round(t, 4) for t in same.tau]}, Re s_dom "
                f"{_fmt(same.re_sdom)} 1/s (P4: {_fmt(d2['P4'])})",
                "agree": same.re_sdom < d2["P4"] and (d2["P5"] > same.re_sdom),
                "note": "agree = the scheduled point is faster than P5 and than P4",
            }
        )
    else:
        rows.append(
            {
                **claim("p5_schedule"),
                "computed": "no safe schedule from P5"
                + (f" ({same.reason})" if same is not None else ""),
                "agree": False,
                "note": "agree = the scheduled point is faster than P5 and than P4",
            }
        )
    p6 = schedules.get("P6")
    rows.append(
        {
            **claim("p6_p7"),
            "computed": f"P6 {v2['P6']}, P7 {v2['P7']}"
            + (
                f"; scheduled P6 -> {[round(t, 4) for t in p6.tau]}"
                if p6 is not None and p6.feasible
                else ""
            ),
            "agree": v2["P6"] == says("case_ii", "P6") and v2["P7"] == says("case_ii", "P7"),
        }
    )
    rows.append(
        {
            **claim("q_cases"),
            "computed": f"case I {v1['Q']}, case II {v2['Q']}",
            "agree": v1["Q"] == says("case_i", "Q") and v2["Q"] == says("case_ii", "Q"),
        }
    )
    m1, m2 = n.maps
    rows.append(
        {
            **claim("fig3"),
            "computed": f"{len(m1.pockets)} pocket(s), area {m1.stable_area:.3g} s^2",
            "agree": len(m1.pockets) == 1 and m1.query((0.005, 0.005)).verdict == "stable",
        }
    )
    up = [p for p in m2.pockets if p.polygon[:, 1].min() < 1.0 < p.polygon[:, 1].max()]
    rows.append(
        {
            **claim("fig4"),
            "computed": f"{len(m2.pockets)} pockets, area {m2.stable_area:.3g} s^2 "
            f"({m2.stable_area / max(m1.stable_area, 1e-300):.0f} x case I)",
            "agree": m2.query((0.005, 0.005)).verdict == "stable" and bool(up),
        }
    )
    t1, t2 = n.runs.tracking["case I"].tracking, n.runs.tracking["case II"].tracking
    rows.append(
        {
            **claim("fig56"),
            "computed": f"RMS x error {t1.rms['x'] * 1e3:.2f} mm vs {t2.rms['x'] * 1e3:.2f} mm; "
            f"theta {np.degrees(t1.rms['theta']):.3f} deg vs "
            f"{np.degrees(t2.rms['theta']):.3f} deg (twin)",
            "agree": t1.rms["x"] < t2.rms["x"] and t1.rms["theta"] < t2.rms["theta"],
        }
    )
    dist = n.runs.disturbance
    r3, r4 = dist["P3"].disturbance, dist["P4"].disturbance
    dr3 = r3.decay_rate if r3 else None
    dr4 = r4.decay_rate if r4 else None
    rows.append(
        {
            **claim("fig9_similar"),
            "computed": f"decay rate of the error envelope {_fmt(dr3)} 1/s at P3, "
            f"{_fmt(dr4)} 1/s at P4 (twin, impulse)",
            "agree": (dr3 is not None and dr4 is not None and 0.5 <= dr4 / dr3 <= 2.0),
            "note": "agree = the two decay rates within a factor of 2 of each other",
        }
    )
    ok = [
        dr is not None and abs(dr - (-d2[p])) <= 0.2 * abs(d2[p])
        for p, dr in (("P3", dr3), ("P4", dr4))
    ]
    rows.append(
        {
            **claim("fig9_roots"),
            "computed": f"P3: {_fmt(dr3)} vs -Re s_dom {_fmt(-d2['P3'])} 1/s; "
            f"P4: {_fmt(dr4)} vs {_fmt(-d2['P4'])} 1/s",
            "agree": all(ok),
            "note": "agree = each decay rate within 20 % of -Re s_dom (Coulomb friction "
            "at the velocity reversals is not in the linear roots)",
        }
    )
    return rows


def _paper_case(problem):
    """ "case_i" or "case_ii" when ``problem`` is that file of the paper's (by its SHA-256)."""
    for key in PAPER_VERDICTS:
        if load_problem(key).sha256 == problem.sha256:
            return key
    return None


def case_rows(problem, verdicts: dict, roots: dict) -> list:
    """The paper's claims about this case's named points; [] for any other problem.

    Parameters
    ----------
    problem : problems.problem.Problem
        The problem the study ran; rows only for the paper's ``case_i`` or ``case_ii``.
    verdicts : dict
        Point name -> (verdict, unstable-root count) of the study's map.
    roots : dict
        Point name -> :class:`design.jobs.stages.PointRoot` (certified Re s_dom).
    """
    key = _paper_case(problem)
    if key is None:
        return []
    rows = []
    for point, (says_, where) in PAPER_VERDICTS[key].items():
        if point not in verdicts:
            continue
        verdict, count = verdicts[point]
        re_paper = PAPER_RE_SDOM.get((key, point))
        re = roots[point].real if point in roots else None
        row = {
            "claim": f"{point} is {says_}" + (f", Re s_dom = {re_paper}" if re_paper else ""),
            "point": point,
            "case": "problem",
            "tau": list(problem.points[point]),
            "paper": f"{says_}"
            + (f", Re s_dom = {re_paper} 1/s" if re_paper else "")
            + f" ({where})",
            "computed": f"{verdict} ({count} unstable roots)"
            + (f", Re s_dom = {re:.3f} 1/s" if re is not None else ""),
        }
        agree = verdict == says_
        if re_paper is not None:
            digits = printed_decimals(re_paper)
            agree = agree and matches_printed(key, point, re) is True
            row["note"] = f"agree = same verdict and Re s_dom equal at {digits} decimal(s)"
        else:
            row["note"] = "agree = same verdict"
        row["agree"] = bool(agree)
        rows.append(row)
    return rows
