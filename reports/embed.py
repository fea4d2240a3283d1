"""Figure references resolved to files, checked (PNG or SVG) and inlined as ``data:`` URIs.

A *figure reference* ("figref") in the report input is either a string ``name`` or a dict
``{"file": name (required), "caption": text, "paper": "Fig. 3"}``. ``name`` is looked up in the
``figures`` mapping given to :func:`reports.render.write_report` (or, when that is ``None``,
taken as a file name inside ``out_dir``). :class:`FigureFiles` resolves the references in
document order and numbers the figures.
"""

from __future__ import annotations

import base64
import struct
from dataclasses import dataclass
from pathlib import Path

from .checks import fail

__all__ = ["Figure", "FigureFiles", "PNG_SIGNATURE", "mime_of"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class Figure:
    """A figure ready to inline: its number in the report, caption and data URI.

    ``number`` is set when the figure is resolved and set again by
    :meth:`FigureFiles.renumber` once the sections' order is known (the other fields do not
    change)."""

    number: int
    name: str
    caption: str
    paper: str
    mime: str
    uri: str
    where: str


def mime_of(path: Path, data: bytes, where: str) -> str:
    """``image/png`` or ``image/svg+xml`` for the bytes of ``path``; anything else is refused."""
    if data.startswith(PNG_SIGNATURE):
        if len(data) < 24 or data[12:16] != b"IHDR":
            fail(where, f"{path} is a truncated PNG")
        w, h = struct.unpack(">II", data[16:24])
        if w == 0 or h == 0:
            fail(where, f"{path} is a PNG of size {w}x{h}")
        return "image/png"
    head = data[:4096].lstrip()
    if path.suffix.lower() == ".svg" and (
        head.startswith(b"<?xml") or head.startswith(b"<svg") or head.startswith(b"<!DOCTYPE svg")
    ):
        if b"<svg" not in data:
            fail(where, f"{path} has no <svg> element")
        return "image/svg+xml"
    fail(where, f"{path} is neither a PNG nor an SVG file")


class FigureFiles:
    """Resolves figure references in document order and numbers them.

    ``figures`` maps names to files (``None``: names are files in ``out_dir``); ``used`` lists
    the :class:`Figure` objects handed out so far, in order.
    """

    def __init__(self, figures, out_dir: Path):
        self.map = None if figures is None else {str(k): Path(v) for k, v in figures.items()}
        self.out_dir = out_dir
        self.used: list[Figure] = []

    def get(self, ref, where: str, default_caption: str = "") -> Figure:
        """The figure of one reference; ``where`` names the field in error messages."""
        if isinstance(ref, str):
            name, caption, paper = ref, "", ""
        elif isinstance(ref, dict) and isinstance(ref.get("file"), str):
            name = ref["file"]
            caption = ref.get("caption") or ""
            paper = ref.get("paper") or ""
        else:
            fail(where, f"a figure reference must be a file name or {{'file': ...}}, got {ref!r}")
        if self.map is None:
            path = self.out_dir / name
        elif name in self.map:
            path = self.map[name]
        else:
            fail(
                where,
                f"figure {name!r} is not among the figures given "
                f"({', '.join(sorted(self.map)) or 'none'})",
            )
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            fail(where, f"figure file {path} does not exist")
        except OSError as exc:
            fail(where, f"figure file {path} cannot be read ({exc.strerror})")
        mime = mime_of(path, data, where)
        fig = Figure(
            number=len(self.used) + 1,
            name=name,
            caption=caption or default_caption,
            paper=paper,
            mime=mime,
            where=where,
            uri=f"data:{mime};base64," + base64.b64encode(data).decode("ascii"),
        )
        self.used.append(fig)
        return fig

    def renumber(self, order) -> None:
        """Number the figures handed out in the document order ``order`` (Figure objects;
        any figure not in it follows, in the order it was resolved); ``used`` takes that
        order."""
        mine = {id(f) for f in self.used}
        ordered, placed = [], set()
        for f in list(order) + self.used:
            if id(f) in mine and id(f) not in placed:
                ordered.append(f)
                placed.add(id(f))
        for n, f in enumerate(ordered, 1):
            f.number = n
        self.used = ordered

    def many(self, refs, where: str, default_caption: str = "") -> list:
        """The figures of a reference or a list of them (``None``: none)."""
        if refs is None:
            return []
        if not isinstance(refs, list):
            refs = [refs]
        return [self.get(r, f"{where}[{i}]", default_caption) for i, r in enumerate(refs)]
