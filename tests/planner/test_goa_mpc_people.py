"""goa-mpc among people: the velocity history of legs (memory.py), the blind sector of a
laser that does not look behind, and giving way to a person walking head-on in a
corridor (step aside, not back away), in cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.memory import MoverMemory
from services.planner.obstacles import blind_cone, blind_depth


def leg(i, x, y, vx, vy=0.0, r=0.045):
    return m.TrackedObstacle(id=i, x=x, y=y, vx=vx, vy=vy, radius=r, motion="moving",
                             pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0])


# --------------------------------------------------------------------------- memory
def test_a_leg_that_stands_and_swings_gets_its_mean_and_spread():
    mem = MoverMemory(coast=1.0, tau=1.0, split=0.25)
    out = None
    for k in range(12):                                   # 0, 2, 0, 2 ... m/s: walking at 1
        out = mem.update(m.ObstacleList(stamp=0.25 * k, obstacles=[leg(3, 0.5 * k, 0.0, 2.0 * (k % 2))]))
    st = mem.stats[3]
    assert 0.6 < st.mx < 1.4 and abs(st.my) < 1e-9        # the walking speed, not 0 or 2
    assert st.s2 > 0.5                                     # a spread of about 1 (m/s)^2
    now, twin = out.obstacles                             # the leg as seen, and its twin
    assert now.vx == pytest.approx(2.0) and twin.vx == pytest.approx(st.mx)
    assert now.vel_cov[0] == pytest.approx(st.s2) and twin.vel_cov[3] == pytest.approx(st.s2)


def test_a_constant_velocity_mover_is_unchanged():
    mem = MoverMemory(coast=1.0, tau=1.0, split=0.25)
    for k in range(8):
        msg = m.ObstacleList(stamp=0.1 * k, obstacles=[leg(1, 0.1 * k, 0.0, 1.0)])
        assert mem.update(msg) is msg                      # no spread, no twin: the same list


def test_a_lost_leg_is_coasted_at_its_mean_velocity():
    mem = MoverMemory(coast=1.0, tau=1.0, split=0.25)
    for k in range(8):
        mem.update(m.ObstacleList(stamp=0.25 * k, obstacles=[leg(5, 0.5 * k, 0.0, 2.0 * (k % 2))]))
    mx = mem.stats[5].mx
    (ghost,) = mem.update(m.ObstacleList(stamp=2.25, obstacles=[])).obstacles
    assert ghost.x == pytest.approx(3.5 + 0.5 * mx) and ghost.vx == pytest.approx(mx)
    assert not mem.update(m.ObstacleList(stamp=3.0, obstacles=[])).obstacles   # > coast


# --------------------------------------------------------------------------- blind sector
def test_blind_cone_of_a_270_degree_laser():
    pose = m.Pose2D(x=0.0, y=0.0, theta=0.0)
    msg = m.ObstacleList(stamp=0.0, sensor_pose=pose, range_max=10.0,
                         fov=[-0.75 * math.pi, 0.75 * math.pi])
    axis, half = blind_cone(msg)
    assert (math.cos(axis), half) == (pytest.approx(-1.0), pytest.approx(0.25 * math.pi))
    d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 1.0]])
    assert blind_depth(d, (axis, half)) == pytest.approx([math.sin(0.25 * math.pi), 0, 0, 0])
    assert blind_cone(msg.model_copy(update={"fov": [-math.pi, math.pi]})) is None
    assert blind_cone(msg.model_copy(update={"fov": []})) is None      # the list does not say


# --------------------------------------------------------------------------- closed loop
def _legs(s: float, x0: float, y: float, direction: float, step: float, spacing: float,
          leg_r: float, ids: tuple[int, int]) -> list:
    """The two legs of a person who has walked s from x0 along +x (direction 1) or -x
    (-1): the stance leg stays, the swing leg travels at twice the walking speed; they
    swap every ``step`` (docs/world.md, people's legs). Velocities per unit walking speed."""
    n = math.floor(s / step)
    stance = x0 + direction * (n + 0.5) * step
    swing = x0 + direction * ((n - 0.5) * step + 2.0 * (s - n * step))
    xs = [(stance, 0.0), (swing, 2.0 * direction)] if n % 2 == 0 else [(swing, 2.0 * direction), (stance, 0.0)]
    return [(i, x, y + (k - 0.5) * spacing, v, leg_r) for k, (i, (x, v)) in enumerate(zip(ids, xs))]


def _corridor_walk(scale: float, unit: str, people: list[tuple[float, float, float]]):
    """A robot (R = 0.3 scale, 1 scale/s) from x = 4 R to x = 26 R along the middle of a
    corridor 10 R wide; people (x0, y, direction), lengths in R, each two legs (docs/world.md)
    walking at 0.9 x the robot's speed; the laser sees 270 deg about +x, the planner gets
    every leg as a track with its velocity now. Returns the robot's path, the least
    clearance to a leg over the swept motion, and the longest backward step (scene unit)."""
    R, vmax, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=30.0 * R, ymin=0.0, ymax=10.0 * R)
    goal = np.array([26.0 * R, 5.0 * R])
    pl = GoaMpcPlanner({"seed": 1})
    p = np.array([4.0 * R, 5.0 * R])
    u = 0.9 * vmax
    worst, back, path = math.inf, 0.0, [p.copy()]
    fov = [-0.75 * math.pi, 0.75 * math.pi]
    for k in range(100):
        t = k * dt
        legs = [g for j, (x0, y, d) in enumerate(people)
                for g in _legs(u * t, x0 * R, y * R, d, 1.0 * R, 0.67 * R, 0.15 * R, (2 * j, 2 * j + 1))]
        tracks = [leg(i, x, y, v * u, r=r) for i, x, y, v, r in legs]
        od = m.Odometry(stamp=t, seq=k, x=float(p[0]), y=float(p[1]), radius=R, max_speed=vmax,
                        dt=dt, geofence=fence, unit=unit)
        msg = m.ObstacleList(stamp=t, obstacles=tracks, unit=unit, range_max=30.0 * R, fov=fov,
                             sensor_pose=m.Pose2D(x=float(p[0]), y=float(p[1]), theta=0.0))
        out = pl.plan(t, od, m.Target(stamp=t, x=float(goal[0]), y=float(goal[1]), tolerance=R), msg)
        p0 = p.copy()
        p = p + dt * np.array([out.cmd.vx, out.cmd.vy])
        path.append(p.copy())
        back = max(back, p0[0] - p[0])
        for i, x, y, v, r in legs:                         # swept: start and end of the step
            for a in (0.0, 0.5, 1.0):
                q = p0 + a * (p - p0)
                worst = min(worst, math.hypot(q[0] - x - a * dt * v * u, q[1] - y) - R - r)
        if out.cmd.status == "arrived":
            break
    return np.array(path), worst, back, goal


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_gives_way_to_two_people_walking_head_on(scale, unit):
    """Two people side by side come head-on: the robot steps aside into the free lane and
    lets them pass with room to spare, instead of backing away into what it cannot see
    (before: 0.3 R of clearance and 0.6 R backward steps)."""
    path, worst, back, goal = _corridor_walk(scale, unit, [(20.0, 3.5, -1.0), (20.0, 6.5, -1.0)])
    R = 0.3 * scale
    assert worst > 0.5 * R                                 # never near a leg
    assert back < 0.25 * R                                 # no backing into the blind sector
    assert float(np.hypot(*(path[-1] - goal))) <= R        # and on to the target
