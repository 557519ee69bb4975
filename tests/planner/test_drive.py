"""The tracking controller: a holonomic planner's choice followed by a unicycle base."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.compose import run_episode
from services.planner.drive import to_base, track
from services.world.drive import arc_poses
from shared.messages import Odometry, VelocityCommand
from shared.scenario import load_scenario

from ..conftest import SCENARIOS


def odom(**kw) -> Odometry:
    base = dict(stamp=0.0, x=0.0, y=0.0, radius=1.0, max_speed=5.0, dt=0.1,
                drive="unicycle", max_omega=5.0, theta=0.3)
    return Odometry(**{**base, **kw})


def test_the_base_heads_along_the_planners_direction_after_one_step():
    o = odom(max_omega=10.0)
    vx, vy = 4.0 * math.cos(0.6), 4.0 * math.sin(0.6)        # 0.3 rad off the heading
    v, w = track(vx, vy, o)
    p, th = arc_poses(0.0, 0.0, o.theta, v, w, np.array([o.dt]))
    assert th[0] == pytest.approx(0.6, abs=1e-12)            # aligned: no swing back
    L, e = 4.0 * o.dt, 0.3                                    # within L tan(e/2) of the point
    assert np.hypot(*(p[0] - [vx * o.dt, vy * o.dt])) <= L * math.tan(e / 2) + 1e-12
    assert v <= o.max_speed and abs(w) <= o.max_omega


def drive(vx: float, vy: float, o: Odometry, steps: int) -> tuple[list[float], float]:
    """Headings after each step and the distance made along (vx, vy) by a unicycle base
    following the constant world velocity (vx, vy) with the tracking controller."""
    from services.world.drive import UnicycleBase

    base = UnicycleBase(max_speed=o.max_speed, max_omega=o.max_omega, theta0=o.theta)
    p, out = np.zeros(2), []
    for _ in range(steps):
        v, w = track(vx, vy, o.model_copy(update={"x": p[0], "y": p[1], "theta": base.theta}))
        v, w = base.limit(v, w, o.dt)
        xy, th = base.path(p, v, w, np.array([1.0]), o.dt)
        p = xy[0]
        base.commit(th[0], v, w)
        out.append(base.theta)
    u = np.array([vx, vy]) / math.hypot(vx, vy)
    return out, float(p @ u)


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_a_constant_command_off_the_heading_settles_instead_of_swinging(scale):
    # a point one period ahead turns the heading by twice the bearing: the bearing comes
    # back with the other sign every step and the turn-rate limit slows each arc
    o = odom(max_speed=5.0 * scale, radius=1.0 * scale, theta=0.0, max_omega=3.0)
    c = 0.5                                                   # rad off the heading
    heads, along = drive(4.0 * scale * math.cos(c), 4.0 * scale * math.sin(c), o, 20)
    assert max(abs(h - c) for h in heads[5:]) < 1e-9
    assert along >= 0.9 * 4.0 * scale * 20 * o.dt              # >= 90 % of the planner's way


def test_acceleration_limit_caps_forward_speed_and_points_at_the_goal():
    o = odom(max_accel=10.0, forward=1.0)
    v, w = track(5.0 * math.cos(0.5), 5.0 * math.sin(0.5), o)
    assert v == pytest.approx(1.0 + 10.0 * 0.1)
    assert w == pytest.approx(0.2 / 0.1)                     # the bearing, 0.2 rad, in one step


def test_commands_are_converted_only_for_a_unicycle_world_frame():
    cmd = VelocityCommand(stamp=0.0, vx=0.0, vy=3.0, status="optimised")
    body = to_base(cmd, odom(theta=0.0))
    assert body.frame == "body" and body.forward == 0.0 and body.omega > 0.0   # turns first
    assert (body.vx, body.vy, body.status) == (0.0, 3.0, "optimised")
    holo = odom(drive="holonomic", max_omega=0.0)
    assert to_base(cmd, holo) is cmd
    already = cmd.model_copy(update={"frame": "body", "forward": 1.0})
    assert to_base(already, odom()) is already
    assert track(math.nan, 0.0, odom()) == (0.0, 0.0)


@pytest.mark.slow
def test_goa_reaches_the_target_in_static30_with_a_unicycle_robot():
    sc = load_scenario(SCENARIOS / "static30.yaml")
    sc = sc.model_copy(update={"robot": sc.robot.model_copy(update={"drive": "unicycle"})})
    ep = run_episode(sc, seed=1, planner="goa")
    assert ep.result["outcome"] == "success", ep.result
    assert ep.result["min_clearance"] > 0.0


def test_unicycle_lockstep_over_zenoh_equals_the_cores_in_one_process(router_endpoint, tmp_path):
    """The world, sensing, tracking and planner services with a unicycle robot that must
    turn round first: step for step the same as services.compose (body-frame commands
    made in the planner service, applied by the world service)."""
    from shared.scenario import load_scenario

    from ..system.pipeline import run_pipeline
    from ..world.util import write_scenario

    path = write_scenario(
        tmp_path / "turn.yaml", bounds={"xmin": 0, "xmax": 40, "ymin": 0, "ymax": 40},
        robot={"start": [6.0, 20.0], "radius": 1.0, "max_speed": 5.0, "drive": "unicycle",
               "start_heading_deg": 150.0},
        target={"at": [16.0, 21.0]}, time_limit=20.0,
        obstacles=[{"shape": "circle", "radius": 1.5, "at": [11.0, 20.5]}])
    rec = run_pipeline(router_endpoint, str(path), seed=2, wall_timeout_s=60.0)
    ep = run_episode(load_scenario(path), seed=2)
    assert rec.outcome is not None and ep.outcome.kind == "success"
    zen = rec.trajectory()
    assert zen == ep.trajectory[: len(zen)] and len(zen) == ep.outcome.data["steps"] + 1
    assert rec.outcome.data["path_length"] == pytest.approx(ep.outcome.data["path_length"], abs=1e-9)
    headings = [o.theta for o in rec.odom]
    assert headings[0] == pytest.approx(math.radians(150.0)) and abs(headings[-1]) < math.pi / 2


def test_the_arc_never_takes_the_disc_over_the_geofence_where_the_point_does_not():
    fence = {"xmin": 0.0, "xmax": 10.0, "ymin": 0.0, "ymax": 10.0}
    # heading +y along the east wall, 1.005 from it (radius 1): the planner's point up and
    # to the left is inside, but the arc towards it swings out to the right first
    o = odom(x=8.995, y=5.0, theta=math.pi / 2 - 0.3, geofence=fence, max_omega=10.0)
    vx, vy = 4.0 * math.cos(math.pi / 2 + 0.1), 4.0 * math.sin(math.pi / 2 + 0.1)
    free = track(vx, vy, odom(x=8.995, y=5.0, theta=math.pi / 2 - 0.3, max_omega=10.0))
    assert free[0] > 0.0
    v, w = track(vx, vy, o)
    assert v == 0.0 and w > 0.0                              # turns towards it on the spot
    # away from the wall the same choice is followed on its arc
    v2, _ = track(vx, vy, o.model_copy(update={"x": 5.0}))
    assert v2 == pytest.approx(free[0])
