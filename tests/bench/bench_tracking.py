"""Obstacle tracking: per-scan processing time at 720 beams (360 degrees) with 30 tracks.

The scene: 30 obstacles (15 circles r 0.6-1.5, 15 boxes 1.5-3 x 1-2) at distinct bearings
15-22 from the sensor (range 25), a third of them moving back and forth across the line of
sight at 1-2 length unit/s, 1 % range noise. The scans
are made first (not timed); after a warm-up in which the 30 tracks are confirmed,
``TrackingCore.step`` (points, clusters, fits, assignment, 30 Kalman filters,
classification, the ObstacleList) is timed per scan.

Figures (ms per scan): ``step_ms`` (default settings: kalman classifier, rings published),
``step_no_rings_ms`` (publish_rings off), ``step_rings_classifier_ms`` (classifier rings);
``tracks`` and ``detections`` seen in the timed part.
"""
from __future__ import annotations

import math

import numpy as np

from services.tracking.core import TrackingCore, TrackingParams
from shared.seeding import stream_rng
from tests.tracking.synth import Box, Circle, make_scan

from .stats import summary

BEAMS, OBSTACLES = 720, 30


def scene(seed: int = 0):
    """30 shapes at distinct bearings (12 degrees apart), 15-22 from the sensor."""
    rng = stream_rng(seed, "bench.tracking")
    shapes = []
    ang = np.linspace(0, 2 * math.pi, OBSTACLES, endpoint=False)
    for i, a in enumerate(ang):
        d = rng.uniform(15.0, 22.0)
        x, y = d * math.cos(a), d * math.sin(a)
        v = rng.uniform(1.0, 2.0) if i % 3 == 0 else 0.0
        h = a + math.pi / 2  # movers go across the line of sight, back and forth
        vx, vy = v * math.cos(h), v * math.sin(h)
        if i % 2:
            shapes.append(Circle(x, y, float(rng.uniform(0.6, 1.5)), vx, vy))
        else:
            shapes.append(Box(x, y, float(rng.uniform(1.5, 3.0)), float(rng.uniform(1.0, 2.0)),
                              float(rng.uniform(0, math.pi)), vx, vy))
    return shapes


def shuttle(t: float, period: float = 2.0) -> float:
    """Triangle wave in [0, period / 2]: movers go back and forth, s."""
    u = t % period
    return u if u < period / 2 else period - u


def scans(n: int, seed: int = 0):
    shapes = scene(seed)
    rng = stream_rng(seed, "bench.tracking.noise")
    return [make_scan([s.at(shuttle(0.1 * k)) for s in shapes], stamp=0.1 * k, seq=k,
                      beams=BEAMS, range_min=0.5, range_max=25.0, noise=0.01, rng=rng)
            for k in range(n)]


def time_core(params: TrackingParams, data, warmup: int) -> tuple[np.ndarray, float, float]:
    import time

    core = TrackingCore(params)
    for s in data[:warmup]:
        core.step(s)
    out, ntr, ndet = [], [], []
    for s in data[warmup:]:
        t0 = time.perf_counter_ns()
        res = core.step(s)
        out.append(time.perf_counter_ns() - t0)
        ntr.append(len(res.obstacles.obstacles))
        ndet.append(res.detections.k)
    return np.asarray(out) * 1e-9, float(np.mean(ntr)), float(np.mean(ndet))


def run(quick: bool) -> dict:
    warmup = 20
    n = 100 if quick else 600
    data = scans(warmup + n)
    t_default, ntr, ndet = time_core(TrackingParams(), data, warmup)
    t_plain, _, _ = time_core(TrackingParams(publish_rings=False), data, warmup)
    t_rings, _, _ = time_core(TrackingParams(classifier="rings"), data, warmup)
    return {
        "beams": BEAMS, "obstacles": OBSTACLES, "tracks": ntr, "detections": ndet,
        "step_ms": summary(t_default, "ms"),
        "step_no_rings_ms": summary(t_plain, "ms"),
        "step_rings_classifier_ms": summary(t_rings, "ms"),
    }
