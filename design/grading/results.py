"""Typed results above :mod:`ctcr`: grades and designs (what-if studies: :mod:`.whatif_results`).

Inside :mod:`design` these objects are passed around and read by attribute (``g.feasible``,
``g.score``); plain data (JSON) exists only at the edges: the command line's ``--json``, the
candidate store and the process pool (:mod:`design.execution.pool`), and the report input built
by :mod:`design.jobs.study`, :mod:`design.jobs.study_design` and :mod:`design.jobs.paper.job`. Each
class has ``to_dict()``, the plain data written there (the same keys and values as the dicts these
results were before they were typed), and ``from_dict(d)``, its inverse; ``from_dict`` is
tolerant of the keys an older stored grade lacks.

The status enums mix in ``str``: a status compares equal to its string (``GradeStatus.GRADED
== "graded"``) and ``to_dict()`` writes the plain string.
"""

from __future__ import annotations

import copy
import enum
from dataclasses import dataclass, field
from typing import Any

__all__ = ["GradeStatus", "DesignStatus", "Grade", "DesignResult"]


class GradeStatus(enum.StrEnum):
    """How a grade ended: ``GRADED`` (the exact map was computed and the candidate graded) or
    ``INCONCLUSIVE`` (the map's two independent counting routes disagreed; never feasible)."""

    GRADED = "graded"
    INCONCLUSIVE = "inconclusive"


class DesignStatus(enum.StrEnum):
    """The status of a whole design (:func:`design.engine.run_design`).

    ``OK``: a feasible (and, in the abscissa and joint modes, verified) design was found;
    ``NO_FEASIBLE_CANDIDATE``: the alpha, structured or no search graded no feasible
    candidate; ``NO_STABILISING_GAIN`` (abscissa mode), ``NO_SCHEDULABLE_DESIGN`` (joint mode)
    and ``VERIFICATION_FAILED`` (both): the statuses of those modes' searches, kept as they are.
    """

    OK = "ok"
    NO_FEASIBLE_CANDIDATE = "no feasible candidate"
    NO_STABILISING_GAIN = "no stabilising gain found"
    NO_SCHEDULABLE_DESIGN = "no schedulable design"
    VERIFICATION_FAILED = "verification failed"


def _plain(x):
    """A deep copy of ``x`` with every enum replaced by its value (plain JSON data)."""
    if isinstance(x, enum.Enum):
        return x.value
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return copy.copy(x)


@dataclass(frozen=True)
class Grade:
    """The grade of one candidate gain (:func:`design.grading.grader.grade`).

    Attributes
    ----------
    label : str
        What the candidate is (e.g. ``"alpha=0.1"``, ``"K[1.2, 80]"``, ``"given"``).
    status : GradeStatus
        ``GRADED``, or ``INCONCLUSIVE`` when the exact map could not be decided.
    K : list of list of float
        The gain graded (p x n).
    gain_norm : float
        The Frobenius norm of K (the gain's units).
    pockets : int
        Number of stable regions in the delay box (pockets for two delays, intervals for one).
    stable_area : float or None
        Their measure: area in s^2 (two delays), length in s (one delay); None when no exact map
        exists (three or more delays); 0.0 for an inconclusive grade.
    measure_unit : str or None
        ``"s^2"``, ``"s"`` or None (no exact map; also None on an inconclusive grade, whose
        plain data has no such key).
    pocket_areas : list of float
        The measure of each stable region (same unit).
    unstable_roots_at_origin : int or None
        Roots of the delay-free closed loop in the open right half plane (None: inconclusive).
    delay_free_poles : list of [float, float]
        Poles of the delay-free closed loop as [real, imaginary] (1/s).
    remarks : list of str
        Notes of the map (and the reason of an inconclusive grade).
    schedule : dict
        The delay schedule (:meth:`design.scheduling.schedule.Schedule.to_dict`): scheduled ``tau``
        (s), ``safe_margin_samples``, ``sample_period`` (s), ``feasible``, ``reason``, ...
    inherent_verdict : str
        The verdict at the inherent delays ("stable", "unstable", "inconclusive", ...).
    inherent_re_sdom : float or None
        Re s_dom (1/s) at the inherent delays.
    schedulable : bool
        Whether a safe scheduled point exists.
    scheduled_re_sdom : float or None
        Re s_dom (1/s) at the scheduled point.
    boundary_distance : float or None
        Distance (s) from the scheduled point to the nearest stability boundary.
    performance : dict or None
        The twin's measures at the scheduled point, per named state
        (:func:`design.grading.performance.evaluate_performance`): ``tracking`` (``status``,
        ``verdict``, ``rms`` and ``peak`` per state, in the states' units), ``impulse`` and
        ``hinf`` when bounded; None when nothing was measured (no schedulable point).
    violations : list of str
        The constraints of ``[design]`` violated, one message each.
    feasible : bool
        Schedulable and no constraint violated.
    score : float
        The weighted objective (maximised; :func:`design.grading.grader.score`).
    seconds : float
        Wall time of the grading (s).
    reason : str or None
        Why the grade is inconclusive (None on a graded grade).
    key : str or None
        The candidate's content key (:func:`design.grading.grader.candidate_key`), set by the
        searches after grading; None (absent from the plain data) before.
    alpha : float or None
        The scale of K' = alpha K of an alpha-search candidate (dimensionless); None otherwise.
    ascent : dict or None
        Where a gradient-search candidate sits on its ascent: ``start`` and ``step``.
    casadi : bool
        True for the gain of the CasADi refinement (absent from the plain data when False).
    """

    label: str
    status: GradeStatus
    K: list
    gain_norm: float
    pockets: int
    stable_area: float | None
    pocket_areas: list
    unstable_roots_at_origin: int | None
    delay_free_poles: list
    remarks: list
    schedule: dict
    inherent_verdict: str | None
    inherent_re_sdom: float | None
    schedulable: bool
    scheduled_re_sdom: float | None
    boundary_distance: float | None
    violations: list
    feasible: bool
    score: float
    seconds: float
    measure_unit: str | None = None
    performance: dict | None = None
    reason: str | None = None
    key: str | None = None
    alpha: float | None = None
    ascent: dict | None = None
    casadi: bool = False

    def __post_init__(self):
        if not isinstance(self.status, GradeStatus):
            object.__setattr__(self, "status", GradeStatus(self.status))

    @property
    def inconclusive(self) -> bool:
        """Whether the exact map could not be decided."""
        return self.status is GradeStatus.INCONCLUSIVE

    def to_dict(self) -> dict:
        """The grade as plain data: the keys and order :func:`grade` has always written."""
        d: dict[str, Any] = {"label": self.label, "status": self.status.value}
        if self.reason is not None:
            d["reason"] = self.reason
        d.update(
            K=self.K, gain_norm=self.gain_norm, pockets=self.pockets, stable_area=self.stable_area
        )
        if not self.inconclusive:
            d["measure_unit"] = self.measure_unit
        d.update(
            pocket_areas=self.pocket_areas,
            unstable_roots_at_origin=self.unstable_roots_at_origin,
            delay_free_poles=self.delay_free_poles,
            remarks=self.remarks,
            schedule=self.schedule,
            inherent_verdict=self.inherent_verdict,
            inherent_re_sdom=self.inherent_re_sdom,
            schedulable=self.schedulable,
            scheduled_re_sdom=self.scheduled_re_sdom,
            boundary_distance=self.boundary_distance,
        )
        if not self.inconclusive:
            d["performance"] = self.performance
        d.update(
            violations=self.violations,
            feasible=self.feasible,
            score=self.score,
            seconds=self.seconds,
        )
        if self.key is not None:
            d["key"] = self.key
        if self.alpha is not None:
            d["alpha"] = self.alpha
        if self.ascent is not None:
            d["ascent"] = self.ascent
        if self.casadi:
            d["casadi"] = True
        return _plain(d)

    #: Keys every stored grade has; a store entry without them is damaged, whatever else it holds.
    STORED_KEYS = ("K", "feasible", "score", "violations", "schedulable", "stable_area", "pockets")

    @classmethod
    def from_stored(cls, d: dict) -> Grade:
        """:meth:`from_dict` of a candidate-store entry, refused (KeyError) when it lacks a key
        every grade has."""
        missing = [k for k in cls.STORED_KEYS if k not in d]
        if missing:
            raise KeyError(f"not a grade: no {', '.join(missing)}")
        return cls.from_dict(d)

    @classmethod
    def from_dict(cls, d: dict) -> Grade:
        """The grade of plain data ``d`` (as :meth:`to_dict` writes; keys an older stored grade
        lacks take their defaults: no measure unit, no performance, no remarks)."""
        return cls(
            label=d.get("label", ""),
            status=GradeStatus(d.get("status", "graded")),
            K=copy.deepcopy(d["K"]),
            gain_norm=d.get("gain_norm"),
            pockets=d["pockets"],
            stable_area=d["stable_area"],
            pocket_areas=list(d.get("pocket_areas", [])),
            unstable_roots_at_origin=d.get("unstable_roots_at_origin"),
            delay_free_poles=copy.deepcopy(d.get("delay_free_poles", [])),
            remarks=list(d.get("remarks", [])),
            schedule=copy.deepcopy(d.get("schedule") or {}),
            inherent_verdict=d.get("inherent_verdict"),
            inherent_re_sdom=d.get("inherent_re_sdom"),
            schedulable=d["schedulable"],
            scheduled_re_sdom=d.get("scheduled_re_sdom"),
            boundary_distance=d.get("boundary_distance"),
            violations=list(d["violations"]),
            feasible=d["feasible"],
            score=d["score"],
            seconds=d.get("seconds", 0.0),
            measure_unit=d.get("measure_unit"),
            performance=copy.deepcopy(d.get("performance")),
            reason=d.get("reason"),
            key=d.get("key"),
            alpha=d.get("alpha"),
            ascent=copy.deepcopy(d.get("ascent")),
            casadi=bool(d.get("casadi", False)),
        )


@dataclass(frozen=True)
class DesignResult:
    """A whole design (:func:`design.engine.run_design`).

    Attributes
    ----------
    problem : str
        The problem's title.
    problem_sha256 : str
        The content hash of the problem file.
    nominal : dict
        The nominal design (:meth:`design.nominal.gains.NominalDesign.to_dict`).
    spec : dict
        The ``[design]`` settings used: ``choose``, ``kind``, ``constraints``,
        ``margin_samples``, ``twin_duration`` (s), and ``weights`` (alpha, structured and no
        search) or ``starts``, ``seed``, ``spread`` (abscissa and joint modes).
    search : dict
        The search's own summary (``kind``, ``evaluations``, ``seconds`` (s), method-specific
        entries); in the abscissa and joint modes the whole search result.
    candidates : list of Grade
        Every candidate graded ([] in the abscissa and joint modes).
    best : Grade, dict or None
        The chosen candidate: a :class:`Grade`; in the abscissa and joint modes a plain dict
        (``label``, ``K``, ``re_sdom`` (1/s), ``verification``, ...); None when nothing is
        feasible.
    status : DesignStatus
        ``OK`` or why there is no design.
    computed, reused : int
        Grades computed now and taken from the candidate store.
    seconds : float
        Wall time of the design (s).
    """

    problem: str
    problem_sha256: str
    nominal: dict
    spec: dict
    search: dict
    candidates: list = field(default_factory=list)
    best: Grade | dict | None = None
    status: DesignStatus = DesignStatus.OK
    computed: int = 0
    reused: int = 0
    seconds: float = 0.0

    def __post_init__(self):
        if not isinstance(self.status, DesignStatus):
            object.__setattr__(self, "status", DesignStatus(self.status))

    @property
    def mode(self) -> bool:
        """Whether this is an abscissa or joint design (``best`` is then a plain dict)."""
        return self.spec.get("kind") in ("abscissa", "joint")

    @property
    def best_label(self) -> str | None:
        """The chosen candidate's label (None when there is none), whatever the mode."""
        if self.best is None:
            return None
        return self.best.label if isinstance(self.best, Grade) else self.best["label"]

    def to_dict(self) -> dict:
        """The design as plain data (what ``delaysched design --json`` writes)."""
        best = self.best.to_dict() if isinstance(self.best, Grade) else _plain(self.best)
        return {
            "problem": self.problem,
            "problem_sha256": self.problem_sha256,
            "nominal": _plain(self.nominal),
            "spec": _plain(self.spec),
            "search": _plain(self.search),
            "candidates": [g.to_dict() for g in self.candidates],
            "best": best,
            "status": self.status.value,
            "computed": self.computed,
            "reused": self.reused,
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, d: dict) -> DesignResult:
        """The design of plain data ``d`` (as :meth:`to_dict` writes)."""
        mode = (d.get("spec") or {}).get("kind") in ("abscissa", "joint")
        best = d.get("best")
        if best is not None:
            best = copy.deepcopy(best) if mode else Grade.from_dict(best)
        return cls(
            problem=d["problem"],
            problem_sha256=d["problem_sha256"],
            nominal=copy.deepcopy(d["nominal"]),
            spec=copy.deepcopy(d["spec"]),
            search=copy.deepcopy(d["search"]),
            candidates=[Grade.from_dict(g) for g in d.get("candidates", [])],
            best=best,
            status=DesignStatus(d["status"]),
            computed=d.get("computed", 0),
            reused=d.get("reused", 0),
            seconds=d.get("seconds", 0.0),
        )
