"""The unicycle (differential-drive) base: pure pursuit, limits, exact arcs, swept
collisions and odometry."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.world.core import WorldCore
from services.world.drive import UnicycleBase, arc_poses, pursue

from .util import make_scenario


def unicycle_core(obstacles=(), start=(10.0, 50.0), heading_deg=0.0, **robot) -> WorldCore:
    spec = {"start": list(start), "drive": "unicycle", "start_heading_deg": heading_deg, **robot}
    return WorldCore(make_scenario(robot=spec, obstacles=list(obstacles)), seed=0)


@pytest.mark.parametrize("bearing_deg", [0.0, 10.0, -30.0, 44.0])
def test_pursuit_arc_ends_on_the_chosen_point(bearing_deg):
    L, dt, theta = 0.4, 0.1, 0.7
    a = theta + math.radians(bearing_deg)
    dx, dy = L * math.cos(a), L * math.sin(a)
    v, w = pursue(dx, dy, theta, dt, max_speed=100.0, max_omega=100.0)
    p, th = arc_poses(0.0, 0.0, theta, v, w, np.array([dt]))
    assert p[0] == pytest.approx([dx, dy], abs=1e-12)
    assert th[0] == pytest.approx(theta + 2 * math.radians(bearing_deg))


def test_pursuit_limits_keep_the_arc_and_far_points_turn_in_place():
    v1, w1 = pursue(1.0, 0.5, 0.0, 0.1, max_speed=100.0, max_omega=100.0)
    v2, w2 = pursue(1.0, 0.5, 0.0, 0.1, max_speed=2.0, max_omega=100.0)
    assert v2 == pytest.approx(2.0) and w2 / v2 == pytest.approx(w1 / v1)   # same curvature
    v3, w3 = pursue(1.0, 0.5, 0.0, 0.1, max_speed=100.0, max_omega=1.0)
    assert abs(w3) == pytest.approx(1.0) and w3 / v3 == pytest.approx(w1 / v1)
    v, w = pursue(-1.0, 0.1, 0.0, 0.1, max_speed=5.0, max_omega=2.0)   # behind: turn first
    assert v == 0.0 and w == pytest.approx(2.0)
    assert pursue(0.0, 0.0, 0.0, 0.1, 5.0, 2.0) == (0.0, 0.0)


def test_base_limits_speed_turn_rate_and_acceleration():
    b = UnicycleBase(max_speed=5.0, max_omega=2.0, max_accel=10.0)
    assert b.limit(9.0, -7.0, 0.1) == (1.0, -2.0)          # +a dt from rest, omega clipped
    b.commit(0.0, 1.0, 0.0)
    assert b.limit(9.0, 0.0, 0.1) == (2.0, 0.0)
    assert b.limit(-9.0, 0.0, 0.1) == (0.0, 0.0)           # braking limited too
    assert b.limit(math.nan, 0.0, 0.1) is None
    free = UnicycleBase(max_speed=5.0, max_omega=2.0)
    assert free.limit(9.0, 0.5, 0.1) == (5.0, 0.5)


def test_world_integrates_heading_and_reports_body_velocities():
    core = unicycle_core(max_omega=1.0)
    for _ in range(10):
        core.step(0.0, 0.0, cmd_status="optimised", body=(2.0, 0.5))
    o = core.odom()
    assert o.drive == "unicycle" and o.max_omega == 1.0
    assert o.theta == pytest.approx(0.5) and o.omega == 0.5 and o.forward == 2.0
    assert (o.vx, o.vy) == pytest.approx((2.0 * math.cos(0.5), 2.0 * math.sin(0.5)))
    # the exact arc of radius v / omega = 4 about (10, 54)
    assert (o.x, o.y) == pytest.approx((10.0 + 4 * math.sin(0.5), 54.0 - 4 * math.cos(0.5)))
    assert core.path_length == pytest.approx(10 * 8 * math.sin(0.025))   # chords of the arc


def test_default_turn_rate_is_speed_over_radius_and_start_heading_is_used():
    core = unicycle_core(heading_deg=90.0)
    core.step(0.0, 0.0, body=(0.0, 100.0))
    o = core.odom()
    assert o.max_omega == pytest.approx(5.0)              # max_speed 5 / radius 1
    assert o.theta == pytest.approx(math.pi / 2 + 0.5)


def test_world_frame_command_on_a_unicycle_turns_towards_it():
    core = unicycle_core(heading_deg=90.0, max_omega=1.0)
    core.step(5.0, 0.0)                                   # wants +x, faces +y: turn first
    o = core.odom()
    assert (o.x, o.y) == pytest.approx((10.0, 50.0)) and o.theta < math.pi / 2
    for _ in range(30):
        core.step(5.0, 0.0)
    o = core.odom()
    assert abs(o.theta) < 0.05 and o.x > 12.0 and abs(o.y - 50.0) < 2.0


def test_unicycle_swept_arc_collision_is_caught():
    """Both ends of the step are clear; only the swept arc passes through the obstacle."""
    obs = [{"shape": "circle", "radius": 1.0, "at": [10.0, 58.0]}]
    # three quarters of a turn in one step on the circle of radius 4 about (10, 54): from
    # (10, 50) through (14, 54) and (10, 58) (the obstacle) to (6, 54), both ends clear
    core = unicycle_core(obs, max_speed=1000.0, max_omega=1000.0)
    core.step(0.0, 0.0, cmd_status="straight", body=(4.0 * 1.5 * math.pi / 0.1, 1.5 * math.pi / 0.1))
    assert core.status == "collision" and core.collided_with == 0
    assert core.p[0] > 10.0                               # stopped on the arc, before contact
    # the same command with the obstacle off the arc: clear
    core = unicycle_core([{"shape": "circle", "radius": 1.0, "at": [10.0, 54.0]}],
                         max_speed=1000.0, max_omega=1000.0)
    core.step(0.0, 0.0, cmd_status="straight", body=(4.0 * 1.5 * math.pi / 0.1, 1.5 * math.pi / 0.1))
    assert core.status == "running"
    # sub-step chords lie inside the arc: a slightly smaller (safe) clearance
    assert 2.0 - 0.01 < core.min_clearance <= 2.0


def test_non_finite_body_command_holds_and_is_counted():
    core = unicycle_core()
    core.step(0.0, 0.0, body=(math.inf, 0.0))
    assert core.bad_commands == 1 and (core.odom().x, core.odom().y) == (10.0, 50.0)


def test_world_service_applies_body_frame_commands_to_a_unicycle(hub, tmp_path):
    from services.world.shell import Settings, WorldNode, build_core
    from shared.messages import VelocityCommand
    from shared.topics import CMD, ODOM

    from .util import write_scenario

    path = write_scenario(tmp_path / "u.yaml", robot={"drive": "unicycle", "max_omega": 1.0})
    s = Settings(scenario=str(path), clock_mode="lockstep")
    node = WorldNode(hub.bus(name="world"), s, build_core(s), clock=lambda: 100.0)
    pl = hub.bus(name="planner")
    odoms = []
    pl.subscribe(ODOM, odoms.append, depth=100)
    node.tick(100.0)
    pl.publish(CMD, VelocityCommand(stamp=0.0, seq=0, frame="body", forward=2.0, omega=0.5,
                                    vx=99.0, vy=99.0))              # vx, vy ignored
    node.bus.drain()
    pl.drain()
    o = odoms[-1]
    assert o.seq == 1 and o.drive == "unicycle" and o.theta == pytest.approx(0.05)
    assert o.forward == 2.0 and o.x == pytest.approx(10.0 + 4.0 * math.sin(0.05))


def holonomic_core(**robot) -> WorldCore:
    return WorldCore(make_scenario(robot={"start": [10.0, 50.0], **robot}), seed=0)


def test_a_holonomic_heading_turns_by_the_commands_omega_within_its_limit():
    core = holonomic_core(start_heading_deg=30.0)            # max_speed 5 / radius 1: 5 rad/s
    o = core.odom()
    assert o.drive == "holonomic" and o.theta == pytest.approx(math.radians(30.0))
    assert o.max_omega == pytest.approx(5.0) and core.truth().robot.theta == o.theta
    core.step(1.0, 0.0, turn=2.0)
    o = core.odom()
    assert o.theta == pytest.approx(math.radians(30.0) + 0.2) and o.omega == 2.0
    assert (o.x, o.y) == pytest.approx((10.1, 50.0))        # the translation is the command's
    core.step(0.0, 0.0, turn=-100.0)                         # limited to max_omega
    assert core.odom().theta == pytest.approx(math.radians(30.0) + 0.2 - 0.5)
    core.step(0.0, 0.0, turn=math.nan)                       # not finite: kept
    assert core.odom().omega == 0.0 and core.truth().robot.theta == pytest.approx(
        math.radians(30.0) - 0.3)


def test_a_holonomic_heading_is_kept_without_omega_and_its_limit_is_the_scenarios():
    core = holonomic_core(max_omega=0.5)
    for _ in range(5):
        core.step(2.0, 1.0)
    assert core.odom().theta == 0.0 and core.truth().robot.theta == 0.0
    core.step(0.0, 0.0, turn=3.0)
    assert core.odom().theta == pytest.approx(0.05) and core.odom().max_omega == 0.5
