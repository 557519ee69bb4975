"""msgpack encoding and decoding of messages, in one place.

Any failure to decode (bad bytes, truncated data, not a map, wrong types, NaN where not
allowed, wrong schema version) raises one typed error, :class:`DecodeError`, whose
``reason`` is a short category used for counting.
"""
from __future__ import annotations

import threading
from typing import TypeVar

import msgpack
from pydantic import BaseModel, ValidationError

from .packed import PACK_MIN_VALUES, packed_fields, wire_value
from .topics import Topic
from .trusted_rows import Rows, packed

M = TypeVar("M", bound=BaseModel)

MAX_PAYLOAD_BYTES = 16 * 1024 * 1024


class DecodeError(ValueError):
    """A payload that is not a valid message of its topic."""

    def __init__(self, topic: str, reason: str, detail: str):
        super().__init__(f"{topic}: {reason}: {detail}")
        self.topic = topic
        self.reason = reason  # one of: too_large, msgpack, not_a_map, version, validation
        self.detail = detail


def encode(msg: BaseModel) -> bytes:
    """Message -> msgpack bytes (a map of field name to value, in field order: the bytes
    of ``msg.model_dump(mode="python")``, except that a float array field declared packed
    (``shared.packed``) of at least ``PACK_MIN_VALUES`` values is written as its packed
    map). msgpack walks the
    message itself: lists, numbers and strings are packed as they are held (no copy),
    each nested model becomes the map of its fields (:func:`_plain`); a packed field from
    the array a core made it from (``shared.trusted_rows.Rows``) when it has one; in a
    message without packed fields, Rows are written from their arrays (the bytes of their
    lists)."""
    spec = packed_fields(type(msg))
    if spec:
        fields = msg.__dict__
        for name, sp in spec.items():
            v = fields.get(name)
            if v is not None and len(v) * (sp.columns or 1) >= PACK_MIN_VALUES:
                if fields is msg.__dict__:
                    fields = dict(_plain(msg))      # a copy: the message is not changed
                fields[name] = wire_value(v, sp)
        # shorter arrays: msgpack walks their lists (in a service, caches cold, cheaper
        # than writing them from their arrays: docs/benchmarks.md)
        return msgpack.packb(msg if fields is msg.__dict__ else fields, use_bin_type=True,
                             default=_plain)
    if any(type(v) is Rows for v in msg.__dict__.values()):
        return _encode_with_rows(_plain(msg))
    return msgpack.packb(msg, use_bin_type=True, default=_plain)


def _encode_with_rows(fields: dict) -> bytes:
    """``encode`` of a message's fields with ``Rows`` among them: the map written in
    runs, the fields between Rows packed together (a map's pairs without its header), each
    Rows from its array (``trusted_rows.packed``: the bytes of its list)."""
    pack = _packer().pack
    n = len(fields)
    out: list = [bytes((0x80 | n,)) if n < 16 else b"\xde" + n.to_bytes(2, "big")]
    run: dict = {}
    for k, v in fields.items():
        b = packed(v)
        if b is None:
            run[k] = v
            continue
        if run:
            out.append(_pairs(pack(run)))
            run = {}
        out.append(pack(k))
        out.append(b)
    if run:
        out.append(_pairs(pack(run)))
    return b"".join(out)


def _pairs(packed_map: bytes) -> memoryview:
    """The key-value pairs of a packed map (its header dropped)."""
    head = packed_map[0]
    skip = 1 if head & 0xf0 == 0x80 else 3 if head == 0xde else 5
    return memoryview(packed_map)[skip:]


_local = threading.local()


def _packer() -> msgpack.Packer:
    """This thread's packer (the options of ``encode``)."""
    p = getattr(_local, "packer", None)
    if p is None:
        p = _local.packer = msgpack.Packer(use_bin_type=True, default=_plain, autoreset=True)
    return p


_FIELDS: dict[type, tuple[str, ...]] = {}   # per model class: its field names, in order


def _plain(obj: object) -> object:
    """msgpack's hook for what it cannot pack itself: a model -> the dict of its fields
    (field order, as ``model_dump``), a numpy scalar or array -> its Python value."""
    if isinstance(obj, BaseModel):
        cls = type(obj)
        names = _FIELDS.get(cls)
        if names is None:
            names = _FIELDS[cls] = tuple(cls.model_fields)
        d = obj.__dict__
        if tuple(d) == names:
            return d
        return {k: d[k] for k in names if k in d}
    tolist = getattr(obj, "tolist", None)          # numpy scalars and arrays
    if tolist is not None and type(obj).__module__ == "numpy":
        return tolist()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def decode(topic: Topic, payload: bytes | bytearray | memoryview) -> BaseModel:
    """msgpack bytes -> validated message of ``topic``'s model, or DecodeError."""
    return decode_as(topic.model, payload, topic.name, topic.schema_version)


def decode_as(model: type[M], payload: bytes | bytearray | memoryview, name: str = "",
              schema_version: int | None = None) -> M:
    name = name or model.__name__
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise DecodeError(name, "too_large", f"{len(payload)} bytes")
    try:
        obj = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several types (ExtraData, ValueError, ...)
        raise DecodeError(name, "msgpack", f"{type(exc).__name__}: {exc}") from None
    if not isinstance(obj, dict):
        raise DecodeError(name, "not_a_map", f"top level is {type(obj).__name__}")
    if schema_version is not None and obj.get("v", schema_version) != schema_version:
        raise DecodeError(name, "version", f"v={obj.get('v')!r}, expected {schema_version}")
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        errors = exc.errors()        # a packed map's own error before the list form's
        first = next((e for e in errors if "packed" in e["loc"] and e["type"] != "dict_type"),
                     errors[0])
        loc = ".".join(str(p) for p in first["loc"])
        raise DecodeError(name, "validation", f"{loc}: {first['msg']}") from None
    except (ValueError, TypeError, RecursionError) as exc:
        raise DecodeError(name, "validation", str(exc)) from None
