"""The compiled scan view (services/planner/view_kernels.py) against obstacles.ScanView, bit
for bit: random scans (m and cm sizes, narrow and all-round fields of view, tracks hiding
what is behind them, the sensor inside a track), the test of points seen through, and the
route's seen cells against the numpy way (Route.observe)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner import view_kernels as vk
from services.planner.obstacles import ScanView
from services.planner.route import Route, RouteConfig
from shared.messages import Bounds


def _scene(rng, scale):
    s = rng.uniform(-1, 1, 2) * scale
    n = int(rng.integers(0, 400))
    ang = rng.uniform(-math.pi, math.pi, n)
    r = rng.uniform(0.1, 8.0, n) * scale
    E = s[None] + r[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    m = int(rng.integers(0, 12))
    D = np.column_stack([s[None] + rng.uniform(-5, 5, (m, 2)) * scale,
                         rng.uniform(0.05, 1.5, m) * scale])
    if m and rng.random() < 0.2:
        D[0, :2] = s                                          # the sensor inside a track
    return s, float(rng.uniform(-4, 4)), E, D


@pytest.mark.parametrize("seed", range(5))
def test_view_is_scan_view(seed):
    rng = np.random.default_rng(seed)
    for _ in range(30):
        scale = float(rng.choice([1.0, 100.0]))
        s, th, E, D = _scene(rng, scale)
        bin_w = float(rng.uniform(0.005, 0.1))
        half_fov = float(rng.choice([math.pi, 0.75 * math.pi, rng.uniform(0.3, 3.0)]))
        args = (bin_w, half_fov, 8.0 * scale)
        ref = ScanView(s, th, E, D, *args)
        got = vk.CompiledScanView(s, th, E, D, *args)
        alone = vk.CompiledScanView(s, th, E, np.zeros((0, 3)), *args)
        assert np.array_equal(got.first, ref.first)
        assert np.array_equal(alone.hiding(D).first, ref.first)
        assert np.array_equal(alone.first, ScanView(s, th, E, np.zeros((0, 3)), *args).first)
        assert ((got.n, got.bin_w, got.half_fov, got.range_max)
                == (ref.n, ref.bin_w, ref.half_fov, ref.range_max))
        Q = s[None] + rng.uniform(-9, 9, (300, 2)) * scale
        rr = np.hypot(*(Q - s[None]).T) + rng.uniform(-0.5, 0.5, 300) * scale
        assert np.array_equal(got.seen_through(Q, rr), ref.seen_through(Q, rr))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_not_finite_inputs_take_the_numpy_way():
    E = np.array([[1.0, 0.0], [np.nan, 1.0], [0.0, 2.0]])
    ref = ScanView(np.zeros(2), 0.0, E, np.zeros((0, 3)), 0.05, 2.0, 5.0)
    got = vk.CompiledScanView(np.zeros(2), 0.0, E, np.zeros((0, 3)), 0.05, 2.0, 5.0)
    assert np.array_equal(got.first, ref.first, equal_nan=True)
    Q = np.array([[2.0, 0.0], [np.inf, 0.0], [0.0, 3.0]])
    assert np.array_equal(got.seen_through(Q, np.array([2.0, 1.0, 3.0])),
                          ref.seen_through(Q, np.array([2.0, 1.0, 3.0])))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_route_seen_cells_as_numpy(scale):
    rng = np.random.default_rng(11)
    fence = Bounds(xmin=-6 * scale, xmax=6 * scale, ymin=-4 * scale, ymax=4 * scale)
    cfg = RouteConfig(radius=0.25 * scale, cell=0.125 * scale, spread=0.5 * scale, unknown=2.0)
    a, b = Route(cfg), Route(cfg)
    for r in (a, b):
        r.update(0.0, np.zeros(2), np.array([5.0, 0.0]) * scale, fence, np.zeros((0, 2)), None)
    for _ in range(6):
        s, th, E, _ = _scene(rng, scale)
        ref = ScanView(s, th, E, np.zeros((0, 3)), 0.02, 0.75 * math.pi, 6.0 * scale)
        got = vk.CompiledScanView(s, th, E, np.zeros((0, 3)), 0.02, 0.75 * math.pi, 6.0 * scale)
        a.dirty = False
        seen = a.seen.copy() if a.seen is not None else np.zeros(a.grid.size, bool)
        a.observe(got)                                        # compiled
        if b.seen is None:
            b.seen = np.zeros(b.grid.size, bool)
        marked = b._seen_numpy(ref)                           # numpy
        assert np.array_equal(a.seen, b.seen)
        assert a.dirty == marked == (not np.array_equal(seen, a.seen))
    assert a.seen.any() and not a.seen.all()


def test_bearings_are_the_numpy_estimates():
    """Field of view and beam spacing of the knowledge (numpy: the wrapped bearings' largest
    magnitude, obstacles.beam_spacing) on random returns: few and many, on a lattice
    (repeated bearings), a sensor heading past +-pi."""
    from services.planner.obstacles import beam_spacing

    rng = np.random.default_rng(2)
    for t in range(400):
        n = int(rng.integers(1, 30)) if t % 2 else int(rng.integers(30, 1500))
        E = rng.normal(0, 5, (n, 2))
        if t % 3 == 0:
            E = np.round(E, 1)
        s, th = rng.normal(0, 1, 2), float(rng.uniform(-7, 7))
        wide, gap = vk.bearings(E, float(s[0]), float(s[1]), th)
        a = np.arctan2(E[:, 1] - s[1], E[:, 0] - s[0]) - th
        assert wide == float(np.abs((a + math.pi) % (2 * math.pi) - math.pi).max())
        assert gap == beam_spacing(E, s)
    for n in range(1, 50):
        x = np.sort(rng.random(n))
        assert vk._quantile_sorted(x, 0.25) == np.quantile(x, 0.25)


def test_seen_map_keeps_what_numpy_kept():
    """SeenMap.update (its blind-sector test compiled) against the numpy test it replaced,
    over a drive: a 270 deg sensor turning and moving among random returns."""
    from services.planner.obstacles import SeenMap
    from shared.messages import ObstacleList, Pose2D

    rng = np.random.default_rng(9)
    sm, ref = SeenMap(max_points=3000), np.zeros((0, 2))
    for k in range(25):
        sp = Pose2D(x=0.2 * k, y=0.1 * k, theta=0.4 * k)
        fov = [-0.75 * math.pi, 0.75 * math.pi]
        msg = ObstacleList(stamp=0.1 * k, seq=k, obstacles=[], sensor_pose=sp, fov=fov, range_max=6.0)
        now = np.array([sp.x, sp.y]) + rng.uniform(-7, 7, (150, 2))
        if len(ref):
            d = ref - np.array([sp.x, sp.y])[None]
            a = np.arctan2(d[:, 1], d[:, 0]) - sp.theta - fov[0]
            keep = (np.mod(a, 2.0 * math.pi) > fov[1] - fov[0]) & (np.hypot(d[:, 0], d[:, 1]) <= 6.0)
            ref = ref[keep]
        ref = np.concatenate([now, ref])[:3000]
        assert np.array_equal(sm.update(msg, now), ref)
    assert 150 < len(ref) < 3000
