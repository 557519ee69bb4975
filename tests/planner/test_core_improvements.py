"""Behaviour changes of the GOA planner's local-minimum escape and of the shell's realtime
mode (docs/planner.md, "Escape and moving obstacles", "Realtime: newest odometry").

Each test builds its small scene here and fails on the former behaviour:

- the escape follows still obstacles only (``escape_static_only``): a robot held back by
  moving obstacles alone does not start boundary following;
- the stall window restarts while a moving obstacle closes in (``stall_moving_guard``);
- boundary following ends after a full turn around a closed obstacle that is not in the
  way (``escape_loop_turns``);
- realtime: the shell plans on the newest queued odometry only.
"""
from __future__ import annotations

import numpy as np

from services.planner import shell
from services.planner.base import PlannerParams
from services.planner.core import GOAPlanner, _Escape
from shared import messages as m
from shared.bus import MemoryHub
from shared.topics import CLOCK, CMD, ODOM, OBSTACLES, TARGET

from . import sim

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)


def target(x, y, tol=1.0):
    return m.Target(stamp=0.0, x=x, y=y, tolerance=tol)


def held(planner, p, goal, obs_at, seconds: float):
    """Plan every 0.1 s for ``seconds`` with the robot held at p (it cannot progress:
    the stall detector sees no progress); ``obs_at(t)`` gives the obstacles at t.
    Returns the debug modes and all events."""
    modes, events = [], []
    for k in range(int(round(seconds / sim.DT))):
        t = k * sim.DT
        res = planner.plan(t, sim.odom(p, k, t, B), target(*goal), sim.obstacle_list(obs_at(t), k, t))
        modes.append(res.debug.mode)
        events += res.events
    return modes, events


# --------------------------------------------------------------------------- static only
def test_no_boundary_following_around_moving_obstacles_only():
    # a moving disc on the straight line to the target, 12 cm ahead and drifting away at
    # 0.8 cm/s (it blocks the straight check; nothing still anywhere; beyond the guard)
    p, goal = (50.0, 50.0), (50.0, 90.0)
    obs = lambda t: [sim.Obs("circle", 50.0, 62.0 + 0.8 * t, radius=3.0, vy=0.8)]  # noqa: E731
    old = GOAPlanner(PlannerParams(escape_static_only=False))
    modes_old, _ = held(old, p, goal, obs, 4.0)
    assert "escape" in modes_old                                    # the former behaviour
    new = GOAPlanner(PlannerParams())
    modes_new, events = held(new, p, goal, obs, 4.0)
    assert "escape" not in modes_new
    assert not any(e.kind == "info" and "trapped" in e.detail for e in events)


def test_still_obstacles_still_start_the_escape():
    # the same stall in front of a still wall is a trap
    p, goal = (50.0, 50.0), (50.0, 90.0)
    wall = [sim.Obs("box", 50.0, 55.0, length=30.0, width=2.0)]
    modes, events = held(GOAPlanner(PlannerParams()), p, goal, lambda t: wall, 4.0)
    assert "escape" in modes
    assert any(e.kind == "info" and "trapped" in e.detail for e in events)


def test_escape_side_ignores_a_moving_obstacle():
    # a still wall ahead (its right end nearer the target) and a moving disc beside the
    # robot, nearer than the wall: the side comes from the wall, not from the disc
    p, goal = (50.0, 50.0), (70.0, 90.0)
    obs = [sim.Obs("box", 50.0, 56.0, length=30.0, width=2.0),
           sim.Obs("circle", 45.5, 51.0, radius=1.5, vx=0.0, vy=-1.0)]
    for static_only, expect_wall in ((True, True), (False, False)):
        pl = GOAPlanner(PlannerParams(escape_static_only=static_only))
        res = pl.plan(0.0, sim.odom(p, 0, 0.0, B), target(*goal), sim.obstacle_list(obs, 0, 0.0))
        assert res.cmd.status in ("optimised", "blocked")
        cy = pl._make_cycle(sim.odom(p, 0, 0.0, B), np.array(goal), sim.obstacle_list(obs, 0, 0.0))
        e = pl._start_escape(cy, np.array(goal), 40.0, 0.0)
        along_wall = abs(e.heading[1]) < 0.3                        # tangent of the wall: +-x
        assert along_wall == expect_wall
        if expect_wall:
            assert e.heading[0] > 0                                 # towards the target's side


# --------------------------------------------------------------------------- moving pressure
def test_a_closing_moving_obstacle_restarts_the_stall_window():
    # a still wall ahead (a trap) and a disc coming at the robot from the side at 0.6 cm/s
    p, goal = (50.0, 50.0), (50.0, 90.0)

    def obs(t):
        return [sim.Obs("box", 50.0, 55.0, length=30.0, width=2.0),
                sim.Obs("circle", 58.0 - 0.6 * t, 50.0, radius=1.5, vx=-0.6)]

    old = GOAPlanner(PlannerParams(stall_moving_guard=0.0))
    assert "escape" in held(old, p, goal, obs, 4.0)[0]
    new = GOAPlanner(PlannerParams())
    assert "escape" not in held(new, p, goal, obs, 4.0)[0]


def test_a_receding_moving_obstacle_does_not_restart_it():
    p, goal = (50.0, 50.0), (50.0, 90.0)

    def obs(t):
        return [sim.Obs("box", 50.0, 55.0, length=30.0, width=2.0),
                sim.Obs("circle", 55.0 + 0.6 * t, 50.0, radius=1.5, vx=0.6)]

    assert "escape" in held(GOAPlanner(PlannerParams()), p, goal, obs, 4.0)[0]


# --------------------------------------------------------------------------- full loop
def _loop_scene():
    """A still disc beside the robot, a long wall far behind it between the robot and
    the target (the straight check never passes), and the planner already following the
    disc with a hit distance it can never beat: the former rule circles the disc until
    the 20 s timeout."""
    obs = [sim.Obs("circle", 30.0, 30.0, radius=3.0),
           sim.Obs("box", 50.0, 75.0, length=98.0, width=2.0)]
    return obs, (30.0, 35.5), (50.0, 95.0)


def _follow(planner, obs, start, goal, seconds):
    p = np.array(start, float)
    planner._escape = _Escape(side=1, d_hit=1.0, t_start=0.0, heading=np.array([1.0, 0.0]))
    events, escaping = [], []
    for k in range(int(round(seconds / sim.DT))):
        t = k * sim.DT
        res = planner.plan(t, sim.odom(p, k, t, B), target(*goal), sim.obstacle_list(obs, k, t))
        events += res.events
        escaping.append(planner._escape is not None)
        p = p + np.array([res.cmd.vx, res.cmd.vy]) * sim.DT
    return escaping, events


def test_boundary_following_leaves_after_a_full_loop():
    obs, start, goal = _loop_scene()
    old, _ = _follow(GOAPlanner(PlannerParams(escape_loop_turns=0.0)), obs, start, goal, 15.0)
    assert all(old)                                                 # still circling at 15 s
    new, events = _follow(GOAPlanner(PlannerParams()), obs, start, goal, 15.0)
    assert not all(new)
    assert any(e.kind == "info" and "full loop" in e.detail for e in events)
    first_off = new.index(False)
    assert first_off > 30                                           # not before it went round


# --------------------------------------------------------------------------- shell, realtime
def _node(hub):
    node = shell.PlannerNode(hub.bus(name="planner"), shell.Settings())
    world = hub.bus(name="world")
    cmds: list[m.VelocityCommand] = []
    world.subscribe(CMD, cmds.append)
    return node, node.bus, world, cmds


def _pump(*buses):
    for _ in range(10):
        if not sum(b.drain() for b in buses):
            break


def test_realtime_plans_on_the_newest_queued_odometry_only():
    hub = MemoryHub()
    node, nb, world, cmds = _node(hub)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="realtime"))
    world.publish(TARGET, m.Target(stamp=0.0, x=80.0, y=20.0, tolerance=1.0))
    world.publish(OBSTACLES, sim.obstacle_list([], 0, 0.0))
    _pump(nb, world)
    for k in range(1, 13):                                          # an outage: 12 queued readings
        world.publish(ODOM, sim.odom((20 + 0.5 * k, 20), k, 0.1 * k, B))
    _pump(nb, world)
    assert [c.seq for c in cmds] == [12]                            # one command, the newest step
    assert node.counts["stale_odom"] == 11 and node.counts["planned"] == 1
    world.publish(ODOM, sim.odom((27, 20), 13, 1.3, B))              # then one per reading again
    _pump(nb, world)
    world.publish(ODOM, sim.odom((27.5, 20), 14, 1.4, B))
    _pump(nb, world)
    assert [c.seq for c in cmds] == [12, 13, 14]


def test_realtime_a_refused_queued_reading_does_not_lose_the_newest():
    hub = MemoryHub()
    node, nb, world, cmds = _node(hub)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="realtime"))
    world.publish(TARGET, m.Target(stamp=0.0, x=80.0, y=20.0, tolerance=1.0))
    world.publish(OBSTACLES, sim.obstacle_list([], 0, 0.0))
    _pump(nb, world)
    world.publish(ODOM, sim.odom((20, 20), 5, 0.5, B))
    world.publish(ODOM, sim.odom((20, 20), 5, 0.5, B))               # a duplicate queued behind it
    _pump(nb, world)
    assert [c.seq for c in cmds] == [5]
    assert node.counts["duplicates"] == 1


def test_lockstep_still_plans_every_queued_step():
    hub = MemoryHub()
    node, nb, world, cmds = _node(hub)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="lockstep"))
    _pump(nb, world)
    for k in range(4):                                              # queued (target depth 4)
        t = 0.1 * k
        world.publish(CLOCK, m.Clock(stamp=t, seq=k, dt=0.1, mode="lockstep"))
        world.publish(ODOM, sim.odom((20 + 0.5 * k, 20), k, t, B))
        world.publish(TARGET, m.Target(stamp=t, seq=k, x=80.0, y=20.0, tolerance=1.0))
        world.publish(OBSTACLES, sim.obstacle_list([], k, t))
    _pump(nb, world)
    assert [c.seq for c in cmds] == list(range(4))
    assert node.counts["stale_odom"] == 0


# --------------------------------------------------------------------------- wall bounces
def test_predictions_bounce_off_the_geofence():
    from services.planner.core import ObstacleSet
    ol = sim.obstacle_list([sim.Obs("circle", 95.0, 50.0, radius=2.0, vx=5.0),
                            sim.Obs("box", 50.0, 3.0, length=4.0, width=2.0, vy=-2.0)], 0, 0.0)
    t = np.array([0.0, 1.0, 2.0])
    through = ObstacleSet.from_message(ol, 0.0).prepare(t)
    bounced = ObstacleSet.from_message(ol, 0.0, fence=B).prepare(t)
    np.testing.assert_allclose(through.cc[:, 0], [95.0, 100.0, 105.0])   # x + v t
    np.testing.assert_allclose(bounced.cc[:, 0], [95.0, 96.0, 91.0])     # off x = 100 - 2
    np.testing.assert_allclose(bounced.bc[:, 1], [3.0, 1.0, 3.0])        # off y = 0 + 1 at 1 s
    np.testing.assert_allclose(bounced.bc[:, 0], [50.0] * 3)            # x does not move


def test_straight_check_sees_an_obstacle_coming_back_from_the_wall():
    # the disc runs to the wall (x = 100), bounces at 0.5 s and is at x = 92 when the robot
    # driving straight down x = 90 passes y = 40 (2 s): not straight with bounces
    obs = [sim.Obs("circle", 96.0, 40.0, radius=2.0, vx=4.0)]
    p, goal = (90.0, 50.0), (90.0, 20.0)
    statuses = {}
    for bounce in (False, True):
        pl = GOAPlanner(PlannerParams(predict_bounce=bounce))
        res = pl.plan(0.0, sim.odom(p, 0, 0.0, B), target(*goal), sim.obstacle_list(obs, 0, 0.0))
        statuses[bounce] = res.cmd.status
    assert statuses[False] == "straight"
    assert statuses[True] != "straight"
