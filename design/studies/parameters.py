"""What a what-if study may vary: parameter names, value ranges and the varied problem.

A name is ``alpha`` (K' = alpha K0), ``K[i,j]`` (an entry of the gain in use, 0-based), or a
parameter of the plant: ``plant.NAME`` (a physical parameter of a model-based plant) or
``plant.A[i,j]`` / ``plant.B[i,j]`` (an entry of a matrix plant). :func:`parse_name` checks a
name against a problem, :func:`parse_vary` reads ``NAME=START:STOP:STEPS``,
:func:`check_values` checks the values, :func:`variant` builds the problem and gain after a set
of changes and :func:`current_value` reads the problem's own value. Errors name these
functions' own arguments (``name``, ``text``, ``values``); the command line names its flag.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ctcr.errors import InputError

__all__ = ["parse_name", "parse_vary", "check_values", "variant", "current_value"]

_ENTRY = re.compile(r"^\s*K\s*\[\s*([+-]?\d+)\s*,\s*([+-]?\d+)\s*\]\s*$")
_PLANT_PARAMETER = re.compile(r"^plant\.([A-Za-z_]\w*)$")
_PLANT_ENTRY = re.compile(r"^plant\.([AB])\[([+-]?\d+),([+-]?\d+)\]$")


def parse_name(name: str, problem, field: str = "name") -> tuple:
    """The parameter ``name`` checked against ``problem``.

    Parameters
    ----------
    name : str
        ``"alpha"`` or ``"K[i,j]"`` (0-based row ``i`` and column ``j`` of K).
    problem : problems.problem.Problem
        A feedback-form problem (it has a gain K).
    field : str
        The field named in errors.

    Returns
    -------
    tuple
        ``("alpha", None)`` or ``("entry", (i, j))``.

    Raises
    ------
    ctcr.errors.InputError
        On a raw-form problem (field ``field``), a name of neither form, or an entry outside
        K's shape.
    """
    if problem.form != "feedback" or problem.K0 is None:
        raise InputError(
            field,
            name,
            "a raw-form problem has no gain K to vary; give a "
            "problem with [plant] and [controller]",
        )
    if not isinstance(name, str):
        raise InputError(field, name, "the name must be alpha or K[row,col], or plant.NAME")
    if name.strip() == "alpha":
        return "alpha", None
    compact = "".join(name.split())
    if compact.startswith("plant."):
        return _parse_plant_name(compact, problem, field)
    mt = _ENTRY.match(name)
    if mt is None:
        raise InputError(
            field,
            name,
            "the name must be alpha or K[row,col] (0-based), or a "
            "plant parameter plant.NAME (plant.K_T2, plant.A[i,j], ...)",
        )
    i, j = int(mt.group(1)), int(mt.group(2))
    p, n = problem.K0.shape
    if not (0 <= i < p and 0 <= j < n):
        raise InputError(
            field,
            name,
            f"entry [{i},{j}] is outside K ({p}x{n}; rows 0..{p - 1}, columns 0..{n - 1})",
        )
    return "entry", (i, j)


def _parse_plant_name(name: str, problem, field: str):
    mt = _PLANT_ENTRY.match(name)
    if mt is not None:
        which, i, j = mt.group(1), int(mt.group(2)), int(mt.group(3))
        if problem.parameters is not None:
            raise InputError(
                field,
                name,
                "this plant is a model: vary its parameters (plant.NAME), not its matrices",
            )
        M = problem.plant_A if which == "A" else problem.plant_B
        r, c = M.shape
        if not (0 <= i < r and 0 <= j < c):
            raise InputError(field, name, f"entry [{i},{j}] is outside {which} ({r}x{c})")
        return f"plant_{which}", (i, j)
    mt = _PLANT_PARAMETER.match(name)
    if mt is None:
        raise InputError(
            field, name, "a plant parameter is plant.NAME or plant.A[i,j] / plant.B[i,j]"
        )
    if problem.parameters is None:
        raise InputError(
            field, name, "this plant is given by matrices: vary plant.A[i,j] or plant.B[i,j]"
        )
    known = sorted(problem.parameters.to_dict())
    if mt.group(1) not in known:
        raise InputError(field, name, f"unknown plant parameter; known: {', '.join(known)}")
    return "parameter", mt.group(1)


def parse_vary(text: str, problem, field: str = "text") -> tuple:
    """``NAME=START:STOP:STEPS`` as ``(name, values)``, the values ``linspace(START, STOP, STEPS)``.

    Parameters
    ----------
    text : str
        The specification, e.g. ``"K[1,1]=70:100:4"`` or ``"alpha=0.05:0.2:4"``.
    problem : problems.problem.Problem
        The problem whose gain is varied (checked by :func:`parse_name`).
    field : str
        The field named in errors.

    Returns
    -------
    tuple
        ``(name, values)``: the name with spaces removed, and a list of floats.

    Raises
    ------
    ctcr.errors.InputError
        When the text is not of that form, a number is not finite, STEPS is not a whole number
        of at least 2, START is not below STOP, or alpha would not be positive.
    """
    if not isinstance(text, str) or text.count("=") != 1:
        raise InputError(field, text, "must be NAME=START:STOP:STEPS, e.g. K[1,1]=70:100:4")
    name, rng = text.split("=")
    name = "".join(name.split())
    parse_name(name, problem, field)
    parts = rng.split(":")
    if len(parts) != 3:
        raise InputError(field, text, "the range must be START:STOP:STEPS")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(field, text, "START and STOP must be numbers") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise InputError(field, text, "START and STOP must be finite numbers")
    try:
        steps = int(parts[2])
    except ValueError:
        raise InputError(field, text, "STEPS must be a whole number") from None
    if steps < 2:
        raise InputError(field, text, "STEPS must be at least 2")
    if start >= stop:
        raise InputError(field, text, "START must be below STOP")
    values = [float(v) for v in np.linspace(start, stop, steps)]
    check_values(name, values, problem, field)
    return name, values


def check_values(name, values, problem, field="values"):
    """The values of a parameter: finite, at least one, and valid for it (alpha > 0, ...)."""
    kind, entry = parse_name(name, problem, field)
    if len(values) == 0:
        raise InputError(field, values, "needs at least one value")
    for v in values:
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float, np.floating, np.integer))
            or not math.isfinite(v)
        ):
            raise InputError(field, v, "values must be finite numbers")
        if kind == "alpha" and v <= 0:
            raise InputError(field, v, "alpha must be positive (K' = alpha K0)")
    if kind == "parameter":
        for v in values:  # the model's own checks (positive masses, ...)
            problem.with_plant(parameters={entry: float(v)})


def variant(problem, changes):
    """The problem and gain after the changes ``[(kind, entry, value), ...]``, in order."""
    K = np.array(problem.K, dtype=float)
    pars, mats = {}, {}
    for kind, entry, value in changes:
        if kind == "alpha":
            K = value * np.asarray(problem.K0, float)
        elif kind == "entry":
            K[entry] = value
        elif kind == "parameter":
            pars[entry] = value
        else:  # plant_A or plant_B: an entry of a copy of that matrix
            if kind not in mats:
                mats[kind] = np.array(getattr(problem, kind), float)
            mats[kind][entry] = value
    if pars or mats:
        problem = problem.with_plant(
            parameters=pars or None, A=mats.get("plant_A"), B=mats.get("plant_B")
        )
    return problem, K


def current_value(problem, kind, entry) -> float:
    """The problem's own value of the parameter ``(kind, entry)`` (as :func:`parse_name`)."""
    if kind == "alpha":
        return float(problem.alpha)
    if kind == "entry":
        return float(problem.K[entry])
    if kind == "parameter":
        return float(problem.parameters.to_dict()[entry])
    return float((problem.plant_A if kind == "plant_A" else problem.plant_B)[entry])
