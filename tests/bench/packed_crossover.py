"""Where the packed form pays (shared/packed.py ``PACK_MIN_VALUES``): decode (msgpack +
validation) of a scan's ranges and of an obstacle list's static points, as lists and as
packed arrays, with the caches cold as in a service (a 32 MB array summed before each
call, as a core's work evicts the codec's code and data), p50 us; and the encoding of
the shorter arrays: msgpack walking their lists (``codec.encode``) against writing them
from their arrays (``trusted_rows.packed``, the same bytes).

    python -m tests.bench.packed_crossover
"""
from __future__ import annotations

import math
import time

import msgpack
import numpy as np

from shared import codec
from shared.packed import to_wire
from shared.topics import OBSTACLES, SCAN

_BIG = np.random.default_rng(0).random(4_000_000)


def cold_us(fn, n: int = 200) -> float:
    t = np.empty(n)
    for i in range(n):
        _BIG.sum()
        t0 = time.perf_counter_ns()
        fn()
        t[i] = time.perf_counter_ns() - t0
    return round(float(np.median(t)) * 1e-3, 1)


def scan_payload(n: int, packed: bool) -> bytes:
    r = np.random.default_rng(n).uniform(1.0, 25.0, n)
    inc = 2 * math.pi / n
    d = {"stamp": 1.0, "seq": 1, "angle_min": -math.pi, "angle_max": -math.pi + (n - 1) * inc,
         "angle_increment": inc, "range_min": 0.5, "range_max": 25.0,
         "ranges": to_wire(r) if packed else r.tolist(), "pose": {"x": 1.0, "y": 2.0}}
    return msgpack.packb(d, use_bin_type=True)


def points_payload(n: int, packed: bool) -> bytes:
    p = np.random.default_rng(n).uniform(0.0, 20.0, (n, 2))
    return msgpack.packb({"stamp": 1.0, "seq": 1, "static_points": to_wire(p) if packed
                          else p.tolist()}, use_bin_type=True)


def run() -> dict:
    from shared import codec as c
    from tests.bench.codec_costs import obstacles, scan

    out = {}
    for name, msg in (("encode: scan 360", scan(360)), ("encode: obstacles 3/60", obstacles(3, 60))):
        out[name] = {"list_us": cold_us(lambda: c.encode(msg)),
                     "packed_us": cold_us(lambda: c._encode_with_rows(c._plain(msg)))}
    for what, topic, make, sizes in (("ranges", SCAN, scan_payload, (360, 720, 1440, 2880)),
                                     ("static points", OBSTACLES, points_payload, (60, 300, 600, 1200))):
        for n in sizes:
            a, b = make(n, False), make(n, True)
            out[f"{what} {n}"] = {"list_us": cold_us(lambda: codec.decode(topic, a)),
                                  "packed_us": cold_us(lambda: codec.decode(topic, b))}
    return out


if __name__ == "__main__":
    for name, r in run().items():
        print(f"{name:24s} list {r['list_us']:7.1f} us  packed / from the array "
              f"{r['packed_us']:7.1f} us")
