"""The compiled motion models (services/world/motion_kernel.py) against their numpy form
(``MotionSet.positions_numpy``), bit for bit: every kind mixed at random, in cm and m,
at times before, during and long after the motions (many bounces, laps, the last
trajectory sample), lanes narrower than the body, and the paper's scenarios."""
from __future__ import annotations

import numpy as np
import pytest

from services.world.motion import MotionSet
from shared.scenario import (BoundsSpec, ConstantVelocityMotion, OrbitMotion, PatrolMotion,
                             StaticMotion, TrajectoryMotion, load_scenario)

from ..conftest import SCENARIOS


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape and values (NaN where NaN, the same sign of zero)."""
    ok = ~np.isnan(a)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a[ok]), np.signbit(b[ok]))


def motion(rng, scale: float):
    k = int(rng.integers(0, 5))
    if k == 0:
        return StaticMotion()
    if k == 1:
        return ConstantVelocityMotion(kind="constant_velocity", vx=float(rng.normal() * 5 * scale),
                                      vy=float(rng.choice([0.0, rng.normal() * 5 * scale])))
    if k == 2:
        return OrbitMotion(kind="orbit", centre=[float(x) for x in rng.uniform(-20, 20, 2) * scale],
                           radius=float(rng.uniform(0.5, 10) * scale), omega=float(rng.normal()),
                           phase_deg=float(rng.uniform(-180, 180)))
    if k == 3:
        w = np.cumsum(rng.uniform(0.5, 5, (int(rng.integers(2, 6)), 2)) * scale, axis=0)
        return PatrolMotion(kind="patrol", waypoints=w.tolist(), speed=float(rng.uniform(0.1, 3) * scale),
                            mode=str(rng.choice(["loop", "back_and_forth"])))
    n = int(rng.integers(1, 6))
    ts = np.cumsum(rng.uniform(0.1, 3, n)) - (0.1 if rng.random() < 0.5 else 0.0)
    xy = rng.uniform(-20, 20, (n, 2)) * scale
    return TrajectoryMotion(kind="trajectory", points=[(float(t), float(x), float(y))
                                                       for t, (x, y) in zip(ts, xy)])


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_compiled_positions_are_the_numpy_ones(scale):
    rng = np.random.default_rng(9)
    b = BoundsSpec(xmin=-30 * scale, xmax=30 * scale, ymin=-25 * scale, ymax=40 * scale)
    for trial in range(60):
        N = int(rng.integers(1, 12))
        ms = [motion(rng, scale) for _ in range(N)]
        starts = rng.uniform(-20, 20, (N, 2)) * scale
        half = rng.uniform(0, 3, (N, 2)) * scale
        if trial % 5 == 0:
            half[0] = 40 * scale                                     # lane narrower than the body
        m = MotionSet(ms, starts, half, b)
        t = np.concatenate([rng.uniform(-1, 20, 20), [0.0, 1e4 + 0.3, 0.1 * trial]])
        p, v = m.positions(t)
        p0, v0 = m.positions_numpy(t)
        assert same(p, p0) and same(v, v0), trial


def test_the_paper_scenarios_move_the_same_over_an_episode():
    for name in ("dynamic45", "mixed20-15", "dynamic-target", "crowd-crossing"):
        sc = load_scenario(SCENARIOS / f"{name}.yaml")
        w = sc.resolve(3)
        obs = w.obstacles
        half = np.array([o.half_extents() for o in obs] + [(0.0, 0.0)], float).reshape(-1, 2)
        m = MotionSet([o.motion for o in obs] + [w.target.motion],
                      [o.start for o in obs] + [w.target.start], half, sc.bounds)
        t = np.arange(0.0, sc.time_limit, sc.dt / 3.0)
        p, v = m.positions(t)
        p0, v0 = m.positions_numpy(t)
        assert same(p, p0) and same(v, v0), name
        assert same(m.state(1.7)[0], m.positions_numpy([1.7])[0][0])
