"""goa-mpc's heading for a laser with a blind sector (goa_mpc/look.py): the blind sector
faces where the least space is unseen (in a corridor, the nearer wall), the way the
robot goes stays in view, and nothing turns with a laser all round, a unicycle, a base
that reports no turn rate or a laser that does not turn with the robot. In cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.goa_mpc.look import Look, exposure, free_range
from services.planner.obstacles import blind_cone

FOV_270 = [-0.75 * math.pi, 0.75 * math.pi]


def _scene(scale, theta=0.0, y=1.5, fov=FOV_270, sensor_theta=None, **odom):
    """A 0.3 m robot at 1 m/s (x scale) in a 24 x 3 m corridor (its geofence), heading
    ``theta``, the laser facing ``sensor_theta`` (default: the heading)."""
    R, vmax, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=24.0 * scale, ymin=0.0, ymax=3.0 * scale)
    x, yy = 10.0 * scale, y * scale
    od = m.Odometry(stamp=0.0, seq=0, x=x, y=yy, radius=R, max_speed=vmax, dt=dt, geofence=fence,
                    theta=theta, max_omega=vmax / R, **odom)
    st = theta if sensor_theta is None else sensor_theta
    ol = m.ObstacleList(stamp=0.0, seq=0, sensor_pose=m.Pose2D(x=x, y=yy, theta=st),
                        range_max=10.0 * scale, fov=list(fov))
    return od, ol, R, vmax


def _omega(look, od, ol, R, vmax, travel=(1.0, 0.0), movers=np.zeros((0, 2))):
    least = math.asin(R / (vmax * 2.4))
    return look.omega(od, ol, blind_cone(ol), least, np.zeros((0, 2)), movers,
                      None if travel is None else np.array(travel, float), 16 * R,
                      math.radians(45.0), 0.5, 0.05)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_in_a_corridor_the_blind_sector_turns_to_the_nearer_wall(scale):
    """Facing the way (+x), a 270 deg laser leaves the corridor behind unseen to the
    reach (16 R); facing the far wall, only a sliver beside the nearer one. The heading
    turns there at up to max_omega and stays; the way (+x) stays in view."""
    od, ol, R, vmax = _scene(scale, y=1.2)                 # 0.3 m below the middle
    r = free_range(np.array([od.x, od.y]), np.zeros((0, 2)), od.geofence, 16 * R)
    E = exposure(np.array([0.0, math.pi / 2, -math.pi / 2]), r, math.pi / 4, 16 * R)
    assert E[1] < 0.2 * E[0] and E[1] < E[2]               # far wall up: the least unseen
    look, theta = Look(), 0.0
    for k in range(6):
        od, ol, R, vmax = _scene(scale, theta=theta, y=1.2)
        w = _omega(look, od, ol, R, vmax)
        assert abs(w) <= od.max_omega
        theta += w * od.dt
    assert theta == pytest.approx(math.pi / 2, abs=math.radians(5.0))
    assert look.turns is True and w == pytest.approx(0.0, abs=math.radians(5.0) / od.dt)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_way_the_robot_goes_stays_inside_the_field_of_view(scale):
    """Going -y towards the nearer wall, the blind sector may not face it: the laser turns
    no farther than 90 deg (270 deg field, 45 deg margin) from the way."""
    look, theta = Look(), -math.pi / 2
    for k in range(6):
        od, ol, R, vmax = _scene(scale, theta=theta, y=1.2)
        theta += _omega(look, od, ol, R, vmax, travel=(0.0, -1.0)) * od.dt
    off = abs((theta + math.pi / 2 + math.pi) % (2 * math.pi) - math.pi)
    assert off <= math.pi / 2 + 1e-9


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_a_mover_beside_the_robot_is_kept_in_view(scale):
    """In the middle of the corridor both walls leave the same sliver: a person 1 m away
    at -y decides, the blind sector faces +y."""
    look, theta = Look(), 0.0
    for k in range(6):
        od, ol, R, vmax = _scene(scale, theta=theta)
        person = np.array([[od.x + 0.3 * scale, od.y - 1.0 * scale]])
        theta += _omega(look, od, ol, R, vmax, movers=person) * od.dt
    assert theta == pytest.approx(-math.pi / 2, abs=math.radians(5.0))


def test_nothing_turns_all_round_on_a_unicycle_without_a_turn_rate_or_a_fixed_laser():
    od, ol, R, vmax = _scene(1.0, fov=[-math.pi, math.pi])
    assert _omega(Look(), od, ol, R, vmax) == 0.0                      # all round
    od, ol, R, vmax = _scene(1.0, drive="unicycle")
    assert _omega(Look(), od, ol, R, vmax) == 0.0                      # the drive's heading
    od, ol, R, vmax = _scene(1.0)
    assert _omega(Look(), od.model_copy(update={"max_omega": 0.0}), ol, R, vmax) == 0.0
    look = Look()
    assert _omega(look, od, ol, R, vmax) != 0.0
    od2, ol2, _, _ = _scene(1.0, theta=0.5, sensor_theta=0.0)          # robot turned, laser not
    assert _omega(look, od2, ol2, R, vmax) == 0.0 and look.turns is False


def _planner_cmd(fov, look, scale=1.0):
    od, ol, R, vmax = _scene(scale, fov=fov)
    ol = ol.model_copy(update={"obstacles": [m.TrackedObstacle(
        id=1, x=od.x + 3.0 * scale, y=od.y + 0.5 * scale, vx=-1.0 * scale, radius=0.045 * scale,
        motion="moving", hits=5)]})
    pl = GoaMpcPlanner({"seed": 3, "options": {"goa-mpc": {"look": look}}})
    tg = m.Target(stamp=0.0, x=20.0 * scale, y=1.5 * scale, tolerance=0.3 * scale)
    return pl.plan(0.0, od, tg, ol).cmd


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_heading_leaves_the_translation_as_it_was(scale):
    """The heading is chosen beside the knots: the same (vx, vy) with and without it, a
    turn with a 270 deg laser, and with a laser all round the very same command."""
    on, off = _planner_cmd(FOV_270, True, scale), _planner_cmd(FOV_270, False, scale)
    assert (on.vx, on.vy) == (off.vx, off.vy) and on.omega != 0.0 and off.omega == 0.0
    round_on = _planner_cmd([-math.pi, math.pi], True, scale)
    assert round_on == _planner_cmd([-math.pi, math.pi], False, scale) and round_on.omega == 0.0


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_with_the_laser_turned_the_translation_keeps_out_of_the_way_s_blind_sector(scale):
    """Once the laser is seen turning with the robot, the local problem's blind sector is
    the one a laser facing the route's way (+x) would have (the robot does not back away
    along its way while it looks aside); look_way false: the laser's own."""
    def cones(look_way):
        pl = GoaMpcPlanner({"seed": 3, "options": {"goa-mpc": {"look_way": look_way}}})
        tg = m.Target(stamp=0.0, x=20.0 * scale, y=1.5 * scale, tolerance=0.3 * scale)
        for k, th in enumerate((0.0, 0.8)):
            od, ol, R, vmax = _scene(scale, theta=th)
            od = od.model_copy(update={"stamp": 0.25 * k, "seq": k})
            ol = ol.model_copy(update={"stamp": 0.25 * k, "seq": k})
            pl.plan(0.25 * k, od, tg, ol)
        pb = pl.last[0].__self__
        P, p = pb.route.path, pb.lim.p
        d = P[np.hypot(*(P - p[None]).T) > pb.R][0] - p                # the route's way
        return pb.cone, pb.seen_cone, math.atan2(d[1], d[0])
    (way, seen, a), (own, seen2, _) = cones(True), cones(False)
    assert abs(math.cos(a)) > 0.5                                      # ahead, not aside
    assert way[0] == pytest.approx(a + math.pi) and way[1] == pytest.approx(math.pi / 4)
    assert seen[0] == pytest.approx(0.8 + math.pi) and own == seen2 == seen


def _drive_to(scale, fade):
    """Steps (dt 0.1 s) a 0.3 m robot at 1 m/s (x scale) takes to a target 4 m away in an
    empty 10 m room."""
    R, vmax, dt = 0.3 * scale, 1.0 * scale, 0.1
    fence = m.Bounds(xmin=0.0, xmax=10.0 * scale, ymin=0.0, ymax=10.0 * scale)
    pl = GoaMpcPlanner({"seed": 2, "options": {"goa-mpc": {"smooth_goal_fade": fade}}})
    p, goal = np.array([3.0, 5.0]) * scale, np.array([7.0, 5.0]) * scale
    for k in range(200):
        od = m.Odometry(stamp=k * dt, seq=k, x=float(p[0]), y=float(p[1]), radius=R,
                        max_speed=vmax, dt=dt, geofence=fence)
        ol = m.ObstacleList(stamp=k * dt, seq=k, sensor_pose=m.Pose2D(x=float(p[0]), y=float(p[1])),
                            range_max=10.0 * scale, fov=[-math.pi, math.pi])
        out = pl.plan(k * dt, od, m.Target(stamp=k * dt, x=float(goal[0]), y=float(goal[1]),
                                           tolerance=R), ol)
        if out.cmd.status == "arrived":
            return k
        p = p + dt * np.array([out.cmd.vx, out.cmd.vy])
    return 200


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_robot_drives_into_the_target_rather_than_creeping(scale):
    """3.7 m to the tolerance at 1 m/s: 37 periods at full speed. With the knot changes at
    the target faded (``smooth_goal_fade``), stopping there costs nothing and the robot
    keeps its speed to about 1 m from it (43 periods); without, it crept in at distance /
    horizon from 2.4 m on (53)."""
    fast, slow = _drive_to(scale, True), _drive_to(scale, False)
    assert fast <= 37 + 8 and slow >= fast + 8
