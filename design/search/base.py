"""The search protocol, the registry of search kinds, and what every search is handed.

A design is one call, :func:`design.engine.design`, with a search strategy object: ``Alpha``,
``Area``, ``Abscissa``, ``Joint``, ``Front`` or ``Given`` (one module each in this package). Each
is a frozen dataclass of its own settings, with the defaults stated once as field defaults and
checked when it is built (``dataclasses.replace`` re-checks), and implements:

- ``kind`` (class attribute): the name a problem file gives in ``[design.search] kind``;
- ``from_table(table, problem)``: the strategy of a problem file's ``[design.search]`` table,
  every key checked, errors naming the dotted key;
- ``check(problem, spec)``: what depends on the problem and the design's common settings
  (entries inside K, points inside the box, a quantity the objective needs that is not defined
  for the problem's number of delays);
- ``run(context)``: the search itself, returning a :class:`SearchOutcome` whose candidates are
  :class:`design.grading.results.Candidate` objects, every one graded (CTCR map where one
  exists, certified roots, twin, constraints) through the context's executor;
- ``to_dict()``: its settings as plain data (what a design result records).

The registry (:data:`SEARCHES`) maps each kind, and its aliases, to its class; a new search
registers with :func:`register` and is then reachable from problem files and the API alike.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number

__all__ = [
    "OBJECTIVES",
    "SEARCHES",
    "Search",
    "SearchContext",
    "SearchOutcome",
    "check_objective",
    "register",
    "search_class",
    "whole",
]


@runtime_checkable
class Search(Protocol):
    """What the engine needs of a search strategy (see the module docstring)."""

    kind: ClassVar[str]

    @classmethod
    def from_table(cls, table: dict, problem) -> Search: ...

    def check(self, problem, spec=None) -> None: ...

    def run(self, context: SearchContext) -> SearchOutcome: ...

    def to_dict(self) -> dict: ...


#: kind (and alias) -> search class
SEARCHES: dict[str, type] = {}


def register(cls=None, *aliases: str):
    """Register a search class under its ``kind`` and ``aliases``: ``@register`` or
    ``@register("alias", ...)`` on the class; returns it."""
    if isinstance(cls, str) or cls is None:
        names = tuple(a for a in (cls, *aliases) if a)
        return lambda c: register(c, *names)
    for name in (cls.kind, *aliases):
        SEARCHES[name] = cls
    return cls


def search_class(kind) -> type:
    """The search class of ``kind``; InputError (``design.search.kind``) for an unknown one."""
    if not isinstance(kind, str) or kind not in SEARCHES:
        raise InputError(
            "design.search.kind", kind, "must be one of " + ", ".join(sorted(SEARCHES))
        )
    return SEARCHES[kind]


@dataclass(frozen=True)
class SearchContext:
    """What a search is handed: the problem, the start gain, the design's common settings
    (:class:`design.search.spec.DesignSpec`), the nominal design and the executor (the only way
    a search may use processes)."""

    problem: Any
    K: np.ndarray
    spec: Any
    nominal: Any
    executor: Any

    @property
    def settings(self) -> dict:
        """The grading settings of every candidate (part of its content key)."""
        return self.spec.grading_settings()


@dataclass(frozen=True)
class SearchOutcome:
    """What a search returns: every candidate it graded, the chosen one (None when none is
    feasible), its own summary as plain data, how many evaluations it made, and the status."""

    candidates: list
    best: Any
    summary: dict = field(default_factory=dict)
    evaluations: int = 0
    #: the design's status when the search decides it (None: OK when ``best`` is set, else
    #: no feasible candidate)
    status: Any = None
    #: what a caller composing searches may reuse (not plain data: certified roots, maps)
    extra: dict = field(default_factory=dict, repr=False)


def whole(v, name: str, lo: int = 0) -> int:
    """``v`` as a whole number >= ``lo``; InputError naming ``name`` otherwise."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise InputError(name, v, f"must be a whole number >= {lo}")
    return int(v)


def positive(v, name: str) -> float:
    return check_number(v, name, positive=True)


#: The objectives a search may name (``[design.search] objective``).
OBJECTIVES = ("abscissa", "delay_margin")


def check_objective(value, allowed, kind: str) -> str:
    """``value`` if it is one of the objectives the ``kind`` search takes (``allowed``), else
    InputError naming ``design.search.objective``."""
    if value not in OBJECTIVES:
        raise InputError("design.search.objective", value, "must be " + " or ".join(OBJECTIVES))
    if value not in allowed:
        raise InputError(
            "design.search.objective",
            value,
            f"does not apply to the {kind} search; it takes " + " or ".join(allowed),
        )
    return value


def fields_of(cls) -> set:
    """The settings a search class takes (its dataclass fields)."""
    return {f.name for f in dataclasses.fields(cls)}


def plain(v):
    """Settings as plain data: tuples to lists, numpy scalars to numbers."""
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _tupled(v):
    """Lists of a table as tuples (the frozen settings' form)."""
    if isinstance(v, list):
        return tuple(_tupled(x) for x in v)
    return v


@dataclass(frozen=True)
class SearchBase:
    """Shared behaviour of the built-in searches: reading a ``[design.search]`` table into the
    dataclass's fields (every other key refused), plain-data settings, and no problem-dependent
    checks unless a search adds them."""

    kind: ClassVar[str] = ""

    @classmethod
    def from_table(cls, table: dict, problem):
        allowed = fields_of(cls) | {"kind"}
        for k in table:
            if k not in allowed:
                raise InputError(
                    f"design.search.{k}",
                    table[k],
                    f"not a setting of the {cls.kind} search; its settings: "
                    + (", ".join(sorted(allowed - {"kind"})) or "none"),
                )
        return cls(**{k: _tupled(v) for k, v in table.items() if k != "kind"})

    def check(self, problem, spec=None) -> None:
        """Problem-dependent checks (none by default); ``spec`` the design's common settings."""

    def to_dict(self) -> dict:
        return {"kind": self.kind} | {
            f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)
        }

    def needs_exact_map(self, problem, what: str) -> None:
        """Refuse a problem whose delay count has no exact map (three or more delays), naming
        the quantity ``what`` the search needs from it."""
        m = problem.system.m
        if m > 2:
            raise InputError(
                "design.search.kind",
                self.kind,
                f"{what} is not defined for {m} delays (the exact map exists for one and two); "
                'use the abscissa or joint search, or choose = "re_sdom"',
            )
