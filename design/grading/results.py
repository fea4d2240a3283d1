"""Typed results above :mod:`ctcr`: candidates and designs (what-if studies:
:mod:`design.studies.whatif_results`).

(About 480 lines, above the project's usual 400: the candidate and design result types, their
status enums with groups and messages and their attribute lists are one contract, kept together.)

Every search returns :class:`Candidate` objects and a :class:`DesignResult` whose ``best`` is a
Candidate or None, whatever the mode and the number of delays. Inside :mod:`design` these are
read by attribute; plain data (JSON) exists only at the edges: the command line's ``--json``, the
candidate store (:mod:`design.execution.store`) and the report input built by
:mod:`design.jobs`. Each class has ``to_dict()`` and its inverse ``from_dict(d)``.

The status enums mix in ``str``: a status compares equal to its string
(``CandidateStatus.FEASIBLE == "feasible"``) and ``to_dict()`` writes the plain string; each
member carries its group (:class:`StatusGroup`) and a message.
"""

from __future__ import annotations

import copy
import enum
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

from ctcr.display import grid_table, html_table

__all__ = [
    "StatusGroup",
    "CandidateStatus",
    "DesignStatus",
    "Candidate",
    "DesignResult",
    "to_plain",
]


class StatusGroup(enum.StrEnum):
    """What a status says of the answer, in the manner of cvxpy's ``SOLUTION_PRESENT`` /
    ``INACCURATE`` groups: ``FOUND`` (an answer, checked), ``NOT_FOUND`` (a definite no: the
    checks ran and the answer fails them), ``UNVERIFIED`` (no definite answer: two independent
    routes disagreed or a certificate could not be had)."""

    FOUND = "found"
    NOT_FOUND = "not found"
    UNVERIFIED = "unverified"


class CandidateStatus(enum.StrEnum):
    """How a candidate ended; each member has its :attr:`group` and :attr:`message`."""

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    UNSCHEDULABLE = "unschedulable"
    INCONCLUSIVE = "inconclusive"
    UNCERTIFIED = "uncertified"

    @property
    def group(self) -> StatusGroup:
        if self is CandidateStatus.FEASIBLE:
            return StatusGroup.FOUND
        if self in (CandidateStatus.INFEASIBLE, CandidateStatus.UNSCHEDULABLE):
            return StatusGroup.NOT_FOUND
        return StatusGroup.UNVERIFIED

    @property
    def message(self) -> str:
        return _CANDIDATE_MESSAGES[self]


_CANDIDATE_MESSAGES = {
    CandidateStatus.FEASIBLE: "stable at its operating point with the margin asked for, the map "
    "and the certified roots agreeing, and every constraint met",
    CandidateStatus.INFEASIBLE: "stable at its operating point, but a constraint is violated",
    CandidateStatus.UNSCHEDULABLE: "no operating point is stable with the margin asked for",
    CandidateStatus.INCONCLUSIVE: "the exact map could not be decided (its two counting routes "
    "disagreed); never feasible",
    CandidateStatus.UNCERTIFIED: "the rightmost roots at the operating point could not be "
    "certified, or disagree with the map's count; never feasible",
}


class DesignStatus(enum.StrEnum):
    """The status of a whole design (:func:`design.engine.design`); each member has its
    :attr:`group` and :attr:`message`.

    ``OK``: a feasible, verified candidate was found; ``NO_FEASIBLE_CANDIDATE``: candidates
    were graded and none is feasible; ``NO_STABILISING_GAIN`` (abscissa, front): no start reached
    a negative certified abscissa; ``NO_SCHEDULABLE_DESIGN`` (joint): no route ends at a safe
    operating point; ``VERIFICATION_FAILED``: the chosen gain's independent re-check failed.
    """

    OK = "ok"
    NO_FEASIBLE_CANDIDATE = "no feasible candidate"
    NO_STABILISING_GAIN = "no stabilising gain found"
    NO_SCHEDULABLE_DESIGN = "no schedulable design"
    VERIFICATION_FAILED = "verification failed"

    @property
    def group(self) -> StatusGroup:
        if self is DesignStatus.OK:
            return StatusGroup.FOUND
        if self is DesignStatus.VERIFICATION_FAILED:
            return StatusGroup.UNVERIFIED
        return StatusGroup.NOT_FOUND

    @property
    def message(self) -> str:
        return _DESIGN_MESSAGES[self]

    @classmethod
    def unmet(cls, candidates) -> DesignStatus:
        """Why graded ``candidates`` give no design: VERIFICATION_FAILED when one of them is
        unverified (two routes disagreed), else NO_FEASIBLE_CANDIDATE."""
        if any(g.status.group is StatusGroup.UNVERIFIED for g in candidates):
            return cls.VERIFICATION_FAILED
        return cls.NO_FEASIBLE_CANDIDATE


_DESIGN_MESSAGES = {
    DesignStatus.OK: "a feasible design was found and re-checked",
    DesignStatus.NO_FEASIBLE_CANDIDATE: "no graded candidate meets the constraints",
    DesignStatus.NO_STABILISING_GAIN: "no start reached a gain that is stable at the operating "
    "point(s)",
    DesignStatus.NO_SCHEDULABLE_DESIGN: "no route ends at an operating point stable with the "
    "margin asked for",
    DesignStatus.VERIFICATION_FAILED: "the chosen gain failed its independent re-check",
}


def to_plain(x):
    """A deep copy of ``x`` with every enum replaced by its value (plain JSON data)."""
    if isinstance(x, enum.Enum):
        return x.value
    if isinstance(x, dict):
        return {k: to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_plain(v) for v in x]
    return copy.copy(x)


@dataclass(frozen=True)
class Candidate:
    """One candidate design: a gain at an operating point, graded (every search's result type).

    Built by :func:`design.grading.grader.grade`: the exact map of the gain where one exists, the
    operating point (scheduled from the inherent delays, or fixed), the certified rightmost roots
    there, the twin's run, every constraint's value against its bound, and where it came from.

    Attributes
    ----------
    label : str
        What the candidate is (e.g. ``"alpha=0.1"``, ``"K[1.2, 80]"``, ``"abscissa, start 3"``).
    status : CandidateStatus
        How it ended; ``status.group`` is found, not found or unverified, ``status.message``
        says what that means, ``reason`` (when set) why this candidate ended so.
    K : list of list of float
        The gain (p x n).
    gain_norm : float
        The Frobenius norm of K (the gain's units).
    pockets : int
        Number of stable regions in the delay box (pockets for two delays, intervals for one).
    stable_area : float or None
        Their measure: area in s^2 (two delays), length in s (one delay); None when no exact map
        exists (three or more delays); 0.0 for an inconclusive candidate.
    measure_unit : str or None
        ``"s^2"``, ``"s"`` or None (no exact map).
    pocket_areas : list of float
        The measure of each stable region (same unit).
    unstable_roots_at_origin : int or None
        Roots of the delay-free closed loop in the open right half plane (None: inconclusive).
    delay_free_poles : list of [float, float]
        Poles of the delay-free closed loop as [real, imaginary] (1/s).
    remarks : list of str
        Notes of the map (and the reason of an inconclusive candidate).
    schedule : dict
        The operating point (:meth:`design.scheduling.schedule.Schedule.to_dict`): ``tau`` (s),
        ``samples_added`` (whole samples per line over the inherent delays), ``rule``
        (``"scheduled"`` from the inherent delays, or ``"fixed"``), ``safe_margin_samples``,
        ``sample_period`` (s), ``feasible``, ``reason``, ...
    inherent_verdict : str
        The verdict at the inherent delays ("stable", "unstable", "inconclusive", ...).
    inherent_re_sdom : float or None
        Re s_dom (1/s) at the inherent delays.
    schedulable : bool
        Whether the operating point is stable with the margin asked for.
    scheduled_re_sdom : float or None
        Re s_dom (1/s) at the operating point (certified rightmost root).
    boundary_distance : float or None
        Distance (s) from the operating point to the nearest stability boundary (its delay
        margin); None without an exact map or a boundary in the box.
    roots : dict or None
        The certified rightmost roots at the operating point: ``re_sdom``, ``s_dom``
        ([re, im], 1/s), ``certified``, ``status``, ``N``, ``unstable`` (count); None when
        there is no operating point.
    performance : dict or None
        The twin's measures at the operating point, per named state
        (:func:`design.grading.performance.evaluate_performance`): ``tracking`` (``status``,
        ``verdict``, ``rms`` and ``peak`` per state, in the states' units), ``impulse`` and
        ``hinf`` when bounded; None when nothing was measured (no operating point).
    constraints : list of dict
        Every constraint of the design: ``name``, ``value``, ``bound``, ``sense`` (``"<="``),
        ``holds`` (True, False, or None when it could not be evaluated) and ``unit``.
    violations : list of str
        The constraints violated, one message each.
    score : float
        The weighted objective (maximised; :func:`design.grading.grader.score`).
    seconds : float
        Wall time of the grading (s).
    reason : str or None
        Why the candidate ended as it did, when not feasible.
    key : str or None
        The candidate's content key (:func:`design.grading.grader.candidate_key`).
    alpha : float or None
        The scale of K' = alpha K of an alpha-search candidate (dimensionless); None otherwise.
    ascent : dict or None
        Where a gradient-search candidate sits on its ascent: ``start`` and ``step``.
    casadi : bool
        True for the gain of the CasADi refinement.
    provenance : dict
        Where it came from: ``mode`` (the search kind), and as the search knows them ``start``,
        ``evaluations``, ``seconds`` and the search's own figures (a descent's value and
        rounds, a route's name, a front's radius, ...).
    """

    label: str
    status: CandidateStatus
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
    score: float
    seconds: float
    measure_unit: str | None = None
    roots: dict | None = None
    performance: dict | None = None
    constraints: list = field(default_factory=list)
    reason: str | None = None
    key: str | None = None
    alpha: float | None = None
    ascent: dict | None = None
    casadi: bool = False
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.status, CandidateStatus):
            object.__setattr__(self, "status", CandidateStatus(self.status))

    @property
    def feasible(self) -> bool:
        """Whether the candidate is a design: status FEASIBLE."""
        return self.status is CandidateStatus.FEASIBLE

    @property
    def inconclusive(self) -> bool:
        """Whether the exact map could not be decided."""
        return self.status is CandidateStatus.INCONCLUSIVE

    @property
    def mode(self) -> str:
        """The search kind that produced the candidate ("" when graded on its own)."""
        return self.provenance.get("mode", "")

    @property
    def tau(self) -> tuple | None:
        """The operating point (s), one delay per line; None when there is none."""
        t = self.schedule.get("tau")
        return None if t is None else tuple(t)

    @property
    def re_sdom(self) -> float | None:
        """Re s_dom (1/s) at the operating point."""
        return self.scheduled_re_sdom

    def __repr__(self) -> str:
        re = self.scheduled_re_sdom
        at = "" if self.tau is None else f" at {[round(t, 6) for t in self.tau]} s"
        rs = "" if re is None else f", Re s_dom {re:.4g} 1/s"
        return f"Candidate({self.label!r}, {self.status.value}{at}{rs})"

    def _repr_html_(self) -> str:
        """A short table for notebooks: what a person reads first (every text escaped)."""
        return html_table(
            f"Candidate {self.label}",
            [
                (
                    "status",
                    f"{self.status.value} ({self.status.group.value}): {self.status.message}",
                ),
                ("K", self.K),
                ("operating point (s)", self.tau),
                ("samples added", self.schedule.get("samples_added")),
                ("rule", self.schedule.get("rule", "scheduled")),
                ("Re s_dom (1/s)", self.scheduled_re_sdom),
                ("stable regions", self.pockets),
                (f"stable measure ({self.measure_unit or 'no map'})", self.stable_area),
                ("distance to the boundary (s)", self.boundary_distance),
                *[
                    (
                        f"{c['name']} {c.get('sense', '<=')} {c['bound']:.4g}",
                        f"{_number(c['value'])} ({_held(c['holds'])})",
                    )
                    for c in self.constraints
                ],
                ("reason" if self.reason else None, self.reason),
            ],
        )

    #: The keys of :meth:`to_dict` between ``label``, ``status`` (and ``reason`` when set) and
    #: the optional ``key``, ``alpha``, ``ascent`` and ``casadi``, in order.
    PLAIN_KEYS = tuple(
        "K gain_norm pockets stable_area measure_unit pocket_areas unstable_roots_at_origin "
        "delay_free_poles remarks schedule inherent_verdict inherent_re_sdom schedulable "
        "scheduled_re_sdom boundary_distance roots performance constraints violations feasible "
        "score seconds provenance".split()
    )

    def to_dict(self) -> dict:
        """The candidate as plain data (the keys in a fixed order)."""
        d: dict[str, Any] = {"label": self.label, "status": self.status.value}
        if self.reason is not None:
            d["reason"] = self.reason
        d |= {k: getattr(self, k) for k in self.PLAIN_KEYS}
        d |= {
            k: getattr(self, k) for k in ("key", "alpha", "ascent") if getattr(self, k) is not None
        }
        if self.casadi:
            d["casadi"] = True
        return to_plain(d)

    #: Keys every stored candidate has; plain data without them is not a candidate.
    STORED_KEYS = (
        "K",
        "status",
        "score",
        "violations",
        "schedulable",
        "stable_area",
        "pockets",
        "schedule",
    )

    @classmethod
    def from_dict(cls, d: dict) -> Candidate:
        """The candidate of plain data ``d`` (as :meth:`to_dict` writes); KeyError when ``d``
        lacks one of :data:`STORED_KEYS`, the other keys default."""
        missing = [k for k in cls.STORED_KEYS if k not in d]
        if missing:
            raise KeyError(f"not a candidate: no {', '.join(missing)}")
        kw = {}
        for f in fields(cls):
            if f.name in d:
                kw[f.name] = copy.deepcopy(d[f.name])
            elif f.default_factory is not MISSING:
                kw[f.name] = f.default_factory()
            else:
                kw[f.name] = copy.deepcopy(
                    _ABSENT.get(f.name, None if f.default is MISSING else f.default)
                )
        return cls(**kw | {"schedule": kw["schedule"] or {}, "provenance": kw["provenance"] or {}})

    #: a candidate-store entry is read as any plain candidate (refused when damaged)
    from_stored = from_dict


#: What a candidate's plain data without the key means (fields without a default).
_ABSENT = {"label": "", "pocket_areas": [], "delay_free_poles": [], "remarks": [], "seconds": 0.0}


@dataclass(frozen=True)
class DesignResult:
    """A whole design (:func:`design.engine.design`).

    Attributes
    ----------
    problem : str
        The problem's title.
    problem_sha256 : str
        The content hash of the problem file.
    nominal : dict
        The nominal design (:meth:`design.nominal.result.NominalDesign.to_dict`).
    spec : dict
        The settings used: ``choose``, ``kind``, ``constraints``, ``weights``,
        ``margin_samples``, ``twin_duration`` (s), and ``search``, the search's own settings.
    search : dict
        The search's own summary (``kind``, ``evaluations``, ``seconds`` (s), method-specific
        entries: a multistart's starts, a joint design's routes, a front's members, ...).
    candidates : list of Candidate
        Every candidate graded, whatever the mode.
    best : Candidate or None
        The chosen candidate; None when nothing is feasible.
    status : DesignStatus
        ``OK`` or why there is no design (``status.group``, ``status.message``).
    computed, reused : int
        Results computed now and taken from the candidate store.
    seconds : float
        Wall time of the design (s).
    """

    problem: str
    problem_sha256: str
    nominal: dict
    spec: dict
    search: dict
    candidates: list = field(default_factory=list)
    best: Candidate | None = None
    status: DesignStatus = DesignStatus.OK
    computed: int = 0
    reused: int = 0
    seconds: float = 0.0

    def __post_init__(self):
        if not isinstance(self.status, DesignStatus):
            object.__setattr__(self, "status", DesignStatus(self.status))

    @property
    def kind(self) -> str:
        """The search kind."""
        return self.spec.get("kind", "")

    @property
    def best_label(self) -> str | None:
        """The chosen candidate's label (None when there is none)."""
        return None if self.best is None else self.best.label

    def __repr__(self) -> str:
        best = "none" if self.best is None else repr(self.best)
        return (
            f"DesignResult({self.kind}: {self.status.value}, {len(self.candidates)} candidates, "
            f"best {best})"
        )

    def _repr_html_(self) -> str:
        """Tables for notebooks: the status and the best candidate, then every candidate
        (every text escaped)."""
        b = self.best
        head = html_table(
            f"Design ({self.kind}) of {self.problem}",
            [
                (
                    "status",
                    f"{self.status.value} ({self.status.group.value}): {self.status.message}",
                ),
                ("candidates", len(self.candidates)),
                ("best", None if b is None else b.label),
                ("K", None if b is None else b.K),
                ("operating point (s)", None if b is None else b.tau),
                ("Re s_dom (1/s)", None if b is None else b.scheduled_re_sdom),
                ("seconds", round(self.seconds, 3)),
            ],
        )
        return head + grid_table(
            "Candidates",
            [
                "candidate",
                "status",
                "operating point (s)",
                "Re s_dom (1/s)",
                "stable measure",
                "score",
            ],
            [
                [
                    g.label + (" (chosen)" if g is b else ""),
                    g.status.value,
                    g.tau,
                    g.scheduled_re_sdom,
                    g.stable_area,
                    g.score,
                ]
                for g in self.candidates
            ],
        )

    def plot(self, ax=None):
        """Draw the candidates into ``ax`` and return it (a new Figure without one): Re s_dom
        at each operating point against the stable measure, the chosen one ringed
        (:func:`reports.notebook.plot_design`)."""
        from reports.notebook import plot_design  # lazy: matplotlib, only when drawn

        return plot_design(self, ax)

    def to_dict(self) -> dict:
        """The design as plain data (what ``delaysched design --json`` writes)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["candidates"] = [g.to_dict() for g in self.candidates]
        d["best"] = None if self.best is None else self.best.to_dict()
        return to_plain(d)

    @classmethod
    def from_dict(cls, d: dict) -> DesignResult:
        """The design of plain data ``d`` (as :meth:`to_dict` writes)."""
        kw = {f.name: copy.deepcopy(d[f.name]) for f in fields(cls) if f.name in d}
        kw["candidates"] = [Candidate.from_dict(g) for g in kw.get("candidates", [])]
        kw["best"] = None if kw.get("best") is None else Candidate.from_dict(kw["best"])
        return cls(**kw | {"status": DesignStatus(d["status"])})


def _number(x) -> str:
    """A constraint's value in a table: 4 significant digits, or as given when not a number."""
    return f"{x:.4g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


def _held(holds) -> str:
    return {True: "met", False: "violated"}.get(holds, "not evaluated")
