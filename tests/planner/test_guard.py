"""The command guard (services/planner/guard.py): every command is checked against what the
robot has seen before it leaves for the base, in any unit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner.guard import CommandGuard, GuardOptions, for_base
from shared.messages import Bounds, ObstacleList, Odometry, TrackedObstacle, VelocityCommand


def odom(scale: float = 1.0, **kw) -> Odometry:
    base = dict(stamp=0.0, x=0.0, y=0.0, radius=1.0 * scale, max_speed=5.0 * scale, dt=0.1)
    return Odometry(**{**base, **kw})


def wall_points(x: float, scale: float = 1.0) -> list[list[float]]:
    """A wall x = const seen as returns every 0.1 (scaled), y in [-3, 3]."""
    return [[x * scale, y * scale] for y in np.arange(-3.0, 3.01, 0.1)]


def cmd(vx: float, vy: float = 0.0, **kw) -> VelocityCommand:
    return VelocityCommand(stamp=0.0, vx=vx, vy=vy, **kw)


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_a_step_into_a_seen_wall_is_slowed_to_stop_short_of_it(scale):
    # robot surface 0.3 from the wall; a full step (0.5) would go 0.2 into it
    o = odom(scale)
    lst = ObstacleList(stamp=0.0, static_points=wall_points(1.3, scale))
    g = CommandGuard()
    out, events = g.check(cmd(5.0 * scale), o, lst)
    assert 0.0 < out.vx < 5.0 * scale                   # slowed, not stopped: part is free
    gap = 1.3 * scale - (out.vx * o.dt) - o.radius
    assert gap >= 0.05 * o.radius - 1e-12                # the margin is kept
    assert [e.kind for e in events] == ["guard"] and g.interventions == 1
    # the next intervention in a row says nothing new; a free command ends the stretch
    out2, ev2 = g.check(cmd(5.0 * scale), o, lst)
    assert out2.vx == out.vx and ev2 == []
    free, ev3 = g.check(cmd(-5.0 * scale), o, lst)
    assert free.vx == -5.0 * scale and ev3 == [] and not g.active


def test_a_free_command_passes_unchanged_and_moving_away_from_contact_is_allowed():
    o = odom()
    far = ObstacleList(stamp=0.0, static_points=wall_points(3.0))
    c = cmd(5.0)
    assert CommandGuard().check(c, o, far)[0] is c
    # already touching (0.01 from the wall): backing off is admitted whole
    touching = ObstacleList(stamp=0.0, static_points=wall_points(1.01))
    back = cmd(-5.0)
    assert CommandGuard().check(back, o, touching)[0] is back
    # sliding along the wall at the same distance is not refused either
    along = cmd(0.0, 5.0)
    assert CommandGuard().check(along, o, touching)[0].vy == pytest.approx(5.0)


def test_a_mover_coming_into_the_step_slows_the_robot():
    o = odom()
    # a disc of radius 0.5 at x = 2.2 coming at 3 /s: at 0.1 s its surface is at 1.4
    mover = TrackedObstacle(id=1, x=2.2, y=0.0, vx=-3.0, radius=0.5, motion="moving")
    out, _ = CommandGuard().check(cmd(5.0), o, ObstacleList(stamp=0.0, obstacles=[mover]))
    assert out.vx < 5.0
    # the same disc standing there (static track, no static returns): a full step is free
    still = mover.model_copy(update={"vx": 0.0, "motion": "static"})
    c = cmd(5.0)
    assert CommandGuard().check(c, o, ObstacleList(stamp=0.0, obstacles=[still]))[0] is c


def test_static_tracks_yield_to_the_static_returns_when_there_are_some():
    # a fitted box over free space in front; the returns say the wall is far
    o = odom()
    box = TrackedObstacle(id=2, x=1.6, y=0.0, shape="box", length=0.4, width=2.0,
                          radius=1.0, motion="static")
    c = cmd(5.0)
    lst = ObstacleList(stamp=0.0, obstacles=[box], static_points=wall_points(4.0))
    assert CommandGuard().check(c, o, lst)[0] is c
    alone = ObstacleList(stamp=0.0, obstacles=[box])
    assert CommandGuard().check(c, o, alone)[0].vx < 5.0


def test_the_geofence_counts_and_a_disabled_guard_passes_everything():
    o = odom(geofence=Bounds(xmin=-10, xmax=1.3, ymin=-10, ymax=10))
    c = cmd(5.0)
    assert CommandGuard().check(c, o, None)[0].vx < 5.0
    assert CommandGuard(GuardOptions(enabled=False)).check(c, o, None)[0] is c


def test_a_unicycle_that_cannot_brake_in_time_is_slowed_earlier():
    # forward 4 /s now, deceleration 10 /s^2: a full step (0.4) then 0.8 to stop, while
    # the wall is 1.0 ahead of the robot's surface: the step alone would be free
    o = odom(drive="unicycle", theta=0.0, forward=4.0, max_accel=10.0, max_omega=5.0)
    lst = ObstacleList(stamp=0.0, static_points=wall_points(2.0))
    out, _ = for_base(cmd(4.0), o, lst, CommandGuard())
    assert out.frame == "body" and out.forward < 4.0
    # it can still stop: braking from the reachable speed ends short of the wall
    v = max(o.forward - o.max_accel * o.dt, out.forward)
    travel = v * o.dt + v * v / (2 * o.max_accel)
    assert 2.0 - travel - o.radius >= 0.05 * o.radius - 1e-9
    # with no acceleration limit the same step is free
    o2 = o.model_copy(update={"max_accel": 0.0})
    assert for_base(cmd(4.0), o2, lst, CommandGuard())[0].forward == pytest.approx(4.0)


class Straight:
    """A test planner that drives at full speed straight at the target, blind."""

    name = "straight-test"

    def __init__(self, settings):
        pass

    def reset(self):
        pass

    def plan(self, now, odom, target, obstacles):
        from services.planner.base import PlanResult
        from shared.messages import PlanDebug

        dx, dy = target.x - odom.x, target.y - odom.y
        d = math.hypot(dx, dy) or 1.0
        v = min(odom.max_speed, d / odom.dt)
        return PlanResult(cmd=VelocityCommand(stamp=now, vx=v * dx / d, vy=v * dy / d,
                                              planner=self.name, status="straight"),
                          debug=PlanDebug(stamp=now, planner=self.name, mode="straight"), events=[])


@pytest.mark.parametrize("drive", ["holonomic", "unicycle"])
def test_a_blind_planner_hits_the_square_and_the_guard_stops_it_short(monkeypatch, drive):
    from services.compose import run_episode
    from services.planner import base
    from shared.scenario import load_scenario
    from tests.evaluation.conftest import TINY

    base.load_plugins()
    monkeypatch.setitem(base.PLANNERS, "straight-test", Straight)
    sc = load_scenario(TINY)
    robot = {"drive": drive, **({"max_accel": 20.0} if drive == "unicycle" else {})}
    sc = sc.model_copy(update={"robot": sc.robot.model_copy(update=robot), "time_limit": 8.0,
                               "obstacles": sc.obstacles[:1]})          # the square only
    off = run_episode(sc, seed=1, planner="straight-test", roundtrip=False,
                      overrides={"planner": {"guard": {"enabled": False}}})
    on = run_episode(sc, seed=1, planner="straight-test", roundtrip=False)
    assert off.outcome.kind == "collision"
    assert on.outcome.kind != "collision" and on.outcome.data["min_clearance"] > 0.0
    assert [e.kind for e in on.events].count("guard") >= 1


def test_what_the_laser_cannot_see_now_is_remembered_and_what_it_sees_replaces_it():
    # a 180-degree laser looking along +x; a wall at x = -1.3 (behind) seen earlier
    g = CommandGuard()
    pose = {"x": 0.0, "y": 0.0, "theta": math.pi}
    seen_before = ObstacleList(stamp=0.0, seq=1, sensor_pose=pose, range_max=10.0,
                               fov=[-math.pi / 2, math.pi / 2], static_points=wall_points(-1.3))
    g.check(cmd(0.0), odom(), seen_before)                       # (stands: only remembers)
    ahead = dict(pose, theta=0.0)
    now = ObstacleList(stamp=0.1, seq=2, sensor_pose=ahead, range_max=10.0,
                       fov=[-math.pi / 2, math.pi / 2], static_points=wall_points(3.0))
    back, events = g.check(cmd(-5.0), odom(stamp=0.1), now)
    assert back.vx > -5.0 and [e.kind for e in events] == ["guard"]
    # looking back at the place where the wall was, and seeing nothing there: forgotten
    empty_back = ObstacleList(stamp=0.2, seq=3, sensor_pose=pose, range_max=10.0,
                              fov=[-math.pi / 2, math.pi / 2])
    c = cmd(-5.0)
    assert g.check(c, odom(stamp=0.2), empty_back)[0] is c


def unicycle(scale: float = 1.0, **kw) -> Odometry:
    return odom(scale, drive="unicycle", max_omega=3.0, **kw)


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_a_unicycle_turning_on_the_spot_drives_out_of_a_movers_way(scale):
    # heading +x, the planner wants -y (a quarter turn: 0.52 s at 3 rad/s); a disc comes
    # down the y axis at 3 /s from 2.5 above: at rest, the robot is hit within the turn
    o = unicycle(scale)
    mover = TrackedObstacle(id=1, x=0.0, y=2.5 * scale, vy=-3.0 * scale, radius=0.5 * scale,
                            motion="moving")
    lst = ObstacleList(stamp=0.0, obstacles=[mover])
    intent = cmd(0.0, -5.0 * scale)
    g = CommandGuard()
    out, events = for_base(intent, o, lst, g)
    assert out.frame == "body" and out.omega < 0.0           # still turning towards -y
    assert out.forward != 0.0                                # but no longer standing
    assert [e.kind for e in events] == ["guard"] and g.evasions == 1 and g.evading
    # standing would be hit, the chosen speed keeps the robot clear over the turn
    rest = CommandGuard(GuardOptions(evade=False))
    stood, _ = for_base(intent, o, lst, rest)
    assert stood.forward == 0.0
    from services.planner.guard import Scene, held_paths, turn_time
    H = turn_time(intent, o)
    t = np.linspace(0.0, H, 41)[1:]
    scene = Scene.of(o, lst, np.zeros((0, 2)), math.inf)
    clear = scene.clearance(held_paths(o, np.array([0.0, out.forward]), out.omega, t), t, o.radius)
    assert clear[0] < 0.0 < clear[1]


def test_a_turn_on_the_spot_nothing_comes_to_is_left_alone_and_holonomic_never_evades():
    o = unicycle()
    far = TrackedObstacle(id=1, x=0.0, y=20.0, vy=-1.0, radius=0.5, motion="moving")
    lst = ObstacleList(stamp=0.0, obstacles=[far])
    out, _ = for_base(cmd(0.0, -5.0), o, lst, CommandGuard())
    assert out.forward == 0.0 and out.omega < 0.0
    # a holonomic robot's command is the planner's (here free: it steps aside)
    near = far.model_copy(update={"y": 2.5, "vy": -3.0})
    away = cmd(5.0, 0.0)
    assert for_base(away, odom(), ObstacleList(stamp=0.0, obstacles=[near]), CommandGuard())[0] is away
