"""Problem files (TOML), read into the :class:`problems.problem.Problem` they describe.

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
from pathlib import Path


from ctcr.errors import InputError
from ctcr.stability_map import check_box
from ctcr.system import DelaySystem, as_matrix
from ctcr.system import check_number as _number

from .cart_pendulum import INPUT_NAMES, STATE_NAMES, CartPendulumParameters, linear_model
from .performance import check_performance
from .problem import Problem, delays_vector
from .readings import parse_readings
from .schema import check_design_keys, check_section_keys, check_simulation_keys

__all__ = ["Problem", "load_problem", "parse_problem", "builtin_problem", "BUILTIN"]

HERE = Path(__file__).resolve().parent
BUILTIN = {"case_i": HERE / "case_i.toml", "case_ii": HERE / "case_ii.toml"}


def _table(doc: dict, name: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise InputError(name, t, "must be a table")
    check_section_keys(t, name)
    return t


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
        inherent = delays_vector(delays["inherent"], system.m, "delays.inherent")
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
    return {str(k): delays_vector(v, m, f"analysis.points.{k}") for k, v in pts.items()}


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
