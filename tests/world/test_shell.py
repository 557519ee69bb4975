"""The world shell on a MemoryHub: the lockstep protocol (seq handling, step-0
re-publication, no wall-clock deadline, liveness, pace, run id, outcome event), realtime braking, main()'s exit codes."""
from __future__ import annotations

import pytest

from services.world.shell import Settings, WorldNode, build_core, main
from shared.messages import VelocityCommand
from shared.topics import CLOCK, CMD, EVENTS, ODOM, TARGET, TRUTH

from .util import write_scenario


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Planner:
    """Plays the planner's role on the hub: records what the world publishes."""

    def __init__(self, hub):
        self.bus = hub.bus(name="planner")
        self.got = {t.name: [] for t in (CLOCK, TRUTH, ODOM, TARGET, EVENTS)}
        for t in (CLOCK, TRUTH, ODOM, TARGET, EVENTS):
            self.bus.subscribe(t, self.got[t.name].append, depth=10_000)

    def drain(self):
        self.bus.drain()
        return self

    def cmd(self, seq, vx=5.0, vy=0.0, status="straight", plan_ms=3.0):
        self.bus.publish(CMD, VelocityCommand(stamp=0.0, seq=seq, vx=vx, vy=vy, status=status,
                                              plan_ms=plan_ms))

    def odom(self):
        return self.drain().got["odom"][-1]


def make_node(hub, tmp_path, **settings):
    path = write_scenario(tmp_path / "s.yaml", target={"at": [20.0, 50.0]})   # 10 cm ahead
    s = Settings(scenario=str(path), **settings)
    clock = FakeClock()
    done = []
    node = WorldNode(hub.bus(name="world"), s, build_core(s), clock=clock,
                     on_done=lambda: done.append(True))
    return node, clock, done


def test_lockstep_protocol(hub, tmp_path):
    node, clock, done = make_node(hub, tmp_path, clock_mode="lockstep", exit_on_done=True)
    pl = Planner(hub)
    node.tick(clock())                                   # start: episode_start + step 0
    pl.drain()
    assert [e.kind for e in pl.got["events"]] == ["episode_start"]
    assert [m.seq for m in pl.got["odom"]] == [0] and pl.got["clock"][0].mode == "lockstep"
    assert pl.got["truth"][0].seq == 0 and pl.got["target"][0].seq == 0
    # no command yet: step 0 is re-published every 0.5 s, never advanced by a deadline
    clock.now += 0.6
    node.tick(clock())
    clock.now += 30.0
    node.tick(clock())
    assert [m.seq for m in pl.drain().got["odom"]] == [0, 0, 0] and node.core.k == 0
    # a command for a future step is ignored; cmd(0) advances to step 1
    pl.cmd(seq=5)
    node.bus.drain()
    assert node.core.k == 0 and node.counts["future_cmds"] == 1
    pl.cmd(seq=0)
    node.bus.drain()
    od = pl.odom()
    assert node.core.k == 1 and od.seq == 1 and od.x == pytest.approx(10.5)
    # a duplicate of cmd(0) is stale now
    pl.cmd(seq=0)
    node.bus.drain()
    assert node.core.k == 1 and node.counts["stale_cmds"] == 1
    cmd_stats = node.bus.stats.topics[CMD.key()]
    assert cmd_stats.rejected == {"seq_ahead": 1, "seq_not_newer": 1}
    assert cmd_stats.handler_errors == 0
    assert node.health_extra()["step"] == 1 and node.health_extra()["clock_mode"] == "lockstep"
    # no wall-clock deadline: however long cmd(1) takes, step 1 waits for it
    for _ in range(3):
        clock.now += 30.0
        node.tick(clock())
    assert node.core.k == 1 and node.core.deadlines_missed == 0 and not node.failed
    # ... re-published meanwhile (a lost message downstream cannot block the run)
    assert [m.seq for m in pl.drain().got["odom"]] == [0, 0, 0, 1, 1, 1, 1]
    # play the planner until the end
    for _ in range(100):
        if node.core.done:
            break
        pl.cmd(seq=pl.odom().seq)
        node.bus.drain()
    pl.drain()
    outcome = [e for e in pl.got["events"] if e.kind != "episode_start"]
    assert len(outcome) == 1 and outcome[0].kind == "success" and outcome[0].source == "world"
    data = outcome[0].data
    assert data["deadlines_missed"] == 0 and data["stale_cmds"] == 1 and data["future_cmds"] == 1
    assert data["clock_mode"] == "lockstep" and data["path_length"] == pytest.approx(8.0)
    assert data["plan_ms_p50"] == 3.0
    seqs = [m.seq for m in pl.got["odom"]]
    assert seqs[7:] == list(range(2, node.core.k + 1))       # one odom per step, in order
    assert done == [True] and node.done                       # exit_on_done
    pl.cmd(seq=node.core.k)
    node.bus.drain()
    assert node.counts["late_cmds"] == 1


def test_after_the_episode_the_final_truth_keeps_coming(hub, tmp_path):
    node, clock, done = make_node(hub, tmp_path, clock_mode="lockstep", final_period_s=1.0)
    pl = Planner(hub)
    node.tick(clock())
    for _ in range(100):
        if node.core.done:
            break
        pl.cmd(seq=pl.odom().seq)
        node.bus.drain()
    n = len(pl.drain().got["truth"])
    for _ in range(3):
        clock.now += 1.01
        node.tick(clock())
    truths = pl.drain().got["truth"]
    assert len(truths) == n + 3 and truths[-1].status == "success"
    assert not done and not node.done


def test_realtime_steps_with_the_newest_command_and_brakes_without(hub, tmp_path):
    node, clock, _ = make_node(hub, tmp_path, clock_mode="realtime", cmd_timeout_s=0.25)
    pl = Planner(hub)
    node.tick(clock())
    clock.now += 0.3
    node.tick(clock())
    assert node.core.k == 0                                  # waits for a first command
    pl.cmd(seq=0, vx=2.0)
    node.bus.drain()
    node.tick(clock())
    assert node.core.k == 1 and pl.odom().vx == 2.0
    node.tick(clock())                                       # not yet due: one step per dt
    assert node.core.k == 1
    clock.now += 0.1
    node.tick(clock())                                       # same command, still fresh
    assert node.core.k == 2 and pl.odom().vx == 2.0
    pl.cmd(seq=0, vx=4.0)                                    # not newer than the last: ignored
    node.bus.drain()
    assert node.counts["stale_cmds"] == 1
    clock.now += 0.1
    node.tick(clock())
    assert pl.odom().vx == 2.0
    clock.now += 0.15                                        # 0.35 s old > 0.25 s: brake
    node.tick(clock())
    od = pl.odom()
    assert od.vx == 0.0 and od.vy == 0.0 and node.core.k == 4
    assert pl.drain().got["clock"][-1].mode == "realtime"


def test_start_delay(hub, tmp_path):
    node, clock, _ = make_node(hub, tmp_path, clock_mode="lockstep", start_delay_s=1.0,
                               realtime_factor=2.0)
    assert node.period == pytest.approx(0.05) and node.cmd_timeout == pytest.approx(0.1)
    pl = Planner(hub)
    node.tick(clock())
    assert pl.drain().got["odom"] == []
    pl.cmd(seq=0)
    node.bus.drain()
    assert node.counts["early_cmds"] == 1 and node.core.k == 0
    clock.now += 1.0
    node.tick(clock())
    assert len(pl.drain().got["odom"]) == 1


def test_main_with_a_bad_scenario_returns_2_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nrobot: {radius: -1}\n")
    assert main(Settings(scenario=str(bad))) == 2
    err = capsys.readouterr().err
    assert f"{bad}: robot.radius: Input should be greater than 0" in err
    assert "Traceback" not in err
    assert main(Settings(scenario=str(tmp_path / "missing.yaml"))) == 2
    assert "cannot read" in capsys.readouterr().err


def test_run_world_cli_refuses_a_bad_scenario(tmp_path, capsys):
    from services.cli import main as goanav

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    assert goanav(["run", "world", "--scenario", str(bad), "--lockstep", "--seed", "3"]) == 2
    assert "YAML error" in capsys.readouterr().err


def test_lockstep_liveness_ends_the_run_with_an_error_not_an_outcome(hub, tmp_path):
    node, clock, done = make_node(hub, tmp_path, clock_mode="lockstep", liveness_s=60.0)
    pl = Planner(hub)
    node.tick(clock())
    pl.cmd(seq=0)
    node.bus.drain()
    clock.now += 59.0
    node.tick(clock())
    assert node.core.k == 1 and not node.failed
    clock.now += 2.0
    node.tick(clock())
    events = pl.drain().got["events"]
    assert node.failed and node.done and done == [True] and node.core.k == 1
    assert [e.kind for e in events] == ["episode_start", "error"]
    assert "liveness_s" in events[-1].detail


def test_lockstep_pace_delays_steps_without_changing_them(hub, tmp_path):
    """pace 1: cmd(k) is applied dt wall s after step k was published, never earlier."""
    node, clock, _ = make_node(hub, tmp_path, clock_mode="lockstep", pace=1.0)
    fast, fclock, _ = make_node(hub.__class__(), tmp_path, clock_mode="lockstep")
    pl, fpl = Planner(hub), Planner(fast.bus.hub)
    node.tick(clock())
    fast.tick(fclock())
    for k in range(5):
        pl.cmd(seq=k)
        node.bus.drain()
        assert node.core.k == k                               # held for the pace
        clock.now += node.core.dt * 0.99
        node.tick(clock())
        assert node.core.k == k
        clock.now += node.core.dt * 0.02
        node.tick(clock())
        assert node.core.k == k + 1
        fpl.cmd(seq=k)
        fast.bus.drain()
    assert pl.odom() == fpl.odom().model_copy(update={"run": pl.odom().run})


def test_every_message_carries_the_run_and_foreign_commands_are_refused(hub, tmp_path):
    node, clock, _ = make_node(hub, tmp_path, clock_mode="lockstep", run="runA")
    pl = Planner(hub)
    node.tick(clock())
    pl.drain()
    got = [m for msgs in pl.got.values() for m in msgs]
    assert got and {m.run for m in got} == {"runA"}
    assert pl.got["clock"][0].seed == node.core.seed == pl.got["truth"][0].seed
    pl.bus.publish(CMD, VelocityCommand(stamp=0.0, seq=0, vx=5.0, vy=0.0, run="runB"))
    node.bus.drain()
    assert node.core.k == 0 and node.gate.counts["foreign_run"] == 1
    assert node.bus.stats.topics[CMD.key()].rejected == {"foreign_run": 1}
    pl.cmd(seq=0)                                   # run "" (not tied to a run): accepted
    node.bus.drain()
    assert node.core.k == 1


def test_without_a_run_setting_the_world_makes_a_fresh_run_id(hub, tmp_path):
    a, _, _ = make_node(hub, tmp_path)
    b, _, _ = make_node(hub, tmp_path)
    assert a.run and b.run and a.run != b.run
