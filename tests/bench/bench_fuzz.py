"""Fuzz at volume: 100 000 payloads per topic (5 000 with ``quick``) through a MemoryHub
bus into a handler that applies the seq rule, for every topic of the registry.

Payloads (``tests/deploy/fuzzgen.py``, drawn from ``stream_rng(0, "bench.fuzz", i)``):
20 % garbage bytes, 20 % msgpack of wrong shapes, 40 % mutated valid messages (0.05 % of
them with a 1 000 to 100 000 element array), 20 % valid messages whose seq sometimes repeats
or goes back.

Figures per topic: ``bus_rate_hz`` (messages/s: publish + decode + handle, generation excluded),
``decode_us`` (codec.decode alone per payload: p50, p99, mean), ``decode_max_ms`` (the
slowest payload), the decoder's rejections by reason (``malformed``), the handler's
(``rejected``), ``handled`` and ``max_accepted_seq`` (a mutated but schema-valid message
with a huge seq, up to 2**64-1, makes every later one "not newer" for a seq-ordered
consumer: most valid messages then end as ``out_of_order_seq``); ``worst_decode_ms``: one payload per topic with an array
of 100 000 nil elements (the pydantic error list is the cost), and the total rate ``total_bus_rate_hz``, messages/s.
"""
from __future__ import annotations

import collections
import time
from typing import Any

import numpy as np

from shared import codec
from shared.bus import MemoryHub, Rejected
from shared.seeding import stream_rng
from shared.topics import TOPICS
from tests.deploy.fuzzgen import KIND_P, KINDS, SeqGuard, pack, paths, random_payload, samples, set_path

from .stats import summary

CHUNK = 5_000
HUGE_P = 0.0005


def _payloads(rng: np.random.Generator, sample: dict[str, Any], n: int, seq0: int) -> list[bytes]:
    kinds = rng.choice(len(KINDS), size=n, p=KIND_P)
    return [random_payload(rng, sample, KINDS[k], seq0 + i, HUGE_P) for i, k in enumerate(kinds)]


def _worst_case(name: str, sample: dict[str, Any]) -> float:
    """ms to refuse the sample with its first array field set to 100 000 nils."""
    lists = [p for p in paths(sample) if isinstance(_get(sample, p), list)]
    if not lists:
        return float("nan")
    payload = pack(set_path(sample, lists[0], [None] * 100_000))
    t0 = time.perf_counter()
    try:
        codec.decode(TOPICS[name], payload)
    except codec.DecodeError:
        pass
    return (time.perf_counter() - t0) * 1e3


def _get(obj: Any, path: tuple) -> Any:
    for k in path:
        obj = obj[k]
    return obj


def run_topic(i: int, name: str, sample: dict[str, Any], n: int) -> dict[str, Any]:
    topic = TOPICS[name]
    rng = stream_rng(0, "bench.fuzz", i)
    hub = MemoryHub()
    tx, rx = hub.bus(name="fuzzer"), hub.bus(name="consumer")
    guard = SeqGuard()

    def handler(msg: Any) -> None:
        reason = guard.check(msg)
        if reason is not None:
            raise Rejected(reason)

    sub = rx.subscribe(topic, handler, depth=CHUNK + 1)
    pub = tx.publisher(topic)
    bus_s = 0.0
    decode_s: list[float] = []
    done = 0
    while done < n:
        batch = _payloads(rng, sample, min(CHUNK, n - done), done)
        t0 = time.perf_counter()
        for p in batch:
            pub.put_bytes(p)
        rx.drain()
        bus_s += time.perf_counter() - t0
        clock = time.perf_counter_ns
        for p in batch:  # the decoder alone, per payload
            t1 = clock()
            try:
                codec.decode(topic, p)
            except codec.DecodeError:
                pass
            decode_s.append((clock() - t1) * 1e-9)
        done += len(batch)
    st = rx.stats.topics[sub.key]
    return {"bus_rate_hz": n / bus_s, "decode_us": summary(decode_s, "us"),
            "decode_max_ms": max(decode_s) * 1e3,
            "malformed": dict(collections.Counter(st.malformed).most_common()),
            "rejected": dict(collections.Counter(st.rejected).most_common()),
            "handled": st.handled, "handler_errors": st.handler_errors,
            "stale_dropped": st.stale_dropped, "max_accepted_seq": guard.last_seq,
            "_bus_s": bus_s}


def run(quick: bool = False) -> dict[str, Any]:
    n = 5_000 if quick else 100_000
    out: dict[str, Any] = {"messages_per_topic": n, "topics": {}, "worst_decode_ms": {}}
    total_s = 0.0
    for i, (name, sample) in enumerate(sorted(samples().items())):
        figs = run_topic(i, name, sample, n)
        total_s += figs.pop("_bus_s")
        out["topics"][name] = figs
        out["worst_decode_ms"][name] = _worst_case(name, sample)
    out["total_bus_rate_hz"] = n * len(out["topics"]) / total_s
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2, default=str))
