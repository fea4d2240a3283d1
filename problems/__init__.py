"""problems: delay-feedback problems as TOML files, read into :class:`Problem` objects.

- :class:`Problem` — one problem: the plant (matrices, or a physical model and its parameters),
  the gain, the feedback lines that carry the delays, the analysis box, the inherent delays and
  sample period, and the optional [design], [simulation] and [readings] tables;
  ``Problem.from_arrays`` builds one from arrays (or a python-control ``StateSpace``) in code.
- :func:`load_problem` (a file), :func:`parse_problem` (TOML text) and :func:`builtin_problem`
  (the seed paper's two cases, ``case_i`` and ``case_ii``, by name). Every table and key
  is checked at load (:mod:`problems.schema`); a bad one raises :class:`ctcr.InputError` naming
  the field and the value.
- :class:`Units` — the problem's unit of time (seconds by default) and its states' and
  inputs' units, from the optional ``[units]`` table; every label and JSON field name follows
  it (:mod:`problems.units`).
- :class:`CartPendulumParameters` and :func:`linear_model` — the fully actuated cart-pendulum
  of the seed paper, linearised about the upright equilibrium.
"""

from .cart_pendulum import CartPendulumParameters, linear_model
from .load import BUILTIN, builtin_problem, load_problem, parse_problem
from .problem import Problem
from .units import Units

__all__ = [
    "Problem",
    "load_problem",
    "parse_problem",
    "builtin_problem",
    "BUILTIN",
    "CartPendulumParameters",
    "linear_model",
    "Units",
]
