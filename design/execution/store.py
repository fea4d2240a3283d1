"""The content-keyed store of finished results: one JSON file per key, written atomically, with
the :class:`Codec` that turns one kind of result into plain data and back."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ctcr.errors import InputError

from design.execution.atomic import write_json

__all__ = ["PLAIN", "CandidateStore", "Codec"]


@dataclass(frozen=True)
class Codec:
    """How results of one kind are stored: ``encode(result) -> dict`` (plain JSON data) and
    ``decode(dict) -> result``, which raises KeyError, TypeError or ValueError on data that is not
    such a result (the store then sets the entry aside and the result is recomputed)."""

    encode: Callable[[Any], dict]
    decode: Callable[[dict], Any]


#: Results that are plain data already: stored as they are (a dict is required).
PLAIN = Codec(
    encode=lambda r: r if isinstance(r, dict) else _not_a_dict(r),
    decode=lambda d: d if isinstance(d, dict) else _not_a_dict(d),
)


def _not_a_dict(d):
    raise TypeError(f"a plain result must be a dict (a JSON object), not {type(d).__name__}")


class CandidateStore:
    """A folder of finished results, ``<key>.json`` each.

    An entry is ``{"format": 1, "key": <key>, "result": <the codec's dict>}``: it names the key
    it was stored under, so an entry that is not the result of its key (copied from another
    store or renamed) is recognised. The store heals: an entry that does not parse, is not of
    this form, names another key (a foreign entry) or whose result the codec refuses is set
    aside (renamed ``<key>.json.damaged``, with a one-line warning naming the file) and the
    result is recomputed, never trusted.
    """

    #: The form of the entries written (an entry of another form is set aside).
    FORMAT = 1

    def __init__(self, root, warn=None):
        self.root = Path(root)
        self.warn = warn if warn is not None else (lambda msg: sys.stderr.write(msg + "\n"))
        if self.root.exists() and not self.root.is_dir():
            raise InputError("store", str(root), "is a file; the candidate store is a folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError("store", str(root), f"cannot be created ({exc.strerror})") from None

    def path(self, key):
        return self.root / f"{key}.json"

    def get(self, key: str, codec: Codec = PLAIN):
        """The stored result of ``key``, decoded by ``codec``, or None when there is none (or it
        was damaged or foreign and set aside)."""
        p = self.path(key)
        if not p.exists():
            return None
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            d = None
        what = "damaged"
        if (
            isinstance(d, dict)
            and d.get("format") == self.FORMAT
            and isinstance(d.get("result"), dict)
        ):
            if d.get("key") != key:
                what = "foreign"
            else:
                try:
                    return codec.decode(d["result"])
                except (KeyError, TypeError, ValueError, AttributeError, IndexError):
                    pass
        self._set_aside(p, what)
        return None

    def _set_aside(self, p: Path, what: str = "damaged"):
        dest = p.with_name(p.name + ".damaged")
        why = " (it holds another key's result)" if what == "foreign" else ""
        try:
            os.replace(p, dest)
            self.warn(
                f"delaysched: warning: {what} store entry {p}{why} set aside as {dest.name}; "
                "recomputing it"
            )
        except OSError:
            self.warn(f"delaysched: warning: {what} store entry {p}{why} ignored; recomputing it")

    def put(self, key: str, result, codec: Codec = PLAIN) -> None:
        """Store ``result`` under ``key`` as ``codec.encode`` writes it."""
        entry = {"format": self.FORMAT, "key": key, "result": codec.encode(result)}
        write_json(self.path(key), entry)

    def __len__(self):
        """The finished entries (not the temporary files of writes under way)."""
        return sum(1 for p in self.root.glob("*.json") if not p.name.startswith("."))
