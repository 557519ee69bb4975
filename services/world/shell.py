"""World shell: runs a :class:`WorldCore` on a Bus.

    goanav run world --scenario deploy/scenarios/static30.yaml [--lockstep] [--seed N]

Publishes ``goanav/clock``, ``goanav/world/truth``, ``goanav/<robot>/odom`` and
``goanav/<robot>/target`` once per step (all with ``seq = k``, ``stamp = k dt``), the
``episode_start`` and outcome events on ``goanav/<robot>/events``; reads
``goanav/<robot>/cmd``.

Clock modes (docs/architecture.md, "Time and the lockstep protocol"):

* lockstep: publish step k, wait for ``cmd(seq=k)`` however long it takes, apply it and
  advance: no wall-clock deadline decides a step. ``pace`` > 0 paces the steps to the wall
  clock (at most ``pace`` simulation s per wall s: a live-looking run, the same result);
  0 steps as fast as the pipeline. When a command is awaited for more than
  ``liveness_s`` wall s (after the first command) the world ends the run with an error
  event and exit code 1, never with another result. Step k is re-published every
  ``republish_period_s`` until cmd(k) arrives (step 0: until the first command; later: in
  case a message was lost; every stage answers a repeated step with the same output).
  Commands whose seq is not k are ignored and counted.
* realtime: a step every ``dt / realtime_factor`` wall s with the newest command;
  braking to zero when it is older than ``cmd_timeout_s``. The first step waits for
  the first command (``wait_for_first_cmd``), re-publishing step 0 meanwhile.

Braking (realtime, the world stands in for the robot base): a step whose newest command
arrived more than ``cmd_timeout_s`` wall s ago (default two control periods, 2 dt /
realtime_factor), or was computed for a step more than ``cmd_max_lag_steps`` back (stale
odometry: a planner working through a backlog; default the same deadline in steps, 2),
applies zero velocity, and no later step applies that command again.
Each stretch of braking counts once in ``brakes`` (its steps in ``braked_steps``); its
start publishes an event ``stale_inputs`` (``data.brake = "start"``) and the first step
moving again on a fresh command an event ``info`` (``data.brake = "end"``, with the
stretch's first step, steps and wall s and where the robot held still), each kind at
most once per ``brake_event_period_s`` wall s (the others counted in
``brake_events_suppressed``).

After the episode the final truth is re-published every ``final_period_s`` (viewers),
unless ``exit_on_done``.

Run id (shared/run.py): every message published carries the run id (setting ``run``, or a
fresh one), the clock and the truth also the run seed (services started without a seed
draw from it); commands of another run are refused (``foreign_run``).
"""
from __future__ import annotations

import logging
import math
import sys
import threading
import time
from typing import Any, Callable, ClassVar, Literal

from pydantic import Field

from shared.bus import Bus, Rejected, ZenohBus
from shared.log import RateLimitedLog, setup_logging
from shared.messages import Event, VelocityCommand
from shared.node import install_stop_signals, run_node
from shared.run import RunGate, new_run_id
from shared.scenario import ScenarioError, load_scenario
from shared.settings import ServiceSettings
from shared.topics import CLOCK, CMD, EVENTS, ODOM, TARGET, TRUTH
from shared.zconfig import build_config

from .core import WorldCore
from .drive import body_of, turn_of

log = logging.getLogger("goanav.world")


class Settings(ServiceSettings):
    """Settings of the world service (wall times in wall s, the rest in simulation units)."""

    service: ClassVar[str] = "world"

    scenario: str = Field(..., description="scenario YAML file")
    seed: int | None = Field(None, ge=0, description="run seed; default the scenario's seed")
    clock_mode: Literal["realtime", "lockstep"] = Field("realtime", description="clock mode")
    pace: float = Field(0.0, ge=0.0, le=1000.0, description="lockstep: at most this many "
                        "simulation s per wall s (1: live-looking, same result); 0: as fast "
                        "as the pipeline")
    liveness_s: float | None = Field(120.0, gt=0.0, description="lockstep: wall s to wait for "
                                     "cmd(seq=k) before ending the run with an error (never "
                                     "another result); none: wait forever")
    cmd_timeout_s: float | None = Field(None, gt=0.0, description="realtime: brake to zero when "
                                        "the newest command is older than this, wall s; "
                                        "default 2 control periods (2 dt / realtime_factor)")
    cmd_max_lag_steps: int | None = Field(None, ge=0, description="realtime: brake to zero "
                                          "when the newest command is for a step more than "
                                          "this many steps back (its seq vs the world's step); "
                                          "default the deadline in steps, floor(cmd_timeout_s "
                                          "/ period) (2)")
    brake_event_period_s: float = Field(1.0, ge=0.0, description="realtime: minimum wall s "
                                        "between two brake-start (or two brake-end) events")
    start_delay_s: float = Field(0.0, ge=0.0, description="wall s before the first publication")
    exit_on_done: bool = Field(False, description="stop the service after the outcome event")
    realtime_factor: float = Field(1.0, gt=0.0, le=1000.0, description="realtime: simulation s "
                                   "per wall s")
    blocked_timeout: float = Field(10.0, gt=0.0, description="simulation s of continuous "
                                   "'blocked' commands that end the episode as blocked")
    safety_distance: float | None = Field(None, ge=0.0, description="clearance below which time "
                                          "counts as unsafe, length unit; default the robot radius")
    wait_for_first_cmd: bool = Field(True, description="realtime: hold step 0 until a first "
                                     "command arrives (lockstep always does)")
    republish_period_s: float = Field(0.5, gt=0.0, description="wall s between re-publications "
                                      "of step 0 while waiting for the first command (lockstep: "
                                      "of step k while waiting for cmd(k))")
    final_period_s: float = Field(1.0, gt=0.0, description="wall s between re-publications of "
                                  "the final truth after the episode")


class WorldNode:
    """Subscribes to commands, publishes the world; ``tick(now)`` paces it (wall s from
    ``clock``, the same clock run_node passes)."""

    def __init__(self, bus: Bus, settings: Settings, core: WorldCore,
                 clock: Callable[[], float] = time.monotonic,
                 on_done: Callable[[], None] | None = None):
        self.bus, self.settings, self.core = bus, settings, core
        self.mode = settings.clock_mode
        self._clock = clock
        self._on_done = on_done
        self.period = core.dt / settings.realtime_factor                 # wall s per step
        self.cmd_timeout = settings.cmd_timeout_s or 2.0 * self.period
        self.cmd_max_lag = (settings.cmd_max_lag_steps if settings.cmd_max_lag_steps is not None
                            else math.floor(self.cmd_timeout / self.period + 1e-9))  # steps
        self.gate = RunGate(settings.run or new_run_id(), own=True)
        self.run = self.gate.run
        self.pubs = {t.name: self.gate.publisher(bus, t)
                     for t in (CLOCK, TRUTH, ODOM, TARGET, EVENTS)}
        bus.subscribe(CMD, self.gate.guard(self.on_cmd), depth=256)
        self.pace_period = core.dt / settings.pace if settings.pace > 0 else 0.0  # wall s
        self.held: VelocityCommand | None = None       # lockstep: cmd(k) held for the pace
        self.failed = False                            # ended by the liveness timeout
        self.created_at = clock()
        self.step_at = self.created_at
        self.started = False
        self.first_cmd = False
        self.published_at = self.created_at
        self.next_step_at = self.created_at
        self.latest: VelocityCommand | None = None
        self.latest_at = 0.0
        self.latest_used = False
        self.last_cmd_seq = -1
        self.final_at: float | None = None
        self.done = False
        self.counts = {"stale_cmds": 0, "future_cmds": 0, "late_cmds": 0, "early_cmds": 0,
                       "republished": 0, "overruns": 0, "brakes": 0, "braked_steps": 0,
                       "lagging_cmd_steps": 0, "brake_events_suppressed": 0}
        self.braking_since: tuple[int, float, float, float] | None = None  # (k, wall s, x, y)
        self._brake_event_at: dict[str, float] = {}    # "start" / "end" -> wall s of the last
        self._rl = RateLimitedLog(log, clock=clock)

    # -- publication ----------------------------------------------------------------
    def publish_state(self, now: float) -> None:
        c = self.core
        seed = {"seed": c.seed}
        self.pubs["clock"].put(c.clock(self.mode).model_copy(update=seed))
        self.pubs["truth"].put(c.truth().model_copy(update=seed))
        self.pubs["odom"].put(c.odom())
        self.pubs["target"].put(c.target())
        self.published_at = now

    def _advance(self, vx: float, vy: float, status: str | None, plan_ms: float | None,
                 missed: bool, now: float, body: tuple[float, float] | None = None,
                 turn: float = 0.0) -> None:
        self.core.step(vx, vy, cmd_status=status, plan_ms=plan_ms, deadline_missed=missed,
                       body=body, turn=turn)
        self.publish_state(now)
        self.step_at = now
        if self.core.done:
            self._finish(now)

    def _finish(self, now: float) -> None:
        ev = self.core.outcome_event()
        ev.data.update({"clock_mode": self.mode, **self.counts})
        self.pubs["events"].put(ev)
        self.final_at = now
        d = ev.data
        log.info("episode %s: %s (path %.2f, min clearance %s, %d steps)", ev.kind, ev.detail,
                 d["path_length"], d["min_clearance"], d["steps"])
        if self.settings.exit_on_done:
            self.done = True
            if self._on_done is not None:
                self._on_done()

    # -- input ----------------------------------------------------------------------
    def on_cmd(self, msg: VelocityCommand) -> None:
        """A command: applied (lockstep: seq must be k), kept as the newest (realtime), or
        refused, counted in ``counts`` and by the Bus (:class:`Rejected` reasons)."""
        now = self._clock()
        if self.core.done:
            self._refuse("late_cmds", "episode_over", msg)
        if not self.started:
            self._refuse("early_cmds", "not_started", msg)
        if self.mode == "lockstep":
            if msg.seq < self.core.k:
                self._refuse("stale_cmds", "seq_not_newer", msg)
            if msg.seq > self.core.k:
                self._refuse("future_cmds", "seq_ahead", msg)
            if self.held is not None:
                self._refuse("stale_cmds", "seq_not_newer", msg)
            self.first_cmd = True
            if self.pace_period > 0.0 and now < self.step_at + self.pace_period:
                self.held = msg                        # applied by tick, at the pace
                return
            self._advance(msg.vx, msg.vy, msg.status, msg.plan_ms, False, now, body_of(msg),
                          turn_of(msg))
            return
        if msg.seq >= 0 and msg.seq <= self.last_cmd_seq:
            self._refuse("stale_cmds", "seq_not_newer", msg)
        if msg.seq > self.core.k:
            self._refuse("future_cmds", "seq_ahead", msg)
        self.last_cmd_seq = max(self.last_cmd_seq, msg.seq)
        self.latest, self.latest_at, self.latest_used = msg, now, False
        if not self.first_cmd:
            self.first_cmd = True
            self.next_step_at = now

    def _refuse(self, counter: str, reason: str, msg: VelocityCommand) -> None:
        self.counts[counter] += 1
        raise Rejected(reason, f"cmd seq {msg.seq} at world step {self.core.k}")

    # -- pacing ---------------------------------------------------------------------
    def tick(self, now: float) -> None:
        s = self.settings
        if not self.started:
            if now - self.created_at < s.start_delay_s:
                return
            self.started = True
            self.pubs["events"].put(self.core.episode_start_event(self.mode))
            self.publish_state(now)
            log.info("episode start: %s", self.core.world.summary())
            return
        if self.core.done:
            if not self.done and self.final_at is not None and now - self.final_at >= s.final_period_s:
                self.pubs["truth"].put(self.core.truth())
                self.final_at = now
            return
        waiting = not self.first_cmd and (self.mode == "lockstep" or s.wait_for_first_cmd)
        if waiting:
            if now - self.published_at >= s.republish_period_s:
                self.publish_state(now)
                self.counts["republished"] += 1
            return
        if self.mode == "lockstep":
            held = self.held
            if held is not None:
                if now >= self.step_at + self.pace_period:
                    self.held = None
                    self._advance(held.vx, held.vy, held.status, held.plan_ms, False, now,
                                  body_of(held), turn_of(held))
            elif s.liveness_s is not None and now - self.step_at >= s.liveness_s:
                self._fail(now)
            elif now - self.published_at >= s.republish_period_s:
                # a message of step k may have been lost (a newest-only queue downstream
                # shared with another publisher): every stage answers a repeated step with
                # the same output, so this only unblocks, never changes, the step
                self.publish_state(now)
                self.counts["republished"] += 1
            return
        if now < self.next_step_at:
            return
        cmd = self.latest
        stale = self.stale_reason(now)
        if cmd is not None and stale is None:
            if self.braking_since is not None:
                self._brake_end(now, cmd)
            plan = None if self.latest_used else cmd.plan_ms
            self.latest_used = True
            self._advance(cmd.vx, cmd.vy, cmd.status, plan, False, now, body_of(cmd), turn_of(cmd))
        else:                                                          # brake: no fresh command
            self.latest = None                                         # never applied again
            if self.braking_since is None:
                self._brake_start(now, stale or "no_cmd", cmd)
            self.counts["braked_steps"] += 1
            if stale == "lag":
                self.counts["lagging_cmd_steps"] += 1
            self._advance(0.0, 0.0, None, None, False, now)
        self.next_step_at += self.period
        if now - self.next_step_at > self.period:                      # fell behind: no burst
            self.counts["overruns"] += 1
            self.next_step_at = now + self.period

    def _fail(self, now: float) -> None:
        """Lockstep liveness: no cmd(k) for liveness_s wall s. Ends the run with an error
        (an ``error`` event, exit code 1), never with an outcome."""
        c = self.core
        detail = (f"no command for step {c.k} within {self.settings.liveness_s:g} wall s "
                  f"(liveness_s): is the planner running on this router and run {self.run}?")
        log.error("%s; stopping the run", detail)
        self.pubs["events"].put(Event(stamp=c.t, seq=c.k, kind="error", source="world",
                                      detail=detail, data={"step": c.k, **self.counts}))
        self.failed = self.done = True
        if self._on_done is not None:
            self._on_done()

    # -- braking ----------------------------------------------------------------------
    def stale_reason(self, now: float) -> str | None:
        """Why the newest command may not move the robot at wall time ``now`` (None: it
        is fresh): "no_cmd", "timeout" (arrived more than cmd_timeout_s ago) or "lag" (for
        a step more than cmd_max_lag_steps back; seq -1 is not checked)."""
        cmd = self.latest
        if cmd is None:
            return "no_cmd"
        if now - self.latest_at > self.cmd_timeout:
            return "timeout"
        if cmd.seq >= 0 and self.core.k - cmd.seq > self.cmd_max_lag:
            return "lag"
        return None

    def _brake_event(self, which: str, now: float) -> bool:
        """Rate limit: may a brake ``which`` ("start" / "end") event go out now?"""
        last = self._brake_event_at.get(which)
        if last is not None and now - last < self.settings.brake_event_period_s:
            self.counts["brake_events_suppressed"] += 1
            return False
        self._brake_event_at[which] = now
        return True

    def _brake_start(self, now: float, reason: str, cmd: VelocityCommand | None) -> None:
        """The first braked step of a stretch (the robot is still where it stops).
        ``cmd``: the newest command, stale for ``reason`` (see :meth:`stale_reason`)."""
        c = self.core
        x, y = float(c.p[0]), float(c.p[1])
        self.braking_since = (c.k, now, x, y)
        self.counts["brakes"] += 1
        age = now - self.latest_at if self.first_cmd else None       # wall s, None: never
        lag = c.k - cmd.seq if cmd is not None and cmd.seq >= 0 else None   # steps
        if reason == "lag":
            why = f"newest command is for step {cmd.seq if cmd else '?'}, {lag} steps back"
        else:
            why = ("no command yet" if age is None
                   else f"no fresh command for {age:.3f} wall s")
        self._rl.warning("brake", "braking at step %d: %s (cmd_timeout_s %.3f, "
                         "cmd_max_lag_steps %d)", c.k, why, self.cmd_timeout, self.cmd_max_lag)
        if self._brake_event("start", now):
            self.pubs["events"].put(Event(
                stamp=c.t, seq=c.k, kind="stale_inputs", source="world",
                detail=f"{why}: braking to zero",
                data={"brake": "start", "reason": reason, "step": c.k, "x": x, "y": y,
                      "cmd_age_s": age, "cmd_lag_steps": lag, "last_cmd_seq": self.last_cmd_seq,
                      "cmd_timeout_s": self.cmd_timeout, "cmd_max_lag_steps": self.cmd_max_lag,
                      "brakes": self.counts["brakes"]}))

    def _brake_end(self, now: float, cmd: VelocityCommand) -> None:
        """A fresh command ends the stretch (before the step that applies it)."""
        c = self.core
        k0, t0, x0, y0 = self.braking_since  # type: ignore[misc]
        self.braking_since = None
        self._rl.warning("resume", "commands resumed at step %d after %d braked steps "
                         "(%.3f wall s)", c.k, c.k - k0, now - t0)
        if self._brake_event("end", now):
            self.pubs["events"].put(Event(
                stamp=c.t, seq=c.k, kind="info", source="world",
                detail=f"commands resumed after {c.k - k0} braked steps",
                data={"brake": "end", "step": c.k, "since_step": k0, "steps": c.k - k0,
                      "wall_s": now - t0, "x": float(c.p[0]), "y": float(c.p[1]),
                      "since_x": x0, "since_y": y0, "cmd_seq": cmd.seq,
                      "brakes": self.counts["brakes"]}))

    def health_extra(self) -> dict[str, Any]:
        """World figures for health replies (called by run_node on the service thread)."""
        c = self.core
        return {"scenario": c.scenario.name, "seed": c.seed, "run": self.run,
                "clock_mode": self.mode, "pace": self.settings.pace,
                "step": c.k, "time_s": c.t, "status": c.status, **self.counts}


def build_core(settings: Settings) -> WorldCore:
    """The core for ``settings`` (ScenarioError on a bad scenario file)."""
    scenario = load_scenario(settings.scenario)
    return WorldCore(scenario, settings.seed, blocked_timeout=settings.blocked_timeout,
                     safety_distance=settings.safety_distance)


def main(settings: Settings, stop: threading.Event | None = None) -> int:
    """Run the world service until ``stop`` (or SIGINT / SIGTERM, or the episode's end
    with ``exit_on_done``). Exit codes: 0 fine, 1 no Zenoh session, 2 bad scenario."""
    setup_logging("world", settings.log_level)
    try:
        core = build_core(settings)
    except ScenarioError as exc:
        print(exc, file=sys.stderr)
        return 2
    stop = stop if stop is not None else threading.Event()
    install_stop_signals(stop)
    try:
        bus = ZenohBus(build_config(settings.zenoh), robot=settings.robot, name="world")
    except Exception as exc:  # zenoh raises its own error types
        print(f"world: cannot open a Zenoh session ({settings.zenoh.connect}): {exc}",
              file=sys.stderr)
        return 1
    with bus:
        node = WorldNode(bus, settings, core, on_done=stop.set)
        tick = max(0.0005, min(0.01, node.period / 10.0))
        if node.mode == "lockstep" and node.pace_period > 0.0:
            tick = max(0.0005, min(tick, node.pace_period / 10.0))
        log.info("run %s: %s seed %d, %s clock%s", node.run, core.scenario.name, core.seed,
                 node.mode, f", pace {settings.pace:g}" if node.mode == "lockstep" else "")
        run_node(bus, node, stop, tick_period=tick)
    return 1 if node.failed else 0
