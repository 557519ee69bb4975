"""The sense-to-act bench's stage breakdown (tests/bench/bench_sense_to_act.py): events of
three processes on one clock -> one duration per stage, adding up to the latency."""
from __future__ import annotations

import pytest

from shared.topics import CMD, OBSTACLES, SCAN
from tests.bench import bench_sense_to_act as b


def one_step(t0: float, robot: str = "r1") -> tuple[dict, float]:
    """Events of one step of ``robot`` starting at t0 (s), 1 ms per stage, in path order."""
    ev = {"bench": [], "tracking": [], "planner": []}
    t = t0
    for _, proc, stage, topic in b.PATH:
        t += 0.001
        if stage != "cmd":                          # the bench's handler time is run["got"]
            ev[proc].append([t, stage, topic.key(robot) if topic else ""])
    return ev, t


def test_each_stage_gets_its_duration_and_they_add_up():
    ev, end = one_step(10.0)
    ev["planner"].append([10.0005, "dispatch", "goanav/r1/odom"])     # other work: ignored
    st = b.stages({"sent": {1: 10.0}, "got": {1: end}, "events": ev})
    assert set(st) == {name for name, *_ in b.PATH} | {b.PATH_ONLY}
    for name, *_ in b.PATH:
        assert st[name] == [pytest.approx(0.001)], name
    assert st[b.PATH_ONLY] == [pytest.approx(end - 10.0 - 0.002)]       # minus the two cores


def test_a_step_missing_a_stage_is_left_out_not_misattributed():
    ev, end = one_step(10.0)
    ev["planner"] = [e for e in ev["planner"] if e[1] != "planned"]     # the plan never ended
    st = b.stages({"sent": {1: 10.0}, "got": {1: end}, "events": ev})
    assert all(v == [] for v in st.values())


def test_events_after_the_command_belong_to_the_next_step():
    ev1, end1 = one_step(10.0)
    ev2, end2 = one_step(20.0)
    ev = {p: ev1[p] + ev2[p] for p in ev1}
    st = b.stages({"sent": {1: 10.0, 2: 20.0}, "got": {1: end1, 2: end2}, "events": ev})
    assert st["plan (core)"] == [pytest.approx(0.001)] * 2


def test_two_robots_steps_in_turn_are_told_apart():
    ev_a, end_a = one_step(10.0, "old")
    ev_b, end_b = one_step(end_a + 0.001, "new")
    ev_b["bench"] = ev_a["bench"] + ev_b["bench"]         # one bench process for both
    run = {"robot": "new", "sent": {1: end_a + 0.001}, "got": {1: end_b}, "events": ev_b}
    st = b.stages(run)
    assert st["hop cmd -> bench"] == [pytest.approx(0.001)]
    side = b.side_work({"robot": "new", "events": {"bench": ev_b["bench"] + [
        [1.0, "encoded", ""], [1.5, "put", SCAN.key("old")]]}})
    assert "bench: put call scan" not in side                          # old's, not new's


def test_side_work_counts_put_calls_and_other_handlers():
    ev = {"tracking": [[1.0, "dispatch", SCAN.key()], [1.1, "encoded", ""],
                       [1.3, "put", OBSTACLES.key()], [1.4, "handled", SCAN.key()],
                       [2.0, "dispatch", "goanav/r1/odom"], [2.25, "handled", "goanav/r1/odom"]],
          "planner": [[3.0, "encoded", ""], [3.5, "put", CMD.key()]]}
    side = b.side_work({"events": ev})
    assert side["tracking: put call obstacles"] == [pytest.approx(0.2)]
    assert side["tracking: handler odom"] == [pytest.approx(0.25)]
    assert side["planner: put call cmd"] == [pytest.approx(0.5)]
    assert "tracking: handler scan" not in side                        # on the path
