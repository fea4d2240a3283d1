"""The base of the report input's sections: a dataclass that gives back the dict it was made of.

A :class:`Record` made from a dict (:meth:`Record.from_checked`, which the sections'
``from_dict`` call once they have checked it) keeps the keys outside the schema (``extra``) and
the order of the keys given (``given``), so that :meth:`Record.to_dict` gives back the very same
dict, a key given as null included. A record made in code writes its required fields and those
not null.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields

__all__ = ["Record"]


def _plain(v):
    """Plain data of a field value: records as dicts, containers copied."""
    if isinstance(v, Record):
        return v.to_dict()
    if isinstance(v, list):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


@dataclass
class Record:
    """Base of the sections: their keys outside the schema and the order the input gave.

    ``extra`` holds the keys of the input dict that are not fields; ``given`` the input's keys
    in order, so that :meth:`to_dict` gives back the very same dict, a key given as null
    included. Both are kept by :func:`dataclasses.replace`.
    """

    extra: dict = field(default_factory=dict, kw_only=True)
    given: tuple = field(default=(), kw_only=True, repr=False, compare=False)

    @classmethod
    def schema_keys(cls) -> tuple[str, ...]:
        """The schema's keys: the field names other than ``extra`` and ``given``."""
        return tuple(f.name for f in fields(cls) if f.name not in ("extra", "given"))

    @classmethod
    def from_checked(cls, d: dict, **converted):
        """An instance of the dict ``d``, already checked; ``converted`` the fields of ``d``
        already converted (nested sections), the other fields are taken from ``d`` as they are."""
        names = cls.schema_keys()
        values = {k: d[k] for k in names if k in d}
        values.update(converted)
        return cls(**values, extra={k: v for k, v in d.items() if k not in names}, given=tuple(d))

    def to_dict(self) -> dict:
        """The plain data: the keys given, in order, then the required fields and the fields
        set since that are not null, then the other keys outside the schema."""
        names = self.schema_keys()
        required = {
            f.name for f in fields(self) if f.default is MISSING and f.default_factory is MISSING
        }
        out = {}
        for k in self.given:
            if k in names:
                out[k] = _plain(getattr(self, k))
            elif k in self.extra:
                out[k] = _plain(self.extra[k])
        for k in names:
            if k not in out and (k in required or getattr(self, k) is not None):
                out[k] = _plain(getattr(self, k))
        for k, v in self.extra.items():
            if k not in out:
                out[k] = _plain(v)
        return out
