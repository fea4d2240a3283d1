"""Problem files (TOML) and the :class:`Problem` they describe.

Two forms. The feedback form names a plant (the cart-pendulum from its parameters, or raw A and
B), a gain K and the delay lines; the raw form gives the delay system directly:

    [system]
    A0 = [[...]]
    A = [ [[...]], [[...]] ]        # one matrix per delay
    [analysis]
    box = [[0.0, 0.3], [0.0, 1.5]]  # one [min, max] per delay

A feedback-form problem with a model-based plant may name alternative readings of its
model, each a set of changes and a sentence saying why it is a defensible reading::

    [readings]
    hub_constant = { K_T2 = 0.022, why = "the table's 0.022 V s read as the hub motor's K_T2" }
    lines_swapped = { lines = [[1, 3], [0, 2]], why = "..." }

A reading's keys are plant parameters (``K_T2``, ``c``, ...), ``lines`` (the delay lines, as
``delays.lines``) and ``why`` (required). :meth:`Problem.with_reading` builds the problem under a
reading; the problem itself is the model as written.

Every key is checked: an unknown key, a wrong shape or a bad number is an
:class:`ctcr.errors.InputError` naming the key (``analysis.box``, ``controller.K``,
``readings.hub_constant.K_T2``, ...).
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ctcr.errors import InputError
from ctcr.stability_map import check_box
from ctcr.system import DelaySystem, as_matrix
from ctcr.system import check_number as _number

from .cart_pendulum import CartPendulumParameters, linear_model
from .performance import check_performance
from .readings import parse_readings
from .schema import check_design_keys, check_section_keys, check_simulation_keys

__all__ = ["Problem", "load_problem", "parse_problem", "builtin_problem", "BUILTIN"]

HERE = Path(__file__).resolve().parent
BUILTIN = {"case_i": HERE / "case_i.toml", "case_ii": HERE / "case_ii.toml"}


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
    ) -> "Problem":
        """A feedback-form problem from arrays, for notebooks and scripts.

        ``Problem.from_arrays(A, B, K, lines=[[0], [1]], kind="measurement", box=[[0, 1],
        [0, 1]])``; a python-control ``StateSpace`` may stand in for ``A, B`` positionally:
        ``Problem.from_arrays(ss, K, lines=..., box=...)``. The arguments are checked as a
        problem file's keys are (an :class:`InputError` names the field); ``design`` and
        ``simulation`` are dicts like the file's ``[design]`` and ``[simulation]`` tables.
        """
        if hasattr(A, "A") and hasattr(A, "B"):
            if K is not None:
                raise InputError(
                    "K", K, "with a StateSpace plant give (plant, K), not three matrices"
                )
            A, B, K = np.asarray(A.A), np.asarray(A.B), B
        pA = as_matrix(A, "plant.A", square=True)
        pB = as_matrix(B, "plant.B", rows=pA.shape[0])
        K0 = as_matrix(K, "controller.K", rows=pB.shape[1], cols=pA.shape[0])
        if kind not in ("measurement", "actuation"):
            raise InputError("delays.kind", kind, "must be 'measurement' or 'actuation'")
        try:
            system = DelaySystem.from_feedback(pA, pB, K0, lines, kind, names=tuple(names))
        except InputError as exc:
            raise InputError(
                "delays." + exc.field if exc.field.startswith(("lines", "names")) else exc.field,
                exc.value,
                exc.reason,
            ) from None
        m = system.m
        try:
            bx = check_box(box, m)
        except InputError as exc:
            raise InputError("analysis.box", exc.value, exc.reason) from None
        inh = None if inherent is None else _delays_vector(list(inherent), m, "delays.inherent")
        ts = (
            None
            if sample_period is None
            else _number(sample_period, "delays.sample_period", positive=True)
        )
        pts = {
            str(k): _delays_vector(list(v), m, f"analysis.points.{k}")
            for k, v in (points or {}).items()
        }
        n, p = pA.shape[0], pB.shape[1]
        sn = tuple(state_names) or tuple(f"x{i + 1}" for i in range(n))
        inn = tuple(input_names) or tuple(f"u{i + 1}" for i in range(p))
        if len(sn) != n:
            raise InputError("plant.state_names", state_names, f"must name {n} states")
        if len(inn) != p:
            raise InputError("plant.input_names", input_names, f"must name {p} inputs")
        check_design_keys(dict(design or {}))
        check_simulation_keys(dict(simulation or {}), None)
        check_performance(dict(simulation or {}), dict(design or {}), sn, inn, None)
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
        )

    def __repr__(self) -> str:
        n = self.system.n
        lines = self.line_kind if self.form == "feedback" else "raw"
        return (
            f"Problem({self.title!r}: {n} states, {self.system.m} delay(s) "
            f"{list(self.system.names)} on {lines} lines, box {self.box_list})"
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


def _table(doc: dict, name: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise InputError(name, t, "must be a table")
    check_section_keys(t, name)
    return t


def _delays_vector(value, m: int, field: str):
    if not isinstance(value, (list, tuple)) or len(value) != m:
        raise InputError(field, value, f"must be a list of {m} delays")
    return tuple(_number(v, f"{field}[{i}]", nonneg=True) for i, v in enumerate(value))


def parse_problem(text: str, source: str = "<string>") -> Problem:
    """A :class:`Problem` from the text of a TOML problem file."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("problem", source, f"is not valid TOML: {exc}") from None
    check_section_keys(doc, "")
    title = doc.get("title", Path(source).stem)
    if not isinstance(title, str):
        raise InputError("title", title, "must be a string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise InputError("description", description, "must be a string")
    analysis = _table(doc, "analysis")
    design = doc.get("design", {})
    simulation = doc.get("simulation", {})
    for name, t in (("design", design), ("simulation", simulation)):
        if not isinstance(t, dict):
            raise InputError(name, t, "must be a table")
    check_design_keys(design)  # every key known, at load (schema.py)
    sha = hashlib.sha256(text.encode()).hexdigest()
    common = dict(
        title=title,
        description=description,
        design=design,
        simulation=simulation,
        source=source,
        sha256=sha,
    )
    if "system" in doc:
        if "readings" in doc:
            raise InputError(
                "readings",
                sorted(doc["readings"]) if isinstance(doc["readings"], dict) else doc["readings"],
                "a raw-form problem has no plant parameters to read otherwise",
            )
        if any(k in doc for k in ("plant", "controller", "delays")):
            raise InputError(
                "system",
                "[system]",
                "give either [system] (raw form) or [plant]/[controller]/[delays], not both",
            )
        sysd = _table(doc, "system")
        if "A0" not in sysd:
            raise InputError("system.A0", None, "is required")
        if "A" not in sysd:
            raise InputError("system.A", None, "is required")
        A0 = as_matrix(sysd["A0"], "system.A0", square=True)
        mats = sysd["A"]
        if not isinstance(mats, list) or not mats:
            raise InputError("system.A", mats, "must be a list of matrices, one per delay")
        A = tuple(
            as_matrix(a, f"system.A[{k}]", rows=A0.shape[0], cols=A0.shape[0])
            for k, a in enumerate(mats)
        )
        names = tuple(sysd.get("names", ()))
        system = DelaySystem(A0, A, names)
        box = _box(analysis, system.m)
        return Problem(
            system=system, box=box, form="raw", points=_points(analysis, system.m), **common
        )
    plant = _table(doc, "plant")
    ctrl = _table(doc, "controller")
    delays = _table(doc, "delays")
    model = plant.get("model")
    params = None
    if model is not None:
        if model != "cart_pendulum":
            raise InputError("plant.model", model, "unknown model; known: cart_pendulum")
        if "A" in plant or "B" in plant:
            raise InputError("plant.A", plant.get("A"), "give a model or A and B, not both")
        pars = plant.get("parameters", {})
        if not isinstance(pars, dict):
            raise InputError("plant.parameters", pars, "must be a table")
        known = {f for f in CartPendulumParameters.__dataclass_fields__}
        for k in pars:
            if k not in known:
                raise InputError(
                    f"plant.parameters.{k}",
                    pars[k],
                    f"unknown parameter; known: {', '.join(sorted(known))}",
                )
        params = CartPendulumParameters(**pars)
        pA, pB = linear_model(params)
        from .cart_pendulum import INPUT_NAMES, STATE_NAMES

        snames, inames = STATE_NAMES, INPUT_NAMES
    else:
        if "A" not in plant or "B" not in plant:
            raise InputError("plant", sorted(plant), "needs a model or both A and B")
        pA = as_matrix(plant["A"], "plant.A", square=True)
        pB = as_matrix(plant["B"], "plant.B", rows=pA.shape[0])
        snames = tuple(plant.get("state_names", [f"x{i + 1}" for i in range(pA.shape[0])]))
        inames = tuple(plant.get("input_names", [f"u{i + 1}" for i in range(pB.shape[1])]))
    if "K" not in ctrl:
        raise InputError("controller.K", None, "is required")
    K0 = as_matrix(ctrl["K"], "controller.K", rows=pB.shape[1], cols=pA.shape[0])
    alpha = _number(ctrl.get("alpha", 1.0), "controller.alpha", positive=True)
    kind = delays.get("kind", "measurement")
    if kind not in ("measurement", "actuation"):
        raise InputError("delays.kind", kind, "must be 'measurement' or 'actuation'")
    lines = delays.get("lines")
    if not isinstance(lines, list) or not lines or not all(isinstance(g, list) for g in lines):
        raise InputError("delays.lines", lines, "must be a list of line-index lists, one per delay")
    names = tuple(delays.get("names", ()))
    try:
        system = DelaySystem.from_feedback(pA, pB, alpha * K0, lines, kind, names=names)
    except InputError as exc:
        field = exc.field if exc.field.startswith(("K", "plant")) else "delays." + exc.field
        raise InputError(field, exc.value, exc.reason) from None
    inherent = None
    if "inherent" in delays:
        inherent = _delays_vector(delays["inherent"], system.m, "delays.inherent")
    ts = None
    if "sample_period" in delays:
        ts = _number(delays["sample_period"], "delays.sample_period", positive=True)
    box = _box(analysis, system.m)
    check_simulation_keys(simulation, model)
    check_performance(simulation, design, snames, inames, model)
    readings = parse_readings(doc, params, lines, kind, system.names, pA, pB, alpha * K0)
    return Problem(
        system=system,
        box=box,
        form="feedback",
        plant_A=pA,
        plant_B=pB,
        K0=K0,
        alpha=alpha,
        lines=tuple(tuple(int(i) for i in g) for g in lines),
        line_kind=kind,
        inherent=inherent,
        sample_period=ts,
        points=_points(analysis, system.m),
        model=model,
        parameters=params,
        state_names=snames,
        input_names=inames,
        readings=readings,
        **common,
    )


def _box(analysis: dict, m: int):
    if "box" not in analysis:
        raise InputError("analysis.box", None, "is required")
    try:
        return check_box(analysis["box"], m)
    except InputError as exc:
        raise InputError("analysis.box", exc.value, exc.reason) from None


def _points(analysis: dict, m: int) -> dict:
    pts = analysis.get("points", {})
    if not isinstance(pts, dict):
        raise InputError("analysis.points", pts, "must be a table of name = [tau, ...]")
    return {str(k): _delays_vector(v, m, f"analysis.points.{k}") for k, v in pts.items()}


def load_problem(path) -> Problem:
    """Load a problem file; ``case_i`` and ``case_ii`` name the paper's built-in cases."""
    key = str(path)
    p = BUILTIN.get(key, Path(key))
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(
            "problem", key, "no such file (built-in problems: " + ", ".join(BUILTIN) + ")"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("problem", key, f"cannot be read: {exc.__class__.__name__}") from None
    return parse_problem(text, str(p))


def builtin_problem(name: str) -> Problem:
    """One of the seed paper's two cases by name (``"case_i"`` or ``"case_ii"``)."""
    if name not in BUILTIN:
        raise InputError("name", name, "is not a built-in problem (" + ", ".join(BUILTIN) + ")")
    return load_problem(name)
