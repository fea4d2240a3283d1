"""Performance entries of a problem file that name states and inputs, checked when it loads.

    [simulation]
    reference = { angle = [0.5, 0.5] }         # state = [amplitude, frequency in Hz]: a sine
    impulse = { input = "torque", amplitude = 1.0, width = 0.01, time = 1.0 }
    quantisation = { angle = 1e-3 }             # per-state resolution (state units)
    noise = { angle = 1e-4 }                    # per-state standard deviation of sensor noise
    limits = { angle = 2.0 }                    # per-state divergence thresholds on the error

    [design.constraints]
    tracking_rms = { angle = 0.01 }             # RMS tracking error per state (state units)
    tracking_peak = { angle = 0.02 }            # peak tracking error per state
    settling_time = 3.0                         # after an impulse disturbance (time unit)
    hinf = 10.0                                 # H-infinity norm, inputs -> states
    hinf_output = { states = ["angle"], inputs = ["torque"] }   # or, for z = C x + D w:
    hinf_output = { C = [[1.0, 0.0]], D = [[0.1]], inputs = ["torque"] }

Times are in the problem's time unit (seconds unless its ``[units]`` table says otherwise,
:mod:`problems.units`) and frequencies in cycles per time unit (Hz for seconds). A reference is
a sine ``a sin(2 pi f t)`` per state, as the seed paper's eq. (14) gives one for
x and one for theta. A tracking bound on a state needs a reference on that state. The H-infinity
bound is on the norm from a disturbance ``w`` entering at the named plant inputs (``inputs``,
default all: the columns of B) to the performance output ``z = C x + D w``; ``states`` picks
states (C their rows of the identity, D zero), ``C`` and ``D`` give the output in full (C one
column per state, D one row per row of C and one column per input named). Without
``hinf_output`` the output is the full state (:func:`parse_hinf_output`). The
cart-pendulum's former keys ``tracking_rms_x`` and ``tracking_rms_theta`` are read as
``tracking_rms.x`` and ``tracking_rms.theta`` (:func:`tracking_aliases`), here and where the
design spec is parsed, so that nothing past the loader knows them. Everything
here is checked by name only (no numerics beyond finiteness): an :class:`InputError` names the
dotted key, e.g. ``simulation.reference.angle`` or ``design.constraints.tracking_rms.angle``.
"""

from __future__ import annotations

from ctcr.errors import InputError
from ctcr.hinf import output_matrices
from ctcr.system import check_number as _number

__all__ = [
    "TRACKING_ALIASES",
    "TRACKING_KEYS",
    "check_performance",
    "parse_hinf_output",
    "parse_reference",
    "parse_state_table",
    "tracking_aliases",
]

#: Tracking bounds, tables keyed by state name.
TRACKING_KEYS = ("tracking_rms", "tracking_peak")
#: The cart-pendulum's former keys, read as entries of the per-state tables: key -> (table, state).
TRACKING_ALIASES = {
    "tracking_rms_x": ("tracking_rms", "x"),
    "tracking_rms_theta": ("tracking_rms", "theta"),
}


def tracking_aliases(constraints, state_names) -> dict:
    """``[design.constraints]`` with the former keys folded into the per-state tables.

    ``tracking_rms_x = 0.011`` reads as ``tracking_rms = { x = 0.011 }`` (the table takes the
    place of the first key that opens it, the other keys keep their order). An alias on a state
    the plant lacks, or one that repeats an entry of the table, is an :class:`InputError`
    naming ``design.constraints.<alias>``. Anything but a dict is returned as it is (the design
    spec reports the type error).
    """
    if not isinstance(constraints, dict) or not any(k in TRACKING_ALIASES for k in constraints):
        return constraints
    names = tuple(state_names)
    out: dict = {}
    for key, value in constraints.items():
        if key not in TRACKING_ALIASES:
            if key in TRACKING_KEYS and key in out:  # opened by an alias before it
                if not isinstance(value, dict):
                    raise InputError(
                        f"design.constraints.{key}", value, "must be a table of state = number"
                    )
                for name, v in value.items():
                    if name in out[key]:
                        _repeated(key, name, out[key][name])
                    out[key][name] = v
                continue
            out[key] = value
            continue
        table, name = TRACKING_ALIASES[key]
        field = f"design.constraints.{key}"
        if name not in names:
            raise InputError(
                field, value, f"reads as {table}.{name}; no state {name}: states {', '.join(names)}"
            )
        entries = out.setdefault(table, {})
        if not isinstance(entries, dict):
            raise InputError(
                f"design.constraints.{table}", entries, "must be a table of state = number"
            )
        entries = out[table] = dict(entries)
        if name in entries:
            _repeated(table, name, value, alias=key)
        entries[name] = value
    return out


def _repeated(table: str, name: str, value, alias: str | None = None):
    key = alias or next(k for k, v in TRACKING_ALIASES.items() if v == (table, name))
    raise InputError(
        f"design.constraints.{key}",
        value,
        f"bounds the same state as design.constraints.{table}.{name}; give one of the two",
    )


def _state(name, names: tuple, field: str) -> int:
    if name not in names:
        raise InputError(field, name, f"no state of that name; states: {', '.join(names)}")
    return names.index(name)


def parse_reference(raw, state_names, field: str = "simulation.reference") -> dict:
    """``{state name: (amplitude, frequency in cycles per time unit: Hz for seconds)}`` from
    ``{name = [a, f], ...}``.

    The frequency must be positive (a sine of frequency 0 is identically zero); the amplitude
    may have either sign.
    """
    out = {}
    for key, name, v in _state_entries(raw, state_names, field, "[amplitude, frequency_hz]"):
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise InputError(key, v, "must be [amplitude, frequency_hz]")
        out[name] = (_number(v[0], key), _number(v[1], key, positive=True))
    return out


def parse_state_table(raw, state_names, field: str, *, positive: bool = True) -> dict:
    """``{state name: number}`` from a table keyed by state names (positive numbers)."""
    return {
        name: _number(v, key, positive=positive, nonneg=not positive)
        for key, name, v in _state_entries(raw, state_names, field, "number")
    }


def _state_entries(raw, state_names, field: str, what: str):
    """(field.name, name, value) of a table keyed by state names, each name checked."""
    names = tuple(state_names)
    if not isinstance(raw, dict):
        raise InputError(field, raw, f"must be a table of state = {what}")
    for name, v in raw.items():
        key = f"{field}.{name}"
        _state(name, names, key)
        yield key, name, v


#: Keys of ``design.constraints.hinf_output``.
HINF_OUTPUT_KEYS = ("inputs", "states", "C", "D")


def parse_hinf_output(
    raw, state_names, input_names, field: str = "design.constraints.hinf_output"
) -> dict:
    """The performance output of the H-infinity bound as plain data: ``{"inputs": [names],
    "C": [[...]], "D": [[...]]}`` from ``{states = [...]}`` or ``{C = ..., D = ...}`` with an
    optional ``inputs`` list (default every plant input).

    Raises :class:`InputError` naming the dotted key for an unknown key, a state or an input
    the plant has not got, ``states`` together with ``C``, and a C or D of the wrong shape.
    """
    if not isinstance(raw, dict):
        raise InputError(field, raw, "must be a table: { states = [...] } or { C = ..., D = ... }")
    for key in raw:
        if key not in HINF_OUTPUT_KEYS:
            raise InputError(
                f"{field}.{key}", raw[key], f"unknown key; allowed: {', '.join(HINF_OUTPUT_KEYS)}"
            )
    snames, inames = tuple(state_names), tuple(input_names or ())
    inputs = raw.get("inputs", list(inames))
    if not isinstance(inputs, list) or not inputs:
        raise InputError(f"{field}.inputs", inputs, "must be a non-empty list of input names")
    for name in inputs:
        if name not in inames:
            raise InputError(
                f"{field}.inputs",
                name,
                f"no input of that name; inputs: {', '.join(inames) or 'none'}",
            )
    if len(set(inputs)) != len(inputs):
        raise InputError(f"{field}.inputs", inputs, "names an input twice")
    if "states" in raw:
        if "C" in raw:
            raise InputError(f"{field}.states", raw["states"], "give states or C, not both")
        states = raw["states"]
        if not isinstance(states, list) or not states:
            raise InputError(f"{field}.states", states, "must be a non-empty list of state names")
        rows = [_state(name, snames, f"{field}.states") for name in states]
        C = [[1.0 if col == row else 0.0 for col in range(len(snames))] for row in rows]
    elif "C" in raw:
        C = raw["C"]
    else:
        raise InputError(field, raw, "needs states = [...] or C = [[...]]")
    try:
        Cm, Dm = output_matrices(len(snames), len(inputs), C, raw.get("D"))
    except InputError as exc:
        raise InputError(f"{field}.{exc.field}", exc.value, exc.reason) from None
    return {"inputs": list(inputs), "C": Cm.tolist(), "D": Dm.tolist()}


def check_performance(
    simulation: dict, design: dict, state_names, input_names, model: str | None = None
) -> None:
    """Check the name-bearing entries of ``[simulation]`` and ``[design.constraints]``.

    Raises :class:`InputError` naming the dotted key for a reference, a quantisation, a noise
    or a limit on a state that does not exist, an impulse on an input that does not exist, an
    H-infinity output naming a state or an input that does not exist (or given without the
    bound), and a tracking bound on a state that has no reference (for the cart-pendulum, whose twin
    follows eq. (14) unless told otherwise, x and theta always have one).
    """
    names = tuple(state_names)
    sim = simulation or {}
    refs = {}
    if "reference" in sim:
        refs = parse_reference(sim["reference"], names)
    for key in ("quantisation", "noise", "limits"):
        if isinstance(sim.get(key), dict):
            parse_state_table(sim[key], names, f"simulation.{key}")
    imp = sim.get("impulse")
    if isinstance(imp, dict) and "input" in imp and imp["input"] not in tuple(input_names):
        raise InputError(
            "simulation.impulse.input",
            imp["input"],
            f"no input of that name; inputs: {', '.join(input_names)}",
        )
    cons = tracking_aliases((design or {}).get("constraints", {}), names)
    if not isinstance(cons, dict):
        return  # the design spec reports the type error
    if "hinf_output" in cons:
        if "hinf" not in cons:
            raise InputError(
                "design.constraints.hinf_output",
                cons["hinf_output"],
                "is the output of an H-infinity bound: add design.constraints.hinf",
            )
        parse_hinf_output(cons["hinf_output"], names, input_names)
    referenced = set(refs)
    if model == "cart_pendulum" and "reference" not in sim:
        referenced = {"x", "theta"}  # eq. (14)
    for key in TRACKING_KEYS:
        if key not in cons:
            continue
        field = f"design.constraints.{key}"
        bounds = parse_state_table(cons[key], names, field)
        for name in bounds:
            if name not in referenced:
                raise InputError(
                    f"{field}.{name}",
                    bounds[name],
                    f"a tracking bound needs a reference: add "
                    f"simulation.reference.{name} = [amplitude, frequency_hz]",
                )
