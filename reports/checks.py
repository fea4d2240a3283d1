"""The report package's error, :class:`ReportError`, and the checks of the input's fields.

Every check fails with a one-line message ``"<field>: <reason>"`` naming the field at fault,
e.g. ``result.problem.A[1]: has 1 entries, row 0 has 2``.
"""

from __future__ import annotations

from typing import NoReturn

__all__ = ["ReportError", "check_matrix", "fail", "need_dict", "typed"]


class ReportError(RuntimeError):
    """The report could not be made; the message says where and why."""


def fail(where: str, reason: str) -> NoReturn:
    """Raise :class:`ReportError` with the message ``"<where>: <reason>"``."""
    raise ReportError(f"{where}: {reason}")


def typed(obj: dict, key: str, types, where: str, required: bool = False):
    """``obj[key]`` if it is an instance of ``types``; None if absent or null.

    Refused if absent or null and ``required``, or of another type; ``where`` names ``obj``.
    """
    if key not in obj or obj[key] is None:
        if required:
            fail(f"{where}.{key}", "is required")
        return None
    if not isinstance(obj[key], types):
        names = types.__name__ if isinstance(types, type) else "/".join(t.__name__ for t in types)
        fail(f"{where}.{key}", f"must be {names}, got {type(obj[key]).__name__}")
    return obj[key]


def need_dict(obj, where: str):
    """``obj`` if it is a dict; refused otherwise."""
    if not isinstance(obj, dict):
        fail(where, "must be a dict")
    return obj


def check_matrix(m, where: str) -> None:
    """Refuse anything but a non-empty list of equally long rows of numbers (not booleans)."""
    if not isinstance(m, list) or not m or not all(isinstance(r, list) for r in m):
        fail(where, "must be a non-empty list of rows")
    width = len(m[0])
    for i, r in enumerate(m):
        if len(r) != width:
            fail(f"{where}[{i}]", f"has {len(r)} entries, row 0 has {width}")
        for j, x in enumerate(r):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                fail(f"{where}[{i}][{j}]", f"must be a number, got {x!r}")
