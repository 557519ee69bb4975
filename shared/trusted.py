"""Messages built from values a core has just computed and checked, without pydantic's
re-validation: validation stays where messages cross a process boundary (the Bus decode).

    from shared.trusted import trusted
    part = trusted(ObstacleTruth, {"id": 3, "shape": "circle", "x": 1.0, "y": 2.0})

The caller vouches that every given value has the schema's Python type (float, int, bool,
str, lists of them, trusted parts) and passes its constraints (finite numbers, bounds);
fields not given take their defaults (a dict of every field in declaration order becomes
the instance's own: do not reuse it). The instance then equals, field for field and in
its encoding (fields in declaration order), the one ``cls(**given)`` validates, with the
same ``model_fields_set``. Callers check the few values that could break the schema
(non-finite numbers) and build validated otherwise, so a bad value still raises the
schema's error.
"""
from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel

M = TypeVar("M", bound=BaseModel)
_set = object.__setattr__
_DEFAULTS: dict[type, tuple] = {}   # per model: its field names, (field, default factory, default)


def trusted(cls: type[M], given: dict[str, Any]) -> M:
    """``cls(**given)`` without re-validation (see the module doc)."""
    got = _DEFAULTS.get(cls)
    if got is None:
        got = _DEFAULTS[cls] = (tuple(cls.model_fields),
                                [(name, f.default_factory, f.default)
                                 for name, f in cls.model_fields.items()])
    names, defaults = got
    if tuple(given) == names:                # every field, in order: ``given`` is taken over
        fields = given
    else:
        fields = {name: given[name] if name in given else (make() if make else value)
                  for name, make, value in defaults}
    m = cls.__new__(cls)
    _set(m, "__dict__", fields)
    _set(m, "__pydantic_fields_set__", set(given))
    _set(m, "__pydantic_extra__", None)
    _set(m, "__pydantic_private__", None)
    return m
