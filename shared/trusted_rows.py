"""Lists of floats that keep the array they were made from, so that the codec packs them
straight from it and a core in the same process reads the array back without a copy: a
message's ``[[x, y], ...]`` or ``[r, ...]`` field built by a core from a float64 array
is a :class:`Rows` (a real ``list`` of the same floats, equal to any list of the same
values); :func:`shared.codec.encode` writes its msgpack bytes from the array in a few
numpy operations instead of walking the lists (the same bytes: msgpack arrays of float
64, big endian, as msgpack packs Python floats), and :func:`array_of` gives the array
(for a list that is not a Rows, ``np.asarray(value, float)``: the same values).

    from shared.trusted_rows import rows, floats, array_of
    fields["static_points"] = rows(points)          # points: (N, 2) float64
    fields["ranges"] = floats(ranges)               # ranges: (N,) float64
    r = array_of(scan.ranges)                       # (N,) float64, read only by contract

A Rows is meant to be read (messages are not edited: ``model_copy(update=...)`` gives
another list, packed as any list); one changed in place (an item set or deleted, append,
sort, ...) lets its array go and is packed and read as the list it is then. The array
must not change after ``rows``, nor a row's own items (plain lists).
"""
from __future__ import annotations

import numpy as np

_MAX_COLUMNS = 15   # a row is a msgpack fixarray (at most 15 items)


class Rows(list):
    """A list of floats (N,) or of float rows (N, C) and the float64 array it was made
    from. Changing the list itself (an item set or deleted, append, sort, ...) lets the
    array go, so the codec packs the list as it is then (a row's own items are plain
    lists: not to be edited)."""

    __slots__ = ("array",)


def _letting_go(name: str):
    method = getattr(list, name)

    def changed(self, *args, **kwargs):
        self.array = _GONE                                  # the list is the truth now
        return method(self, *args, **kwargs)

    changed.__name__ = name
    return changed


_GONE = np.zeros((0, 0), np.int8)   # no float64 of any length: never packed, never read back
for _name in ("__setitem__", "__delitem__", "__iadd__", "__imul__", "append", "extend",
              "insert", "pop", "remove", "reverse", "sort", "clear"):
    setattr(Rows, _name, _letting_go(_name))


def rows(a: np.ndarray) -> Rows:
    """``a.tolist()`` as a :class:`Rows` keeping ``a`` ((N, C) float 64, C <= 15; other
    arrays are packed as their lists)."""
    out = Rows(a.tolist())
    out.array = a
    return out


def floats(a: np.ndarray) -> Rows:
    """``a.tolist()`` as a :class:`Rows` keeping ``a`` ((N,) float 64)."""
    out = Rows(a.tolist())
    out.array = a
    return out


def kept_array(value: object) -> np.ndarray | None:
    """A :class:`Rows`' own array when it still holds its values (native float64,
    C-contiguous, its length), else None. Not to be written to."""
    if type(value) is Rows:
        a = value.array
        if a.dtype == np.float64 and a.flags.c_contiguous and a.shape[0] == len(value):
            return a
    return None


def array_of(value: object) -> np.ndarray:
    """The float64 array of a list of floats or of float rows: a :class:`Rows`' own
    ((N,) or (N, C), C-contiguous, native float64, its length), else ``np.asarray(value,
    dtype=float)`` (an empty list: shape (0,)). Not to be written to (it may be the
    message's)."""
    a = kept_array(value)
    return a if a is not None else np.asarray(value, dtype=float)


def array_header(n: int) -> bytes:
    """msgpack's header of an array of ``n`` items."""
    if n < 16:
        return bytes((0x90 | n,))
    if n < 1 << 16:
        return b"\xdc" + n.to_bytes(2, "big")
    return b"\xdd" + n.to_bytes(4, "big")


def packed(value: object) -> bytes | None:
    """The msgpack bytes of ``value`` when it is a :class:`Rows` of its array's length
    (``msgpack.packb(value)``, written from the array), else None."""
    if type(value) is not Rows:
        return None
    a = value.array
    if a.dtype.kind != "f" or a.itemsize != 8 or len(value) != a.shape[0]:
        return None                                        # (float 64 of either byte order)
    n = a.shape[0]
    if a.ndim == 1:
        out = np.empty(n, _layout(0))
        out["t"] = 0xcb                                    # each value: a float 64
        out["v"] = a
        return array_header(n) + out.tobytes()
    if a.ndim != 2 or a.shape[1] > _MAX_COLUMNS:
        return None
    c = a.shape[1]
    out = np.empty(n, _layout(c))
    out["h"] = 0x90 | c                                    # each row: a fixarray of c
    out["c"]["t"] = 0xcb
    out["c"]["v"] = a
    return array_header(n) + out.tobytes()


_LAYOUTS: dict[int, np.dtype] = {}


def _layout(c: int) -> np.dtype:
    """The packed bytes of one item as a numpy record: a float 64 (tag 0xcb, big-endian
    value) for ``c`` = 0, else a row of ``c`` of them after its fixarray header."""
    got = _LAYOUTS.get(c)
    if got is None:
        cell = np.dtype([("t", "u1"), ("v", ">f8")])           # 9 bytes, no padding
        got = _LAYOUTS[c] = cell if c == 0 else np.dtype([("h", "u1"), ("c", cell, (c,))])
    return got
