"""Dataclasses to JSON objects and back, driven by their fields and type hints.

The encoder writes a dataclass as an object of its fields in declaration order: enums as their
values, lists and ``dict[str, ...]`` element by element, nested dataclasses as nested objects.
The decoder reads one back through ``typing.get_type_hints``: nested dataclasses, ``X | None``,
``list[X]``, ``dict[str, X]`` and enums are rebuilt; other values are taken as they are. Keys the
class does not declare are ignored and missing ones take the field's default, so a record with
more or fewer keys than the class loads (what each key reads as then: docs/results.md).

Field metadata changes the layout (``flattened``, ``omitted_when_null``), and a class can name
properties it also writes (``ALSO_WRITTEN``), which the decoder ignores as it ignores any key
it does not declare.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, field, fields, is_dataclass
from enum import Enum
from types import NoneType, UnionType
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

T = TypeVar("T")

_FLATTENED = "flattened"  # metadata: the keys left out of the parent's object
_OMITTED_WHEN_NULL = "omitted_when_null"


def flattened(*, leaving_out: tuple[str, ...] = (), default: Any = MISSING) -> Any:
    """A dataclass field whose keys are written into its parent's object, not under its own name,
    and read back from it. Its keys must not clash with the parent's. ``leaving_out``: keys of it
    the parent's object does not have (read back as their defaults). Declared ``X | None``, it is
    None when the parent's object has none of X's keys."""
    return field(default=default, metadata={_FLATTENED: leaving_out})


def omitted_when_null() -> Any:
    """A field defaulting to None whose key is left out of the object while it is None."""
    return field(default=None, metadata={_OMITTED_WHEN_NULL: True})


def encode(value: Any) -> Any:
    """``value`` as JSON-ready data: new dicts and lists, never the record's own."""
    if is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        for f in fields(value):
            item = getattr(value, f.name)
            if item is None and f.metadata.get(_OMITTED_WHEN_NULL):
                continue
            if _FLATTENED in f.metadata:
                if item is not None:
                    leaving_out = f.metadata[_FLATTENED]
                    out |= {k: v for k, v in encode(item).items() if k not in leaving_out}
            else:
                out[f.name] = encode(item)
        for name in getattr(value, "ALSO_WRITTEN", ()):
            out[name] = encode(getattr(value, name))
        return out
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, Mapping):
        return {k: encode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [encode(v) for v in value]
    return value


def decode(cls: type[T], data: Mapping[str, Any]) -> T:
    """An instance of the dataclass ``cls`` from its JSON object (see the module's docstring)."""
    hints = get_type_hints(cls)
    values = {}
    for f in fields(cls):
        hint = hints[f.name]
        if _FLATTENED in f.metadata:
            inner = _without_none(hint)
            if inner is not hint and not {g.name for g in fields(inner)} & data.keys():
                values[f.name] = None
            else:
                values[f.name] = decode(inner, data)
        elif f.name in data:
            values[f.name] = _decode_value(hint, data[f.name])
    return cls(**values)


def _without_none(hint: Any) -> Any:
    """``X`` for ``X | None``; any other hint as it is. Only ``X | None`` unions are supported."""
    if get_origin(hint) not in (Union, UnionType):
        return hint
    (inner,) = (a for a in get_args(hint) if a is not NoneType)
    return inner


def _decode_value(hint: Any, value: Any) -> Any:
    if value is None:
        return None
    hint = _without_none(hint)
    origin = get_origin(hint)
    if origin is list:
        (item,) = get_args(hint)
        return [_decode_value(item, v) for v in value]
    if origin is dict:
        _, item = get_args(hint)
        return {k: _decode_value(item, v) for k, v in value.items()}
    if isinstance(hint, type) and is_dataclass(hint):
        return decode(hint, value)
    if isinstance(hint, type) and issubclass(hint, Enum):
        return hint(value)
    return value
