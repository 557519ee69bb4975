"""shared.sequence.SeqGate (the rule), and the consumers that apply it: sensing core,
planner shell; the world's command check, which needs no restart rule (it bounds the seq
it keeps by its own step)."""
from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from services.planner import shell as planner_shell
from services.sensing.core import SensingCore
from services.world.shell import Settings as WorldSettings, WorldNode, build_core
from shared import messages as m
from shared.scenario import SensorSpec
from shared.sequence import (NEW, NOT_NEWER, REASON_NOT_NEWER, REASON_RESTART, RESTART,
                             SeqGate)
from shared.topics import CLOCK, CMD, OBSTACLES, ODOM, TARGET

HUGE = 2**64 - 1


def verdicts(gate: SeqGate, seqs, stamp=lambda s: 0.1 * max(s, 0)) -> list[str]:
    return [gate.admit(s, stamp(s)) for s in seqs]


# ------------------------------------------------------------------ the rule
def test_newer_is_taken_duplicates_and_small_reorders_are_refused():
    g = SeqGate()
    assert verdicts(g, [3, 3, 2, 4, 4, 5, 1]) == [NEW, NOT_NEWER, NOT_NEWER, NEW, NOT_NEWER,
                                                   NEW, NOT_NEWER]
    assert g.last_seq == 5 and g.counts == {REASON_NOT_NEWER: 4, REASON_RESTART: 0}


def test_lockstep_step_0_repeats_are_duplicates_not_restarts():
    g = SeqGate()
    assert verdicts(g, [0, 0, 0, 1, 1, 2]) == [NEW, NOT_NEWER, NOT_NEWER, NEW, NOT_NEWER, NEW]
    assert g.counts[REASON_RESTART] == 0


def test_back_to_zero_is_a_restart_and_the_stream_goes_on():
    g = SeqGate()
    assert verdicts(g, [0, 1, 2, 3, 0, 0, 1, 2]) == [NEW] * 4 + [RESTART, NOT_NEWER, NEW, NEW]
    assert g.last_seq == 2 and g.counts == {REASON_NOT_NEWER: 1, REASON_RESTART: 1}


@pytest.mark.parametrize("huge", [HUGE, 2**63 - 1, 10**6])
def test_a_huge_seq_does_not_stall_the_consumer(huge):
    g = SeqGate()
    assert verdicts(g, [10, 11, huge, 12, 13, 14]) == [NEW, NEW, NEW, RESTART, NEW, NEW]
    assert g.last_seq == 14


def test_a_bogus_seq_within_the_gap_holds_the_stream_until_it_passes_it():
    g = SeqGate(gap=10)
    got = verdicts(g, [1, 2, 9] + list(range(3, 12)))
    # 3..9 are refused (the bogus 9 is "newer"), 10 on is taken: within gap + 1 messages
    assert got == [NEW, NEW, NEW] + [NOT_NEWER] * 7 + [NEW, NEW]
    g2 = SeqGate(gap=10)
    assert verdicts(g2, [1, 2, 15, 3, 4]) == [NEW, NEW, NEW, RESTART, NEW]   # 12 back > 10


def test_the_gap_and_restart_seq_are_settable():
    assert verdicts(SeqGate(gap=0, restart_seq=None), [5, 4, 5]) == [NEW, RESTART, NEW]
    assert verdicts(SeqGate(restart_seq=None), [5, 0, 6]) == [NEW, NOT_NEWER, NEW]
    assert verdicts(SeqGate(restart_seq=2), [5, 2, 3]) == [NEW, RESTART, NEW]
    with pytest.raises(ValueError, match="gap"):
        SeqGate(gap=-1)
    with pytest.raises(ValueError, match="unsequenced"):
        SeqGate(unsequenced="maybe")  # type: ignore[arg-type]


def test_a_restart_to_zero_can_require_a_pause():
    g = SeqGate(pause_s=1.0)
    assert g.admit(5, 0.5, now=10.0) == NEW
    assert g.admit(0, 0.0, now=10.2) == NOT_NEWER     # too soon: a reordering, not a restart
    assert g.admit(0, 0.0, now=11.5) == RESTART       # a publisher that came back
    assert g.admit(0, 0.0) == NOT_NEWER               # duplicate of the new start
    assert g.check(HUGE, 1.0) == NEW and g.check(0, 0.0) == NOT_NEWER   # no clock: no pause


def test_unsequenced_messages_are_ordered_by_stamp_or_all_taken():
    g = SeqGate()
    assert [g.admit(-1, t) for t in (1.0, 1.0, 0.5, 1.5)] == [NEW, NOT_NEWER, NOT_NEWER, NEW]
    assert g.last_seq is None and g.last_stamp == 1.5
    assert g.admit(0, 1.0) == NOT_NEWER and g.admit(0, 2.0) == NEW   # first seq: by stamp
    a = SeqGate(unsequenced="accept")
    assert [a.admit(-1, t) for t in (1.0, 1.0, 0.5)] == [NEW, NEW, NEW]
    assert a.last_stamp is None and a.admit(3, 0.0) == NEW and a.admit(-1, 0.0) == NEW
    s = SeqGate(stamp_gap_s=10.0)
    assert [s.admit(-1, t) for t in (1e300, 5.0, 6.0, 3.0)] == [NEW, RESTART, NEW, NOT_NEWER]
    d = SeqGate()                                    # default: 60 s back is a restart
    assert [d.admit(-1, t) for t in (100.0, 50.0, 39.0)] == [NEW, NOT_NEWER, RESTART]
    assert d.admit(0, 1e308) == NEW and d.admit(1, 0.0) == NEW   # seqs order, not stamps
    off = SeqGate(stamp_gap_s=None)
    assert [off.admit(-1, t) for t in (1e300, 5.0)] == [NEW, NOT_NEWER]


def test_check_changes_nothing_and_reset_keeps_the_counts():
    g = SeqGate()
    g.admit(4, 0.4)
    g.admit(4, 0.4)
    assert g.check(HUGE, 0.0) == NEW and g.check(4, 0.4) == NOT_NEWER and g.last_seq == 4
    g.reset()
    assert g.last_seq is None and g.last_stamp is None and g.counts[REASON_NOT_NEWER] == 1
    assert g.admit(0, 0.0) == NEW


@settings(max_examples=200, deadline=None, derandomize=True)
@given(before=st.lists(st.integers(0, 50), max_size=20),
       bogus=st.integers(0, HUGE), start=st.integers(0, 60), n=st.integers(1, 30))
def test_after_any_bogus_seq_a_normal_stream_is_taken_within_gap_plus_one(before, bogus, start, n):
    """Whatever came before, after one message with any seq a stream start, start+1, ...
    is taken again after at most ``gap + 1`` of its messages, and then every message is."""
    gap = 40
    g = SeqGate(gap=gap)
    for s in before + [bogus]:
        g.admit(s, 0.0)
    got = verdicts(g, range(start, start + gap + 1 + n), stamp=lambda s: 0.0)
    first = got.index(NEW) if NEW in got else got.index(RESTART)
    assert first <= gap + 1
    assert all(v in (NEW, RESTART) for v in got[first:])
    assert RESTART not in got[first + 1:]


# ------------------------------------------------------------------ the consumers
def _truth(seq, stamp=None):
    return m.WorldTruth(stamp=0.1 * seq if stamp is None else stamp, seq=seq,
                        bounds=m.Bounds(xmin=-50, xmax=50, ymin=-50, ymax=50),
                        robot=m.RobotTruth(x=0.0, y=0.0, radius=1.0),
                        target=m.TargetTruth(x=40, y=40, tolerance=1.0), obstacles=[])


def test_sensing_after_a_huge_seq_scans_the_next_truths_again():
    core = SensingCore(SensorSpec(beams=8), seed=0)
    out = [core.scan(_truth(s, stamp=0.1 * i)) for i, s in enumerate([1, 2, HUGE, 3, 4, 4])]
    assert [o.seq if o else None for o in out] == [1, 2, HUGE, 3, 4, None]
    assert core.counts.restarts == 1 and core.counts.duplicates == 1
    assert core.gate.counts == {REASON_NOT_NEWER: 1, REASON_RESTART: 1}


def test_sensing_restart_to_zero_still_resets_the_noise_and_decimation():
    core = SensingCore(SensorSpec(beams=8, noise_std_abs=0.1, rate_hz=5.0), seed=1)
    first = [core.scan(_truth(k)) for k in range(4)]
    again = [core.scan(_truth(k)) for k in range(4)]
    assert [s.seq if s else None for s in first] == [0, None, 2, None]
    assert [s.ranges if s else None for s in again] == [s.ranges if s else None for s in first]
    assert core.counts.restarts == 1


def _planner(hub, mode="realtime"):
    node = planner_shell.PlannerNode(hub.bus(name="planner"), planner_shell.Settings())
    world = hub.bus(name="world")
    cmds: list[m.VelocityCommand] = []
    world.subscribe(CMD, cmds.append, depth=1000)
    world.publish(CLOCK, m.Clock(stamp=0.0, seq=0, dt=0.1, mode=mode))
    world.publish(TARGET, m.Target(stamp=0.0, seq=-1, x=80.0, y=80.0, tolerance=1.0))
    return node, world, cmds


def _odom(seq, t):
    return m.Odometry(stamp=t, seq=seq, x=20.0, y=20.0, radius=1.0, max_speed=5.0, dt=0.1)


def _pump(hub):
    for _ in range(5):
        if not sum(b.drain() for b in hub._buses):
            break


def test_planner_after_a_huge_odom_seq_commands_again_and_counts_rejections(hub):
    node, world, cmds = _planner(hub)
    for i, s in enumerate([1, 2, HUGE, 3, 3, 4]):
        world.publish(OBSTACLES, m.ObstacleList(stamp=0.1 * i, seq=s, obstacles=[]))
        world.publish(ODOM, _odom(s, 0.1 * i))
        _pump(hub)
    # the repeated odom(3) is answered with the same cmd(3) (a repeated step), not planned
    assert [c.seq for c in cmds] == [1, 2, HUGE, 3, 3, 4] and cmds[3] == cmds[4]
    assert node.counts["restarts"] == 2 and node.counts["duplicates"] == 2   # odom + obstacles
    assert node.counts["resends"] == 1
    rej = node.bus.health().rejected
    assert rej == {REASON_NOT_NEWER: 2}


def test_planner_lockstep_after_a_huge_odom_seq_plans_the_next_step(hub):
    node, world, cmds = _planner(hub, mode="lockstep")
    world.publish(ODOM, _odom(HUGE, 0.0))           # never planned: no obstacles(HUGE)
    node.tick(1e9)                                  # its wait is over: a stale zero cmd
    for k in (5, 6):
        world.publish(CLOCK, m.Clock(stamp=0.1 * k, seq=k, dt=0.1, mode="lockstep"))
        world.publish(ODOM, _odom(k, 0.1 * k))
        world.publish(OBSTACLES, m.ObstacleList(stamp=0.1 * k, seq=k, obstacles=[]))
        _pump(hub)
    assert [c.seq for c in cmds][-2:] == [5, 6] and cmds[-1].status != "stale"


def test_the_world_is_not_stalled_by_a_huge_cmd_seq(hub, tmp_path):
    """The world refuses a cmd seq ahead of its step (seq_ahead), so the seq it keeps
    never exceeds its step: no restart rule is needed there."""
    from tests.world.util import write_scenario

    path = write_scenario(tmp_path / "s.yaml", target={"at": [20.0, 50.0]})
    s = WorldSettings(scenario=str(path))
    t = [100.0]
    node = WorldNode(hub.bus(name="world"), s, build_core(s), clock=lambda: t[0])
    planner = hub.bus(name="planner")
    node.tick(t[0])
    for seq in (0, HUGE, 0):
        planner.publish(CMD, m.VelocityCommand(stamp=0.0, seq=seq, vx=1.0, vy=0.0))
    node.bus.drain()
    for _ in range(3):
        t[0] += node.period
        node.tick(t[0])
    k = node.core.k
    planner.publish(CMD, m.VelocityCommand(stamp=0.0, seq=k, vx=2.0, vy=0.0))
    node.bus.drain()
    assert node.latest is not None and node.latest.seq == k and node.latest.vx == 2.0
    assert node.bus.stats.topics[CMD.key()].rejected == {"seq_ahead": 1, "seq_not_newer": 1}
