"""Obstacle tracking: per-scan processing time at 720 beams (360 degrees) with 30 tracks.

The scene: 30 obstacles (15 circles r 0.6-1.5, 15 boxes 1.5-3 x 1-2) at distinct bearings
15-22 from the sensor (range 25), a third of them moving back and forth across the line of
sight at 1-2 length unit/s, 1 % range noise. The scans
are made first (not timed); after a warm-up in which the 30 tracks are confirmed,
``TrackingCore.step`` (points, clusters, fits, assignment, 30 Kalman filters,
classification, the ObstacleList) is timed per scan.

Figures (ms per scan): ``step_ms`` (default settings: kalman classifier, rings published),
``step_cpu_ms`` (the same, CPU time of the thread: less sensitive to other processes on a
shared machine), ``step_no_rings_ms`` (publish_rings off), ``step_rings_classifier_ms``
(classifier rings), ``step_cv_ms`` (motion_model cv, the first design's single filter);
``stages_ms``: median per scan of the pieces of ``TrackingCore.step`` called one by one
(segmentation and fits, the free-space test, the tracker, the ring sensor, the static
geometry and messages); ``slow_scans``: what the slow scans are (births, merged
clusters, full garbage collections inside a step); ``tracks`` and
``detections`` seen in the timed part.

With ``GOANAV_BENCH_BASELINE=DIR`` (a checkout of an earlier commit), the same scans go
through both that code and this one, each in a subprocess of its own, in alternating
rounds (``baseline``): CPU ms per step of both (default settings), the ratio old / new,
and how many of the published obstacle lists and ring sensor states (msgpack
bytes) are identical.

    GOANAV_BENCH_BASELINE=/path/to/old/checkout python -m tests.bench --only tracking --quick
"""
from __future__ import annotations

import gc
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.segmentation import (ScanView, cluster_points, detect, neighbour_gaps,
                                            scan_points, split_concave, split_corners)
from services.tracking.static import moving_clusters, static_geometry
from shared.seeding import stream_rng
from tests.tracking.synth import Box, Circle, make_scan

from .stats import summary

BEAMS, OBSTACLES = 720, 30
ROBOT = {"robot_radius": 1.5, "robot_max_speed": 5.0}   # the paper's scale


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


def time_core(params: TrackingParams, data, warmup: int, cpu: bool = False
              ) -> tuple[np.ndarray, float, float]:
    """Seconds per ``TrackingCore.step`` (wall, or the thread's CPU time), mean tracks and
    detections."""
    clock = time.thread_time_ns if cpu else time.perf_counter_ns
    core = TrackingCore(params)
    for s in data[:warmup]:
        core.step(s)
    out, ntr, ndet = [], [], []
    for s in data[warmup:]:
        t0 = clock()
        res = core.step(s)
        out.append(clock() - t0)
        ntr.append(len(res.obstacles.obstacles))
        ndet.append(res.detections.k)
    return np.asarray(out) * 1e-9, float(np.mean(ntr)), float(np.mean(ndet))


def slow_scans(data, warmup: int) -> dict:
    """Which scans are slow (default settings, CPU time of the thread): the median ms per
    step of the scans in which a track was born (a birth relayouts the table), of those
    with a merged cluster, and of the others; how many of the slowest 1 % had a birth; and
    the full (generation 2) garbage collections that ran inside a timed step, and the
    longest, ms (before the heap was frozen at start-up, ``preload.freeze_heap``, each
    took 35-70 ms)."""
    core = TrackingCore(TrackingParams(**ROBOT))
    for s in data[:warmup]:
        core.step(s)
    full: list[float] = []       # ms of each full collection
    start = [0.0]

    def seen(phase: str, info: dict) -> None:
        if info["generation"] == 2:
            if phase == "start":
                start[0] = time.perf_counter()
            else:
                full.append(1e3 * (time.perf_counter() - start[0]))

    gc.callbacks.append(seen)
    rows = []
    try:
        for s in data[warmup:]:
            st = core.tracker.stats
            born, merged, g = st["born"], st["merged"], len(full)
            t0 = time.thread_time_ns()
            core.step(s)
            t = (time.thread_time_ns() - t0) * 1e-6
            rows.append((t, st["born"] > born, st["merged"] > merged, full[g:]))
    finally:
        gc.callbacks.remove(seen)
    t = np.array([r[0] for r in rows])
    birth = np.array([r[1] for r in rows])
    merge = np.array([r[2] for r in rows]) & ~birth
    slow = np.argsort(t)[::-1][:max(1, len(t) // 100)]
    med = lambda m: round(float(np.median(t[m])), 3) if m.any() else math.nan  # noqa: E731
    return {"birth_scans": int(birth.sum()), "birth_ms_p50": med(birth),
            "merge_scans": int(merge.sum()), "merge_ms_p50": med(merge),
            "other_ms_p50": med(~birth & ~merge),
            "slowest_1pct_with_birth": f"{int(birth[slow].sum())} of {slow.size}",
            **_gc_figures("", [{"full_gc": [x for r in rows for x in r[3]]}])}


def time_stages(data, warmup: int) -> dict:
    """Median ms per scan of the pieces of TrackingCore.step (default settings), called as
    the step calls them: the segmentation (points, gaps, clusters, splits, fits), the
    free-space test (the view's dropouts filled, its evidence and the walking legs before
    the tracker, the returns kept after), the tracker, the ring sensor, the static
    geometry and the messages."""
    core = TrackingCore(TrackingParams(**ROBOT))
    p = core.params
    for s in data[:warmup]:
        core.step(s)
    names = ("segmentation", "freespace", "tracker", "rings", "messages")
    acc: dict[str, list[float]] = {k: [] for k in names}
    lam = math.radians(p.seg_lambda_deg)
    for scan in data[warmup:]:
        t0 = time.perf_counter()
        dt = core._accept(scan)
        pts = scan_points(scan)
        gaps = neighbour_gaps(pts, p.seg_gap, lam, p.range_noise, p.range_noise_abs,
                              p.seg_noise_k)
        cl = cluster_points(pts, p.seg_gap, lam, p.range_noise, p.range_noise_abs, p.seg_noise_k,
                            p.min_points, p.seg_max_beam_gap, gaps)
        cl = split_concave(pts, cl, p.range_noise, p.range_noise_abs, p.concave_k, p.min_points)
        cl = split_corners(pts, cl, p.large_extent, p.corner_dev_frac * p.large_extent)
        dets = detect(pts, cl, core.fit)
        t1 = time.perf_counter()
        view = ScanView.of_points(pts, scan)
        fview = core.freespace.seen(view)
        free = core.freespace.evidence(dets, fview)
        src = None
        if core.legs is not None:
            dets, src = core.legs.step(dets, free, core.tracker.tab, dt)
        t2 = time.perf_counter()
        core.tracker.step(dets, scan.stamp, dt, pts.origin, core.robot_vel, view, free)
        t3 = time.perf_counter()
        core.freespace.remember(dets, fview, core.tracker.tab)
        t4 = time.perf_counter()
        polar = core.freespace.polar_of(dets.xy, fview) if fview.origin is dets.origin else None
        rres = core.rings.step(dets, scan.range_max, polar)
        core._apply_rings(rres)
        t5 = time.perf_counter()
        core.last_stamp, core.last_seq = scan.stamp, scan.seq
        tab = core.tracker.tab
        mc = moving_clusters(dets.k, tab["last_detection"], tab["moving"],
                             core.tracker.moving_merged)
        if src is not None:
            mc = mc[src]
        geo = static_geometry(pts, cl, mc, p.seg_gap, lam, p.range_noise, p.range_noise_abs,
                              p.seg_noise_k, gaps=gaps)
        core._obstacle_list(scan, geo)
        t6 = time.perf_counter()
        for name, dt_s in zip(names, (t1 - t0, (t2 - t1) + (t4 - t3), t3 - t2, t5 - t4,
                                      t6 - t5)):
            acc[name].append(1e3 * dt_s)
    return {k: round(float(np.median(v)), 3) for k, v in acc.items()}


ROOT = Path(__file__).resolve().parents[2]

# run by a checkout's own interpreter path: its TrackingCore over the scans in argv[1]
_SAMPLE = """
import gc, hashlib, json, sys, time
import msgpack
from shared.messages import LaserScan
from services.tracking.core import TrackingCore, TrackingParams
scans = [LaserScan.model_validate(d) for d in json.load(open(sys.argv[1]))]
warmup, robot = int(sys.argv[2]), json.loads(sys.argv[3])
gcs = []
core = TrackingCore(TrackingParams(**robot))
cpu, digests, rings, full, gc_t = [], [], [], [], [0.0]
def on_gc(phase, info):
    if info["generation"] == 2:
        if phase == "start":
            gc_t[0] = time.perf_counter()
        else:
            full.append(1e3 * (time.perf_counter() - gc_t[0]))
gc.callbacks.append(on_gc)
digest = lambda m: hashlib.sha1(msgpack.packb(m.model_dump(mode="python"),
                                              use_bin_type=True)).hexdigest()
for k, s in enumerate(scans):
    g = len(full)
    t0 = time.thread_time_ns()
    res = core.step(s)
    t1 = time.thread_time_ns()
    if k >= warmup:
        cpu.append(t1 - t0)
        gcs.extend(full[g:])
    digests.append(digest(res.obstacles))
    rings.append(digest(res.rings) if res.rings is not None else "")
print(json.dumps({"cpu_ns": cpu, "digests": digests, "rings": rings, "full_gc": gcs}))
"""


def _sample(root: Path, path: str, warmup: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", _SAMPLE, path, str(warmup), json.dumps(ROBOT)],
                         cwd=root, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _gc_figures(name: str, runs: list[dict]) -> dict:
    """How many full garbage collections ran inside the timed steps of ``runs``, and the
    longest, ms."""
    ms = [t for r in runs for t in r.get("full_gc", [])]
    pre = f"{name}_" if name else ""
    return {f"{pre}full_gc_in_steps": len(ms),
            f"{pre}full_gc_max_ms": round(max(ms), 3) if ms else 0.0}


def baseline(base: Path, data, warmup: int, rounds: int = 2) -> dict:
    """This code and the checkout ``base`` on the same scans, in alternating subprocess
    rounds: CPU ms per step of both, old / new, identical obstacle lists."""
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "scans.json")
        with open(path, "w") as f:
            json.dump([s.model_dump(mode="json") for s in data], f)
        old, new = [], []
        for _ in range(rounds):
            old.append(_sample(base, path, warmup))
            new.append(_sample(ROOT, path, warmup))
    t_old = np.concatenate([r["cpu_ns"] for r in old]) * 1e-9
    t_new = np.concatenate([r["cpu_ns"] for r in new]) * 1e-9
    same = sum(a == b for a, b in zip(old[0]["digests"], new[0]["digests"]))
    same_rings = sum(a == b for a, b in zip(old[0]["rings"], new[0]["rings"]))
    return {"old_step_cpu_ms": summary(t_old, "ms"), "new_step_cpu_ms": summary(t_new, "ms"),
            "p50_old_over_new": float(np.median(t_old) / np.median(t_new)),
            "old_step_cpu_ms_p999_max": [round(float(np.percentile(t_old, 99.9)) * 1e3, 3),
                                         round(float(t_old.max()) * 1e3, 3)],
            "new_step_cpu_ms_p999_max": [round(float(np.percentile(t_new, 99.9)) * 1e3, 3),
                                         round(float(t_new.max()) * 1e3, 3)],
            **_gc_figures("old", old), **_gc_figures("new", new),
            "obstacle_lists_identical": f"{same} of {len(data)}",
            "ring_states_identical": f"{same_rings} of {len(data)}"}


def run(quick: bool) -> dict:
    warmup = 20
    n = 100 if quick else 600
    data = scans(warmup + n)
    t_default, ntr, ndet = time_core(TrackingParams(**ROBOT), data, warmup)
    t_cpu, _, _ = time_core(TrackingParams(**ROBOT), data, warmup, cpu=True)
    t_plain, _, _ = time_core(TrackingParams(publish_rings=False, **ROBOT), data, warmup)
    t_rings, _, _ = time_core(TrackingParams(classifier="rings", **ROBOT), data, warmup)
    t_cv, _, _ = time_core(TrackingParams(motion_model="cv", **ROBOT), data, warmup)
    return {
        "beams": BEAMS, "obstacles": OBSTACLES, "tracks": ntr, "detections": ndet,
        "step_ms": summary(t_default, "ms"),
        "step_cpu_ms": summary(t_cpu, "ms"),
        "step_no_rings_ms": summary(t_plain, "ms"),
        "step_rings_classifier_ms": summary(t_rings, "ms"),
        "step_cv_ms": summary(t_cv, "ms"),
        "stages_ms": time_stages(data, warmup),
        "slow_scans": slow_scans(data, warmup),
        **({"baseline": baseline(Path(os.environ["GOANAV_BENCH_BASELINE"]), data, warmup)}
           if os.environ.get("GOANAV_BENCH_BASELINE") else {}),
    }
