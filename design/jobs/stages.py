"""Pieces shared by the jobs that end in a report (the paper's main job, the study of any
problem): stage timing with progress lines, how a problem file is shown, the problem and
provenance sections, a schedule's entry and its move on a map figure, the certified rightmost
roots at the named points and the fastest point of a dominant-root grid reachable from the
inherent delays."""

from __future__ import annotations

import dataclasses
import platform
import time
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ctcr.dominant import dominant_map
from ctcr.protocol import Verdict
from ctcr.roots import check_against_ctcr, rhp_roots, rightmost_roots
from ctcr.stability_map import stability_map
from ctcr.system import DelaySystem, check_delays
from problems.load import HERE as PROBLEMS
from problems.units import SECONDS
from reports.format import tau_text
from reports.render import package_versions

from design.execution.background import background

__all__ = [
    "stage",
    "shown_path",
    "problem_section",
    "provenance",
    "schedule_entry",
    "schedule_move",
    "PointRoot",
    "point_roots",
    "FastestPoint",
    "fastest_reachable",
    "plane_dominant",
    "readout_grid",
]

#: At most this many grid points per delay go into the page's read-out (reports.interactive):
#: every k-th point of a finer grid, so that a 200 x 200 map adds ~0.2 MB, not ~1 MB, to the
#: HTML. The values are the grid's own (not interpolated), to 6 significant digits: the read-out
#: prints 4.
READOUT_POINTS = 100


@contextmanager
def stage(progress, timings, name):
    """A context manager timing one stage of a job into ``timings[name]``, with progress lines."""
    progress(f"[{name}] ...")
    t = time.perf_counter()
    try:
        yield
    finally:
        timings[name] = time.perf_counter() - t
    progress(f"[{name}] done in {timings[name]:.1f} s")


def shown_path(source: str) -> str:
    """A problem file as the report shows it: relative to the project for built-in files."""
    path = Path(source)
    try:
        return str(path.resolve().relative_to(PROBLEMS.parent))
    except ValueError:
        return path.name


def problem_section(p) -> dict:
    """The report's problem section of a problem (plain data): its file, lines, box and points,
    and for the feedback form the plant, its states and inputs; parameters, inherent delays and
    sample period when the problem gives them."""
    d = {
        "title": p.title,
        "description": p.description,
        "source": shown_path(p.source),
        "sha256": p.sha256,
        "model": p.model or "",
        "lines": {
            "kind": p.line_kind,
            "names": list(p.system.names),
            "groups": [list(g) for g in p.lines],
        },
        "box": p.box_list,
        "points": {k: list(v) for k, v in p.points.items()},
    }
    if p.form == "feedback":
        d.update(
            {
                "state_names": list(p.state_names),
                "input_names": list(p.input_names),
                "A": p.plant_A.tolist(),
                "B": p.plant_B.tolist(),
            }
        )
    else:
        d["lines"] = {
            "kind": "raw",
            "names": list(p.system.names),
            "groups": [[] for _ in p.system.A],
        }
    if p.parameters is not None:
        d["parameters"] = dict(p.parameters.to_dict())
    if p.inherent is not None:
        d["inherent"] = list(p.inherent)
    if p.sample_period is not None:
        d["sample_period"] = p.sample_period
    if p.units != SECONDS:  # the report labels in these units; absent: seconds, as before
        d["units"] = p.units.to_dict()
    return d


def provenance(command: str, problems, timings: dict) -> dict:
    """The report's provenance section: the command, package versions, the problem files (name,
    shown path, SHA-256), when and where it ran, and the stage timings."""
    return {
        "command": command,
        "versions": package_versions(),
        "problems": [
            {"name": p.title, "source": shown_path(p.source), "sha256": p.sha256} for p in problems
        ],
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "timings": timings,
    }


def schedule_entry(key: str, title: str, s, units=SECONDS) -> dict:
    """The report's entry for one schedule ``s`` (a
    :class:`design.scheduling.schedule.Schedule`) of the case ``key``; its text in the
    problem's ``units`` (:class:`problems.units.Units`, default seconds)."""
    time = "seconds" if units.seconds else units.time
    d = {
        "case": key,
        "title": title,
        "inherent": list(s.inherent),
        "margin_definition": f"a jitter of up to +-{s.margin_samples} samples in every delay "
        f"stays inside the pocket (required); the margin shown is the "
        f"largest such jitter, in {time}",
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
                    f" with Re s_dom = {s.inherent_re_sdom:.4g} {units.rate}"
                    if s.inherent_re_sdom is not None
                    else ""
                )
                + f"; prolonging by {tau_text(s.samples_added)} samples reaches pocket "
                f"{s.pocket + 1} with Re s_dom = {s.re_sdom:.4g} {units.rate} "
                f"({s.graded_points} points graded)"
            ),
        }
    )
    return d


def schedule_move(s, label: str) -> dict:
    """A feasible schedule's move as :func:`reports.figures.schedule_figure` draws it: from the
    inherent delays to the scheduled ones, with the square of the jitter margin."""
    return {
        "inherent": list(s.inherent),
        "scheduled": list(s.tau),
        "label": label,
        "margin": s.margin_samples * s.sample_period,
    }


@dataclass(frozen=True)
class PointRoot:
    """The certified rightmost root at one named point, counted against CTCR.

    Attributes
    ----------
    tau : list of float
        The point's delays.
    real, imag : float
        Re s_dom and |Im s_dom| of the dominant root (1/time, rad/time: the problem's unit).
    time_constant : float or None
        1 / |Re s_dom| where the point is stable (Re s_dom < 0); None elsewhere, where the
        slowest mode does not decay and no time constant means anything.
    unstable_roots : int
        Roots with Re s > 0 among the four rightmost.
    ctcr_unstable_roots : int
        The exact map's count (or the argument principle's, for three or more delays).
    agree : bool
        Whether Re s_dom < 0 exactly where the count says "stable".
    status : str
        The root computation's status.
    """

    tau: list
    real: float
    imag: float
    time_constant: float | None
    unstable_roots: int
    ctcr_unstable_roots: int
    agree: bool
    status: str

    def entry(self) -> dict:
        """The report's dominant-root entry of the point (plain data, the fields in order)."""
        return dataclasses.asdict(self)


def point_roots(system: DelaySystem, points: dict) -> dict:
    """{name: :class:`PointRoot`} at the named points: the four rightmost roots at each, and for
    one or two delays the count of an exact map over a box from the origin that holds every
    point (:func:`ctcr.roots.check_against_ctcr`; a disagreement raises), for more delays the
    argument-principle count."""
    items = [(str(k), check_delays(v, system.m, f"points[{k}]")) for k, v in points.items()]
    stab = None
    if system.m <= 2 and items:
        hi = np.max(np.vstack([t for _, t in items]), axis=0)
        stab = stability_map(system, [[0.0, float(max(h, 1e-6))] for h in hi])
    out = {}
    for name, t in items:
        r = rightmost_roots(system, t, 4)
        if stab is not None:
            chk = check_against_ctcr(system, t, None, stab)
            unstable, verdict = chk["ctcr"], chk["verdict"]
        else:
            rr = rhp_roots(system, t)
            unstable = rr.unstable_count()
            boundary = rr.on_axis() and not unstable  # a root certainly right decides
            verdict = Verdict.BOUNDARY if boundary else Verdict.of_count(unstable)
        d = r.dominant
        out[name] = PointRoot(
            tau=t.tolist(),
            real=d.real,
            imag=abs(d.imag),
            time_constant=1.0 / abs(d.real) if d.real < 0 else None,
            unstable_roots=int(sum(1 for z in r.roots if z.real > 0)),
            ctcr_unstable_roots=unstable,
            agree=(d.real < 0) == (verdict == "stable"),
            status=r.status,
        )
    return out


@dataclass(frozen=True)
class FastestPoint:
    """The fastest stable point found where the inherent delays can reach (tau >= inherent).

    ``tau`` is None (and ``real`` infinite) when no such point was found; ``source`` says
    where it was searched, in words.
    """

    tau: tuple | None
    real: float
    imag: float | None = None
    source: str = ""

    def entry(self) -> dict:
        """The report's ``best`` entry: tau, real and imag."""
        return {"tau": list(self.tau), "real": self.real, "imag": self.imag}


def fastest_reachable(taus, real, imag, stable, inherent, source: str = "") -> FastestPoint:
    """The grid point of least Re s_dom among the stable ones at or beyond ``inherent``.

    ``taus`` has the grid's shape plus one axis of delays; ``real``, ``imag`` and ``stable``
    have the grid's shape. A point counts as reachable within 1e-12 s of the inherent delays.
    """
    reach = np.all(taus >= np.asarray(inherent, float) - 1e-12, axis=-1) & stable
    if not reach.any():
        return FastestPoint(None, float("inf"), None, source)
    idx = np.unravel_index(np.argmin(np.where(reach, real, np.inf)), real.shape)
    return FastestPoint(
        tuple(float(x) for x in taus[idx]), float(real[idx]), float(imag[idx]), source
    )


def plane_dominant(system: DelaySystem, lo, hi, grid: int, stability, inherent) -> tuple:
    """The dominant-root map over a ``grid`` x ``grid`` grid of the box [lo, hi] of two delays
    (:func:`ctcr.dominant.dominant_map`, checked against the exact map ``stability``) and its
    :func:`fastest_reachable` point from ``inherent``: (DominantMap, FastestPoint)."""
    t1, t2 = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    with background() as submit:  # the switch verifications in a background process
        dm = dominant_map(system, t1, t2, stability=stability, submit=submit)
    stable = (dm.unstable_roots == 0) & ~dm.boundary
    taus = np.stack(np.meshgrid(t1, t2, indexing="ij"), axis=-1)
    source = f"the {grid} x {grid} dominant-root map (tau >= inherent delays)"
    return dm, fastest_reachable(taus, dm.real, dm.imag, stable, inherent, source)


def readout_grid(dm) -> dict:
    """The report's ``grid`` entry of a dominant-root map ``dm`` (schema in
    :mod:`reports.interactive`): at most :data:`READOUT_POINTS` of its points per delay (every
    k-th, the last kept), Re s_dom to 6 significant digits (None where no root was computed),
    the exact CTCR counts and the boundary flags."""
    idx = []
    for t in (dm.tau1, dm.tau2):
        step = -(-t.size // READOUT_POINTS)  # ceiling division
        keep = list(range(0, t.size, step))
        if keep[-1] != t.size - 1:
            keep[-1] = t.size - 1
        idx.append(np.array(keep))
    i, j = np.ix_(*idx)
    real = dm.real[i, j]
    return {
        "tau1": dm.tau1[idx[0]].tolist(),
        "tau2": dm.tau2[idx[1]].tolist(),
        "real": [[float(f"{x:.6g}") if np.isfinite(x) else None for x in row] for row in real],
        "unstable_roots": dm.unstable_roots[i, j].tolist(),
        "boundary": dm.boundary[i, j].tolist(),
    }
