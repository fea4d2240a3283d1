"""The reproduction table: one row per claim of the seed paper, agreement decided by rules.

Each rule reads the computed results (maps, dominant roots, schedules, twin runs) and compares
them with the claim (:mod:`design.jobs.paper.claims` holds the claims and the paper's printed
numbers); the rule is stated in the row's note, and no row copies the paper's number as its
result.
"""

from __future__ import annotations

import numpy as np

from design.jobs.paper.claims import PAPER_RE_SDOM, claim

__all__ = ["reproduction_rows"]


def _fmt(x, d=3):
    return "n/a" if x is None else f"{x:.{d}f}"


#: Where the main job's fastest point comes from (a reading's "best" names its own source).
_MAP_BEST = "the 200 x 200 dominant-root map (tau >= inherent delays)"


def reproduction_rows(res, runs, maps, schedules) -> list:
    """One row per claim of the paper; the rule that decides agreement is in each row's note.

    Parameters
    ----------
    res : dict
        The main job's result so far (its ``cases``: maps and dominant roots at the points).
    runs
        The twin runs (``tracking`` by case, ``disturbance`` by point).
    maps : (StabilityMap, StabilityMap)
        The exact maps of case I and case II.
    schedules : dict
        :class:`design.scheduling.schedule.Schedule` by start ("inherent", "P5", "P6", "case_i
        inherent").
    """
    c1, c2 = res["cases"]["case_i"], res["cases"]["case_ii"]
    d1, d2 = c1["dominant"]["points"], c2["dominant"]["points"]
    v1, v2 = c1["map"]["points"], c2["map"]["points"]
    rows = []

    def two_digits(paper, got):
        return None if got is None else round(got, 2) == paper

    paper = PAPER_RE_SDOM

    rows.append(
        {
            **claim("p1_stable"),
            "computed": f"case I {v1['P1']['verdict']}, case II {v2['P1']['verdict']}",
            "agree": v1["P1"]["verdict"] == v2["P1"]["verdict"] == "stable",
        }
    )
    rows.append(
        {
            **claim("p2_re"),
            "computed": f"{_fmt(d1['P2']['real'])} 1/s",
            "agree": two_digits(paper["case_i", "P2"], d1["P2"]["real"]),
            "note": "agree = equal when rounded to the paper's two decimals",
        }
    )

    def fastest(case, sched, name, d):
        b = res["cases"][case]["dominant"]["best"]
        best_re = min(b["real"], sched.re_sdom if sched is not None and sched.feasible else np.inf)
        where = b["tau"] if b["real"] <= best_re else list(sched.tau)
        shown = "none" if where is None else [round(t, 4) for t in where]
        return {
            "computed": f"fastest point found {shown}, Re s_dom "
            f"{_fmt(best_re)} 1/s ({name}: {_fmt(d[name]['real'])})",
            "agree": d[name]["real"] <= best_re + 0.01,
            "note": f"fastest of {b.get('source', _MAP_BEST)} and of the schedule from "
            f"the inherent delays; agree = {name} within 0.01 1/s of it or faster",
        }

    rows.append(
        {**claim("p2_fastest"), **fastest("case_i", schedules.get("case_i inherent"), "P2", d1)}
    )
    rows.append(
        {
            **claim("p3_re"),
            "computed": f"{_fmt(d2['P3']['real'])} 1/s",
            "agree": two_digits(paper["case_ii", "P3"], d2["P3"]["real"]),
            "note": "agree = equal when rounded to the paper's two decimals",
        }
    )
    rows.append({**claim("p3_fastest"), **fastest("case_ii", schedules.get("inherent"), "P3", d2)})
    rows.append(
        {
            **claim("p4_stable_re"),
            "computed": f"{v2['P4']['verdict']}, {_fmt(d2['P4']['real'])} 1/s",
            "agree": v2["P4"]["verdict"] == "stable"
            and two_digits(paper["case_ii", "P4"], round(d2["P4"]["real"], 1)) is True,
            "note": "agree = stable and equal to -0.8 at one decimal",
        }
    )
    same = schedules.get("P5")
    rows.append(
        {
            **claim("p5_stable"),
            "computed": f"{v2['P5']['verdict']} (Re s_dom {_fmt(d2['P5']['real'])} 1/s)",
            "agree": v2["P5"]["verdict"] == "stable",
        }
    )
    if same is not None and same.feasible:
        rows.append(
            {
                **claim("p5_schedule"),
                "computed": f"P5 -> {[round(t, 4) for t in same.tau]}, Re s_dom "
                f"{_fmt(same.re_sdom)} 1/s (P4: {_fmt(d2['P4']['real'])})",
                "agree": same.re_sdom < d2["P4"]["real"] and (d2["P5"]["real"] > same.re_sdom),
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
            "computed": f"P6 {v2['P6']['verdict']}, P7 {v2['P7']['verdict']}"
            + (
                f"; scheduled P6 -> {[round(t, 4) for t in p6.tau]}"
                if p6 is not None and p6.feasible
                else ""
            ),
            "agree": v2["P6"]["verdict"] == "unstable" and v2["P7"]["verdict"] == "stable",
        }
    )
    rows.append(
        {
            **claim("q_cases"),
            "computed": f"case I {v1['Q']['verdict']}, case II {v2['Q']['verdict']}",
            "agree": v1["Q"]["verdict"] == "unstable" and v2["Q"]["verdict"] == "stable",
        }
    )
    m1, m2 = maps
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
    t1, t2 = runs.tracking["case I"].tracking, runs.tracking["case II"].tracking
    rows.append(
        {
            **claim("fig56"),
            "computed": f"RMS x error {t1.rms['x'] * 1e3:.2f} mm vs {t2.rms['x'] * 1e3:.2f} mm; "
            f"theta {np.degrees(t1.rms['theta']):.3f} deg vs "
            f"{np.degrees(t2.rms['theta']):.3f} deg (twin)",
            "agree": t1.rms["x"] < t2.rms["x"] and t1.rms["theta"] < t2.rms["theta"],
        }
    )
    dist = runs.disturbance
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
        dr is not None and abs(dr - (-d2[p]["real"])) <= 0.2 * abs(d2[p]["real"])
        for p, dr in (("P3", dr3), ("P4", dr4))
    ]
    rows.append(
        {
            **claim("fig9_roots"),
            "computed": f"P3: {_fmt(dr3)} vs -Re s_dom {_fmt(-d2['P3']['real'])} 1/s; "
            f"P4: {_fmt(dr4)} vs {_fmt(-d2['P4']['real'])} 1/s",
            "agree": all(ok),
            "note": "agree = each decay rate within 20 % of -Re s_dom (Coulomb friction "
            "at the velocity reversals is not in the linear roots)",
        }
    )
    return rows
