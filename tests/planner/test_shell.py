"""The planner shell on a MemoryHub (lockstep and realtime), and once over Zenoh."""
from __future__ import annotations

import time

import pytest
from pydantic import ValidationError

from services.planner import shell
from services.planner.base import PlanResult
from shared import messages as m
from shared.bus import MemoryHub
from shared.topics import CLOCK, CMD, EVENTS, OBSTACLES, ODOM, PLAN_DEBUG, TARGET, TOPICS, TRUTH

from . import sim

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
OBS = [sim.Obs("circle", 50, 50, radius=5)]


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def make(hub: MemoryHub, clock=None, **kw):
    settings = shell.Settings(**kw)
    node_bus = hub.bus(name="planner")
    node = shell.PlannerNode(node_bus, settings, clock=clock or time.monotonic)
    world = hub.bus(name="world")
    got = {"cmd": [], "plan_debug": [], "events": []}
    world.subscribe(CMD, got["cmd"].append)
    world.subscribe(PLAN_DEBUG, got["plan_debug"].append)
    world.subscribe(EVENTS, got["events"].append)
    return node, node_bus, world, got


def step(world, k, *, mode="lockstep", p=(20.0, 20.0), obstacles=True, odom=True, target=True):
    t = 0.1 * k
    world.publish(CLOCK, m.Clock(stamp=t, seq=k, dt=0.1, mode=mode))
    if odom:
        world.publish(ODOM, sim.odom(p, k, t, B))
    if target:
        world.publish(TARGET, m.Target(stamp=t, seq=k, x=80.0, y=80.0, tolerance=1.0))
    if obstacles:
        world.publish(OBSTACLES, sim.obstacle_list(OBS, k, t))


def pump(*buses):
    for _ in range(5):
        if not sum(b.drain() for b in buses):
            break


def test_lockstep_one_command_per_step(hub):
    node, nb, world, got = make(hub)
    step(world, 0)
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0]
    cmd = got["cmd"][0]
    assert cmd.planner == "goa" and cmd.status in ("straight", "optimised") and cmd.plan_ms > 0.0
    assert [d.seq for d in got["plan_debug"]] == [0] and got["plan_debug"][0].plan_ms > 0.0
    # odom(1) alone: nothing; obstacles(1) then: exactly one cmd(1)
    step(world, 1, obstacles=False)
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0]
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 1, 0.1))
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0, 1]
    # obstacles before odom works too
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 2, 0.2))
    pump(nb, world)
    step(world, 2, obstacles=False)
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0, 1, 2]


def test_lockstep_ignores_stale_and_duplicate_seqs(hub):
    node, nb, world, got = make(hub)
    step(world, 5)
    pump(nb, world)
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 5, 0.5))      # duplicate
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 3, 0.3))      # out of order
    world.publish(ODOM, sim.odom((20, 20), 4, 0.4, B))            # out of order
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [5]
    assert node.counts["duplicates"] == 3 and node.counts["planned"] == 1


def test_lockstep_repeated_step_resends_the_same_command(hub):
    node, nb, world, got = make(hub)
    step(world, 0)
    pump(nb, world)
    world.publish(ODOM, sim.odom((20, 20), 0, 0.0, B))           # the world repeats step 0
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0, 0]
    assert got["cmd"][0] == got["cmd"][1] and node.counts["planned"] == 1


def test_lockstep_waits_for_a_target(hub):
    node, nb, world, got = make(hub)
    step(world, 0, target=False)
    pump(nb, world)
    assert got["cmd"] == []
    world.publish(TARGET, m.Target(stamp=0.0, x=80.0, y=80.0, tolerance=1.0))
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0]


def test_lockstep_waits_for_obstacles_however_long_they_take(hub):
    clock = FakeClock()
    node, nb, world, got = make(hub, clock=clock)
    step(world, 7, obstacles=False)
    pump(nb, world)
    for _ in range(3):
        clock.t += 1000.0                                    # wall time decides nothing
        node.tick(clock.t)
    pump(nb, world)
    assert got["cmd"] == [] and node.counts["stale_zero"] == 0
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 7, 0.7))
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [7] and got["cmd"][0].status != "stale"


def test_realtime_plans_on_each_odom_and_stops_when_obstacles_go_stale(hub):
    clock = FakeClock()
    node, nb, world, got = make(hub, clock=clock, stale_after_s=0.5)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="realtime"))
    world.publish(TARGET, m.Target(stamp=0.0, x=80.0, y=20.0, tolerance=1.0))
    world.publish(OBSTACLES, sim.obstacle_list([], 0, 0.0))
    pump(nb, world)
    for k in range(1, 4):                                          # odom only: newest obstacles
        world.publish(ODOM, sim.odom((20 + 0.5 * k, 20), k, 0.1 * k, B))
        pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [1, 2, 3]
    assert all(c.status == "straight" and c.vx > 0 for c in got["cmd"])
    node.tick(clock.t + 0.2)                                       # still fresh
    pump(nb, world)
    assert len(got["cmd"]) == 3
    node.tick(clock.t + 1.0)                                       # no obstacles for 1 s
    pump(nb, world)
    assert (got["cmd"][-1].status, got["cmd"][-1].vx, got["cmd"][-1].vy) == ("stale", 0.0, 0.0)
    assert any(e.kind == "stale_inputs" for e in got["events"])
    node.tick(clock.t + 1.1)                                       # once, not every tick
    pump(nb, world)
    assert len(got["cmd"]) == 4


def test_never_subscribes_to_truth(hub):
    node, nb, world, got = make(hub)
    keys = {s.key for s in nb._subs}
    assert keys == {CLOCK.key("r1"), ODOM.key("r1"), TARGET.key("r1"), OBSTACLES.key("r1")}
    assert TRUTH.key() not in keys and TOPICS["scan"].key("r1") not in keys


def test_a_new_episode_resets(hub):
    node, nb, world, got = make(hub)
    for k in range(3):
        step(world, k)
        pump(nb, world)
    step(world, 0)                                                 # seq back to 0
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0, 1, 2, 0] and node.counts["resets"] == 1


def test_a_planner_that_raises_gives_a_zero_command_and_an_error_event(hub):
    class Broken:
        def plan(self, now, odom, target, obstacles) -> PlanResult:
            raise RuntimeError("bug")

        def reset(self):
            pass

    settings = shell.Settings()
    nb = hub.bus(name="planner")
    shell.PlannerNode(nb, settings, planner=Broken())
    world = hub.bus(name="world")
    cmds, evs = [], []
    world.subscribe(CMD, cmds.append)
    world.subscribe(EVENTS, evs.append)
    step(world, 0)
    step(world, 1)
    pump(nb, world)
    assert [(c.seq, c.vx, c.vy, c.status) for c in cmds] == [(0, 0.0, 0.0, "blocked"),
                                                              (1, 0.0, 0.0, "blocked")]
    assert [e.kind for e in evs] == ["error", "error"]


def test_settings_from_environment(monkeypatch):
    monkeypatch.setenv("GOANAV_PLANNER_SWARM_SIZE", "50")
    monkeypatch.setenv("GOANAV_PLANNER_LAMBDA1", "0.2")
    s = shell.Settings()
    assert s.swarm_size == 50 and s.lambda1 == 0.2 and s.planner == "goa"
    monkeypatch.delenv("GOANAV_PLANNER_SWARM_SIZE")
    with pytest.raises(ValidationError):
        shell.Settings(swarm_size=1)                                # at least 2 grasshoppers


def test_main_refuses_an_unknown_planner():
    assert shell.main(shell.Settings(planner="no-such")) == 2


@pytest.mark.zenoh
def test_main_over_zenoh_answers_a_lockstep_step(zbus, router_endpoint):
    from shared.zconfig import client_settings

    from ..conftest import run_in_thread

    settings = shell.Settings(zenoh=client_settings(router_endpoint), iterations=2)
    thread, stop = run_in_thread(shell.main, settings)
    try:
        world = zbus("world")
        got = []
        world.subscribe(CMD, got.append)
        deadline = time.monotonic() + 10
        k = 0
        while not got and time.monotonic() < deadline:
            step(world, k)                                         # repeat until it is up
            world.spin(duration=0.3, until=lambda: bool(got))
            k += 1
        assert got and got[0].planner == "goa" and got[0].plan_ms > 0.0
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive()


def test_lockstep_inputs_before_the_first_clock_are_not_lost(hub):
    """A late first clock (start-up) must not change what is planned for step 0."""
    node, nb, world, got = make(hub)
    t = 0.0
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 0, t))
    world.publish(ODOM, sim.odom((20.0, 20.0), 0, t, B))
    world.publish(TARGET, m.Target(stamp=t, seq=0, x=80.0, y=80.0, tolerance=1.0))
    pump(nb, world)
    assert got["cmd"] == []                       # no mode yet: nothing planned
    world.publish(CLOCK, m.Clock(stamp=t, seq=0, dt=0.1, mode="lockstep"))
    pump(nb, world)
    assert [c.seq for c in got["cmd"]] == [0]
    assert got["cmd"][0].status != "stale"        # planned with the obstacles of step 0


def test_lockstep_uses_the_target_of_the_same_step(hub):
    node, nb, world, got = make(hub)
    seen = []
    real = node.planner.plan

    def spy(now, odom, target, obstacles):
        seen.append((odom.seq, target.seq, target.x))
        return real(now, odom, target, obstacles)

    node.planner.plan = spy
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode="lockstep"))
    world.publish(ODOM, sim.odom((20.0, 20.0), 0, 0.0, B))
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 0, 0.0))
    world.publish(TARGET, m.Target(stamp=0.0, seq=0, x=80.0, y=80.0, tolerance=1.0))
    pump(nb, world)
    # step 1: the new target comes last; the planner waits for it
    world.publish(CLOCK, m.Clock(stamp=0.1, seq=1, dt=0.1, mode="lockstep"))
    world.publish(ODOM, sim.odom((20.0, 20.0), 1, 0.1, B))
    world.publish(OBSTACLES, sim.obstacle_list(OBS, 1, 0.1))
    pump(nb, world)
    assert [s[0] for s in seen] == [0]
    world.publish(TARGET, m.Target(stamp=0.1, seq=1, x=70.0, y=80.0, tolerance=1.0))
    pump(nb, world)
    assert seen == [(0, 0, 80.0), (1, 1, 70.0)]
