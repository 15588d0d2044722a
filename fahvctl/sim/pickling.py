"""Pickle support for frozen dataclasses that hold read-only mappings.

``types.MappingProxyType`` does not pickle; blocks (controllers, references) travel to worker
processes, so their dataclasses reduce to plain dicts and are rebuilt on arrival.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

__all__ = ["plain", "reduce_frozen"]


def plain(value):
    """Mappings (incl. read-only proxies) as plain dicts, recursively."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    return value


def _rebuild(cls, fields):
    return cls(**fields)


def reduce_frozen(obj):
    """``__reduce__`` for a frozen dataclass: rebuild it from its init fields."""
    fields = {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    return (_rebuild, (type(obj), fields))
