"""Errors raised by :mod:`ctcr`.

Every error about an input names the field and the value it received, so that a command line
can print it as one line and a script can match on ``field``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["InputError", "ConsistencyError", "describe"]


def describe(value, limit: int = 60) -> str:
    """A short, one-line rendering of ``value`` for an error message."""
    if isinstance(value, np.ndarray):
        if value.ndim == 0:
            text = repr(value.item())
        else:
            text = f"array of shape {value.shape}"
            if value.size <= 8:
                text += " " + np.array2string(value, separator=",").replace("\n", "")
    else:
        text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class InputError(ValueError):
    """An input that is wrong: ``field`` names it, ``value`` is what was received."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {describe(value)})")

    def renamed(self, field: str) -> "InputError":
        """The same error naming ``field`` instead (a command line names its flags this way)."""
        new = type(self).__new__(type(self))  # subclasses keep their extra fields
        new.__dict__.update(self.__dict__)
        new.field = field
        new.args = (f"{field}: {self.reason} (got {describe(self.value)})",)
        return new


class ConsistencyError(RuntimeError):
    """Two independent routes to the same number disagree: never papered over.

    Raised, for instance, when the CTCR count of unstable roots at a point differs from the count
    obtained from the spectral discretisation, or when a count carried across the delay plane
    goes negative.
    """
