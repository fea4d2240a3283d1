"""Progress output only where a person is watching: a bar on a terminal, nothing in a log."""

from __future__ import annotations

import contextlib
import io

from design.execution import Executor
from design.execution.budget import progress


class Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def square(x):
    return x * x


def run(stream) -> str:
    with contextlib.redirect_stderr(stream):
        with Executor(workers=1, progress=True) as ex:
            assert ex.map(square, [1, 2, 3], desc="tasks done") == [1, 4, 9]
        assert list(progress(range(3), "points")) == [0, 1, 2]
    return stream.getvalue()


def test_no_bar_in_a_log():
    """Written to a file (not a terminal) neither the executor nor the loops write a bar: no
    carriage-return updates piling up on one line of a log."""
    assert run(io.StringIO()) == ""


def test_bars_on_a_terminal():
    text = run(Terminal())
    assert "tasks done" in text and "\r" in text
    assert "points" in text
