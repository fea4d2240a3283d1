"""The content-keyed store of finished results: one JSON file per key, written atomically, with
the :class:`Codec` that turns one kind of result into plain data and back.

(About 410 lines, above the project's usual 400: the bounded reader and the field checkers
every codec uses are the store's guarantee, kept with it.)

Nothing read from the store is trusted. Before a file is parsed its size is capped
(:data:`MAX_ENTRY_BYTES`) and it must be a regular file; its nesting is bounded
(:data:`MAX_DEPTH`) before the JSON parser sees it, and the parser refuses ``NaN``,
``Infinity``, floats that overflow and integers of more than :data:`MAX_INT_DIGITS` digits
(JSON has no non-finite numbers: the writer never writes one either). The codec's ``decode``
then checks the result against the schema of its kind with the checks of this module
(:func:`number`, :func:`whole`, :func:`flag`, :func:`text`, :func:`items`, :func:`matrix`,
:func:`plain`): exact types (no booleans for numbers, no strings for numbers), finite numbers,
whole non-negative counts, lists and strings of bounded length. An entry that fails any of it is
set aside with a one-line warning naming the file and the reason, and its result recomputed.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ctcr.errors import InputError

from design.execution.atomic import write_json

__all__ = [
    "MAX_DEPTH",
    "MAX_ENTRY_BYTES",
    "MAX_INT_DIGITS",
    "MAX_ITEMS",
    "MAX_MATRIX",
    "MAX_TEXT",
    "PLAIN",
    "BadEntry",
    "CandidateStore",
    "Codec",
    "flag",
    "items",
    "matrix",
    "number",
    "parse_entry",
    "plain",
    "text",
    "whole",
]

#: The largest entry file read (bytes). The largest legitimate entry measured is 3.8 kB (over
#: 654 entries of every search kind, the paper's four-state cart-pendulum included: a grade with
#: its schedule, roots, twin measures and remarks); a grade grows with K and the poles, about
#: 25 bytes a number, so 4 MiB holds the grade of a 200-state plant with a full 200 x 200 gain
#: (about 1 MB) four times over, and a file above it is set aside unread.
MAX_ENTRY_BYTES = 4 << 20
#: The deepest nesting of arrays and objects read (a grade nests 5 deep, the envelope included).
MAX_DEPTH = 24
#: The most items of any list (and keys of any object) in an entry, and the longest string;
#: a gain matrix may hold up to :data:`MAX_MATRIX` numbers (a 256 x 256 K).
MAX_ITEMS = 4096
MAX_MATRIX = 1 << 16
MAX_TEXT = 20000
#: The most digits of an integer literal (a count or a sample number has a few).
MAX_INT_DIGITS = 18

_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


class BadEntry(ValueError):
    """A stored result that is not one of its kind: the message names the field and why."""


@dataclass(frozen=True)
class Codec:
    """How results of one kind are stored: ``encode(result) -> dict`` (plain JSON data) and
    ``decode(dict) -> result``, which raises :class:`BadEntry` (or KeyError, TypeError,
    ValueError) on data that is not such a result (the store then sets the entry aside and the
    result is recomputed)."""

    encode: Callable[[Any], dict]
    decode: Callable[[dict], Any]


def _plain_dict(d):
    if not isinstance(d, dict):
        raise TypeError(f"a plain result must be a dict (a JSON object), not {type(d).__name__}")
    return d


#: Results that are plain data already: stored as they are (a dict is required).
PLAIN = Codec(encode=_plain_dict, decode=_plain_dict)


# -- the checks a codec's decode is written with ------------------------------------------------


def number(x, field: str, *, lo: float | None = None, hi: float | None = None, none=False):
    """``x`` as a float: a JSON number (int or float, never a bool), finite, within
    ``[lo, hi]``; None passes when ``none``. :class:`BadEntry` naming ``field`` otherwise."""
    if x is None and none:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise BadEntry(f"{field}: {_show(x)} is not a number")
    v = float(x)
    if not math.isfinite(v):
        raise BadEntry(f"{field}: {v} is not finite")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise BadEntry(f"{field}: {v} lies outside [{lo}, {hi}]")
    return v


def whole(x, field: str, *, none=False, hi: int | None = None) -> int | None:
    """``x`` as a whole non-negative count (a JSON integer, or a float with no fraction; never a
    bool), at most ``hi``; None passes when ``none``."""
    if x is None and none:
        return None
    v = number(x, field, lo=0, hi=hi)
    if v != int(v):
        raise BadEntry(f"{field}: {v} is not a whole number")
    return int(v)


def flag(x, field: str, *, none=False) -> bool | None:
    """``x`` as a bool (exactly ``true`` or ``false``); None passes when ``none``."""
    if x is None and none:
        return None
    if not isinstance(x, bool):
        raise BadEntry(f"{field}: {_show(x)} is not true or false")
    return x


def text(x, field: str, *, none=False, choices=None) -> str | None:
    """``x`` as a string of at most :data:`MAX_TEXT` characters (one of ``choices`` when
    given); None passes when ``none``."""
    if x is None and none:
        return None
    if not isinstance(x, str):
        raise BadEntry(f"{field}: {_show(x)} is not a string")
    if len(x) > MAX_TEXT:
        raise BadEntry(f"{field}: a string of {len(x)} characters (at most {MAX_TEXT})")
    if choices is not None and x not in choices:
        raise BadEntry(f"{field}: {_show(x)} is not one of {', '.join(map(str, choices))}")
    return x


def items(x, field: str, check=None, *, none=False, length=None, most: int = MAX_ITEMS):
    """``x`` as a list (a JSON array) of at most ``most`` items (exactly ``length`` when
    given), each passed through ``check(item, field[i])`` when given."""
    if x is None and none:
        return None
    if not isinstance(x, list):
        raise BadEntry(f"{field}: {_show(x)} is not a list")
    if len(x) > most:
        raise BadEntry(f"{field}: {len(x)} items (at most {most})")
    if length is not None and len(x) != length:
        raise BadEntry(f"{field}: {len(x)} items, not {length}")
    if check is None:
        return list(x)
    return [check(v, f"{field}[{i}]") for i, v in enumerate(x)]


def matrix(x, field: str, shape=None, *, most: int = MAX_MATRIX) -> np.ndarray:
    """``x`` as a float matrix: a list of at most :data:`MAX_ITEMS` equally long lists of
    finite numbers, at most ``most`` entries in all, of ``shape`` when given."""
    rows = items(x, field)
    if not rows:
        raise BadEntry(f"{field}: an empty matrix")
    width = None
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, list):
            raise BadEntry(f"{field}[{i}]: {_show(row)} is not a list")
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise BadEntry(f"{field}: rows of {width} and {len(row)} entries")
        if (i + 1) * width > most:  # counted before any number of the row is read
            raise BadEntry(f"{field}: more than {most} entries")
        out.append([number(v, f"{field}[{i}][{j}]") for j, v in enumerate(row)])
    a = np.array(out, dtype=float)
    if shape is not None and a.shape != tuple(shape):
        raise BadEntry(
            f"{field}: a {a.shape[0]} x {a.shape[1]} matrix, not {shape[0]} x {shape[1]}"
        )
    return a


def plain(x, field: str, depth: int = 0):
    """``x`` as plain JSON data whose numbers are finite, strings and lists bounded (what a
    free-form part of a result, e.g. the twin's measures, may hold); returned as it is."""
    if depth > MAX_DEPTH:
        raise BadEntry(f"{field}: nested deeper than {MAX_DEPTH}")
    if x is None or isinstance(x, bool):
        return x
    if isinstance(x, (int, float)):
        number(x, field)
    elif isinstance(x, str):
        text(x, field)
    elif isinstance(x, list):
        items(x, field)
        for i, v in enumerate(x):
            plain(v, f"{field}[{i}]", depth + 1)
    elif isinstance(x, dict):
        if len(x) > MAX_ITEMS:
            raise BadEntry(f"{field}: {len(x)} keys (at most {MAX_ITEMS})")
        for k, v in x.items():
            plain(v, f"{field}.{k}", depth + 1)
    else:
        raise BadEntry(f"{field}: {_show(x)} is not JSON data")
    return x


def _show(x) -> str:
    """A short spelling of a refused value for a warning."""
    s = json.dumps(x)[:40] if isinstance(x, (str, int, float, bool, type(None))) else None
    return s if s is not None else f"a {type(x).__name__}"


# -- reading an entry ----------------------------------------------------------------------------


def _refuse_constant(name):
    raise BadEntry(f"{name} is not a number JSON has (a non-finite value)")


def _finite_float(s: str) -> float:
    v = float(s)
    if not math.isfinite(v):
        raise BadEntry(f"the number {s[:40]} overflows a float")
    return v


def _bounded_int(s: str) -> int:
    if len(s.lstrip("-")) > MAX_INT_DIGITS:
        raise BadEntry(f"an integer of {len(s)} digits (at most {MAX_INT_DIGITS})")
    return int(s)


def nesting(raw: bytes) -> int:
    """The deepest nesting of arrays and objects in the JSON text ``raw`` (strings skipped),
    computed without parsing it."""
    bare = _STRING.sub(b'""', raw)
    a = np.frombuffer(bare, dtype=np.uint8)
    step = (a == ord("[")).astype(np.int64) + (a == ord("{")) - (a == ord("]")) - (a == ord("}"))
    return int(np.cumsum(step).max(initial=0))


def parse_entry(path) -> dict:
    """The JSON object in the file ``path``, read only if it is a regular file of at most
    :data:`MAX_ENTRY_BYTES` bytes nested at most :data:`MAX_DEPTH` deep, parsed with every
    non-finite or oversized number refused; :class:`BadEntry` (or OSError) otherwise."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO must not block the open
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise BadEntry("not a regular file")
        if st.st_size > MAX_ENTRY_BYTES:
            raise BadEntry(f"{st.st_size} bytes (at most {MAX_ENTRY_BYTES})")
        raw = f.read(MAX_ENTRY_BYTES + 1)
    if len(raw) > MAX_ENTRY_BYTES:
        raise BadEntry(f"more than {MAX_ENTRY_BYTES} bytes")
    depth = nesting(raw)
    if depth > MAX_DEPTH:
        raise BadEntry(f"nested {depth} deep (at most {MAX_DEPTH})")
    try:
        d = json.loads(
            raw.decode("utf-8"),
            parse_constant=_refuse_constant,
            parse_float=_finite_float,
            parse_int=_bounded_int,
        )
    except UnicodeDecodeError:
        raise BadEntry("not UTF-8 text") from None
    except RecursionError:  # not reached below MAX_DEPTH; kept as a last guard
        raise BadEntry("nested too deep") from None
    except json.JSONDecodeError as exc:
        raise BadEntry(f"not JSON ({exc.msg} at character {exc.pos})") from None
    if not isinstance(d, dict):
        raise BadEntry(f"a JSON {type(d).__name__}, not an object")
    return d


class CandidateStore:
    """A folder of finished results, ``<key>.json`` each.

    An entry is ``{"format": 1, "key": <key>, "result": <the codec's dict>}``: it names the key
    it was stored under, so an entry that is not the result of its key (copied from another
    store or renamed) is recognised. The store heals: an entry that is too large, does not
    parse, is not of this form, names another key (a foreign entry) or whose result the codec
    refuses is set aside (renamed ``<key>.json.damaged``, with a one-line warning naming the
    file and why) and the result is recomputed, never trusted.

    A store that cannot be written (a read-only folder) still serves what it holds: an entry it
    cannot set aside is ignored for the rest of the run (one warning), and the results it cannot
    write are kept in memory for the run (one warning for the store).

    Attributes
    ----------
    served : set of str
        The keys whose results were read from the folder and accepted (not those computed in
        this run): what a caller re-verifies before it trusts a choice made from them.
    """

    #: The form of the entries written (an entry of another form is set aside).
    FORMAT = 1

    def __init__(self, root, warn=None):
        self.root = Path(root)
        self.warn = warn if warn is not None else (lambda msg: sys.stderr.write(msg + "\n"))
        self.served: set[str] = set()
        self._ignored: set[str] = set()
        self._memory: dict[str, dict] = {}
        self._unwritable = False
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
        if key in self._memory:
            return codec.decode(self._memory[key])
        if key in self._ignored:
            return None
        p = self.path(key)
        if not os.path.lexists(p):
            return None
        what, why = "damaged", ""
        try:
            d = parse_entry(p)
            if d.get("format") != self.FORMAT:
                raise BadEntry(f"format {_show(d.get('format'))}, not {self.FORMAT}")
            if not isinstance(d.get("result"), dict):
                raise BadEntry("no result object")
            if d.get("key") != key:
                what, why = "foreign", "it holds another key's result"
            else:
                got = codec.decode(d["result"])
                self.served.add(key)
                return got
        except BadEntry as exc:
            why = str(exc)
        except OSError as exc:
            why = f"cannot be read: {exc.strerror or exc}"
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            why = f"not a result of its kind: {exc}"
        self.set_aside(key, why, what)
        return None

    def set_aside(self, key: str, why: str = "", what: str = "damaged") -> None:
        """Set the entry of ``key`` aside (renamed ``<key>.json.damaged``) with a one-line
        warning saying ``why``; in a store that cannot rename it, ignore it for the run."""
        p = self.path(key)
        self.served.discard(key)
        dest = p.with_name(p.name + ".damaged")
        why = f" ({_one_line(why)})" if why else ""
        try:
            os.replace(p, dest)
            self.warn(
                f"delaysched: warning: {what} store entry {p}{why} set aside as {dest.name}; "
                "recomputing it"
            )
        except OSError:
            self._ignored.add(key)
            self.warn(f"delaysched: warning: {what} store entry {p}{why} ignored; recomputing it")

    def put(self, key: str, result, codec: Codec = PLAIN) -> None:
        """Store ``result`` under ``key`` as ``codec.encode`` writes it. A result with a
        non-finite number is not stored (JSON has none; a warning says so); in a store that
        cannot be written it is kept in memory for the run."""
        data = codec.encode(result)
        entry = {"format": self.FORMAT, "key": key, "result": data}
        try:
            json.dumps(data, allow_nan=False)
        except ValueError:
            self.warn(
                f"delaysched: warning: the result of {key} holds a non-finite number; "
                "not stored (it is recomputed when asked for again)"
            )
            return
        self.served.discard(key)
        if self._unwritable:
            self._memory[key] = data
            return
        try:
            write_json(self.path(key), entry)
            self._ignored.discard(key)
        except OSError as exc:
            self._unwritable = True
            self._memory[key] = data
            self.warn(
                f"delaysched: warning: the candidate store {self.root} cannot be written "
                f"({exc.strerror or exc}); this run's results are kept in memory only"
            )

    def __len__(self):
        """The finished entries (not the temporary files of writes under way)."""
        return sum(1 for p in self.root.glob("*.json") if not p.name.startswith("."))


def _one_line(s: str) -> str:
    s = " ".join(str(s).split())
    return s if len(s) <= 160 else s[:157] + "..."
