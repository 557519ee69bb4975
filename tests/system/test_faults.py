"""The system survives process crashes and router restarts (realtime clock).

The router and the four services run as separate processes with the command lines of
`goanav up`; a test-side recorder (a ZenohBus client) records the world's truth. Mid-
episode one process is killed with SIGKILL and started again. Each test checks, in steps
and orderings (no wall-time assertions):

* before the fault the robot moves;
* after the fault it stops within a bounded number of steps (the world's brake when no
  command comes, the planner's stale-input stop when no obstacle list comes) and holds
  exactly that position, velocity zero, until the process is back;
* after the restart it moves again, and the episode ends at the target, no collision.

The stop and recovery times (wall s and sim s) go to ``faults-<fault>.json`` in the
test's tmp_path and are printed (``pytest -s``); docs/faults.md lists measured ones.
"""
from __future__ import annotations

import time

import pytest

from shared.scenario import load_scenario
from tests.conftest import QUICK, free_port

from .faults import (SERVICES, Recorder, System, empty_lists_after, first_moving, still_run,
                     wait_until, write_figures)

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]   # about 2 min for the four (load 7)

SCENARIO = QUICK             # ~6 s of sim time, static obstacles
SEED = 1
# sim s per wall s. 2 would halve the run time, but on 2 loaded cores (load 15-20) the
# planner (p90 50-70 ms per plan) then falls several 50 ms periods behind and the world
# brakes on its lagging commands for much of the episode (arrival near the 120 s limit).
REALTIME_FACTOR = 1.0
FAULT_AT_SIM_S = 2.5         # the fault comes once the robot has driven this long
STILL_STEPS = 10             # this many still steps at one position count as "stopped"
HOLD_BLIND_S = 1.0           # wall s kept blind after the stop is seen, before the restart
ROUTER_DOWN_S = 2.0          # wall s without a router (nothing to observe meanwhile)
STOP_SLACK_SIM_S = 1.5       # sim s allowed beyond the deadline for the stop (lag, load)
PLANNER_STALE_SIM_S = 0.5    # the planner's stale_after_s default (sim s)
WAIT_S = 120.0               # generous wall deadlines for every wait (2 loaded cores)

DT = load_scenario(SCENARIO).dt
WORLD_TIMEOUT_SIM_S = 2.0 * DT   # cmd_timeout_s default: 2 periods = 2 dt / factor wall s


@pytest.fixture
def system(tmp_path):
    """Router + world, sensing, tracking, planner processes and the recorder; every
    process stopped and the recorder's session closed at the end, even on failure."""
    sysm = System(tmp_path / "processes.log", f"tcp/127.0.0.1:{free_port()}", str(SCENARIO),
                  SEED, {"world": {"realtime_factor": REALTIME_FACTOR, "exit_on_done": True,
                                   "brake_event_period_s": 0.0}})   # every brake event
    rec: Recorder | None = None
    try:
        sysm.start_router()
        for name in SERVICES:
            sysm.start(name)
        rec = Recorder(sysm.router)
        yield sysm, rec
    finally:
        try:
            if rec is not None:
                rec.close()
                rec.dump(tmp_path / "recording.json")
        finally:
            codes = sysm.close()
            assert all(c is not None for c in codes.values()), codes


def _moving_at(rec: Recorder, sysm: System, t_sim: float):
    """Wait until the robot has driven ``t_sim`` sim s and is moving; the newest pose."""
    def ready():
        p = rec.last()
        return p if p is not None and p.t >= t_sim and not p.still else None
    return wait_until(ready, WAIT_S, f"moving robot at t >= {t_sim} sim s", sysm.tail)


def _finish(rec: Recorder, sysm: System):
    """Wait for the world's outcome; check it is a success without collision."""
    out = wait_until(rec.outcome, WAIT_S + 120.0, "episode outcome", sysm.tail)
    dead = sysm.dead(clean_ok=("world",))                # the world exits when done
    assert dead == [], f"processes died by themselves: {dead}\n{sysm.tail()}"
    assert out.kind == "success", (out.kind, out.detail, out.data)
    assert out.data["min_clearance"] is not None and out.data["min_clearance"] > 0.0
    return out


def _context(rec: Recorder, sysm: System):
    def text() -> str:
        tail = [(p.seq, p.x, p.y, p.still) for p in rec.steps()[-5:]]
        return f"last steps {tail}\n{sysm.tail()}"
    return text


@pytest.mark.parametrize("victim", ["planner", "tracking", "sensing"])
def test_service_killed_and_restarted_robot_stops_blind_then_reaches_the_target(
        system, tmp_path, victim):
    sysm, rec = system
    before = _moving_at(rec, sysm, FAULT_AT_SIM_S)
    fault_wall = time.monotonic()
    sysm.kill(victim)

    # blind: the robot must stop and hold still
    stop_live = wait_until(
        lambda: (run := still_run(rec.steps(), before.seq)) and len(run) >= STILL_STEPS
        and run[0], WAIT_S, f"stop after killing {victim}", _context(rec, sysm))
    time.sleep(HOLD_BLIND_S)
    at_restart = rec.last()
    restart_wall = time.monotonic()
    sysm.start(victim)
    moving = wait_until(lambda: first_moving(rec.steps(), stop_live.seq, restart_wall),
                        WAIT_S, f"movement after restarting {victim}", _context(rec, sysm))
    # the new process is the one that answers (liveliness token and health queryable)
    pid = sysm.current[victim].proc.pid
    wait_until(lambda: (st := rec.status().get(victim)) and st.health.pid == pid, WAIT_S,
               f"health reply of the new {victim} (pid {pid})", _context(rec, sysm))
    out = _finish(rec, sysm)

    steps = rec.steps()
    run = still_run(steps, before.seq, moving.seq)
    stop = run[0]
    # the newest input of the chain the victim feeds that came before the stop (sim s)
    last_cmd = max((c.stamp for w, c in list(rec.cmds) if w <= stop.wall), default=0.0)
    last_obs = max((seq for w, seq, _ in list(rec.obstacles) if w <= stop.wall), default=0) * DT
    # still from the stop until the service was back, at one position, velocity zero
    assert stop.seq == stop_live.seq, "the robot moved again while blind"
    assert stop.wall < restart_wall and len(run) >= STILL_STEPS
    assert all(p.still and (p.x, p.y) == (stop.x, stop.y) for p in steps
               if stop.seq <= p.seq < moving.seq)
    # the stop came from the safety chain, soon after the last input it had
    if victim == "planner":
        last_input, deadline = last_cmd, WORLD_TIMEOUT_SIM_S
        starts = [e for _, e in rec.brake_events("start") if e.data["step"] == stop.seq - 1]
        ends = [e for _, e in rec.brake_events("end") if e.data["since_step"] == stop.seq - 1]
        assert starts, "no brake event from the world for the stop"
        assert len(ends) == 1 and ends[0].data["x"] == ends[0].data["since_x"] == stop.x
        # resumed on the restarted planner's first command (a zero 'stale' one while it
        # has no obstacle list yet), and not later than the first movement
        assert ends[0].data["step"] < moving.seq
        assert out.data["brakes"] >= 1
    else:
        last_input, deadline = last_obs, PLANNER_STALE_SIM_S
        stale = [e for w, e in list(rec.events) if e.source == "planner"
                 and e.kind == "stale_inputs" and fault_wall <= w]
        assert stale, "the planner said nothing about its stale obstacle list"
    assert stop.t - last_input <= deadline + DT + STOP_SLACK_SIM_S, (stop.t, last_input)
    assert moving.wall > restart_wall and moving.seq > stop.seq

    figures = {
        "fault": f"kill -9 {victim}", "realtime_factor": REALTIME_FACTOR,
        "fault_at_sim_s": before.t,
        "fault_to_stop_wall_s": stop.wall - fault_wall,
        "fault_to_stop_sim_s": stop.t - before.t,
        "last_input_to_stop_sim_s": stop.t - last_input,
        "blind_wall_s": restart_wall - fault_wall,
        "restart_to_moving_wall_s": moving.wall - restart_wall,
        "restart_to_moving_sim_s": moving.t - at_restart.t,
        "still_steps": len(run), "brakes": out.data["brakes"],
        "braked_steps": out.data["braked_steps"], "arrival_time_s": out.data["arrival_time"],
        "min_clearance": out.data["min_clearance"], "outcome": out.kind,
        **empty_lists_after(rec, restart_wall),
    }
    write_figures(tmp_path / f"faults-{victim}.json", figures)


def test_router_restarted_clients_reconnect_robot_braked_while_cut_off(system, tmp_path):
    sysm, rec = system
    before = _moving_at(rec, sysm, FAULT_AT_SIM_S)
    fault_wall = time.monotonic()
    sysm.kill("router")
    n_before = len(rec.poses)
    time.sleep(ROUTER_DOWN_S)               # everyone is cut off: nothing to observe
    restart_wall = time.monotonic()
    sysm.start_router()
    listening_wall = time.monotonic()
    back = wait_until(lambda: next((p for p in rec.poses[n_before:]
                                    if p.seq > before.seq and p.wall > restart_wall), None),
                      WAIT_S, "truth after the router restart", _context(rec, sysm))
    moving = wait_until(lambda: first_moving(rec.steps(), back.seq - 1, restart_wall),
                        WAIT_S, "movement after the router restart", _context(rec, sysm))
    # every service re-declared its liveliness token and health queryable by itself
    pids = {n: sysm.current[n].proc.pid for n in SERVICES}
    wait_until(lambda: {n: st.health.pid for n, st in rec.status().items()
                        if n in pids} == pids, WAIT_S,
               "health replies of all four services after the router restart",
               _context(rec, sysm))
    out = _finish(rec, sysm)

    # the world braked while cut off: its brake-end event (the start one had no router)
    # (before was moving, so a stretch covering the outage began after it)
    ends = [(w, e) for w, e in rec.brake_events("end")
            if w > restart_wall and e.data["since_step"] >= before.seq]
    assert ends, "no brake-end event from the world after the router restart"
    end_wall, end = min(ends, key=lambda we: we[1].data["since_step"])
    d = end.data
    k0 = d["since_step"]                     # first braked step: truth(k0 + 1) is still
    assert d["x"] == d["since_x"] and d["y"] == d["since_y"], d   # held still the whole time
    assert d["steps"] >= 1 and k0 < back.seq and d["step"] < moving.seq
    stop_t = (k0 + 1) * DT
    assert stop_t - before.t <= WORLD_TIMEOUT_SIM_S + DT + STOP_SLACK_SIM_S, (stop_t, before.t)
    # what the recorder saw of the braked stretch after reconnecting: still, same place
    seen = [p for p in rec.steps() if k0 < p.seq < moving.seq]
    assert seen, "no truth of the braked stretch after the reconnection"
    assert all(p.still and (p.x, p.y) == (d["since_x"], d["since_y"]) for p in seen)
    assert out.data["brakes"] >= 1

    figures = {
        "fault": "kill -9 router, restart on the same port", "realtime_factor": REALTIME_FACTOR,
        "fault_at_sim_s": before.t, "router_down_wall_s": restart_wall - fault_wall,
        # the world's brake-end event says how long it braked: the stop was that long ago
        "fault_to_stop_wall_s": (end_wall - d["wall_s"]) - fault_wall,
        "fault_to_stop_sim_s": stop_t - before.t,
        "restart_to_listening_wall_s": listening_wall - restart_wall,
        "restart_to_truth_again_wall_s": back.wall - restart_wall,
        "restart_to_moving_wall_s": moving.wall - restart_wall,
        "truth_again_to_moving_sim_s": moving.t - back.t,
        "braked_steps_while_cut_off": d["steps"], "braked_wall_s": d["wall_s"],
        "brakes": out.data["brakes"], "arrival_time_s": out.data["arrival_time"],
        "min_clearance": out.data["min_clearance"], "outcome": out.kind,
        **empty_lists_after(rec, restart_wall),
    }
    write_figures(tmp_path / "faults-router.json", figures)
