"""Simulated laser: 360 beams against 50 obstacles (25 circles, 25 rotated boxes).

Figures, per scan, microseconds: ``cast_rays_us`` (the exact ray casting alone, in a
100 x 100 area with range 25: shapes beyond the range are culled), ``cast_rays_dense_us``
(all 50 obstacles within range: the worst case), ``scan_us`` (a whole SensingCore.scan:
shapes from the truth, casting, noise, dropout, the LaserScan model), ``encode_us``
(msgpack of that scan); and ``scan_bytes``.
"""
from __future__ import annotations

import math

import numpy as np

from services.sensing.core import SensingCore, cast_rays, truth_shapes
from shared import codec, messages as m
from shared.scenario import SensorSpec
from shared.seeding import stream_rng

from .stats import summary, time_calls

BEAMS, OBSTACLES = 360, 50


def scene(seed: int = 0, spread: float = 50.0) -> m.WorldTruth:
    """The robot at (50, 50), 50 obstacles (half circles, half boxes) of size 1..5 within
    ``spread`` of it in x and y (50: the whole 100 x 100 area, many beyond range 25)."""
    rng = stream_rng(seed, "bench.raycast")
    obs = []
    for i in range(OBSTACLES):
        x, y = rng.uniform(50 - spread, 50 + spread, 2)
        if math.hypot(x - 50, y - 50) < 6:
            x += 6 if x >= 50 else -6
        if i % 2:
            obs.append(m.ObstacleTruth(id=i, shape="circle", x=float(x), y=float(y),
                                       radius=float(rng.uniform(0.5, 2.5))))
        else:
            w, h = rng.uniform(1, 5, 2)
            obs.append(m.ObstacleTruth(id=i, shape="rect", x=float(x), y=float(y), width=float(w),
                                       height=float(h), theta=float(rng.uniform(-math.pi, math.pi))))
    return m.WorldTruth(stamp=0.0, seq=0, bounds=m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100),
                        robot=m.RobotTruth(x=50.0, y=50.0, radius=1.0),
                        target=m.TargetTruth(x=90, y=90, tolerance=1.0), obstacles=obs)


def run(quick: bool) -> dict:
    n = 300 if quick else 3000
    truth = scene()
    spec = SensorSpec(beams=BEAMS, fov_deg=360.0, range_min=0.5, range_max=25.0,
                      noise_std=0.01, noise_std_abs=0.02, dropout=0.02)
    core = SensingCore(spec, seed=0)
    circles, boxes = truth_shapes(truth)
    angles = core.layout.angles()
    origin = np.array([truth.robot.x, truth.robot.y])

    cast = time_calls(lambda: cast_rays(origin, angles, circles, boxes, spec.range_max), n, 20)
    dc, db = truth_shapes(scene(spread=17.0))
    dense = time_calls(lambda: cast_rays(origin, angles, dc, db, spec.range_max), n, 20)

    seq = iter(range(1, 10**9))

    def one_scan():
        # a fresh seq each call, so that no call is skipped as a duplicate
        return core.scan(truth.model_copy(update={"seq": next(seq)}))

    scan = time_calls(one_scan, n, 20)
    msg = one_scan()
    enc = time_calls(lambda: codec.encode(msg), n, 20)
    hits = int(np.isfinite(cast_rays(origin, angles, circles, boxes, spec.range_max)).sum())
    return {
        "beams": BEAMS, "obstacles": OBSTACLES, "beams_hitting": hits,
        "cast_rays_us": summary(cast, "us"),
        "cast_rays_dense_us": summary(dense, "us"),
        "scan_us": summary(scan, "us"),
        "encode_us": summary(enc, "us"),
        "scan_bytes": len(codec.encode(msg)),
    }
