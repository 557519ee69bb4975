"""Realtime braking of the world shell (the world stands in for the robot base): on a
MemoryHub with an injected wall clock. No fresh command within ``cmd_timeout_s`` -> zero
velocity from the first step past the deadline, counted, with rate-limited events; a fresh
command moves the robot again; a stale command never moves it."""
from __future__ import annotations

import math

import pytest

from services.world.shell import Settings, WorldNode, build_core
from shared.messages import VelocityCommand
from shared.seeding import stream_rng
from shared.topics import CMD, EVENTS, ODOM

from .util import write_scenario


class FakeClock:
    """Wall clock of the world node, s."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class Robot:
    """Plays the planner on the hub: sends commands, records odometry and events."""

    def __init__(self, hub):
        self.bus = hub.bus(name="planner")
        self.odoms: list = []
        self.events: list = []
        self.bus.subscribe(ODOM, self.odoms.append, depth=100_000)
        self.bus.subscribe(EVENTS, self.events.append, depth=100_000)

    def cmd(self, node, vx=5.0, vy=0.0, seq=None):
        """A command for the world's current step (or ``seq``), handled by the world now."""
        self.bus.publish(CMD, VelocityCommand(stamp=node.core.t, seq=node.core.k if seq is None
                                              else seq, vx=vx, vy=vy, status="straight"))
        node.bus.drain()

    def drain(self) -> "Robot":
        self.bus.drain()
        return self

    def brake_events(self, which: str) -> list:
        return [e for e in self.drain().events if e.source == "world"
                and e.data.get("brake") == which]


def make_node(hub, tmp_path, **settings):
    # 80 cm of free space ahead: 160 steps at full speed, the episode does not end here
    path = write_scenario(tmp_path / "s.yaml", target={"at": [90.0, 50.0]})
    s = Settings(scenario=str(path), clock_mode="realtime", **settings)
    clock = FakeClock()
    node = WorldNode(hub.bus(name="world"), s, build_core(s), clock=clock)
    robot = Robot(hub)
    node.tick(clock())                                 # episode start, step 0 published
    return node, clock, robot


def step(node, clock) -> None:
    """Advance the clock to the world's next step time and tick once (one step)."""
    k = node.core.k
    clock.now = max(clock.now, node.next_step_at)
    node.tick(clock())
    assert node.core.k == k + 1


@pytest.mark.parametrize("factor", [1.0, 2.0, 5.0])
def test_default_cmd_timeout_is_two_control_periods(hub, tmp_path, factor):
    node, _, _ = make_node(hub, tmp_path, realtime_factor=factor)
    assert node.period == pytest.approx(0.1 / factor)
    assert node.cmd_timeout == pytest.approx(2 * 0.1 / factor)
    assert node.cmd_max_lag == 2                           # the same deadline in steps
    node2, _, _ = make_node(hub, tmp_path, realtime_factor=factor, cmd_timeout_s=0.7)
    assert node2.cmd_timeout == 0.7 and node2.cmd_max_lag == round(0.7 * factor / 0.1)
    assert Settings.model_fields["cmd_timeout_s"].default is None   # None means the default


def test_commands_stop_zero_velocity_from_the_first_step_past_the_deadline(hub, tmp_path):
    node, clock, robot = make_node(hub, tmp_path)          # period 0.1 s, timeout 0.2 s
    robot.cmd(node)                                        # first command: step at once
    for _ in range(5):
        step(node, clock)
        robot.cmd(node, vx=4.0)                            # a fresh command every step
    assert robot.drain().odoms[-1].vx == 4.0
    last_cmd_at = clock.now
    # commands stop: steps inside the deadline keep the last command ...
    clock.now = last_cmd_at + node.cmd_timeout - 1e-6
    node.tick(clock())
    od = robot.drain().odoms[-1]
    assert od.vx == 4.0 and node.counts["brakes"] == 0
    # ... the first step past it brakes to zero and the robot holds its position
    clock.now = last_cmd_at + node.cmd_timeout + 1e-6
    node.next_step_at = min(node.next_step_at, clock.now)
    node.tick(clock())
    od = robot.drain().odoms[-1]
    assert (od.vx, od.vy) == (0.0, 0.0)
    x_last = od.x
    assert node.counts["brakes"] == 1 and node.counts["braked_steps"] == 1
    start = robot.brake_events("start")
    assert len(start) == 1 and start[0].kind == "stale_inputs"
    assert start[0].data["step"] == od.seq - 1 and start[0].data["x"] == x_last
    assert start[0].data["cmd_age_s"] > node.cmd_timeout
    for _ in range(20):                                    # blind: still, one brake only
        step(node, clock)
        od = robot.drain().odoms[-1]
        assert (od.vx, od.vy, od.x) == (0.0, 0.0, x_last)
    assert node.counts["brakes"] == 1 and node.counts["braked_steps"] == 21
    assert len(robot.brake_events("start")) == 1 and robot.brake_events("end") == []
    # commands resume: the next step moves again
    robot.cmd(node, vx=3.0, vy=1.0)
    step(node, clock)
    od = robot.drain().odoms[-1]
    assert (od.vx, od.vy) == (3.0, 1.0) and od.x > x_last
    end = robot.brake_events("end")
    assert len(end) == 1 and end[0].kind == "info"
    d = end[0].data
    assert d["steps"] == 21 and d["since_step"] == start[0].data["step"]
    assert d["x"] == d["since_x"] == x_last                # held still the whole stretch
    assert node.counts["brakes"] == 1 and node.health_extra()["brakes"] == 1


def test_a_stale_or_repeated_command_never_moves_the_robot(hub, tmp_path):
    node, clock, robot = make_node(hub, tmp_path)
    robot.cmd(node)
    step(node, clock)
    seq = node.core.k
    robot.cmd(node, vx=5.0, seq=seq)
    for _ in range(10):                                    # past the deadline: braking
        step(node, clock)
    x0 = robot.drain().odoms[-1].x
    robot.cmd(node, vx=5.0, seq=seq)                       # the same command again: refused
    robot.cmd(node, vx=5.0, seq=seq - 1)                   # an older one: refused
    assert node.counts["stale_cmds"] == 2
    for _ in range(3):
        step(node, clock)
        assert robot.drain().odoms[-1].x == x0
    assert node.counts["brakes"] == 1
    # a command that arrived fresh but went stale while the world waited is not used
    robot.cmd(node, vx=5.0)
    clock.now += 10 * node.cmd_timeout
    node.next_step_at = clock.now
    node.tick(clock())
    od = robot.drain().odoms[-1]
    assert od.x == x0 and od.vx == 0.0
    assert node.counts["brakes"] == 1   # no fresh command was applied in between: one stretch


def test_no_step_ever_applies_a_stale_command_random_schedules(hub, tmp_path):
    """Random arrival times and tick times: each step applies the newest command iff it
    arrived within the deadline, else zero; positions change only on applied commands."""
    node, clock, robot = make_node(hub, tmp_path, brake_event_period_s=0.0)
    rng = stream_rng(7, "tests.world.brake")
    newest: tuple[float, float, float, int] | None = None  # (arrival wall s, vx, vy, seq)
    stretches, braking, prev = 0, False, None
    for _ in range(400):
        if node.core.done:
            break
        clock.now += float(rng.exponential(0.08))
        if rng.random() < 0.45:                            # a command arrives now
            vx, vy = float(rng.uniform(-1.0, 2.0)), float(rng.uniform(-0.5, 0.5))
            refused = node.counts["stale_cmds"]
            seq = max(0, node.core.k - int(rng.integers(0, 4)))   # up to 3 steps behind
            robot.cmd(node, vx=vx, vy=vy, seq=seq)
            if node.counts["stale_cmds"] == refused:       # seq not newer than the last: refused
                newest = (clock.now, vx, vy, seq)
            continue
        k = node.core.k
        node.tick(clock())
        if node.core.k == k:
            continue                                       # not due yet
        od = robot.drain().odoms[-1]
        fresh = (newest is not None and clock.now - newest[0] <= node.cmd_timeout
                 and k - newest[3] <= 2)                   # arrived in time, for a recent step
        if fresh:
            assert (od.vx, od.vy) == newest[1:3]
            braking = False
        else:
            assert (od.vx, od.vy) == (0.0, 0.0)
            if prev is not None:
                assert (od.x, od.y) == (prev.x, prev.y)    # no movement while braked
            stretches += 0 if braking else 1
            braking = True
        prev = od
    assert stretches >= 5 and node.counts["brakes"] == stretches
    assert node.counts["lagging_cmd_steps"] >= 1
    assert len(robot.brake_events("start")) == stretches    # no rate limit here
    assert len(robot.brake_events("end")) in (stretches, stretches - 1)


def test_a_command_for_an_old_step_does_not_move_the_robot(hub, tmp_path):
    """A planner working through a backlog: its commands arrive in time but were computed
    for odometry more than the deadline (2 steps) back."""
    node, clock, robot = make_node(hub, tmp_path, cmd_timeout_s=0.35, cmd_max_lag_steps=2)
    robot.cmd(node)
    for _ in range(5):                                     # in step: lag 0
        step(node, clock)
        robot.cmd(node, vx=4.0)
    for _ in range(3):                                     # the planner stalls (0.3 s)
        step(node, clock)
    for _ in range(3):                                     # then answers 2 steps behind
        robot.cmd(node, vx=3.0, seq=node.core.k - 2)
        step(node, clock)
    assert robot.drain().odoms[-1].vx == 3.0 and node.counts["brakes"] == 0
    x0 = robot.odoms[-1].x
    step(node, clock)                                      # one more stall: 3 steps behind
    for _ in range(4):
        robot.cmd(node, vx=3.0, seq=node.core.k - 3)       # fresh in time, stale in steps
        step(node, clock)
        od = robot.drain().odoms[-1]
        assert (od.vx, od.vy, od.x) == (0.0, 0.0, x0)
    assert node.counts["brakes"] == 1 and node.counts["lagging_cmd_steps"] == 5
    start = robot.brake_events("start")
    assert start[0].data["reason"] == "lag" and start[0].data["cmd_lag_steps"] == 3
    robot.cmd(node, vx=4.0, seq=node.core.k)               # caught up: moving again
    step(node, clock)
    assert robot.drain().odoms[-1].vx == 4.0
    assert robot.brake_events("end")[0].data["steps"] == 5


def test_brake_events_are_rate_limited_but_every_brake_is_counted(hub, tmp_path):
    node, clock, robot = make_node(hub, tmp_path, brake_event_period_s=5.0,
                                   cmd_timeout_s=0.25)
    for _ in range(6):                                     # 6 stretches within 5 s wall
        robot.cmd(node)
        step(node, clock)                                  # a fresh command: moving
        robot.cmd(node)
        for _ in range(4):
            step(node, clock)                              # 2 moving, then braking
    assert clock.now - 1000.0 < 5.0
    assert node.counts["brakes"] == 6
    assert len(robot.brake_events("start")) == 1 and len(robot.brake_events("end")) == 1
    assert node.counts["brake_events_suppressed"] == 5 + 4  # the last stretch has not ended
    clock.now += 5.0                                       # after the period: events again
    robot.cmd(node)
    node.next_step_at = clock.now
    for _ in range(4):
        step(node, clock)                                  # resume, 2 moving, brake
    assert node.counts["brakes"] == 7
    assert len(robot.brake_events("start")) == 2 and len(robot.brake_events("end")) == 2


def test_lockstep_never_brakes(hub, tmp_path):
    path = write_scenario(tmp_path / "s.yaml", target={"at": [90.0, 50.0]})
    s = Settings(scenario=str(path), clock_mode="lockstep")
    clock = FakeClock()
    node = WorldNode(hub.bus(name="world"), s, build_core(s), clock=clock)
    robot = Robot(hub)
    node.tick(clock())
    robot.cmd(node)
    clock.now += 100.0                                     # a long pause: lockstep waits
    node.tick(clock())
    robot.cmd(node)
    assert node.counts["brakes"] == 0 and node.core.k >= 2
    assert math.isclose(robot.drain().odoms[-1].vx, 5.0)
