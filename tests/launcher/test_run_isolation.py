"""Run ids: every stage refuses (and counts) another run's messages instead of resetting on
them; a service without a run id binds to the first run and re-binds only after silence."""
from __future__ import annotations

import pytest

from services.planner import shell as planner_shell
from services.sensing.core import SensingCore
from services.sensing.shell import SensingNode
from services.tracking.shell import Settings as TrackingSettings, TrackingNode
from services.world.core import WorldCore
from shared import messages as m
from shared.bus import MemoryHub, Rejected
from shared.run import FOREIGN_RUN, RunGate
from shared.scenario import SensorSpec, load_scenario
from shared.topics import CLOCK, CMD, EVENTS, OBSTACLES, ODOM, SCAN, TARGET, TRUTH
from tests.conftest import SCENARIOS
from tests.planner import sim


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def msg(run: str, seq: int = 0) -> m.Clock:
    return m.Clock(stamp=0.1 * seq, seq=seq, dt=0.1, mode="lockstep", run=run)


# ------------------------------------------------------------------ the gate alone
def test_a_fixed_gate_refuses_every_other_run_and_never_rebinds():
    clock = Clock()
    gate = RunGate("A", clock=clock)
    gate.admit(msg("A"))
    gate.admit(msg(""))                                  # not tied to a run: accepted
    clock.t += 1e6
    with pytest.raises(Rejected) as exc:
        gate.admit(msg("B"))
    assert exc.value.reason == FOREIGN_RUN and gate.run == "A"
    assert gate.counts == {"foreign_run": 1, "rebinds": 0}


def test_an_unbound_gate_binds_first_and_rebinds_only_after_the_bound_run_is_silent():
    clock = Clock()
    rebinds = []
    gate = RunGate(silence_s=10.0, clock=clock, on_rebind=lambda a, b: rebinds.append((a, b)))
    gate.admit(msg(""))
    assert gate.run == ""                                # an unnumbered message does not bind
    gate.admit(msg("A"))
    assert gate.run == "A"
    for _ in range(5):                                   # B while A keeps talking: refused
        clock.t += 9.0
        with pytest.raises(Rejected):
            gate.admit(msg("B"))
        gate.admit(msg("A"))
    assert gate.counts["foreign_run"] == 5 and rebinds == []
    clock.t += 10.0                                      # A silent for the period: B binds
    gate.admit(msg("B"))
    assert gate.run == "B" and rebinds == [("A", "B")] and gate.counts["rebinds"] == 1
    with pytest.raises(Rejected):
        gate.admit(msg("A"))


def test_the_owner_gate_never_binds_to_another_run():
    gate = RunGate("W", own=True)
    with pytest.raises(Rejected):
        gate.admit(msg("X"))


# ------------------------------------------------------------------ the stages
def _rejected(bus, topic) -> dict:
    return bus.stats.topics[topic.key()].rejected


def test_planner_refuses_a_foreign_run_instead_of_resetting():
    hub = MemoryHub()
    node = planner_shell.PlannerNode(hub.bus(name="planner"), planner_shell.Settings(iterations=2))
    world = hub.bus(name="world")
    cmds: list[m.VelocityCommand] = []
    world.subscribe(CMD, cmds.append, depth=1000)
    b = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)

    def step(k: int, run: str) -> None:
        t = 0.1 * k
        world.publish(CLOCK, msg(run, k))
        world.publish(ODOM, sim.odom((20.0, 20.0), k, t, b).model_copy(update={"run": run}))
        world.publish(TARGET, m.Target(stamp=t, seq=k, x=80, y=80, tolerance=1.0, run=run))
        world.publish(OBSTACLES, sim.obstacle_list([], k, t).model_copy(update={"run": run}))
        for _ in range(4):
            node.bus.drain()
            world.drain()

    for k in range(4):
        step(k, "A")
    step(0, "B")                              # another run's step 0 (its clock went "back")
    step(4, "A")
    assert [c.seq for c in cmds] == [0, 1, 2, 3, 4] and {c.run for c in cmds} == {"A"}
    assert node.counts["resets"] == 0 and node.counts["restarts"] == 0
    assert node.gate.counts["foreign_run"] == 4
    for topic in (CLOCK, ODOM, TARGET, OBSTACLES):
        assert _rejected(node.bus, topic) == {FOREIGN_RUN: 1}, topic.name


def _truths(n: int, run: str) -> list[m.WorldTruth]:
    core = WorldCore(load_scenario(SCENARIOS / "static30.yaml"), 1)
    out = []
    for _ in range(n):
        out.append(core.truth().model_copy(update={"run": run}))
        core.step(0.5, 0.0)
    return out


def test_sensing_refuses_a_foreign_run_and_stamps_its_scans():
    hub = MemoryHub()
    node = SensingNode(hub.bus(name="sensing"), SensingCore(SensorSpec(beams=36), seed=0))
    rec = hub.bus(name="rec")
    scans: list[m.LaserScan] = []
    rec.subscribe(SCAN, scans.append, depth=1000)
    a, b = _truths(4, "A"), _truths(1, "B")
    for truth in a[:3] + b + a[3:]:
        rec.publish(TRUTH, truth)
        node.bus.drain()
    rec.drain()
    assert [s.seq for s in scans] == [0, 1, 2, 3] and {s.run for s in scans} == {"A"}
    assert node.core.counts.restarts == 0
    assert _rejected(node.bus, TRUTH) == {FOREIGN_RUN: 1}


def test_tracking_refuses_a_foreign_run_instead_of_restarting():
    hub = MemoryHub()
    node = TrackingNode(hub.bus(name="tracking"), TrackingSettings(robot_wait_scans=0))   # no odometry here
    rec = hub.bus(name="rec")
    got: list[m.ObstacleList] = []
    rec.subscribe(OBSTACLES, got.append, depth=1000)
    sensing = SensingCore(SensorSpec(beams=90), seed=0)
    scans = [sensing.scan(t) for t in _truths(6, "A")]
    foreign = scans[0].model_copy(update={"run": "B"})
    for scan in scans[:4] + [foreign] + scans[4:]:
        rec.publish(SCAN, scan.model_copy(update={"run": scan.run or "A"}))
        node.bus.drain()
    rec.drain()
    assert [o.seq for o in got] == [0, 1, 2, 3, 4, 5] and {o.run for o in got} == {"A"}
    assert node.core.stats.seq_restarts == 0
    assert _rejected(node.bus, SCAN) == {FOREIGN_RUN: 1}


def test_a_planner_started_by_hand_follows_the_seed_the_world_announces():
    hub = MemoryHub()
    node = planner_shell.PlannerNode(hub.bus(name="planner"), planner_shell.Settings())
    world = hub.bus(name="world")
    world.publish(CLOCK, msg("A").model_copy(update={"seed": 7}))
    node.bus.drain()
    assert node.s.seed == 7 and node.planner.params.seed == 7
    fixed = planner_shell.PlannerNode(hub.bus(name="p2"), planner_shell.Settings(seed=3))
    world.publish(CLOCK, msg("A").model_copy(update={"seed": 7}))
    fixed.bus.drain()
    assert fixed.s.seed == 3


def test_events_of_the_stages_carry_the_run():
    hub = MemoryHub()
    node = SensingNode(hub.bus(name="sensing"), SensingCore(SensorSpec(beams=8), seed=0),
                       report_period_s=0.0, run="A")
    rec = hub.bus(name="rec")
    events: list[m.Event] = []
    rec.subscribe(EVENTS, events.append, depth=10)
    rec.publish(TRUTH, _truths(1, "A")[0])
    node.bus.drain()
    node.bus.stats.topics[node.sub.key].handler_errors += 1    # something to report
    node.tick(1.0)
    rec.drain()
    assert events and {e.run for e in events} == {"A"}


def test_sensing_started_by_hand_draws_from_the_seed_the_world_announces():
    hub = MemoryHub()
    node = SensingNode(hub.bus(name="sensing"), SensingCore(SensorSpec(beams=8), seed=0),
                       follow_seed=True)
    fixed = SensingNode(hub.bus(name="s2"), SensingCore(SensorSpec(beams=8), seed=5))
    rec = hub.bus(name="rec")
    rec.publish(TRUTH, _truths(1, "A")[0].model_copy(update={"seed": 7}))
    node.bus.drain()
    fixed.bus.drain()
    assert node.core.seed == 7 and fixed.core.seed == 5
