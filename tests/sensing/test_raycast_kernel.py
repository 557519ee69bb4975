"""The compiled box and circle casting (services/sensing/raycast_kernel.py) against their
numpy forms, ``ray_box_distances(...).min(axis=0)`` and ``ray_circle_distances(...)
.min(axis=0)``, bit for bit: random boxes in cm and m, axis-aligned and rotated, beams
parallel to faces and along them, the origin inside, on a face and at a corner; random
circles around the origin, containing it, touched by a beam; whole scans of the paper's
scenarios."""
from __future__ import annotations

import numpy as np
import pytest

from services.sensing import raycast_kernel
from services.sensing.core import (SensingCore, _circles_compiled, cast_unit_rays,
                                   nearest_box_hits, nearest_circle_hits, ray_box_distances,
                                   ray_circle_distances, truth_shapes)
from services.world.core import WorldCore
from shared.scenario import load_scenario

from ..conftest import SCENARIOS
from . import raycast_reference as reference


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape and values (NaN where NaN, the same sign of zero)."""
    ok = ~np.isnan(a)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a[ok]), np.signbit(b[ok]))


def dirs(n: int) -> np.ndarray:
    a = np.linspace(-np.pi, np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_compiled_box_hits_are_the_numpy_ones(scale):
    rng = np.random.default_rng(8)
    D = dirs(360)
    for trial in range(80):
        K = int(rng.integers(1, 15))
        c = rng.uniform(-10, 10, (K, 2)) * scale
        h = rng.uniform(0.1, 3, (K, 2)) * scale
        th = rng.choice([0.0, np.pi / 2, np.pi / 4, -np.pi], K) if trial % 2 else rng.uniform(-np.pi, np.pi, K)
        o = rng.uniform(-10, 10, 2) * scale
        if trial % 5 == 0:
            o = c[0].copy()                                          # inside box 0
        if trial % 7 == 0:
            th[0], o = 0.0, c[0] + np.array([h[0, 0], 0.0])          # on a face: rays along it
        if trial % 11 == 0:
            th[0], o = 0.0, c[0] + h[0]                              # at a corner
        ref = ray_box_distances(o, D, c, h, th).min(axis=0)
        assert same(nearest_box_hits(o, D, c, h, th), ref), trial


def test_compiled_circle_hits_are_the_numpy_ones():
    assert _circles_compiled()                     # this machine's BLAS: the kernel's bits
    rng = np.random.default_rng(21)
    for trial in range(150):
        o, D, c, r = raycast_kernel.scene(rng, int(rng.integers(1, 50)),
                                          int(rng.choice([1, 2, 5, 360, 720])),
                                          (1.0, 100.0, 0.01)[trial % 3])
        if trial % 4 == 0:
            r[0] = float(np.hypot(*(c[0] - o)))        # the origin on circle 0
        if trial % 6 == 0:                             # a beam tangent to circle 1 (if any)
            c[-1] = o + 5.0 * D[0] + r[-1] * np.array([-D[0, 1], D[0, 0]])
        ref = ray_circle_distances(o, D, c, r).min(axis=0)
        assert same(nearest_circle_hits(o, D, c, r), ref), trial


@pytest.mark.parametrize("name", ["static30", "mixed20-15", "comparison"])
def test_whole_casts_of_a_scenario_are_the_numpy_ones(name):
    world = WorldCore(load_scenario(SCENARIOS / f"{name}.yaml"), seed=4)
    sensing = SensingCore(world.scenario.sensor, seed=4)
    for _ in range(20):
        truth = world.truth()
        (cc, cr), (bc, bh, bt) = truth_shapes(truth)
        o = np.array([truth.robot.x, truth.robot.y])
        got = cast_unit_rays(o, sensing._dirs, (cc, cr), (bc, bh, bt), sensing.spec.range_max)
        ref = reference.cast_unit_rays(o, sensing._dirs, (cc, cr), (bc, bh, bt), sensing.spec.range_max)
        assert same(got, ref) and np.isfinite(got).any()
        world.step(world.max_speed, 0.3 * world.max_speed)
