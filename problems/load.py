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

A ``[units]`` table gives the unit of time of every number of the file (seconds unless it
says otherwise) and the units of named states and inputs (:mod:`problems.units`)::

    [units]
    time = "min"
    states = { T = "K", c_A = "mol/L" }

A reading's keys are plant parameters (``K_T2``, ``c``, ...), ``lines`` (the delay lines, as
``delays.lines``) and ``why`` (required). :meth:`Problem.with_reading` builds the problem under a
reading; the problem itself is the model as written.

Every key is checked: an unknown key, a wrong shape or a bad number is an
:class:`ctcr.errors.InputError` naming the key (``analysis.box``, ``controller.K``,
``readings.hub_constant.K_T2``, ...).

The file itself is checked before it is read: it must be a regular file (a FIFO would wait for
ever, ``/dev/zero`` would never end) of at most :data:`MAX_FILE_BYTES`, and its text nested at
most :data:`problems.problem.MAX_NESTING` deep (the TOML parser recurses once per level). An
integer beyond the range of a float anywhere, a quoted number in a matrix, names that are not
one distinct string per state, input or delay, and a sample period longer than the box are
refused with the field named.
"""

from __future__ import annotations

import hashlib
import os
import re
import stat
import sys
import tomllib
from pathlib import Path


from ctcr.errors import InputError
from ctcr.stability_map import check_box
from ctcr.system import DelaySystem
from ctcr.system import check_number as _number

from .cart_pendulum import INPUT_NAMES, STATE_NAMES, CartPendulumParameters, linear_model
from .performance import check_performance
from .problem import (
    MAX_NESTING,
    Problem,
    check_sample_period,
    delays_vector,
    float_range,
    name_list,
    numbers_only,
    numeric_matrix,
)
from .readings import parse_readings
from .schema import check_design_keys, check_section_keys, check_simulation_keys
from .units import Units

__all__ = [
    "Problem",
    "load_problem",
    "parse_problem",
    "builtin_problem",
    "BUILTIN",
    "MAX_FILE_BYTES",
    "nesting_depth",
    "read_regular",
]

HERE = Path(__file__).resolve().parent
BUILTIN = {"case_i": HERE / "case_i.toml", "case_ii": HERE / "case_ii.toml"}

#: The largest problem file read: 8 MB. A 200-state raw problem with two delay matrices written
#: out in full, at 20 characters an entry, is 2.4 MB; the paper's problems are 2 kB.
MAX_FILE_BYTES = 8_000_000
#: The longest integer the TOML parser reads (digits); longer ones refuse the whole file. Any
#: integer beyond 309 digits is refused anyway, naming its key; reading 20000 digits takes a
#: millisecond, where Python's own limit of 4300 would refuse without naming the key.
MAX_INT_DIGITS = 20_000


def nesting_depth(text: str, limit: int | None = None) -> int:
    """The deepest nesting of ``[`` and ``{`` in TOML text, strings and comments skipped.

    A linear pre-scan, so that text nested thousands deep is refused before the recursive
    parser sees it. Table headers (``[a]``, ``[[a]]``) count as the one or two levels they open.
    With ``limit``, the scan stops as soon as the depth passes it (and returns that depth).
    """
    depth = deepest = 0
    i, n = 0, len(text)
    while True:
        mt = _SPECIAL.search(text, i)
        if mt is None:
            return deepest
        c, i = mt.group(), mt.end()
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j + 1
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if limit is not None and deepest > limit:
                return deepest
        elif c in "]}":
            depth = max(depth - 1, 0)
        else:  # a string: skip to its end (an unclosed one is the parser's to report)
            end = _STRING_END[c].match(text, i)
            i = n if end is None else end.end()


_SPECIAL = re.compile(r'"""|' + r"'''|" + r"""[\[\]{}#"']""")
#: The end of each kind of string (unrolled loops, linear in the string's length): a basic
#: string skips its escapes; a one-line string stops at the end of its line.
_STRING_END = {
    '"""': re.compile(r'[^\\"]*(?:(?:\\.|"(?!""))[^\\"]*)*"""', re.S),
    "'''": re.compile(r"(?s:.*?)'''"),
    '"': re.compile(r'[^\\"\n]*(?:\\.[^\\"\n]*)*(?:"|\n|$)'),
    "'": re.compile(r"[^'\n]*(?:'|\n|$)"),
}


def _check_values(doc: dict) -> None:
    """Every value of the parsed file: nesting (dotted keys nest too) and integer range."""
    stack = [(doc, "", 0)]
    while stack:
        v, where, level = stack.pop()
        if level > MAX_NESTING:
            raise InputError(
                where or "problem", "...", f"is nested more than {MAX_NESTING} levels deep"
            )
        if isinstance(v, dict):
            stack.extend((x, f"{where}.{k}" if where else str(k), level + 1) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((x, f"{where}[{i}]", level + 1) for i, x in enumerate(v))
        else:
            float_range(v, where)


def _table(doc: dict, name: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise InputError(name, t, "must be a table")
    check_section_keys(t, name)
    return t


def parse_problem(text: str, source: str = "<string>") -> Problem:
    """A :class:`Problem` from the text of a TOML problem file."""
    if nesting_depth(text, limit=MAX_NESTING) > MAX_NESTING:
        raise InputError("problem", source, f"is nested more than {MAX_NESTING} levels deep")
    digits = sys.get_int_max_str_digits()
    try:
        # integers up to MAX_INT_DIGITS are parsed so that the check below can name their key
        sys.set_int_max_str_digits(max(digits, MAX_INT_DIGITS) if digits else 0)
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("problem", source, f"is not valid TOML: {exc}") from None
    except RecursionError:  # nesting the pre-scan did not see: the same one line
        raise InputError("problem", source, f"is nested more than {MAX_NESTING} levels deep")
    except ValueError:  # an integer of more digits than that
        raise InputError(
            "problem", source, f"has an integer of more than {MAX_INT_DIGITS} digits"
        ) from None
    finally:
        sys.set_int_max_str_digits(digits)
    _check_values(doc)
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
        A0 = numeric_matrix(sysd["A0"], "system.A0", square=True)
        mats = sysd["A"]
        if not isinstance(mats, list) or not mats:
            raise InputError("system.A", mats, "must be a list of matrices, one per delay")
        A = tuple(
            numeric_matrix(a, f"system.A[{k}]", rows=A0.shape[0], cols=A0.shape[0])
            for k, a in enumerate(mats)
        )
        names = name_list(sysd.get("names"), len(mats), "system.names", "delay", "")
        system = DelaySystem(A0, A, names)
        box = _box(analysis, system.m)
        return Problem(
            system=system,
            box=box,
            form="raw",
            points=_points(analysis, system.m),
            units=Units.parse(doc.get("units")),
            **common,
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
        pA = numeric_matrix(plant["A"], "plant.A", square=True)
        pB = numeric_matrix(plant["B"], "plant.B", rows=pA.shape[0])
        snames = name_list(plant.get("state_names"), pA.shape[0], "plant.state_names", "state", "x")
        inames = name_list(plant.get("input_names"), pB.shape[1], "plant.input_names", "input", "u")
    if "K" not in ctrl:
        raise InputError("controller.K", None, "is required")
    K0 = numeric_matrix(ctrl["K"], "controller.K", rows=pB.shape[1], cols=pA.shape[0])
    alpha = _number(ctrl.get("alpha", 1.0), "controller.alpha", positive=True)
    kind = delays.get("kind", "measurement")
    if kind not in ("measurement", "actuation"):
        raise InputError("delays.kind", kind, "must be 'measurement' or 'actuation'")
    lines = delays.get("lines")
    if not isinstance(lines, list) or not lines or not all(isinstance(g, list) for g in lines):
        raise InputError("delays.lines", lines, "must be a list of line-index lists, one per delay")
    names = name_list(delays.get("names"), len(lines), "delays.names", "delay", "")
    try:
        system = DelaySystem.from_feedback(pA, pB, alpha * K0, lines, kind, names=names)
    except InputError as exc:
        field = exc.field if exc.field.startswith(("K", "plant")) else "delays." + exc.field
        raise InputError(field, exc.value, exc.reason) from None
    inherent = None
    if "inherent" in delays:
        inherent = delays_vector(delays["inherent"], system.m, "delays.inherent")
    box = _box(analysis, system.m)
    units = Units.parse(doc.get("units"), snames, inames)
    if model is not None and not units.seconds:
        raise InputError(
            "units.time", units.time, f"the {model} model is in SI units: its time unit is s"
        )
    ts = None
    if "sample_period" in delays:
        ts = check_sample_period(delays["sample_period"], box, time_unit=units.time)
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
        units=units,
        **common,
    )


def _box(analysis: dict, m: int):
    if "box" not in analysis:
        raise InputError("analysis.box", None, "is required")
    numbers_only(analysis["box"], "analysis.box")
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
        data = read_regular(p, key)
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise InputError(
            "problem", key, "no such file (built-in problems: " + ", ".join(BUILTIN) + ")"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("problem", key, f"cannot be read: {exc.__class__.__name__}") from None
    return parse_problem(text, str(p))


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _regular(st: os.stat_result, key: str, field: str, what: str) -> os.stat_result:
    if not stat.S_ISREG(st.st_mode):
        kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputError(field, key, f"is {kind}; {what}")
    return st


def read_regular(
    p: Path, key: str, field: str = "problem", what: str = "a problem is a regular TOML file"
) -> bytes:
    """The bytes of ``p`` if it is a regular file of at most :data:`MAX_FILE_BYTES`.

    Judged by ``stat`` before it is opened and by ``fstat`` of what was opened, before a byte is
    read; opened without blocking (a FIFO put in its place meanwhile would otherwise wait for
    ever); the read stops one byte past the bound, so a file that grows meanwhile is refused.
    Refusals are :class:`~ctcr.errors.InputError` naming ``field`` and ``key`` (``what`` says
    what the file should be).
    """
    _regular(os.stat(p), key, field, what)  # judged before opening: opening a device may act
    fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = _regular(os.fstat(fd), key, field, what)  # and what was opened, if it was swapped
        if st.st_size > MAX_FILE_BYTES:
            raise InputError(
                field,
                key,
                f"is {st.st_size / 1e6:.3g} MB; {field} files are read up to "
                f"{MAX_FILE_BYTES / 1e6:g} MB",
            )
        os.set_blocking(fd, True)
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            b = os.read(fd, min(1 << 20, MAX_FILE_BYTES + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
        if size > MAX_FILE_BYTES:
            raise InputError(field, key, f"grew past {MAX_FILE_BYTES / 1e6:g} MB while it was read")
        return b"".join(chunks)
    finally:
        os.close(fd)


def builtin_problem(name: str) -> Problem:
    """One of the seed paper's two cases by name (``"case_i"`` or ``"case_ii"``)."""
    if name not in BUILTIN:
        raise InputError("name", name, "is not a built-in problem (" + ", ".join(BUILTIN) + ")")
    return load_problem(name)
