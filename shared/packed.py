"""Float arrays carried as packed bytes: the wire form of a message's array fields.

A field declared in :mod:`shared.messages` with :class:`PackedFloats` (the scan's
``ranges``, the obstacle list's ``static_points`` ...) is a list of floats (or of float
rows) in Python, as before, but :func:`shared.codec.encode` writes a non-empty one as a
msgpack map

    {"dtype": "<f8", "shape": [N] or [N, C], "data": <bin: N*C little-endian float64>}

instead of an array of N msgpack floats, when it holds at least ``PACK_MIN_VALUES``
values (N x C): decoding it is one ``np.frombuffer`` and a few vectorised checks instead
of N msgpack items each validated by pydantic. Smaller arrays keep the list form: msgpack
and pydantic-core read a few hundred floats in C faster than the few numpy calls of the
packed form cost in a service whose caches its core has just filled (docs/benchmarks.md,
"Packed arrays"). The values are the same float64 bits (lockstep over Zenoh stays bit for
bit). Decoding accepts either form at any size, and ``"<f4"`` (float32, widened exactly to
float64): any publisher that writes plain msgpack arrays, such as a recording made
before, still works.

On receipt the field holds a :class:`shared.trusted_rows.Rows`: a real list of the floats
that keeps the decoded array, so a core reads it back with ``array_of`` without a copy.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from typing import Any

import numpy as np
from pydantic import GetCoreSchemaHandler
from pydantic_core import PydanticCustomError, core_schema

from .trusted_rows import Rows, kept_array

_DTYPES = {"<f8": np.dtype("<f8"), "<f4": np.dtype("<f4")}   # accepted on receipt
DTYPE = "<f8"                                                  # written
KEYS = ("dtype", "shape", "data")
PACK_MIN_VALUES = 1024      # N x C from which the codec writes the packed form


@dataclass(frozen=True)
class PackedFloats:
    """Marker of a float array field (``Annotated[list[float], PackedFloats(...)]``).

    ``columns``: 0 for a list of floats (N,), C for a list of rows of C floats (N, C).
    ``finite``: every value must be finite (else +-inf and NaN are allowed)."""

    columns: int = 0
    finite: bool = True

    def shape_ok(self, a: np.ndarray) -> bool:
        return a.ndim == 1 if self.columns == 0 else (a.ndim == 2 and a.shape[1] == self.columns)

    def check(self, a: np.ndarray) -> None:
        """Raise pydantic's error when ``a`` (float64) breaks the field's rules."""
        if not self.shape_ok(a):
            raise PydanticCustomError("packed_shape", "array of shape {shape}, expected {want}",
                                      {"shape": list(a.shape), "want": self.want()})
        if self.finite and a.size and not np.isfinite(a).all():
            raise PydanticCustomError("finite_number", "Input should be a finite number")

    def want(self) -> str:
        return "[N]" if self.columns == 0 else f"[N, {self.columns}]"

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler):
        """The packed map (a Python function, called only for a map) or else the list
        form, validated by pydantic-core itself (no Python call for a list)."""
        inner = handler(source)                       # the list form: pydantic's own checks
        packed = core_schema.no_info_after_validator_function(
            lambda obj: self.rows(from_wire(obj, self)), core_schema.dict_schema())
        return core_schema.union_schema([(inner, "list"), (packed, "packed")],
                                        mode="left_to_right", metadata={"packed_list": inner})

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> dict:
        """The list form or the packed map (a recording's channel schema says both)."""
        listed = handler(schema["metadata"]["packed_list"])
        return {"anyOf": [listed, {
            "type": "object", "required": list(KEYS),
            "description": f"packed: {self.want()} little-endian floats, row major",
            "properties": {"dtype": {"enum": list(_DTYPES)},
                           "shape": {"type": "array", "items": {"type": "integer"}},
                           "data": {"type": "string", "contentEncoding": "binary"}}}]}

    def rows(self, a: np.ndarray) -> Rows:
        """A decoded float64 array of this field -> the field's value (a Rows keeping
        ``a``, so that a reader in this process takes the array without a copy)."""
        self.check(a)
        out = Rows(a.tolist())
        out.array = a
        return out


def from_wire(obj: dict, spec: PackedFloats) -> np.ndarray:
    """The packed map -> a float64 array of its own (native byte order, C order,
    writable: the kind of array a core of this process makes, so compiled kernels see one
    type), of the field's shape; else pydantic's error naming what is wrong."""
    try:
        dt, shape, data = _DTYPES[obj["dtype"]], obj["shape"], obj["data"]
        if len(obj) != 3 or type(data) is not bytes:
            raise TypeError
        a = np.frombuffer(data, dt)                 # a size not of whole values: ValueError
    except (KeyError, TypeError, ValueError):
        raise PydanticCustomError(
            "packed_array", "packed array: keys dtype ({known}), shape, data (bytes of "
            "whole values), got {keys}", {"known": ", ".join(_DTYPES),
                                          "keys": sorted(map(str, obj))}) from None
    c, n = spec.columns, a.size
    if shape != ([n] if c == 0 else [n // c, c]) or (c and n % c):
        raise PydanticCustomError("packed_shape", "shape {shape} for {n} values, expected "
                                  "{want}", {"shape": shape, "n": n, "want": spec.want()})
    return a.reshape(shape).astype(np.float64)     # a copy; float32 -> float64: exact


def to_wire(a: np.ndarray) -> dict:
    """A float64 array -> the packed map (little-endian float64 bytes)."""
    return {"dtype": DTYPE, "shape": list(a.shape),
            "data": np.ascontiguousarray(a, DTYPE).tobytes()}


def wire_value(value: Any, spec: PackedFloats) -> Any:
    """What the codec writes for a field value: the packed map of a list of at least
    ``PACK_MIN_VALUES`` floats (or of rows of ``spec.columns`` floats), else the value as
    it is (a shorter list; ragged rows, which only the list form can carry)."""
    if len(value) * max(1, spec.columns) < PACK_MIN_VALUES:
        return value                                  # the list form (codec: from a Rows' array)
    if isinstance(value, np.ndarray):                 # a trusted builder's own array
        if value.dtype.kind not in "fiu":
            return value                              # packed as its list (codec._plain)
        a = value.astype(np.float64, copy=False)
    else:
        a = kept_array(value)
    if a is None:
        a = _array(value, spec.columns)
        if a is None:
            return value
    if not spec.shape_ok(a) or a.shape[0] != len(value):
        return value
    return to_wire(a)


def _array(value: list, columns: int) -> np.ndarray | None:
    """A plain list of floats (or of rows of ``columns`` floats) as a float64 array, read
    flat (2-3x faster than ``np.asarray`` on rows); None when it is not one."""
    try:
        if columns == 0:
            return np.fromiter(value, np.float64, len(value))
        if set(map(len, value)) != {columns}:
            return None
        return np.fromiter(chain.from_iterable(value), np.float64,
                           columns * len(value)).reshape(-1, columns)
    except (TypeError, ValueError):
        return None


_FIELDS: dict[type, dict[str, PackedFloats]] = {}


def packed_fields(model: type) -> dict[str, PackedFloats]:
    """The fields of a model class declared as packed arrays (name -> spec), cached."""
    got = _FIELDS.get(model)
    if got is None:
        got = _FIELDS[model] = {
            name: spec for name, f in getattr(model, "model_fields", {}).items()
            for spec in f.metadata if isinstance(spec, PackedFloats)}
    return got
