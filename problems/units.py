"""The units of a problem: its unit of time, and the units of its states and inputs.

A problem file may say in what unit its numbers are (seconds unless it says otherwise)::

    [units]
    time = "min"
    states = { T = "K", c_A = "mol/L" }
    inputs = { q = "L/min" }

Every number of the problem is in these units as written: the delays, the box and the sample
period in the time unit, the plant's matrices per unit of time. Nothing is converted; the
unit only decides how results are labelled. :class:`Units` derives the labels of the quantities
the workbench shows -- delays in the time unit, areas of the delay plane in its square, rates
and real parts of roots in its inverse, angular frequencies in rad per time unit, frequencies
in Hz for seconds and cycles per time unit otherwise -- and the names of the JSON fields that
carry a unit in their name.

JSON field names follow the problem's unit: the fields spelt for seconds (``time_constant_s``,
``decay_rate_per_s``, ``frequency_rad_s``, ``frequency_hz``, ...) are the canonical names, used
inside the program whatever the unit, and :meth:`Units.relabel` renames them where plain data
leaves the program (``time_constant_min``, ``decay_rate_per_min``,
``frequency_rad_per_min``, ``frequency_cycles_per_min``). For a problem in seconds the renaming
is the identity, so its JSON is what it has always been. Wall-clock times (``seconds``, the
time a computation took) are real seconds and keep their names.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ctcr.errors import InputError

__all__ = ["Units", "SECONDS", "TIME_KEYS", "RATE_KEYS", "ANGULAR_KEYS", "FREQUENCY_KEYS"]

#: JSON fields in the problem's time unit, as spelt for seconds (the ``_s`` is renamed).
TIME_KEYS = frozenset(
    {
        "diverged_at_s",
        "duration_s",
        "impulse_time_s",
        "impulse_width_s",
        "realised_s",
        "requested_s",
        "rounding_s",
        "sample_period_s",
        "settling_s",
        "settling_time_s",
        "t_s",
        "time_constant_s",
        "time_s",
        "width_s",
        "window_s",
    }
)
#: JSON fields in the inverse of the time unit (``_per_s``).
RATE_KEYS = frozenset({"decay_rate_per_s", "minus_re_sdom_per_s", "rate_per_s"})
#: JSON fields in rad per time unit (``_rad_s``).
ANGULAR_KEYS = frozenset(
    {"frequency_rad_s", "omega_max_rad_s", "theta_omega_rad_s", "x_omega_rad_s"}
)
#: JSON fields in cycles per time unit (``_hz``: Hz for seconds).
FREQUENCY_KEYS = frozenset({"frequency_hz"})

#: Fields whose value is a unit label (renamed with the quantities above).
_UNIT_VALUE_KEYS = frozenset({"unit", "measure_unit"})

_TIME_UNIT = re.compile(r"[^\W\d_]+")


def _unit_text(value, field: str) -> str:
    if not isinstance(value, str):
        raise InputError(field, value, 'must be a string (a unit, e.g. "K" or "mol/L")')
    if not value.strip() or value != value.strip():
        raise InputError(field, value, "must be a non-empty unit without surrounding spaces")
    return value


def _named_units(table, names: tuple, field: str, what: str) -> tuple:
    if table is None:
        return ()
    if not isinstance(table, dict):
        raise InputError(field, table, f'must be a table of {what} name = "unit"')
    for name, unit in table.items():
        if name not in names:
            raise InputError(
                f"{field}.{name}",
                unit,
                f"is not a {what} of the problem; its {what}s: {', '.join(names) or 'none'}",
            )
        _unit_text(unit, f"{field}.{name}")
    return tuple((n, table[n]) for n in names if n in table)


@dataclass(frozen=True)
class Units:
    """The unit of time of a problem and the units of its named states and inputs.

    Attributes
    ----------
    time : str
        The unit of every time of the problem (delays, box, sample period, simulated time):
        a word of letters, ``"s"`` (the default), ``"min"``, ``"h"``, ``"ms"``, ...
    states, inputs : tuple
        The units the problem gives, as ``(name, unit)`` pairs in the order of the problem's
        states and inputs; a state or input without one has none (an empty label).
    """

    time: str = "s"
    states: tuple = ()
    inputs: tuple = ()

    @classmethod
    def parse(cls, table, state_names=(), input_names=(), field: str = "units") -> "Units":
        """The units of a problem file's ``[units]`` table (None: seconds, no state units).

        Raises
        ------
        ctcr.errors.InputError
            Naming the key at fault: an unknown key (``units.spam``), a state or input the
            problem does not have (``units.states.Tx``), a value that is not a string, an
            empty time unit, or one that is not a word (``units.time``).
        """
        if table is None:
            return cls()
        if not isinstance(table, dict):
            raise InputError(field, table, "must be a table (time, states, inputs)")
        for key in table:
            if key not in ("time", "states", "inputs"):
                raise InputError(
                    f"{field}.{key}", table[key], "unknown key; allowed: inputs, states, time"
                )
        time = _unit_text(table.get("time", "s"), f"{field}.time")
        if not _TIME_UNIT.fullmatch(time):
            raise InputError(
                f"{field}.time", time, "must be a word of letters (s, min, h, ms, ...)"
            )
        states = _named_units(table.get("states"), tuple(state_names), f"{field}.states", "state")
        inputs = _named_units(table.get("inputs"), tuple(input_names), f"{field}.inputs", "input")
        return cls(time=time, states=states, inputs=inputs)

    @classmethod
    def from_dict(cls, d) -> "Units":
        """The units of :meth:`to_dict` (None or ``{}``: seconds)."""
        if not d:
            return cls()
        return cls(
            time=str(d.get("time", "s")),
            states=tuple((str(k), str(v)) for k, v in (d.get("states") or {}).items()),
            inputs=tuple((str(k), str(v)) for k, v in (d.get("inputs") or {}).items()),
        )

    def to_dict(self) -> dict:
        """``{"time", "states", "inputs"}`` as plain data."""
        return {"time": self.time, "states": dict(self.states), "inputs": dict(self.inputs)}

    @property
    def seconds(self) -> bool:
        """Whether time is in seconds (every label and JSON name as it has always been)."""
        return self.time == "s"

    # ------------------------------------------------------------------ labels

    @property
    def area(self) -> str:
        """The unit of an area of the delay plane, ``min^2``."""
        return f"{self.time}^2"

    @property
    def rate(self) -> str:
        """The unit of a rate and of Re s, ``1/min``."""
        return f"1/{self.time}"

    @property
    def angular(self) -> str:
        """The unit of an angular frequency and of Im s, ``rad/min``."""
        return f"rad/{self.time}"

    @property
    def frequency(self) -> str:
        """The unit of a frequency in cycles: ``Hz`` for seconds, ``cycles/min`` otherwise."""
        return "Hz" if self.seconds else f"cycles/{self.time}"

    @property
    def area_tex(self) -> str:
        """:attr:`area` for a matplotlib label, the square as mathtext (``min$^2$``)."""
        return f"{self.time}$^2$"

    @property
    def area_html(self) -> str:
        """:attr:`area` for the report's text, the square as a superscript character."""
        return f"{self.time}\u00b2"

    def labels(self) -> dict:
        """The labels as plain data: ``time``, ``area``, ``area_html``, ``rate``, ``angular``
        and ``frequency`` (what the report's template reads)."""
        return {
            "time": self.time,
            "area": self.area,
            "area_html": self.area_html,
            "rate": self.rate,
            "angular": self.angular,
            "frequency": self.frequency,
        }

    def state(self, name: str) -> str:
        """The unit of state ``name`` ("" when the problem gives none)."""
        return dict(self.states).get(name, "")

    def input(self, name: str) -> str:
        """The unit of input ``name`` ("" when the problem gives none)."""
        return dict(self.inputs).get(name, "")

    def state_units(self, names) -> tuple:
        """The units of the states ``names``, in order ("" for a state without one)."""
        return tuple(self.state(n) for n in names)

    def input_units(self, names) -> tuple:
        """The units of the inputs ``names``, in order ("" for an input without one)."""
        return tuple(self.input(n) for n in names)

    def unit_of(self, label: str) -> str:
        """A unit label written for seconds (``s``, ``s^2``, ``1/s``, ``rad/s``, ``Hz``) in
        this problem's unit; any other label unchanged."""
        return {
            "s": self.time,
            "s^2": self.area,
            "1/s": self.rate,
            "rad/s": self.angular,
            "Hz": self.frequency,
        }.get(label, label)

    # ------------------------------------------------------------------ JSON names

    def key(self, name: str) -> str:
        """The JSON field ``name`` (spelt for seconds) in this problem's unit.

        ``time_constant_s`` -> ``time_constant_min``, ``rate_per_s`` -> ``rate_per_min``,
        ``frequency_rad_s`` -> ``frequency_rad_per_min``, ``frequency_hz`` ->
        ``frequency_cycles_per_min``; a name that carries no unit is returned unchanged.
        """
        if self.seconds:
            return name
        if name in TIME_KEYS:
            return f"{name[:-2]}_{self.time}"
        if name in RATE_KEYS:
            return f"{name[:-6]}_per_{self.time}"
        if name in ANGULAR_KEYS:
            return f"{name[:-6]}_rad_per_{self.time}"
        if name in FREQUENCY_KEYS:
            return f"{name[:-3]}_cycles_per_{self.time}"
        return name

    def relabel(self, data):
        """Plain data with every field named for seconds renamed by :meth:`key`, and every unit
        label of a ``unit`` or ``measure_unit`` field rewritten by :meth:`unit_of`.

        A new structure (the input is not changed); for seconds, ``data`` itself. Only the
        field names known to carry a unit (:data:`TIME_KEYS` and the others) are renamed, so a
        state called ``T_s`` keeps its name.
        """
        if self.seconds:
            return data
        if isinstance(data, dict):
            out = {}
            for k, v in data.items():
                if k in _UNIT_VALUE_KEYS and isinstance(v, str):
                    out[k] = self.unit_of(v)
                else:
                    out[self.key(k) if isinstance(k, str) else k] = self.relabel(v)
            return out
        if isinstance(data, (list, tuple)):
            return [self.relabel(v) for v in data]
        return data


#: The default: time in seconds, no state or input units.
SECONDS = Units()
