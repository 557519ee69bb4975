"""Episodes of the pure world core: outcomes, metrics, messages."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.world.core import WorldCore
from shared import codec
from shared.scenario import load_scenario
from shared.topics import CLOCK, EVENTS, ODOM, TARGET, TRUTH

from ..conftest import SCENARIOS
from .util import make_scenario


def toward(core: WorldCore, speed: float | None = None) -> tuple[float, float]:
    d = core.tgt_p - core.p
    s = (speed or core.max_speed) / max(float(np.hypot(*d)), 1e-12)
    return float(d[0] * s), float(d[1] * s)


def run(core: WorldCore, policy, status="straight", max_steps=100_000) -> str:
    for _ in range(max_steps):
        if core.done:
            break
        core.step(*policy(core), cmd_status=status)
    return core.status


def test_straight_line_to_the_goal_is_a_success_with_the_straight_path_length():
    core = WorldCore(make_scenario(target={"at": [40.0, 90.0]}))    # 50 cm from (10, 50)
    assert run(core, toward) == "success"
    m = core.outcome_event().data
    assert m["outcome"] == "success" and m["straight_distance"] == pytest.approx(50.0)
    # stops within the 2 cm tolerance: the path is the distance minus at most that
    assert 50.0 - 2.0 <= m["path_length"] <= 50.0
    assert m["final_distance"] <= 2.0
    assert m["arrival_time"] == pytest.approx(core.k * 0.1) == pytest.approx(m["time"])
    assert m["arrival_time"] == pytest.approx(math.ceil((50 - 2) / 0.5) * 0.1)
    assert m["smoothness"] == pytest.approx(0.0, abs=1e-9)
    assert m["min_clearance"] is None and m["collided_with"] is None
    assert m["steps"] == core.k and m["commands"] == core.k


def test_driving_into_an_obstacle_is_a_collision():
    obs = [{"shape": "rect", "width": 4, "height": 20, "theta_deg": 10, "at": [50, 50]}]
    core = WorldCore(make_scenario(obstacles=obs))
    assert run(core, toward) == "collision"
    ev = core.outcome_event()
    assert ev.kind == "collision" and ev.data["collided_with"] == 0
    assert ev.data["arrival_time"] is None and ev.data["min_clearance"] < 0
    assert 45.0 < core.p[0] < 50.0                      # stopped at the rectangle's face
    assert "obstacle 0" in ev.detail


def test_standing_still_is_a_timeout():
    core = WorldCore(make_scenario(time_limit=3.0))
    assert run(core, lambda c: (0.0, 0.0)) == "timeout"
    m = core.metrics()
    assert core.k == 30 and m["steps"] == 30 and m["time"] == pytest.approx(3.0)
    assert m["path_length"] == 0.0 and m["arrival_time"] is None


def test_blocked_commands_for_blocked_timeout_end_the_episode():
    core = WorldCore(make_scenario(), blocked_timeout=1.0)
    for _ in range(9):
        core.step(0.0, 0.0, cmd_status="blocked")
    core.step(0.0, 0.0, cmd_status="optimised")       # interrupts the streak
    for _ in range(9):
        core.step(0.0, 0.0, cmd_status="blocked")
    core.step(0.0, 0.0)                              # no command: neither breaks nor blocks
    assert core.status == "running"
    core.step(0.0, 0.0, cmd_status="blocked")        # 11 steps = 1.1 s since the streak began
    assert core.status == "blocked"
    ev = core.outcome_event()
    assert ev.kind == "blocked" and ev.data["outcome"] == "blocked"
    assert core.truth().status == "timeout"          # the truth contract has no "blocked"


def test_commands_are_clamped_to_max_speed():
    core = WorldCore(make_scenario())
    core.step(30.0, 40.0, cmd_status="straight")
    od = core.odom()
    assert (od.vx, od.vy) == pytest.approx((3.0, 4.0))
    assert (od.x, od.y) == pytest.approx((10.3, 50.4))
    core.step(float("nan"), 1.0)
    assert core.bad_commands == 1 and core.odom().vx == 0.0


def test_min_clearance_and_unsafe_time_passing_an_obstacle():
    """Along y = 50 past a circle r 2 at (50, 55): closest approach 5 - 2 - 1 = 2."""
    obs = [{"shape": "circle", "radius": 2, "at": [50, 55]}]
    core = WorldCore(make_scenario(obstacles=obs), safety_distance=3.0)
    assert run(core, lambda c: (5.0, 0.0)) == "success"
    m = core.metrics()
    assert m["min_clearance"] == pytest.approx(2.0, abs=1e-9)
    # clearance < 3 where |x - 50| < sqrt(6^2 - 5^2) = 3.32 cm: 6.63 cm at 5 cm/s = 1.33 s,
    # counted per step (0.1 s)
    assert 1.2 <= m["unsafe_time"] <= 1.5
    assert m["safety_distance"] == 3.0


def test_smoothness_is_total_turning_over_path_length():
    core = WorldCore(make_scenario())
    for _ in range(10):
        core.step(5.0, 0.0, cmd_status="straight")
    for _ in range(10):
        core.step(0.0, 5.0, cmd_status="straight")
    for _ in range(3):
        core.step(0.0, 0.0, cmd_status="straight")   # standing still: no heading, no turn
    for _ in range(10):
        core.step(-5.0, 0.0, cmd_status="straight")
    m = core.metrics()
    assert m["path_length"] == pytest.approx(15.0)
    assert m["turning"] == pytest.approx(math.pi)
    assert m["smoothness"] == pytest.approx(math.pi / 15.0)


def test_plan_ms_percentiles_and_missed_deadlines():
    core = WorldCore(make_scenario())
    values = [float(v) for v in range(1, 101)]
    for v in values:
        core.step(0.0, 0.0, cmd_status="straight", plan_ms=v)
    core.step(0.0, 0.0, deadline_missed=True)
    core.step(0.0, 0.0, deadline_missed=True)
    m = core.metrics()
    assert m["plan_ms_p50"] == pytest.approx(np.percentile(values, 50))
    assert m["plan_ms_p99"] == pytest.approx(np.percentile(values, 99))
    assert m["deadlines_missed"] == 2 and m["commands"] == 100


def test_messages_carry_step_time_and_round_trip():
    sc = load_scenario(SCENARIOS / "mixed20-15.yaml")
    core = WorldCore(sc, 2)
    for _ in range(7):
        core.step(*toward(core), cmd_status="straight")
    tr, od, tg, ck = core.truth(), core.odom(), core.target(), core.clock("lockstep")
    for msg in (tr, od, tg, ck):
        assert msg.seq == 7 and msg.stamp == pytest.approx(0.7)
    assert ck.mode == "lockstep" and ck.dt == 0.1
    assert od.radius == 1.5 and od.max_speed == 5.0 and od.dt == 0.1
    assert od.geofence.model_dump() == {"xmin": 0.0, "xmax": 100.0, "ymin": 0.0, "ymax": 100.0}
    assert len(tr.obstacles) == 35 and sum(o.moving for o in tr.obstacles) == 15
    assert (tr.robot.x, tr.robot.y) == (od.x, od.y) and tr.status == "running"
    assert (tg.x, tg.y, tg.tolerance) == (94.53, 96.29, 2.0)
    for topic, msg in ((TRUTH, tr), (ODOM, od), (TARGET, tg), (CLOCK, ck)):
        assert codec.encode(codec.decode(topic, codec.encode(msg))) == codec.encode(msg)
    start = core.episode_start_event("lockstep")
    assert start.kind == "episode_start" and start.data["obstacles"] == 35
    with pytest.raises(RuntimeError):
        core.outcome_event()


def test_a_moving_target_is_followed_and_reached():
    core = WorldCore(load_scenario(SCENARIOS / "dynamic-target.yaml"))
    t0 = core.target()
    assert (t0.x, t0.y) == (85.0, 73.52) and (t0.vx, t0.vy) != (0.0, 0.0)
    assert run(core, toward) == "success"
    m = core.outcome_event().data
    # the target came towards the robot: less travel than the initial distance
    assert m["path_length"] < m["straight_distance"] == pytest.approx(95.13, abs=0.005)
    ev = core.outcome_event()
    assert codec.decode(EVENTS, codec.encode(ev)).data == ev.data


def test_same_seed_same_episode_and_reset():
    sc = load_scenario(SCENARIOS / "dynamic45.yaml")
    a, b = WorldCore(sc, 3), WorldCore(sc, 3)
    for _ in range(50):
        a.step(*toward(a, 2.0), cmd_status="straight")
        b.step(*toward(b, 2.0), cmd_status="straight")
    assert codec.encode(a.truth()) == codec.encode(b.truth())
    a.reset()
    assert a.k == 0 and a.path_length == 0.0 and tuple(a.p) == sc.robot.start
    assert codec.encode(a.truth()) == codec.encode(WorldCore(sc, 3).truth())


def test_a_finished_episode_does_not_move():
    core = WorldCore(make_scenario(time_limit=0.2))
    core.step(1.0, 0.0)
    core.step(1.0, 0.0)
    assert core.status == "timeout"
    p, k = core.p.copy(), core.k
    assert core.step(5.0, 0.0) == "timeout" and core.k == k and np.all(core.p == p)
    assert core.odom().vx == 0.0
