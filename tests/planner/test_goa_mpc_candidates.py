"""goa-mpc's initial agents: the best of a dense fan of headings at full speed
(``candidates.heading_knots``, ``options.goa-mpc.heading_fan``) finds a gap between
walkers that the evasive fan misses. In cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.goa_mpc.candidates import heading_knots
from services.planner.goa_mpc.problem import Limits


def _limits(uni=False, vmax=1.0):
    return Limits(K=5, J=24, dt=0.1, uni=uni, speed=vmax, vmax=vmax, wmax=1.0, vmin=0.0,
                  p=np.zeros(2), v0=np.zeros(2), theta=0.0, omega=0.0, max_accel=0.0)


def test_the_fan_s_best_heading_is_refined_by_half_a_step():
    """36 headings 10 deg apart, then the two 5 deg beside the best: for a cost that is the
    angle to 103 deg the agent is the constant motion at full speed at 105 deg (100 deg
    is the grid's best); nothing for a unicycle or a fan of 0."""
    lim = _limits(vmax=2.0)
    want = math.radians(103.0)

    def cost(U):
        X = lim.decode(U)
        a = np.arctan2(X[:, 0, 1], X[:, 0, 0])
        return np.abs((a - want + math.pi) % (2 * math.pi) - math.pi)

    (X,) = heading_knots(cost, lim, 0.0, 36)
    assert np.allclose(X, X[0])                                      # constant
    assert float(np.hypot(*X[0])) == pytest.approx(2.0)              # at full speed
    assert math.degrees(math.atan2(X[0, 1], X[0, 0])) == pytest.approx(105.0)
    assert heading_knots(cost, lim, 0.0, 0).shape == (0, 5, 2)
    assert heading_knots(cost, _limits(uni=True), 0.0, 36).shape == (0, 5, 2)


def _front(scale: float, unit: str, fan: int):
    """A robot (R = 0.3 scale, 1 scale/s) at rest at the origin, its target 50 R ahead
    (+x); a front of five walkers (radius R) 6 R ahead at y = 0, 6.5, -4, 12, -10 R, all
    walking at the robot (-x) at half its speed. The one way through that keeps the
    margin is the gap between the walkers at 0 and 6.5 R, 30-45 deg left of the way,
    between two rays of the evasive fan (6.7 and 34.6 deg off the route); standing is
    walked into. Returns the command (vx, vy) / max_speed and the initial agents'
    violations and first-step headings (deg)."""
    R, vmax = 0.3 * scale, 1.0 * scale
    fence = m.Bounds(xmin=-10 * R, xmax=60.0 * R, ymin=-30.0 * R, ymax=30.0 * R)
    pl = GoaMpcPlanner({"seed": 1, "options": {"goa-mpc": {"heading_fan": fan}}})
    walkers = [(6.0, 0.0), (6.0, 6.5), (6.0, -4.0), (6.0, 12.0), (6.0, -10.0)]
    tracks = [m.TrackedObstacle(id=i, x=x * R, y=y * R, vx=-0.5 * vmax, vy=0.0, radius=R,
                                motion="moving", pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0], hits=20)
              for i, (x, y) in enumerate(walkers)]
    od = m.Odometry(stamp=0.0, seq=0, x=0.0, y=0.0, radius=R, max_speed=vmax, dt=0.1,
                    geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, obstacles=tracks, unit=unit, range_max=30.0 * R,
                         sensor_pose=m.Pose2D(x=0.0, y=0.0, theta=0.0))
    out = pl.plan(0.0, od, m.Target(stamp=0.0, x=50.0 * R, y=0.0, tolerance=R), msg)
    cost, init, _ = pl.last
    _, _, Vw, viol = cost(init, full=True)
    ang = np.degrees(np.arctan2(Vw[:, 0, 1], Vw[:, 0, 0]))
    return np.array([out.cmd.vx, out.cmd.vy]) / vmax, viol, ang


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_a_gap_between_walkers_off_the_fan_s_rays_is_taken(scale, unit):
    """With the dense fan the robot drives into the gap at full speed (about 37 deg); the
    evasive agents alone offer only backing away and stepping aside 90 deg, and without
    the dense fan the robot steps aside (83 deg) and waits for the front to pass."""
    cmd, viol, ang = _front(scale, unit, 36)
    heading = math.degrees(math.atan2(cmd[1], cmd[0]))
    assert 25.0 < heading < 50.0 and float(np.hypot(*cmd)) > 0.95   # through the gap
    feasible = ang[viol <= 0.0]
    assert np.any((feasible > 25.0) & (feasible < 50.0))             # the fan's agent
    cmd0, viol0, ang0 = _front(scale, unit, 0)
    assert not np.any((ang0[viol0 <= 0.0] > 0.0) & (ang0[viol0 <= 0.0] < 60.0))  # none ahead
    assert math.degrees(math.atan2(cmd0[1], cmd0[0])) > 60.0         # it steps aside instead
    assert cmd0[0] < 0.2                                             # and hardly progresses
