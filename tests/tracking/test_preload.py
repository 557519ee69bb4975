"""The tracker loads its compiled kernels when its first core is made (preload.py), with
every argument type its scans use: stepping other scenes afterwards (cm and m, boxes and
circles, one track, none, a moving laser, a 270-degree laser) adds no signature to any
kernel, so no real scan pays for loading or compiling one."""
from __future__ import annotations

import importlib
import math
import pkgutil

import numpy as np
import pytest

import services.tracking as tracking
from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.preload import ray_circle_ranges, synthetic_scans
from shared.seeding import stream_rng

from .synth import Box, Circle, make_scan


def signatures() -> dict[str, int]:
    """Signatures per compiled function of the tracker's kernel modules and shared.npsum."""
    names = [f"services.tracking.{m.name}" for m in pkgutil.iter_modules(tracking.__path__)
             if m.name.endswith("_kernel")] + ["shared.npsum"]
    out = {}
    for name in names:
        mod = importlib.import_module(name)
        for attr, f in vars(mod).items():
            if hasattr(f, "signatures") and hasattr(f, "py_func"):
                out[f"{name}.{attr}"] = len(f.signatures)
    return out


def scenes(unit_scale: float, fov_deg: float, beams: int):
    """(name, scans): a laser driving past boxes and circles, one mover alone, nothing."""
    s = unit_scale
    rng = stream_rng(3, "test.preload")
    shapes = [Box(4 * s, 1 * s, 1.2 * s, 0.6 * s, 0.4), Circle(3 * s, -1.5 * s, 0.3 * s, vy=0.8 * s),
              Box(-3 * s, 2 * s, 0.5 * s, 0.5 * s, vx=0.5 * s), Circle(-2 * s, -2 * s, 0.2 * s),
              Circle(-2 * s, -1.6 * s, 0.2 * s, vx=0.1 * s)]
    drive = [make_scan([sh.at(k * 0.1) for sh in shapes], pose=(0.05 * s * k, 0.0, 0.02 * k),
                       stamp=k * 0.1, seq=k, beams=beams, fov_deg=fov_deg, range_min=0.01 * s,
                       range_max=10 * s, noise=0.01, rng=rng) for k in range(30)]
    alone = [make_scan([Circle(2 * s, -1 * s + 0.1 * s * k, 0.2 * s)], stamp=k * 0.1, seq=k,
                       beams=beams, fov_deg=fov_deg, range_min=0.01 * s, range_max=10 * s)
             for k in range(20)]
    empty = [make_scan([], stamp=k * 0.1, seq=k, beams=beams, fov_deg=fov_deg,
                       range_min=0.01 * s, range_max=10 * s) for k in range(3)]
    return [("drive", drive), ("alone", alone), ("empty", empty)]


@pytest.mark.parametrize("unit,scale", [("m", 1.0), ("cm", 100.0)])
def test_no_scan_loads_a_kernel_after_the_first_core(unit, scale):
    TrackingCore()                          # the first core of the process warms the kernels
    before = signatures()
    assert sum(before.values()) > 20        # the kernels are loaded, not merely importable
    for fov, beams in ((360.0, 360), (270.0, 541)):
        for name, scans in scenes(scale, fov, beams):
            core = TrackingCore()
            for scan in scans:
                core.step(scan.model_copy(update={"unit": unit}))
            after = signatures()
            new = {k: (before.get(k, 0), v) for k, v in after.items() if v != before.get(k, 0)}
            assert not new, f"{unit} {fov} deg {name}: kernels given new types {new}"
    # the bench's crowd (30 obstacles; several tracks born in one scan with free space)
    from tests.bench.bench_tracking import ROBOT, scans as bench_scans
    core = TrackingCore(TrackingParams(**ROBOT))
    for scan in bench_scans(40):
        core.step(scan)
    after = signatures()
    new = {k: (before.get(k, 0), v) for k, v in after.items() if v != before.get(k, 0)}
    assert not new, f"{unit} bench: kernels given new types {new}"


def test_the_synthetic_scene_is_seen_as_drawn():
    # a beam straight at a circle of radius 1 at distance 5 returns 4; one past it, +inf
    r = ray_circle_ranges(np.zeros(2), np.array([0.0, math.pi / 2]), np.array([[5.0, 0.0]]),
                          np.array([1.0]), 10.0)
    assert r[0] == pytest.approx(4.0) and np.isinf(r[1])
    m, cm = synthetic_scans("m", 2), synthetic_scans("cm", 2)
    assert [s.unit for s in m + cm] == ["m", "m", "cm", "cm"]
    a, b = np.array(m[1].ranges), np.array(cm[1].ranges)
    assert np.isfinite(a).sum() > 30
    np.testing.assert_allclose(b[np.isfinite(b)], 100.0 * a[np.isfinite(a)], rtol=1e-12)


def test_the_heap_is_frozen_after_the_kernels_are_loaded():
    """After the first core, the objects of the loaded modules are out of the cyclic
    collector's reach (a full collection traversed them all: 35-70 ms inside a step), and
    objects made later are still collected."""
    import gc
    import weakref

    TrackingCore()
    assert gc.get_freeze_count() > 10_000

    class Cycle:
        pass

    a = Cycle()
    a.self = a
    ref = weakref.ref(a)
    del a
    gc.collect()
    assert ref() is None
