"""In one process: encode and decode (msgpack + validation) of the path's messages as the
cores build them (the scan with its ranges from an array, ``trusted_rows.floats``; the
obstacle list built trusted with its static rows from arrays, ``trusted_rows.rows``), us.

Imports nothing but ``shared``, so that the same text measures an earlier checkout:
``bench_sense_to_act`` runs it with ``python -c`` in this checkout and in the baseline's,
alternately (``tests.bench.stats.old_new_runs``). Prints one JSON line.

    python tests/bench/codec_costs.py [CALLS]
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from shared import codec, messages as m
from shared.topics import CMD, OBSTACLES, SCAN
from shared.trusted import trusted
from shared.trusted_rows import floats, rows


def scan(beams: int) -> m.LaserScan:
    rng = np.random.default_rng(beams)
    r = rng.uniform(1.0, 25.0, beams)
    r[rng.random(beams) < 0.3] = np.inf
    inc = 2 * math.pi / beams
    return m.LaserScan(stamp=1.0, seq=1, angle_min=-math.pi, angle_max=-math.pi + (beams - 1) * inc,
                       angle_increment=inc, range_min=0.5, range_max=25.0, ranges=floats(r),
                       pose=m.Pose2D(x=1.0, y=2.0))


def obstacles(tracks: int, points: int) -> m.ObstacleList:
    rng = np.random.default_rng(tracks)
    obs = [m.TrackedObstacle(id=i, x=float(x), y=float(y), vx=0.3, vy=-0.1,
                             pos_cov=[0.01, 0.0, 0.0, 0.01], vel_cov=[0.1, 0.0, 0.0, 0.1],
                             radius=0.3, motion="moving", age=5, hits=5)
           for i, (x, y) in enumerate(rng.uniform(0, 20, (tracks, 2)))]
    pts = rng.uniform(0, 20, (points, 2))
    return trusted(m.ObstacleList, {
        "stamp": 1.0, "seq": 10, "sensor_pose": m.Pose2D(x=1.0, y=2.0), "range_max": 25.0,
        "fov": [-math.pi, math.pi], "obstacles": obs, "static_points": rows(pts),
        "static_sigma": 0.02, "static_segments": rows(np.hstack([pts[:-1], pts[1:]]))})


def p50_us(fn, n: int) -> float:
    for _ in range(10):
        fn()
    t = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        t[i] = time.perf_counter_ns() - t0
    return float(np.median(t)) * 1e-3


def costs(n: int) -> dict:
    samples = {"scan, 360 beams": (SCAN, scan(360)), "scan, 720 beams": (SCAN, scan(720)),
               "obstacle list, 3 tracks, 60 static points": (OBSTACLES, obstacles(3, 60)),
               "obstacle list, 30 tracks, 300 static points": (OBSTACLES, obstacles(30, 300)),
               "command": (CMD, m.VelocityCommand(stamp=1.0, seq=1, vx=1.0, vy=0.5, planner="goa"))}
    out = {}
    for name, (topic, msg) in samples.items():
        payload = codec.encode(msg)
        assert codec.decode(topic, payload) == msg
        out[name] = {"bytes": len(payload),
                     "encode_us": p50_us(lambda: codec.encode(msg), n),
                     "decode_us": p50_us(lambda: codec.decode(topic, payload), n)}
    return out


if __name__ == "__main__":
    print(json.dumps(costs(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)))
