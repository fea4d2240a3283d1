"""The :class:`Problem`: a delay system with its box, and (feedback form) plant, gain and lines.

Built by :func:`problems.load.parse_problem` from a problem file, or in code by
:meth:`Problem.from_arrays`; :meth:`Problem.with_gain`, :meth:`Problem.with_plant` and
:meth:`Problem.with_reading` derive variants of it (what-if studies, readings of the paper).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.stability_map import check_box
from ctcr.system import DelaySystem, as_matrix
from ctcr.system import check_number as _number

from .cart_pendulum import CartPendulumParameters, linear_model
from .performance import check_performance
from .schema import check_design_keys, check_simulation_keys
from .units import SECONDS, Units

__all__ = [
    "Problem",
    "delays_vector",
    "numeric_matrix",
    "numbers_only",
    "float_range",
    "name_list",
    "check_sample_period",
    "MAX_NESTING",
]

#: The deepest nesting of lists and tables a problem may have. The deepest a problem needs is a
#: list of matrices in a table (``system.A``: four levels) or a table of tables of the design
#: (``design.constraints.tracking_rms.x``: four); sixteen leaves room and keeps every recursive
#: walk of the data (the TOML parser's among them) far from Python's recursion limit.
MAX_NESTING = 16


@dataclass(frozen=True)
class Problem:
    """A delay-scheduling problem: the system, its box, and (feedback form) plant and gain."""

    title: str
    system: DelaySystem
    box: tuple  # (lo, hi) arrays
    form: str  # "feedback" | "raw"
    plant_A: np.ndarray | None = None
    plant_B: np.ndarray | None = None
    K0: np.ndarray | None = None  # the gain as written
    alpha: float = 1.0
    lines: tuple = ()
    line_kind: str = "measurement"
    inherent: tuple | None = None
    sample_period: float | None = None
    points: dict = field(default_factory=dict)
    model: str | None = None
    parameters: CartPendulumParameters | None = None
    state_names: tuple = ()
    input_names: tuple = ()
    design: dict = field(default_factory=dict)
    simulation: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    sha256: str = ""
    readings: dict = field(default_factory=dict)  # name -> {"changes": {...}, "why": text}
    units: Units = SECONDS  # the time unit of every number, and the states' and inputs' units

    @classmethod
    def from_arrays(
        cls,
        A,
        B=None,
        K=None,
        *,
        lines,
        kind: str = "measurement",
        box,
        inherent=None,
        sample_period=None,
        names=(),
        state_names=(),
        input_names=(),
        points=None,
        title: str = "problem",
        description: str = "",
        design=None,
        simulation=None,
        units=None,
    ) -> "Problem":
        """A feedback-form problem from arrays, for notebooks and scripts.

        ``Problem.from_arrays(A, B, K, lines=[[0], [1]], kind="measurement", box=[[0, 1],
        [0, 1]])``; a python-control ``StateSpace`` may stand in for ``A, B`` positionally:
        ``Problem.from_arrays(ss, K, lines=..., box=...)``. The arguments are checked as a
        problem file's keys are (an :class:`InputError` names the field); ``design`` and
        ``simulation`` are dicts like the file's ``[design]`` and ``[simulation]`` tables;
        ``units`` is a dict like the file's ``[units]`` table (``{"time": "min", "states":
        {"T": "K"}}``) or a :class:`~problems.units.Units` (default: seconds).
        """
        if hasattr(A, "A") and hasattr(A, "B"):
            if K is not None:
                raise InputError(
                    "K", K, "with a StateSpace plant give (plant, K), not three matrices"
                )
            A, B, K = np.asarray(A.A), np.asarray(A.B), B
        pA = numeric_matrix(A, "plant.A", square=True)
        pB = numeric_matrix(B, "plant.B", rows=pA.shape[0])
        K0 = numeric_matrix(K, "controller.K", rows=pB.shape[1], cols=pA.shape[0])
        if kind not in ("measurement", "actuation"):
            raise InputError("delays.kind", kind, "must be 'measurement' or 'actuation'")
        try:
            if isinstance(lines, (list, tuple)):  # else from_feedback names what lines must be
                names = name_list(names, len(lines), "names", "delay", "")
            system = DelaySystem.from_feedback(pA, pB, K0, lines, kind, names=tuple(names))
        except InputError as exc:
            raise InputError(
                "delays." + exc.field if exc.field.startswith(("lines", "names")) else exc.field,
                exc.value,
                exc.reason,
            ) from None
        m = system.m
        numbers_only(box, "analysis.box")
        try:
            bx = check_box(box, m)
        except InputError as exc:
            raise InputError("analysis.box", exc.value, exc.reason) from None
        inh = None if inherent is None else delays_vector(list(inherent), m, "delays.inherent")
        pts = {
            str(k): delays_vector(list(v), m, f"analysis.points.{k}")
            for k, v in (points or {}).items()
        }
        n, p = pA.shape[0], pB.shape[1]
        sn = name_list(state_names, n, "plant.state_names", "state", "x")
        inn = name_list(input_names, p, "plant.input_names", "input", "u")
        check_design_keys(dict(design or {}))
        check_simulation_keys(dict(simulation or {}), None)
        check_performance(dict(simulation or {}), dict(design or {}), sn, inn, None)
        un = units if isinstance(units, Units) else Units.parse(units, sn, inn)
        if isinstance(units, Units):  # checked against this problem's names all the same
            Units.parse(units.to_dict(), sn, inn)
        ts = (
            None
            if sample_period is None
            else check_sample_period(sample_period, bx, time_unit=un.time)
        )
        text = repr(
            (
                pA.tolist(),
                pB.tolist(),
                K0.tolist(),
                lines,
                kind,
                bx[0].tolist(),
                bx[1].tolist(),
                inh,
                ts,
                design,
                simulation,
                sn,
                inn,
            )
            + (() if un == SECONDS else (un.to_dict(),))
        )
        return cls(
            title=title,
            system=system,
            box=bx,
            form="feedback",
            plant_A=pA,
            plant_B=pB,
            K0=K0,
            lines=tuple(tuple(int(i) for i in g) for g in lines),
            line_kind=kind,
            inherent=inh,
            sample_period=ts,
            points=pts,
            state_names=sn,
            input_names=inn,
            design=dict(design or {}),
            simulation=dict(simulation or {}),
            description=description,
            source="<arrays>",
            sha256=hashlib.sha256(text.encode()).hexdigest(),
            units=un,
        )

    def __repr__(self) -> str:
        n = self.system.n
        lines = self.line_kind if self.form == "feedback" else "raw"
        return (
            f"Problem({self.title!r}: {n} states, {self.system.m} delay(s) "
            f"{list(self.system.names)} on {lines} lines, box {self.box_list}"
            + ("" if self.units.seconds else f" {self.units.time}")
            + ")"
        )

    def to_dict(self) -> dict:
        """Plain data (JSON-ready): the system, box, lines, delays and the gain."""
        d = {
            "title": self.title,
            "form": self.form,
            "box": self.box_list,
            "names": list(self.system.names),
            "A0": self.system.A0.tolist(),
            "A": [a.tolist() for a in self.system.A],
            "lines": [list(g) for g in self.lines],
            "kind": self.line_kind,
            "inherent": None if self.inherent is None else list(self.inherent),
            "sample_period": self.sample_period,
            "points": {k: list(v) for k, v in self.points.items()},
            "source": self.source,
            "sha256": self.sha256,
        }
        if self.units != SECONDS:  # seconds, the default, leave the dict as it has always been
            d["units"] = self.units.to_dict()
        if self.form == "feedback":
            d.update(
                {
                    "plant_A": self.plant_A.tolist(),
                    "plant_B": self.plant_B.tolist(),
                    "K": self.K.tolist(),
                    "state_names": list(self.state_names),
                    "input_names": list(self.input_names),
                }
            )
        return d

    @property
    def K(self) -> np.ndarray | None:
        """The gain in use, alpha K0."""
        return None if self.K0 is None else self.alpha * self.K0

    @property
    def box_list(self) -> list:
        return [[float(a), float(b)] for a, b in zip(*self.box)]

    def with_gain(self, K, alpha: float = 1.0, title: str | None = None) -> "Problem":
        """The same problem with another gain (feedback form only)."""
        if self.form != "feedback":
            raise InputError("controller.K", K, "a raw-form problem has no gain to change")
        K = as_matrix(K, "controller.K", rows=self.plant_B.shape[1], cols=self.plant_A.shape[0])
        system = DelaySystem.from_feedback(
            self.plant_A,
            self.plant_B,
            alpha * K,
            self.lines,
            self.line_kind,
            names=self.system.names,
        )
        return replace(
            self,
            K0=K,
            alpha=float(alpha),
            system=system,
            title=self.title if title is None else title,
        )

    def with_plant(
        self, *, parameters: dict | None = None, A=None, B=None, title: str | None = None
    ) -> "Problem":
        """The same problem (and gain) with another plant.

        ``parameters`` changes physical parameters of a model-based plant (the linear model is
        rebuilt from them); ``A`` and ``B`` replace the matrices of a matrix plant. The result
        is a new problem; this one is unchanged.
        """
        if self.form != "feedback":
            raise InputError("plant", self.title, "a raw-form problem has no plant to change")
        pars, pA, pB = self.parameters, self.plant_A, self.plant_B
        if parameters:
            if self.parameters is None:
                raise InputError(
                    "plant.parameters",
                    parameters,
                    "this problem's plant is given by matrices, not a model",
                )
            known = set(CartPendulumParameters.__dataclass_fields__)
            for k in parameters:
                if k not in known:
                    raise InputError(
                        f"plant.parameters.{k}",
                        parameters[k],
                        f"unknown parameter; known: {', '.join(sorted(known))}",
                    )
            pars = replace(self.parameters, **{k: float(v) for k, v in parameters.items()})
            pA, pB = linear_model(pars)
        if A is not None or B is not None:
            if self.parameters is not None:
                raise InputError(
                    "plant.A", A, "this problem's plant is a model; change its parameters instead"
                )
            if A is not None:
                pA = as_matrix(A, "plant.A", rows=pA.shape[0], cols=pA.shape[1])
            if B is not None:
                pB = as_matrix(B, "plant.B", rows=pB.shape[0], cols=pB.shape[1])
        system = DelaySystem.from_feedback(
            pA, pB, self.K, self.lines, self.line_kind, names=self.system.names
        )
        return replace(
            self,
            parameters=pars,
            plant_A=pA,
            plant_B=pB,
            system=system,
            title=self.title if title is None else title,
        )

    def with_reading(self, name: str) -> "Problem":
        """The problem under its reading ``name`` (see the module docstring).

        Parameter changes go through :meth:`with_plant`; ``lines`` rebuilds the delay system
        with the other delay lines. The title says the reading; the result has no readings.

        Raises
        ------
        ctcr.errors.InputError
            ``readings`` when the problem has no reading of that name.
        """
        if name not in self.readings:
            raise InputError(
                "readings",
                name,
                "no such reading; this problem has: " + (", ".join(self.readings) or "none"),
            )
        changes = dict(self.readings[name]["changes"])
        lines = changes.pop("lines", None)
        prob = self.with_plant(parameters=changes) if changes else self
        if lines is not None:
            system = DelaySystem.from_feedback(
                prob.plant_A, prob.plant_B, prob.K, lines, prob.line_kind, names=prob.system.names
            )
            prob = replace(prob, system=system, lines=tuple(tuple(g) for g in lines))
        return replace(prob, readings={}, title=f"{self.title} [reading: {name}]")


def delays_vector(value, m: int, field: str) -> tuple:
    """``m`` non-negative delays (problem time unit) from a list, or an InputError naming it."""
    if not isinstance(value, (list, tuple)) or len(value) != m:
        raise InputError(field, value, f"must be a list of {m} delays")
    return tuple(_number(v, f"{field}[{i}]", nonneg=True) for i, v in enumerate(value))


def numbers_only(value, field: str) -> None:
    """Refuse a string anywhere in the nested lists ``value`` (``"1.0"`` is not a number here).

    NumPy would read ``"1.0"`` as 1.0; a problem file that quotes a number has a mistake in it,
    and it is named rather than guessed at.
    """
    stack = [(value, field)]
    while stack:
        v, where = stack.pop()
        if isinstance(v, (str, bytes)):
            raise InputError(where, v, "must be a number, not a string")
        float_range(v, where)
        if isinstance(v, (list, tuple)):
            stack.extend((x, f"{where}[{i}]") for i, x in enumerate(v))


def float_range(value, field: str) -> None:
    """Refuse an integer beyond the range of a float (TOML integers have no bound).

    The error's value is the integer's size in digits, not the integer: printing an integer of
    more than 4300 digits is itself refused by Python.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            float(value)
        except OverflowError:
            digits = int(value.bit_length() * 0.30103) + 1
            raise InputError(
                field,
                f"an integer of about {digits} digits",
                "is beyond the range of a float (about 1.8e308)",
            ) from None


def numeric_matrix(value, field: str, **shape) -> np.ndarray:
    """:func:`ctcr.system.as_matrix` of ``value`` after refusing strings in it (``"1.0"``)."""
    numbers_only(value, field)
    return as_matrix(value, field, **shape)


def name_list(value, count: int, field: str, what: str, default_prefix: str) -> tuple:
    """``count`` distinct non-empty names from a list of strings, or an InputError naming ``field``.

    An empty or missing list gives the default names ``<prefix>1 ... <prefix>count``
    (``default_prefix`` "" keeps the empty tuple, for callers with their own defaults). A string
    is refused rather than split into its letters, and so is a name given twice.
    """
    if value is None or (isinstance(value, (list, tuple)) and len(value) == 0):
        if not default_prefix:
            return ()
        return tuple(f"{default_prefix}{i + 1}" for i in range(count))
    if not isinstance(value, (list, tuple)):
        raise InputError(field, value, f"must be a list of {count} {what} name(s)")
    for i, v in enumerate(value):
        if not isinstance(v, str) or not v.strip():
            raise InputError(f"{field}[{i}]", v, f"must be a non-empty string (a {what} name)")
    if len(value) != count:
        raise InputError(
            field, list(value), f"must name {count} {what}(s), one each; has {len(value)}"
        )
    seen = set()
    for v in value:
        if v in seen:
            raise InputError(field, list(value), f"names {v!r} twice; each {what} once")
        seen.add(v)
    return tuple(value)


def check_sample_period(
    value, box, field: str = "delays.sample_period", time_unit: str = "s"
) -> float:
    """A positive sample period that fits in the box, or an InputError naming ``field``.

    A schedule moves a delay by whole samples inside the box; a sample longer than the widest
    range of the box leaves not one such move, so the period is a mistake (a unit, most often:
    milliseconds written as seconds).
    """
    ts = _number(value, field, positive=True)
    lo, hi = (np.asarray(b, dtype=float) for b in box)
    widest = float(np.max(hi - lo))
    if ts > widest:
        raise InputError(
            field,
            value,
            f"is longer than the widest delay range of the box ({widest:g} {time_unit}): "
            "not one sample step fits in it",
        )
    return ts
