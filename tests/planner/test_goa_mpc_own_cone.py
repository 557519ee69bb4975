"""goa-mpc in recovery while the heading looks aside (``recovery_own_cone``): with no way
out under the blind sector of a laser facing the way, the cycle plans with the laser's own
blind sector, and the robot may back along its way, which the turned laser sees. In cm and
in m."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner

FOV_270 = [-0.75 * math.pi, 0.75 * math.pi]


def _two_walkers(scale, mode):
    """A 0.3 m robot at 1 m/s (x scale) at (10, 1.5) m in a 24 x 3 m corridor heading for
    (20, 1.5); two cycles, the heading turned from 0 to 80 deg (the laser, on the robot,
    turns with it: its blind sector faces the wall at -y); in the second, two persons
    (0.25 m) 1.5 m ahead at y 0.8 and 2.2 walk at the robot at 1.2 m/s: standing or
    stepping aside, the robot is walked into. Returns the command and the plan's mode."""
    R, vmax, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=24.0 * scale, ymin=0.0, ymax=3.0 * scale)
    x, y = 10.0 * scale, 1.5 * scale
    pl = GoaMpcPlanner({"seed": 3, "options": {"goa-mpc": {"recovery_own_cone": mode}}})
    tg = m.Target(stamp=0.0, x=20.0 * scale, y=y, tolerance=R)
    for k, th in enumerate((0.0, math.radians(80.0))):
        tracks = [] if k == 0 else [m.TrackedObstacle(
            id=i, x=x + 1.5 * scale, y=yy * scale, vx=-1.2 * vmax, radius=0.25 * scale,
            motion="moving", hits=10) for i, yy in enumerate((0.8, 2.2))]
        od = m.Odometry(stamp=dt * k, seq=k, x=x, y=y, radius=R, max_speed=vmax, dt=dt,
                        geofence=fence, theta=th, max_omega=vmax / R,
                        unit="m" if scale == 1.0 else "cm")
        ol = m.ObstacleList(stamp=dt * k, seq=k, sensor_pose=m.Pose2D(x=x, y=y, theta=th),
                            range_max=10.0 * scale, fov=FOV_270, obstacles=tracks, unit=od.unit)
        out = pl.plan(dt * k, od, tg, ol)
    return out.cmd, out.debug.mode, pl.last[0].__self__, pl


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_with_no_way_out_under_the_way_s_cone_the_robot_backs_along_its_way(scale):
    """Off: the way's blind sector (behind, about -x) holds the robot from backing: it is
    in recovery and drives on between the walkers. On: the laser's own blind sector (about
    -y, the wall) is the constraint, and the robot backs away along -x at full speed, a
    plan that keeps every margin ('always', and 'reach' at the start of its retreat)."""
    off, mode_off, pb_off, _ = _two_walkers(scale, "off")
    assert mode_off == "recovery" and pb_off.cone is not pb_off.seen_cone
    assert off.vx > 0.0
    for on in ("always", "reach"):
        cmd, mode, pb, pl = _two_walkers(scale, on)
        assert pb.cone == pb.seen_cone and mode == "optimised"
        assert cmd.vx < -0.9 * scale and abs(cmd.vy) < 0.1 * scale
    # 'reach': once the robot is the horizon's reach from where the run of such cycles
    # began, the way's cone holds again; a cycle that is not in recovery ends the run
    reach = pb.lim.speed * pb.T
    way = replace(pb, cone=pb_off.cone)
    start = pl.retreat_from.copy()
    assert start == pytest.approx(pb.lim.p)
    assert pl._own_cone(way, True, start - [0.99 * reach, 0.0], reach).cone == pb.seen_cone
    assert pl._own_cone(way, True, start - [1.01 * reach, 0.0], reach) is way
    assert pl._own_cone(way, False, start, reach) is way and pl.retreat_from is None
