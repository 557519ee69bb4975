"""Motion models: bounce, orbit period, patrol loop / back-and-forth, trajectory
interpolation, and velocities that are the derivative of the positions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.world.motion import MotionSet
from shared.scenario import (BoundsSpec, ConstantVelocityMotion, OrbitMotion, PatrolMotion,
                             StaticMotion, TrajectoryMotion, load_scenario)

from ..conftest import SCENARIOS

BIG = BoundsSpec(xmin=-1000, xmax=1000, ymin=-1000, ymax=1000)


def one(motion, start=(0.0, 0.0), half=(0.0, 0.0), bounds=BIG) -> MotionSet:
    return MotionSet([motion], [start], [half], bounds)


def at(ms: MotionSet, t: float):
    p, v = ms.state(t)
    return p[0], v[0]


def test_constant_velocity_bounces_off_the_bounds():
    b = BoundsSpec(xmin=0, xmax=100, ymin=0, ymax=100)
    ms = one(ConstantVelocityMotion(kind="constant_velocity", vx=10.0, vy=0.0), (50, 50), (2, 2), b)
    p, v = at(ms, 4.8)                 # reaches x = 98 (100 minus the radius 2)
    assert p == pytest.approx([98, 50]) and v[0] == 10.0
    p, v = at(ms, 5.0)                 # reflected: 2 cm back
    assert p == pytest.approx([96, 50]) and v == pytest.approx([-10, 0])
    p, v = at(ms, 14.5)                # 96 - 95 = 1 < 2: reflected again at x = 2
    assert p == pytest.approx([3, 50]) and v == pytest.approx([10, 0])
    period = 2 * 96 / 10.0             # 2 L / v with L = 98 - 2
    assert at(ms, period)[0] == pytest.approx([50, 50])


def test_constant_velocity_diagonal_stays_inside_with_rect_extents():
    b = BoundsSpec(xmin=0, xmax=20, ymin=0, ymax=10)
    half = (3.0, 1.0)
    ms = one(ConstantVelocityMotion(kind="constant_velocity", vx=7.3, vy=-4.1), (10, 5), half, b)
    p, v = ms.positions(np.linspace(0, 100, 2001))
    assert p[..., 0].min() >= 3 - 1e-9 and p[..., 0].max() <= 17 + 1e-9
    assert p[..., 1].min() >= 1 - 1e-9 and p[..., 1].max() <= 9 + 1e-9
    assert np.allclose(np.abs(v[..., 0]), 7.3) and np.allclose(np.abs(v[..., 1]), 4.1)


def test_orbit_period_phase_and_speed():
    T = 8.0
    m = OrbitMotion(kind="orbit", centre=(10, 20), radius=5, omega=2 * math.pi / T, phase_deg=0)
    ms = one(m)
    assert at(ms, 0)[0] == pytest.approx([15, 20])
    assert at(ms, T / 4)[0] == pytest.approx([10, 25])     # a quarter turn counter-clockwise
    assert at(ms, T)[0] == pytest.approx([15, 20])
    _, v = at(ms, 1.234)
    assert np.hypot(*v) == pytest.approx(5 * 2 * math.pi / T)
    cw = one(OrbitMotion(kind="orbit", centre=(0, 0), radius=2, omega=-1.0, phase_deg=90))
    assert at(cw, 0)[0] == pytest.approx([0, 2])
    assert at(cw, math.pi / 2)[0] == pytest.approx([2, 0], abs=1e-12)   # clockwise


def test_orbit_given_by_speed_resolves_to_the_period():
    sc = load_scenario(SCENARIOS / "comparison.yaml")
    world = sc.resolve()
    orb = [o for o in world.obstacles if o.motion.kind == "orbit"][0]
    period = 2 * math.pi * orb.motion.radius / 1.5          # speed 1.5 cm/s in the file
    ms = one(orb.motion)
    p0, p1 = at(ms, 0.0)[0], at(ms, period)[0]
    assert p0 == pytest.approx(orb.start) and p1 == pytest.approx(p0)


def test_patrol_loop():
    m = PatrolMotion(kind="patrol", waypoints=[(0, 0), (10, 0), (10, 10), (0, 10)], speed=2.0,
                     mode="loop")
    ms = one(m)
    expect = {0.0: ((0, 0), (2, 0)), 5.0: ((10, 0), (0, 2)), 7.5: ((10, 5), (0, 2)),
              17.5: ((0, 5), (0, -2)), 20.0: ((0, 0), (2, 0)), 27.5: ((10, 5), (0, 2))}
    for t, (p, v) in expect.items():
        pp, vv = at(ms, t)
        assert pp == pytest.approx(p, abs=1e-9), t
        assert vv == pytest.approx(v, abs=1e-9), t


def test_patrol_back_and_forth():
    m = PatrolMotion(kind="patrol", waypoints=[(0, 0), (10, 0), (10, 10)], speed=2.0,
                     mode="back_and_forth")
    ms = one(m)
    expect = {2.5: ((5, 0), (2, 0)), 7.5: ((10, 5), (0, 2)), 12.5: ((10, 5), (0, -2)),
              17.5: ((5, 0), (-2, 0)), 20.0: ((0, 0), (2, 0)), 22.5: ((5, 0), (2, 0))}
    for t, (p, v) in expect.items():
        pp, vv = at(ms, t)
        assert pp == pytest.approx(p, abs=1e-9), t
        assert vv == pytest.approx(v, abs=1e-9), t


def test_trajectory_interpolates_and_holds():
    m = TrajectoryMotion(kind="trajectory", points=[(1, 0, 0), (3, 4, 0), (5, 4, 8)])
    ms = one(m)
    expect = {0.0: ((0, 0), (0, 0)), 2.0: ((2, 0), (2, 0)), 4.0: ((4, 4), (0, 4)),
              5.0: ((4, 8), (0, 0)), 60.0: ((4, 8), (0, 0))}
    for t, (p, v) in expect.items():
        pp, vv = at(ms, t)
        assert pp == pytest.approx(p), t
        assert vv == pytest.approx(v), t
    single = one(TrajectoryMotion(kind="trajectory", points=[(2, 7, 8)]))
    assert at(single, 0)[0] == pytest.approx([7, 8]) and at(single, 9)[0] == pytest.approx([7, 8])


def test_mixed_set_matches_single_evaluation_and_velocity_is_the_derivative():
    world = load_scenario(SCENARIOS / "mixed20-15.yaml").resolve(4)
    obs = world.obstacles
    ms = MotionSet([o.motion for o in obs], [o.start for o in obs],
                   [o.half_extents() for o in obs], world.scenario.bounds)
    ts = np.linspace(0.0, 60.0, 41)
    P, V = ms.positions(ts)
    for j, t in enumerate(ts[::8]):
        p, v = ms.state(float(t))
        assert np.allclose(p, P[j * 8]) and np.allclose(v, V[j * 8])
    assert np.allclose(P[0], [o.start for o in obs])
    h = 1e-5
    Pp, _ = ms.positions(ts + h)
    Pm, _ = ms.positions(ts - h)
    fd = (Pp - Pm) / (2 * h)                       # central difference
    err = np.hypot(*(fd - V).transpose(2, 0, 1))
    # bounce instants and patrol corners are kinks: allow a few mismatches, no more
    assert (err < 1e-4).mean() > 0.98
    static = [i for i, o in enumerate(obs) if o.motion.kind == "static"]
    assert np.all(V[:, static] == 0) and np.allclose(P[:, static], P[0, static])


def test_unresolved_random_speed_is_refused():
    m = PatrolMotion(kind="patrol", waypoints=[(0, 0), (1, 0)], speed="random")
    with pytest.raises(ValueError, match="resolve"):
        one(m)
    assert StaticMotion().resolved
