"""The report's input: the result dictionary as typed sections, with the checks made on it.

The pipeline builds the report's input as plain (JSON-able) data; :meth:`ReportInput.from_dict`
checks it and gives the typed sections, :meth:`~reports.record.Record.to_dict` the same data
back (``ReportInput.from_dict(d).to_dict() == d``: the keys the input gave, in its order, and
keys outside the schema, kept in each section's ``extra``). A wrong field is a
:class:`~reports.checks.ReportError` whose one-line message names it, for example
``result.reproduction[0].agree: must be true, false or null, got 'yes'``.

Conventions of the field comments: every key is optional unless marked *required*; "tau" is a
list of delays in the problem's time unit (``result["problem"]["units"]["time"]``, seconds when
absent), one per delay; every other time, rate and area is in that unit too; "matrix" a list
of rows of numbers; "text" a string (paragraphs separated by a blank line; it is escaped,
never interpreted as HTML); "figref" a figure reference (a file name or ``{"file", "caption",
"paper"}``, see :mod:`reports.embed`).
A section absent from the input is ``None`` here and omitted from the report; the contents list
says which were omitted. Only what is documented as checked is checked: the other fields are
taken as given (the sections ``readings``, ``schedule_or_retune`` and ``pareto`` are checked by
the views that lay them out, :mod:`reports.readings_view` and :mod:`reports.retune_view`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from .checks import check_matrix, fail, need_dict, typed
from .record import Record

__all__ = [
    "Candidate",
    "CaseSection",
    "DelayLines",
    "DesignSection",
    "ProblemSection",
    "Provenance",
    "ReportInput",
    "ReproductionRow",
    "ReproductionVariant",
    "ScheduleEntry",
    "Simulation",
]

Tau = list[float]
Matrix = list[list[float]]


# ---------------------------------------------------------------- the sections


@dataclass
class DelayLines(Record):
    """Which signal each delay acts on (``result["problem"]["lines"]``).

    ``groups`` holds one list per delay of indices into the problem's ``state_names`` (kind
    "measurement": the delay is on those measured states) or ``input_names`` ("actuation").
    """

    groups: list[list[int]]  #: required: per delay, indices of the lines
    kind: str = "measurement"  #: "measurement" | "actuation"
    names: list[str] | None = None  #: one per delay (default tau1, tau2, ...)


@dataclass
class ProblemSection(Record):
    """``result["problem"]``: the problem, as its file states it.

    ``parameters`` is ``{name: number | {"value": number, "unit": text, "meaning": text}}``;
    ``points`` is ``{name: tau}``, the named delay points.
    """

    title: str  #: required
    description: str | None = None  #: text
    source: str | None = None  #: the problem file
    sha256: str | None = None  #: hex, of the problem file
    model: str | None = None  #: text
    parameters: dict[str, Any] | None = None
    state_names: list[str] | None = None
    input_names: list[str] | None = None
    A: Matrix | None = None  #: n x n, checked as a matrix
    B: Matrix | None = None  #: n x m, checked as a matrix
    lines: DelayLines | None = None  #: groups required; names one per group
    box: list[list[float]] | None = None  #: [[min, max], one per delay]
    inherent: Tau | None = None  #: the delays as built
    sample_period: float | None = None  #: in the time unit
    points: dict[str, Tau] | None = None
    #: ``{"time": text, "states": {name: text}, "inputs": {name: text}}``
    #: (:class:`problems.units.Units`); absent: seconds, no state or input units
    units: dict | None = None

    @classmethod
    def from_dict(cls, d: dict, where: str = "result.problem") -> ProblemSection:
        typed(d, "title", str, where, required=True)
        units = typed(d, "units", dict, where)
        if units is not None:
            time = units.get("time", "s")
            if not isinstance(time, str) or not time:
                fail(f"{where}.units.time", f"must be a non-empty unit, got {time!r}")
        for key in ("A", "B"):
            if d.get(key) is not None:
                check_matrix(d[key], f"{where}.{key}")
        lines = typed(d, "lines", dict, where)
        if lines is not None:
            groups = typed(lines, "groups", list, f"{where}.lines", required=True)
            names = lines.get("names") or []
            if names and len(names) != len(groups):
                fail(
                    f"{where}.lines.names", f"has {len(names)} names for {len(groups)} delay groups"
                )
            lines = DelayLines.from_checked(lines)
        return cls.from_checked(d, **({"lines": lines} if lines is not None else {}))


@dataclass
class Candidate(Record):
    """One graded design candidate (``result["design"]["candidates"][i]``).

    The report shows a column only if at least one candidate has that key.
    """

    name: str  #: required
    method: str | None = None
    alpha: float | None = None
    K: Matrix | None = None
    pockets: int | None = None
    stable_area: float | None = None  #: in s^2
    best_tau: Tau | None = None
    best_real: float | None = None  #: Re s_dom at best_tau, 1/s
    margin: float | None = None  #: in s
    grade: float | str | None = None
    status: str | None = None
    chosen: bool | None = None
    note: str | None = None


@dataclass
class DesignSection(Record):
    """``result["design"]``: the design method and its graded candidates."""

    method: str | None = None
    candidates: list[Candidate] | None = None  #: each a dict with a name
    chosen: str | None = None  #: a candidate's name
    notes: list[str] | None = None
    figures: list | None = None  #: [figref]

    @classmethod
    def from_dict(cls, d: dict, where: str = "result.design") -> DesignSection:
        cands = typed(d, "candidates", list, where)
        if cands is None:
            return cls.from_checked(d)
        out = []
        for i, c in enumerate(cands):
            need_dict(c, f"{where}.candidates[{i}]")
            typed(c, "name", str, f"{where}.candidates[{i}]", required=True)
            out.append(Candidate.from_checked(c))
        return cls.from_checked(d, candidates=out)


@dataclass
class CaseSection(Record):
    """One gain case (``result["cases"][key]``), its CTCR map and dominant-root data.

    ``map`` is the dict of :func:`ctcr.serialize.map_to_dict` (its schema is ctcr's: two delays
    "pockets" [{"area", "point", ...}], "stable_area", "unstable_roots_at_origin", "remarks",
    "box"; one delay "stable_intervals", "stable_length", ...) plus ``"points": {name: {"tau":
    tau, "unstable_roots": int, "verdict": text}}`` and ``"seconds"``. ``dominant`` is::

        {"method": text,
         "points": {name: {"tau": tau, "real": number, "imag": number,
                           "time_constant": number | null, "unstable_roots": int,
                           "ctcr_unstable_roots": int, "agree": bool}},
         "best": {"tau": tau, "real": number, "imag": number, "pocket": int},
         "grid": the grid the page reads out (schema in reports.interactive),
         "seconds": number}

    ``figures`` is ``{"map": figref, "dominant": figref}``. Only the types of ``title``,
    ``map``, ``dominant`` and ``figures`` are checked.
    """

    title: str  #: required
    alpha: float | None = None
    K: Matrix | None = None
    problem_sha256: str | None = None  #: hex
    map: dict | None = None  #: ctcr.serialize.map_to_dict + points, seconds
    dominant: dict | None = None  #: the dict above (design.jobs.study builds it)
    figures: dict | None = None  #: {"map": figref, "dominant": figref}

    @classmethod
    def from_dict(cls, d, where: str) -> CaseSection:
        need_dict(d, where)
        typed(d, "title", str, where, required=True)
        for key in ("map", "dominant", "figures"):
            typed(d, key, dict, where)
        return cls.from_checked(d)


@dataclass
class ScheduleEntry(Record):
    """A delay-scheduling recommendation for one case (``result["schedule"]``, or an entry).

    ``alternatives`` is ``[{"tau": tau, "real": number, "margin": number, "note": text}]``.
    """

    case: str | None = None  #: a key of result["cases"]
    title: str | None = None
    inherent: Tau | None = None  #: the delays as built
    scheduled: Tau | None = None  #: the delays to run with
    added: Tau | None = None  #: the prolongation, >= 0
    samples: list[int] | None = None  #: added, in samples
    real: float | None = None  #: Re s_dom there
    imag: float | None = None
    time_constant: float | None = None
    margin: float | None = None  #: in s
    margin_definition: str | None = None
    pocket: int | None = None  #: index into the case map's pockets, from 0 (shown from 1)
    rationale: str | None = None
    alternatives: list[dict] | None = None
    figures: list | None = None  #: [figref]


@dataclass
class Simulation(Record):
    """A simulation shown in the tracking or the disturbance section.

    ``metrics`` is ``[{"name": text, "value": number | text, "unit": text}]``.
    """

    kind: str  #: required: "tracking" | "disturbance"
    title: str  #: required
    case: str | None = None  #: a key of result["cases"]
    point: str | None = None  #: a point name
    tau: Tau | None = None
    figures: list | None = None  #: [figref]
    metrics: list[dict] | None = None
    notes: list[str] | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> Simulation:
        need_dict(d, where)
        if d.get("kind") not in ("tracking", "disturbance"):
            fail(f"{where}.kind", f"must be 'tracking' or 'disturbance', got {d.get('kind')!r}")
        typed(d, "title", str, where, required=True)
        return cls.from_checked(d)


@dataclass
class ReproductionRow(Record):
    """One claim of the paper (docs/theory.md, section 5) and what the workbench computes."""

    claim: str  #: required
    paper: str  #: required: what the paper says
    computed: str  #: required: what the workbench computes
    agree: bool | None  #: required: true, false or null (not checked)
    point: str | None = None
    case: str | None = None
    tau: Tau | None = None
    note: str | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> ReproductionRow:
        need_dict(d, where)
        for key in ("claim", "paper", "computed"):
            typed(d, key, str, where, required=True)
        if "agree" not in d:
            fail(f"{where}.agree", "is required (true, false or null)")
        if d["agree"] not in (True, False, None):
            fail(f"{where}.agree", f"must be true, false or null, got {d['agree']!r}")
        return cls.from_checked(d)


@dataclass
class ReproductionVariant(Record):
    """Another reading of the model, its reproduction rows shown labelled."""

    label: str  #: required
    rows: list[ReproductionRow]  #: required
    description: str | None = None

    @classmethod
    def from_dict(cls, d, where: str) -> ReproductionVariant:
        need_dict(d, where)
        typed(d, "label", str, where, required=True)
        rows = [
            ReproductionRow.from_dict(r, f"{where}.rows[{j}]")
            for j, r in enumerate(typed(d, "rows", list, where, required=True))
        ]
        return cls.from_checked(d, rows=rows)


@dataclass
class Provenance(Record):
    """``result["provenance"]``: how to reproduce the report and what it ran on.

    ``problems`` is ``[{"name": text, "source": text, "sha256": hex text}]``; when it is absent
    the report lists the hashes of ``result["problem"]`` and of each case.
    """

    command: str | None = None  #: the command that reproduces the report
    versions: dict[str, str] | None = None  #: {package: version}, see package_versions
    problems: list[dict] | None = None
    created: str | None = None  #: ISO time
    python: str | None = None
    platform: str | None = None
    timings: dict[str, float] | None = None  #: {stage: seconds}


@dataclass
class ReportInput(Record):
    """The whole report input (the "result dictionary"), section by section.

    ``schedule`` is one :class:`ScheduleEntry` or a list of them, one per case, as the input
    gave it (:attr:`schedules` is always the list). ``readings`` (the paper's claims under other
    readings of the model, shown in the reproduction section; schema in
    :mod:`reports.readings_view`), ``schedule_or_retune`` and ``pareto`` (schemas in
    :mod:`reports.retune_view`) and ``recommendation`` (:mod:`reports.recommendation_view`)
    stay dicts: their views check them. ``skipped`` is ``{section
    id: text}``, why a section that does not apply is absent (shown with the omitted sections
    in the contents); ``methods`` holds extra method notes ``[{"title": text, "text": text}]``
    (the section's standard text and references are always shown).
    """

    title: str | None = None  #: default "Design report: " + problem title
    recommendation: dict | None = None  #: schema in reports.recommendation_view (shown first)
    summary: str | None = None  #: text, what the report found (shown after the recommendation)
    problem: ProblemSection | None = None
    design: DesignSection | None = None
    cases: dict[str, CaseSection] | None = None  #: in display order
    schedule: ScheduleEntry | list[ScheduleEntry] | None = None
    simulations: list[Simulation] | None = None
    reproduction: list[ReproductionRow] | None = None
    reproduction_variants: list[ReproductionVariant] | None = None
    readings: dict | None = None  #: schema in reports.readings_view
    schedule_or_retune: dict | None = None  #: schema in reports.retune_view
    pareto: dict | None = None  #: schema in reports.retune_view
    margin_front: dict | None = None  #: schema in reports.margin_view
    skipped: dict[str, str] | None = None
    methods: list[dict] | None = None
    provenance: Provenance | None = None

    @property
    def schedules(self) -> list[ScheduleEntry]:
        """The recommendations as a list (empty when there is none)."""
        if self.schedule is None:
            return []
        return [self.schedule] if isinstance(self.schedule, ScheduleEntry) else self.schedule

    @classmethod
    def from_dict(cls, result) -> ReportInput:
        """The typed input of a plain-data result; :class:`~reports.checks.ReportError` names
        the first field at fault."""
        if not isinstance(result, dict):
            fail("result", f"must be a dict, got {type(result).__name__}")
        try:
            json.dumps(result, allow_nan=False)
        except (TypeError, ValueError) as exc:
            fail("result", f"is not plain JSON data ({exc})")
        w = "result"
        sections: dict = {}
        typed(result, "recommendation", dict, w)
        prob = typed(result, "problem", dict, w)
        if prob is not None:
            sections["problem"] = ProblemSection.from_dict(prob)
        design = typed(result, "design", dict, w)
        if design is not None:
            sections["design"] = DesignSection.from_dict(design)
        cases = typed(result, "cases", dict, w)
        if cases is not None:
            sections["cases"] = {
                k: CaseSection.from_dict(c, f"{w}.cases.{k}") for k, c in cases.items()
            }
        sched = result.get("schedule")
        if sched is not None and not isinstance(sched, (dict, list)):
            fail(f"{w}.schedule", "must be a dict or a list of dicts")
        if isinstance(sched, dict):
            sections["schedule"] = ScheduleEntry.from_checked(sched)
        elif sched is not None:
            sections["schedule"] = [
                ScheduleEntry.from_checked(need_dict(s, f"{w}.schedule[{i}]"))
                for i, s in enumerate(sched)
            ]
        sims = typed(result, "simulations", list, w)
        if sims is not None:
            sections["simulations"] = [
                Simulation.from_dict(s, f"{w}.simulations[{i}]") for i, s in enumerate(sims)
            ]
        rows = typed(result, "reproduction", list, w)
        if rows is not None:
            sections["reproduction"] = [
                ReproductionRow.from_dict(r, f"{w}.reproduction[{i}]") for i, r in enumerate(rows)
            ]
        variants = typed(result, "reproduction_variants", list, w)
        if variants is not None:
            sections["reproduction_variants"] = [
                ReproductionVariant.from_dict(v, f"{w}.reproduction_variants[{i}]")
                for i, v in enumerate(variants)
            ]
        prov = typed(result, "provenance", dict, w)
        if prov is not None:
            sections["provenance"] = Provenance.from_checked(prov)
        for key, why in (typed(result, "skipped", dict, w) or {}).items():
            if not isinstance(why, str):
                fail(f"{w}.skipped.{key}", f"must be text, got {type(why).__name__}")
        return cls.from_checked(result, **sections)
