"""Pieces shared by the jobs that end in a report (the paper's main job, the study of any
problem): stage timing with progress lines, how a problem file is shown, a schedule's entry,
the table of rightmost roots at the problem's named points."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ctcr.protocol import Verdict
from ctcr.roots import check_against_ctcr, rhp_roots, rightmost_roots
from ctcr.system import DelaySystem, check_delays
from problems.load import HERE as PROBLEMS

__all__ = ["stage", "shown_path", "schedule_entry", "rightmost_table", "dominant_points"]


def stage(progress, timings, name):
    """A context manager timing one stage of a job into ``timings[name]``, with progress lines."""

    class _T:
        def __enter__(self):
            progress(f"[{name}] ...")
            self.t = time.perf_counter()

        def __exit__(self, *exc):
            timings[name] = time.perf_counter() - self.t
            if exc[0] is None:
                progress(f"[{name}] done in {timings[name]:.1f} s")

    return _T()


def shown_path(source: str) -> str:
    """A problem file as the report shows it: relative to the project for built-in files."""
    path = Path(source)
    try:
        return str(path.resolve().relative_to(PROBLEMS.parent))
    except ValueError:
        return path.name


def schedule_entry(key, title, s, m) -> dict:
    """The report's entry for one schedule ``s`` (a
    :class:`design.scheduling.schedule.Schedule`)."""
    d = {
        "case": key,
        "title": title,
        "inherent": list(s.inherent),
        "margin_definition": f"a jitter of up to +-{s.margin_samples} samples in every delay "
        f"stays inside the pocket (required); the margin shown is the "
        f"largest such jitter, in seconds",
    }
    if not s.feasible:
        d.update({"scheduled": None, "rationale": s.reason})
        return d
    d.update(
        {
            "scheduled": list(s.tau),
            "added": [float(a - b) for a, b in zip(s.tau, s.inherent)],
            "samples": list(s.samples_added),
            "real": s.re_sdom,
            "imag": abs(s.s_dom[1]),
            "time_constant": s.time_constant,
            "margin": s.safe_margin_samples * s.sample_period,
            "distance": s.boundary_distance,
            "pocket": s.pocket,
            "rationale": (
                f"inherent point is {s.inherent_verdict}"
                + (
                    f" with Re s_dom = {s.inherent_re_sdom:.4g} 1/s"
                    if s.inherent_re_sdom is not None
                    else ""
                )
                + f"; prolonging by {list(s.samples_added)} samples reaches pocket "
                f"{s.pocket} with Re s_dom = {s.re_sdom:.4g} 1/s "
                f"({s.graded_points} points graded)"
            ),
        }
    )
    return d


def rightmost_table(system: DelaySystem, points, count: int = 4) -> list:
    """Plain data for a table of rightmost roots at named points.

    Parameters
    ----------
    points : dict name -> delay vector, or a sequence of delay vectors (named by index).

    Returns
    -------
    list of dict
        One row per point: name, tau, dominant [re, im], time_constant 1 / |Re s_dom| (None when
        Re s_dom = 0), roots and residuals (``count`` rightmost), N, status, and for one or two
        delays the CTCR count and verdict (:func:`ctcr.roots.check_against_ctcr`; a
        disagreement raises).
    """
    items = points.items() if isinstance(points, dict) else enumerate(points)
    items = [(str(k), check_delays(v, system.m, f"points[{k}]")) for k, v in items]
    stab = None
    if system.m <= 2 and items:
        from ctcr.stability_map import stability_map

        hi = np.max(np.vstack([t for _, t in items]), axis=0)
        stab = stability_map(system, [[0.0, float(max(h, 1e-6))] for h in hi])
    rows = []
    for name, t in items:
        r = rightmost_roots(system, t, count)
        d = r.dominant
        row = {
            "name": name,
            "tau": t.tolist(),
            "dominant": [d.real, d.imag],
            "time_constant": None if d.real == 0 else 1.0 / abs(d.real),
            "roots": [[z.real, z.imag] for z in r.roots],
            "residuals": r.residuals.tolist(),
            "N": r.N,
            "status": r.status,
        }
        if stab is not None:
            chk = check_against_ctcr(system, t, None, stab)
            row["unstable_roots"] = chk["ctcr"]
            row["verdict"] = chk["verdict"]
        else:
            rr = rhp_roots(system, t)
            row["unstable_roots"] = rr.unstable_count()
            row["verdict"] = (
                Verdict.BOUNDARY if rr.on_axis() else Verdict.of_count(rr.unstable_count())
            )
        rows.append(row)
    return rows


def dominant_points(system: DelaySystem, points: dict) -> dict:
    """The report's dominant-root entry of each named point, from :func:`rightmost_table`.

    ``agree`` says whether the sign of Re s_dom (roots) matches the CTCR verdict (map):
    Re s_dom < 0 exactly where the map says "stable".
    """
    pts = {}
    for r in rightmost_table(system, points):
        pts[r["name"]] = {
            "tau": r["tau"],
            "real": r["dominant"][0],
            "imag": abs(r["dominant"][1]),
            "time_constant": r["time_constant"],
            "unstable_roots": int(sum(1 for z in r["roots"] if z[0] > 0)),
            "ctcr_unstable_roots": r["unstable_roots"],
            "agree": (r["dominant"][0] < 0) == (r["verdict"] == "stable"),
            "status": r["status"],
        }
    return pts
