"""Float arrays carried as packed bytes: the wire form of a message's array fields.

A field declared in :mod:`shared.messages` with :class:`PackedFloats` (the scan's
``ranges``, the obstacle list's ``static_points`` ...) is a list of floats (or of float
rows) in Python, as before, but :func:`shared.codec.encode` writes a non-empty one as a
msgpack map

    {"dtype": "<f8", "shape": [N] or [N, C], "data": <bin: N*C little-endian float64>}

instead of an array of N msgpack floats: decoding it is one ``np.frombuffer`` and a few
vectorised checks instead of N msgpack items each validated by pydantic. The values are
the same float64 bits (lockstep over Zenoh stays bit for bit). Decoding also accepts
``"<f4"`` (float32, widened exactly to float64) and the old list form (any publisher that
writes plain msgpack arrays, such as a recording made before, still works).

On receipt the field holds a :class:`shared.trusted_rows.Rows`: a real list of the floats
that keeps the decoded array, so a core reads it back with ``array_of`` without a copy.
"""
from __future__ import annotations

import array
import math
import sys
from dataclasses import dataclass
from itertools import chain
from typing import Any

import numpy as np
from pydantic import GetCoreSchemaHandler
from pydantic_core import PydanticCustomError, core_schema

from .trusted_rows import Flat, Rows, kept_array

_CODES = {"<f8": "d", "<f4": "f"}      # accepted on receipt -> array.array type codes
DTYPE = "<f8"                          # written
KEYS = ("dtype", "shape", "data")
_KEYSET = frozenset(KEYS)
_SWAP = sys.byteorder != "little"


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
        inner = handler(source)                       # the list form: pydantic's own checks

        def validate(value: Any, nxt: core_schema.ValidatorFunctionWrapHandler) -> Any:
            if type(value) is dict:                   # the packed form, from the wire
                return self.rows(from_wire(value, self))
            a = kept_array(value)                     # a Rows a core made from an array
            if a is not None and self.shape_ok(a):
                self.check(a)
                return value
            return nxt(value)

        return core_schema.no_info_wrap_validator_function(validate, inner)

    def rows(self, d: array.array) -> Rows:
        """Decoded values (float64, row major) -> the field's value: a Rows of Python
        floats (or of rows of them) keeping ``d`` for a reader's array (no numpy call)."""
        if self.finite and not _all_finite(d):
            raise PydanticCustomError("finite_number", "Input should be a finite number")
        c = self.columns
        if c == 0:
            out = Rows(d)
        else:
            it = iter(d)
            out = Rows(map(list, zip(*(it,) * c)))
        out.array = Flat(d, c)
        return out


def _all_finite(d: array.array) -> bool:
    """Every value finite: their sum is (no inf, no NaN), or, when the sum overflows, each."""
    return math.isfinite(sum(d)) or all(map(math.isfinite, d))


def from_wire(obj: dict, spec: PackedFloats) -> array.array:
    """The packed map -> its values as an ``array.array('d')`` (native float64, row
    major), checked against the field's shape; else pydantic's error naming what is
    wrong. Few steps and no numpy call: this runs once per message, in a process whose
    caches a core has just filled (see ``trusted_rows.Flat``)."""
    try:
        code, shape = _CODES[obj["dtype"]], obj["shape"]
        if len(obj) != 3 or type(obj["data"]) is not bytes:
            raise TypeError
        d = array.array(code, obj["data"])          # a size not of whole values: ValueError
    except (KeyError, TypeError, ValueError):
        raise PydanticCustomError(
            "packed_array", "packed array: keys dtype ({known}), shape, data (bytes of "
            "whole values), got {keys}", {"known": ", ".join(_CODES),
                                          "keys": sorted(map(str, obj))}) from None
    c = spec.columns
    n = len(d)
    if shape != ([n] if c == 0 else [n // c, c]) or (c and n % c):
        raise PydanticCustomError("packed_shape", "shape {shape!r} for {n} values, expected "
                                  "{want}", {"shape": shape, "n": n, "want": spec.want()})
    if _SWAP:
        d.byteswap()                                  # little-endian on the wire
    return d if code == "d" else array.array("d", d)  # float32 -> float64: exact


def to_wire(a: np.ndarray) -> dict:
    """A float64 array -> the packed map (little-endian float64 bytes)."""
    return {"dtype": DTYPE, "shape": list(a.shape),
            "data": np.ascontiguousarray(a, DTYPE).tobytes()}


def wire_value(value: Any, spec: PackedFloats) -> Any:
    """What the codec writes for a field value: the packed map of a non-empty list of
    floats (or of rows of ``spec.columns`` floats), else the value as it is (an empty list;
    ragged rows, which only the list form can carry)."""
    if isinstance(value, np.ndarray):                 # a trusted builder's own array
        if value.dtype.kind not in "fiu" or not len(value):
            return value                              # packed as its list (codec._plain)
        a = value.astype(np.float64, copy=False)
    elif not value:
        return value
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
