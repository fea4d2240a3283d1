"""The typed result of a what-if study: one row per value of the varied parameter(s).

Like the grades and designs of :mod:`.results`, read by attribute inside :mod:`design`;
``to_dict()`` is the plain data the command line writes and the report and figure read, and
``from_dict(d)`` its inverse.
"""

from __future__ import annotations

import copy
import enum
from dataclasses import dataclass
from typing import Any

from ctcr.display import grid_table

from design.grading.results import to_plain

__all__ = ["WhatIfStatus", "WhatIfRow", "WhatIfResult"]


class WhatIfStatus(enum.StrEnum):
    """The status of one what-if row: ``FEASIBLE``; ``INFEASIBLE`` (schedulable but violating a
    constraint of ``[design]``); ``UNSCHEDULABLE`` (no safe scheduled point in any pocket);
    ``INCONCLUSIVE`` (the exact map could not be decided)."""

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    UNSCHEDULABLE = "unschedulable"
    INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class WhatIfRow:
    """One value of a what-if study (keys :data:`design.studies.whatif.ROW_KEYS`): the summary
    of the :class:`design.grading.results.Candidate` graded there.

    ``pockets``, ``stable_area``, ``pocket_areas``, ``schedulable``, ``scheduled_re_sdom``,
    ``boundary_distance``, ``inherent_verdict``, ``inherent_re_sdom``, ``gain_norm``,
    ``violations``, ``feasible``, ``score`` and ``key`` are the candidate's (in its units; a
    number that is not finite is None). The others:

    Attributes
    ----------
    value : float or list of float
        The parameter's value (a pair on a grid), in the parameter's own unit.
    K : list of list of float
        The gain graded at that value.
    status : WhatIfStatus
        ``FEASIBLE``, ``INFEASIBLE``, ``UNSCHEDULABLE`` or ``INCONCLUSIVE``.
    scheduled_tau : list of float or None
        The candidate's operating point (s).
    tracking_rms : dict
        The twin's RMS tracking error per state (state units) at the scheduled point; empty
        when the twin did not run (no schedulable point, no reference, or it diverged); a value
        None when not finite.
    points : dict
        Per named point of the problem: ``tau`` (s), ``re_sdom`` (1/s), ``certified`` and
        ``verdict``.
    """

    value: Any
    K: list
    status: WhatIfStatus
    pockets: int
    stable_area: float | None
    pocket_areas: list
    schedulable: bool
    scheduled_tau: list | None
    scheduled_re_sdom: float | None
    boundary_distance: float | None
    inherent_verdict: str | None
    inherent_re_sdom: float | None
    tracking_rms: dict
    gain_norm: float
    violations: list
    feasible: bool
    score: float
    key: str
    points: dict

    def __post_init__(self):
        if not isinstance(self.status, WhatIfStatus):
            object.__setattr__(self, "status", WhatIfStatus(self.status))

    def to_dict(self) -> dict:
        """The row as plain data, keys in the order of ``ROW_KEYS``."""
        return to_plain({k: getattr(self, k) for k in _ROW_FIELDS})

    @classmethod
    def from_dict(cls, d: dict) -> WhatIfRow:
        """The row of plain data ``d``."""
        return cls(**{k: copy.deepcopy(d[k]) for k in _ROW_FIELDS})


_ROW_FIELDS = tuple(WhatIfRow.__dataclass_fields__)


@dataclass(frozen=True)
class WhatIfResult:
    """A what-if study (:func:`design.studies.whatif.whatif` or, with two parameters,
    :func:`design.studies.whatif.whatif_grid`).

    Attributes
    ----------
    problem, problem_sha256 : str
        The problem's title and content hash.
    name : str or None
        The parameter varied (one parameter; None on a grid).
    kind : str or None
        Its kind: "alpha", "entry", "parameter", "plant_A" or "plant_B" (None on a grid).
    entry : list, str or None
        ``[i, j]`` (0-based) of an entry, a plant parameter's name, or None.
    names, kinds, entries : list or None
        The same for the two parameters of a grid (None for one parameter).
    current : float or list of float
        The problem's own value of the parameter (a pair on a grid).
    values : list of float or None
        The values graded (one parameter).
    grid : list of list of float or None
        The two value lists (grid; the second runs fastest in ``rows``).
    settings : dict
        The grading settings used.
    rows : list of WhatIfRow
        One per value (per pair on a grid).
    computed, reused : int
        Grades computed now and taken from the store.
    seconds : float
        Wall time (s).
    """

    problem: str
    problem_sha256: str
    current: Any
    settings: dict
    rows: list
    computed: int = 0
    reused: int = 0
    seconds: float = 0.0
    name: str | None = None
    kind: str | None = None
    entry: Any = None
    values: list | None = None
    names: list | None = None
    kinds: list | None = None
    entries: list | None = None
    grid: list | None = None

    @property
    def is_grid(self) -> bool:
        """Whether two parameters were varied together."""
        return self.grid is not None

    def __repr__(self) -> str:
        what = ", ".join(self.names or []) if self.is_grid else self.name
        feasible = sum(r.status is WhatIfStatus.FEASIBLE for r in self.rows)
        return (
            f"WhatIfResult({what}: {len(self.rows)} value(s), {feasible} feasible, "
            f"current {self.current})"
        )

    def _repr_html_(self) -> str:
        """One row per value graded, as a table for notebooks."""
        what = ", ".join(self.names or []) if self.is_grid else self.name
        return grid_table(
            f"What if {what} changes ({self.problem}; current {self.current})",
            [
                "value",
                "status",
                "pockets",
                "stable measure",
                "scheduled delays (s)",
                "Re s_dom there (1/s)",
            ],
            [
                [
                    r.value,
                    r.status.value,
                    r.pockets,
                    r.stable_area,
                    r.scheduled_tau,
                    r.scheduled_re_sdom,
                ]
                for r in self.rows
            ],
        )

    def to_dict(self) -> dict:
        """The study as plain data (what ``delaysched whatif --json`` writes)."""
        keys = ("problem", "problem_sha256", *_PARAMETER_KEYS[self.is_grid], "settings")
        d = to_plain({k: getattr(self, k) for k in keys})
        d["rows"] = [r.to_dict() for r in self.rows]
        return d | {"computed": self.computed, "reused": self.reused, "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d: dict) -> WhatIfResult:
        """The study of plain data ``d``."""
        opt = [k for k in _PARAMETER_KEYS["grid" in d] if k != "current"]
        return cls(
            problem=d["problem"],
            problem_sha256=d["problem_sha256"],
            current=copy.deepcopy(d["current"]),
            settings=copy.deepcopy(d["settings"]),
            rows=[WhatIfRow.from_dict(r) for r in d["rows"]],
            computed=d.get("computed", 0),
            reused=d.get("reused", 0),
            seconds=d.get("seconds", 0.0),
            **{k: copy.deepcopy(d.get(k)) for k in opt},
        )


#: The keys naming the varied parameter(s), for one parameter (False) and a grid (True).
_PARAMETER_KEYS = {
    False: ("name", "kind", "entry", "current", "values"),
    True: ("names", "kinds", "entries", "current", "grid"),
}
