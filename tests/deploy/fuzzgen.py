"""Payloads for fuzzing the decoders, shared by ``tests/deploy/test_fuzz.py`` (hypothesis
strategies build on the helpers here) and ``tests/bench/bench_fuzz.py`` (numpy streams).

Kinds of payload:

* ``garbage``: random bytes;
* ``wrong_shape``: valid msgpack of random maps, lists and scalars;
* ``mutated``: a valid message of the topic with one part replaced (wrong type, NaN, inf,
  a huge array, a huge or negative number, a long string), removed, or the version changed;
* ``valid``: a valid message of the topic with a chosen ``seq`` and ``stamp`` (the
  sequence may go backwards or repeat: out-of-order stamps, duplicate seqs).
"""
from __future__ import annotations

import copy
import math
from typing import Any

import msgpack
import numpy as np

from shared import messages as m

HUGE_SIZES = (1_000, 10_000, 100_000)
SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, -0.0, 1e308, -1e308, 5e-324)
SPECIAL_INTS = (-1, -(2**63), 2**63 - 1, 2**64 - 1, 0)


def samples() -> dict[str, dict[str, Any]]:
    """Topic name -> ``model_dump()`` of a valid message (the contract test's samples)."""
    from tests.test_contract import sample_messages

    return {name: msg.model_dump(mode="python") for name, msg in sample_messages().items()}


def health_sample() -> dict[str, Any]:
    """A valid Health reply as a map (the health queryable's payload)."""
    return m.Health(service="planner", robot="r1", pid=123, host="h", uptime_s=1.0,
                    wall_time_s=1.7e9, loop_age_s=0.01, messages_in=3, messages_out=2,
                    malformed={"msgpack": 1},
                    topics={"goanav/r1/odom": m.TopicHealth(received=3, handled=2,
                                                            malformed={"msgpack": 1})},
                    extra={"swarm": 40}).model_dump(mode="python")


def pack(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) to a value inside ``obj``, root excluded."""
    out: list[tuple] = []
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list):
        items = enumerate(obj[:8])  # a few elements of long lists are enough
    else:
        return out
    for k, v in items:
        out.append((*prefix, k))
        out.extend(paths(v, (*prefix, k)))
    return out


def set_path(obj: Any, path: tuple, value: Any) -> Any:
    """A deep copy of ``obj`` with the value at ``path`` replaced by ``value``."""
    new = copy.deepcopy(obj)
    node = new
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return new


def del_path(obj: Any, path: tuple) -> Any:
    """A deep copy of ``obj`` without the value at ``path``."""
    new = copy.deepcopy(obj)
    node = new
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]
    return new


def with_seq(obj: dict[str, Any], seq: int, stamp: float) -> dict[str, Any]:
    return {**obj, "seq": seq, "stamp": stamp}


class SeqGuard:
    """The consumer rule of docs/architecture.md, as a handler would apply it: a message
    whose ``seq`` is not newer than the last accepted one is refused (``duplicate_seq``
    or ``out_of_order_seq``). A message not tied to a step (``seq == -1``) is ordered by
    its ``stamp`` instead: one older than the last such message is refused
    (``stamp_backwards``)."""

    def __init__(self) -> None:
        self.last_seq: int | None = None
        self.last_stamp: float | None = None

    def check(self, msg: Any) -> str | None:
        """The reason to refuse ``msg``, or None (and then ``msg`` is the newest)."""
        seq, stamp = getattr(msg, "seq", -1), getattr(msg, "stamp", 0.0)
        if seq >= 0:
            if self.last_seq is not None and seq == self.last_seq:
                return "duplicate_seq"
            if self.last_seq is not None and seq < self.last_seq:
                return "out_of_order_seq"
            self.last_seq = seq
            return None
        if self.last_stamp is not None and stamp < self.last_stamp:
            return "stamp_backwards"
        self.last_stamp = stamp
        return None


# ------------------------------------------------------------------ numpy streams (bench)
def random_scalar(rng: np.random.Generator) -> Any:
    k = int(rng.integers(0, 8))
    if k == 0:
        return None
    if k == 1:
        return bool(rng.integers(0, 2))
    if k == 2:
        return int(rng.integers(-(2**62), 2**62))
    if k == 3:
        return SPECIAL_INTS[int(rng.integers(0, len(SPECIAL_INTS)))]
    if k == 4:
        return float(rng.normal() * 10 ** rng.integers(0, 10))
    if k == 5:
        return SPECIAL_FLOATS[int(rng.integers(0, len(SPECIAL_FLOATS)))]
    if k == 6:
        return "".join(chr(int(c)) for c in rng.integers(32, 0x2FF, int(rng.integers(0, 12))))
    return rng.bytes(int(rng.integers(0, 12)))


def random_value(rng: np.random.Generator, depth: int = 0) -> Any:
    """A random msgpack-able value: scalars, lists and maps up to depth 3."""
    k = int(rng.integers(0, 10 if depth < 3 else 6))
    if k < 6:
        return random_scalar(rng)
    n = int(rng.integers(0, 5))
    if k < 8:
        return [random_value(rng, depth + 1) for _ in range(n)]
    keys = ["stamp", "seq", "v", "x", "ranges", "pose", "obstacles", "kind", "data"]
    return {(keys[int(rng.integers(0, len(keys)))] if rng.random() < 0.5
             else str(rng.integers(0, 100))): random_value(rng, depth + 1) for _ in range(n)}


def huge_array(rng: np.random.Generator, n: int | None = None) -> list[Any]:
    n = n or HUGE_SIZES[int(rng.integers(0, len(HUGE_SIZES)))]
    k = int(rng.integers(0, 3))
    if k == 0:
        return rng.uniform(0.0, 30.0, n).tolist()
    if k == 1:
        return [math.nan] * n
    return [[0.0, 1.0]] * n


def mutate(rng: np.random.Generator, sample: dict[str, Any], huge_p: float = 0.002) -> Any:
    """``sample`` with one random part replaced, removed, or its version changed."""
    ps = paths(sample)
    what = rng.random()
    if what < huge_p:
        list_paths = [p for p in ps if isinstance(_get(sample, p), list)] or [("ranges",)]
        p = list_paths[int(rng.integers(0, len(list_paths)))]
        return _safe_set(sample, p, huge_array(rng))
    if what < 0.05:
        return {**sample, "v": int(rng.integers(-3, 5))}
    p = ps[int(rng.integers(0, len(ps)))]
    if what < 0.2:
        return del_path(sample, p)
    if what < 0.4:
        return set_path(sample, p, SPECIAL_FLOATS[int(rng.integers(0, len(SPECIAL_FLOATS)))])
    return set_path(sample, p, random_value(rng))


def _get(obj: Any, path: tuple) -> Any:
    for k in path:
        obj = obj[k]
    return obj


def _safe_set(obj: Any, path: tuple, value: Any) -> Any:
    try:
        return set_path(obj, path, value)
    except (KeyError, IndexError, TypeError):
        return {**obj, "ranges": value}


KINDS = ("garbage", "wrong_shape", "mutated", "valid")
KIND_P = (0.2, 0.2, 0.4, 0.2)


def random_payload(rng: np.random.Generator, sample: dict[str, Any], kind: str, seq: int,
                   huge_p: float = 0.002) -> bytes:
    """One payload of ``kind`` for the topic whose valid message is ``sample``."""
    if kind == "garbage":
        return rng.bytes(int(rng.integers(0, 64)))
    if kind == "wrong_shape":
        return pack(random_value(rng))
    if kind == "mutated":
        return pack(mutate(rng, sample, huge_p))
    # valid, with a seq that mostly grows, sometimes repeats or goes back
    jitter = int(rng.choice([0, 0, 0, 0, -1, -3]))
    s = max(0, seq + jitter)
    return pack(with_seq(sample, s, float(s) * 0.1))
