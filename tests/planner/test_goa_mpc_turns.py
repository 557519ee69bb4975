"""goa-mpc: a walker whose way meets the geofence within the horizon may turn before it
(turns.py): it is also predicted turned off that wall now. In cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.goa_mpc.turns import turned, wall_time, with_turns
from services.planner.obstacles import Movers


def _movers(rows, R, v):
    """Movers of leg size (0.15 R) at (x, y, vx, vy) rows given in R and max_speed v."""
    a = np.asarray(rows, float)
    M = len(a)
    z = np.zeros(M)
    return Movers(c=a[:, :2] * R, v=a[:, 2:] * v, h=np.zeros((M, 2)), theta=z, r=np.full(M, 0.15 * R),
                  var_p=z.copy(), var_v=z.copy(), static=np.zeros(M, bool))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_a_walker_meeting_a_wall_within_the_horizon_is_also_predicted_turned(scale):
    """In a fence 80 R x 10 R, horizon 8 R / max_speed: a walker 7 R before the corridor's
    end walking at it (meets it in 6.85 R / speed) is turned back along x, one 0.5 R from
    the side wall drifting into it has its y component negated only; one in the middle of
    the corridor, one walking away from the near end, one standing: not turned; the
    time to the wall counts the walker's extent."""
    R, v = 0.3 * scale, 1.0 * scale
    fence = m.Bounds(xmin=0.0, xmax=80.0 * R, ymin=0.0, ymax=10.0 * R)
    T = 8.0 * R / v
    mv = _movers([[73.0, 5.0, 1.0, 0.1], [40.0, 0.5, 1.0, -0.5], [40.0, 5.0, 1.0, 0.0],
                  [75.0, 5.0, -1.0, 0.0], [78.0, 5.0, 0.0, 0.0]], R, v)
    t, axis = wall_time(mv, fence)
    assert t[0] == pytest.approx((80.0 - 0.15 - 73.0) * R / v) and axis[0] == 0
    assert t[1] == pytest.approx((0.5 - 0.15) * R / (0.5 * v)) and axis[1] == 1
    assert t[2] > T and t[3] > T and math.isinf(t[4])
    g = turned(mv, fence, T)
    assert len(g) == 2
    assert g.v / v == pytest.approx(np.array([[-1.0, 0.1], [1.0, 0.5]]))
    assert g.c == pytest.approx(mv.c[:2])
    both = with_turns(mv, fence, T)
    assert len(both) == 7 and np.array_equal(both.c[:5], mv.c)
    assert not len(turned(mv, None, T))                         # no fence: no wall to meet


def _end_of_corridor(scale: float, turns: bool):
    """One cycle (R = 0.3 scale, 1 scale/s, dt 0.25 s) at the end of a corridor 80 R x
    10 R: the robot at (66 R, 5 R) driving +x at full speed to its target at (73 R, 5 R);
    a person (two legs) at 72 R in its lane walking on at the robot's speed towards the
    end wall, 8 R ahead of the person."""
    R, v, dt = 0.3 * scale, 1.0 * scale, 0.25
    unit = "m" if scale == 1.0 else "cm"
    fence = m.Bounds(xmin=0.0, xmax=80.0 * R, ymin=0.0, ymax=10.0 * R)
    tracks = [m.TrackedObstacle(id=i, x=72.0 * R, y=y * R, vx=v, radius=0.15 * R,
                                motion="moving", hits=10, pos_cov=[0, 0, 0, 0],
                                vel_cov=[0, 0, 0, 0]) for i, y in enumerate((4.7, 5.3))]
    od = m.Odometry(stamp=0.0, seq=0, x=66.0 * R, y=5.0 * R, vx=v, radius=R, max_speed=v,
                    dt=dt, geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, obstacles=tracks, range_max=30.0 * R, unit=unit,
                         fov=[-math.pi, math.pi], sensor_pose=m.Pose2D(x=66.0 * R, y=5.0 * R))
    pl = GoaMpcPlanner({"seed": 1, "options": {"goa-mpc": {"wall_turns": "turned" if turns else "off"}}})
    out = pl.plan(0.0, od, m.Target(stamp=0.0, x=73.0 * R, y=5.0 * R, tolerance=R), msg)
    pb = pl.last[0].__self__
    Q = pb.cost(pl.last[2].best_x[None], full=True)[1][0]
    t = dt * np.arange(1, pb.lim.J + 1)
    back = np.array([72.0 * R, 5.0 * R])[None] - v * t[:, None] * np.array([1.0, 0.0])[None]
    clear = (np.hypot(*(Q - back).T) - R - 0.15 * R) / R         # to the person turned now, R
    return out, Q / R, clear, len(pb.movers)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_by_a_corridor_s_end_the_robot_leaves_the_lane_a_walker_comes_back_in(scale):
    """A person walking on ahead of the robot to the corridor's end must turn within the
    horizon, and may turn at once. Predicted only reflected off the end wall (the version
    before), the robot drives on in the person's lane into its target, where a person
    turning now would meet it (least clearance below 0); with ``wall_turns`` it keeps
    clear of that too: it steps out of the lane and slows (clearance above the margin,
    1/3 R), the same plan in cm and in m."""
    out0, Q0, c0, M0 = _end_of_corridor(scale, False)
    out1, Q1, c1, M1 = _end_of_corridor(scale, True)
    assert (M0, M1) == (2, 4)                                   # each leg and its turned one
    assert c0.min() < 0.0 < 1.0 / 3.0 < c1.min()
    assert abs(Q0[-1, 1] - 5.0) < 0.5 and abs(Q1[-1, 1] - 5.0) > 1.5   # in the lane / out of it
    assert out1.debug.mode == "optimised"
    if scale != 1.0:
        _, Qm, cm, _ = _end_of_corridor(1.0, True)
        assert Q1 == pytest.approx(Qm, abs=1e-6) and c1 == pytest.approx(cm, abs=1e-6)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_inflated_a_walker_meeting_a_wall_gets_its_whole_speed_as_manoeuvre(scale):
    """``wall_turns: inflated``: the person walking at the end wall (meets it within the
    horizon) is inflated by its whole speed x t (capped at ``inflation_cap_radii`` R),
    not by ``manoeuvre_frac`` of it; another walker, at (60 R, 2 R) walking -x at half the
    robot's speed (it meets no wall within the horizon), keeps its allowance; 'off' is
    the version before."""
    R, v, dt = 0.3 * scale, 1.0 * scale, 0.25
    radii = {}
    for mode in ("off", "inflated"):
        unit = "m" if scale == 1.0 else "cm"
        fence = m.Bounds(xmin=0.0, xmax=80.0 * R, ymin=0.0, ymax=10.0 * R)
        tracks = [m.TrackedObstacle(id=0, x=72.0 * R, y=5.0 * R, vx=v, radius=0.15 * R,
                                    motion="moving", hits=10, pos_cov=[0, 0, 0, 0],
                                    vel_cov=[0, 0, 0, 0]),
                  m.TrackedObstacle(id=1, x=60.0 * R, y=2.0 * R, vx=-0.5 * v, radius=0.15 * R,
                                    motion="moving", hits=10, pos_cov=[0, 0, 0, 0],
                                    vel_cov=[0, 0, 0, 0])]
        od = m.Odometry(stamp=0.0, seq=0, x=66.0 * R, y=5.0 * R, radius=R, max_speed=v,
                        dt=dt, geofence=fence, unit=unit)
        msg = m.ObstacleList(stamp=0.0, obstacles=tracks, range_max=30.0 * R, unit=unit,
                             fov=[-math.pi, math.pi], sensor_pose=m.Pose2D(x=66.0 * R, y=5.0 * R))
        pl = GoaMpcPlanner({"seed": 1, "options": {"goa-mpc": {"wall_turns": mode}}})
        pl.plan(0.0, od, m.Target(stamp=0.0, x=73.0 * R, y=5.0 * R, tolerance=R), msg)
        radii[mode] = pl.last[0].__self__.pred.r / R                # (J, M), radii
    t = dt * np.arange(1, len(radii["off"]) + 1)
    assert radii["off"][:, 0] == pytest.approx(0.15 + np.minimum(0.1 * v * t / R, 1.0))
    assert radii["inflated"][:, 0] == pytest.approx(0.15 + np.minimum(v * t / R, 1.0))
    assert radii["inflated"][:, 1] == pytest.approx(radii["off"][:, 1])
