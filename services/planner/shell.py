"""Planner shell: odometry, target and tracked obstacles in; velocity command, plan debug
and events out. Never reads the world truth.

    goanav run planner --seed 3
    goanav run planner --set planner=goa --set swarm_size=50 --set iterations=20

Subscribes ``goanav/clock``, ``goanav/<robot>/odom``, ``.../target``, ``.../obstacles``;
publishes ``.../cmd`` (seq = the odometry's seq), ``.../plan_debug`` and ``.../events``.

Lockstep (``clock.mode == "lockstep"``): plans exactly once per step k, when it holds
odom(k) and obstacles(k) (and a target), however long they take to come: no wall-clock
wait decides a step (the world's ``liveness_s`` ends a stuck run with an error); a
repeated odom(k) after cmd(k) re-sends the same cmd(k) unchanged (start-up: the world
repeats step 0 until a command arrives). Realtime (or before any clock): plans on
the newest odometry only, with the newest obstacle list: a reading with a newer one
already queued behind it is not planned on (counted in ``stale_odom``), so after an outage
it sends one command for the newest step, not one per queued old step (which the world
refuses as stale); with no obstacle list for
``stale_after_s`` wall seconds it sends zero commands from ``tick``. Odometry and obstacle
lists whose seq is not newer than the last handled are refused (counted in ``duplicates``
and by the Bus as ``rejected: seq_not_newer``); a seq far back or back to 0
(:class:`shared.sequence.SeqGate`: a restarted publisher, or the message after a bogus huge
seq) is accepted as a restart (``restarts``). A clock whose seq goes back (a new
episode) resets the planner. The wall time of each plan (``time.perf_counter`` here, not in
the core) goes into ``cmd.plan_ms`` and ``plan_debug.plan_ms``.

Run (shared/run.py): inputs of another run are refused (``foreign_run``), never reset on;
what it publishes carries the run of its inputs. Without a ``seed`` setting the planner
draws from the run seed the world announces on the clock (0 when it announces none).
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable, ClassVar

from pydantic import Field

from shared.bus import Bus, Rejected
from shared.log import RateLimitedLog, setup_logging
from shared.messages import (Clock, Event, ObstacleList, Odometry, PlanDebug, Target,
                             VelocityCommand)
from shared.node import install_stop_signals, open_bus, run_node
from shared.run import RunGate
from shared.sequence import NOT_NEWER, REASON_NOT_NEWER, RESTART, SeqGate
from shared.settings import ServiceSettings
from shared.topics import CLOCK, CMD, EVENTS, OBSTACLES, ODOM, PLAN_DEBUG, TARGET

from .base import Planner, PlannerParams, PlanResult, make_planner
from .guard import CommandGuard, GuardOptions, for_base

log = logging.getLogger("goanav.planner")

MAX_PENDING = 64   # lockstep: steps kept waiting for their other half


class Settings(ServiceSettings, PlannerParams):
    """Settings of the planner service: the planner parameters (services.planner.base.
    PlannerParams, units in their descriptions) plus these."""

    service: ClassVar[str] = "planner"

    planner: str = Field("goa", description="logical name of the planner plug-in (goa, ...)")
    seed: int | None = Field(None, description="run seed; each cycle draws from stream_rng("
                             "seed, 'planner.<name>', seq); default the seed the world "
                             "announces on the clock")
    tick_period_s: float = Field(0.05, gt=0.0, description="wall s between two ticks (staleness checks)")
    guard: GuardOptions = Field(default_factory=GuardOptions, description="the command guard "
                                "(services/planner/guard.py): every command checked against "
                                "what the robot has seen before it is sent")


class PlannerNode:
    """The planner on a Bus. ``clock`` is the wall clock used for waits (s)."""

    def __init__(self, bus: Bus, settings: Settings, planner: Planner | None = None,
                 clock: Callable[[], float] = time.monotonic):
        # follow the world's announced seed unless a seed (or the planner) is given
        self.follow_seed = settings.seed is None and planner is None
        if settings.seed is None:
            settings = settings.model_copy(update={"seed": 0})
        self.bus, self.s = bus, settings
        self.planner = planner or make_planner(settings.planner, settings)
        self.guard = CommandGuard(settings.guard)
        self.name = settings.planner
        self._clock = clock
        self._rl = RateLimitedLog(log)
        self.mode: str | None = None
        self.target: Target | None = None
        self.pending_odom: dict[int, tuple[Odometry, float]] = {}
        self.pending_obs: dict[int, ObstacleList] = {}
        self.pending_target: dict[int, Target] = {}
        self.latest_obs: ObstacleList | None = None
        self.latest_obs_wall: float | None = None
        self.last_odom: Odometry | None = None
        # seq -1 (not tied to a step) is always taken; a restart is far back or back to 0
        self.odom_gate = SeqGate(unsequenced="accept")
        self.obs_gate = SeqGate(unsequenced="accept")
        self.last_clock_seq = -1
        self.last_planned = -1
        self.last_cmd: VelocityCommand | None = None
        self._moving_since_fresh = False
        self._last_stale_wall: float | None = None
        self.counts = {"planned": 0, "duplicates": 0, "stale_zero": 0, "resends": 0,
                       "errors": 0, "resets": 0, "restarts": 0, "stale_odom": 0}
        self._rt_odom: Odometry | None = None   # realtime: newest reading not planned on yet
        self.gate = RunGate(settings.run, silence_s=settings.run_silence_s, clock=clock,
                            on_rebind=lambda old, new: self.reset())
        g = self.gate.guard
        self.subs = [bus.subscribe(CLOCK, g(self.on_clock), depth=16),
                     bus.subscribe(ODOM, g(self.on_odom), depth=16),
                     bus.subscribe(TARGET, g(self.on_target), depth=4),
                     bus.subscribe(OBSTACLES, g(self.on_obstacles), depth=16)]
        self._odom_sub = self.subs[1]
        self.cmd_pub = self.gate.publisher(bus, CMD)
        self.debug_pub = self.gate.publisher(bus, PLAN_DEBUG)
        self.event_pub = self.gate.publisher(bus, EVENTS)

    # ------------------------------------------------------------------ handlers
    @property
    def lockstep(self) -> bool:
        return self.mode == "lockstep"

    def on_clock(self, msg: Clock) -> None:
        if self.follow_seed and msg.seed is not None and msg.seed != self.s.seed:
            self.s = self.s.model_copy(update={"seed": msg.seed})    # the run's seed
            self.planner = make_planner(self.name, self.s)
        if msg.seq >= 0 and 0 <= msg.seq < self.last_clock_seq:       # time went back: new episode
            self.reset()
        first = self.mode is None
        self.mode = msg.mode
        self.last_clock_seq = max(self.last_clock_seq, msg.seq)
        if first and self.pending_odom:
            # odometry that came before the first clock waited for the mode
            if self.lockstep:
                self._plan_ready()
            else:
                k = max(self.pending_odom)
                odom, _ = self.pending_odom.pop(k)
                self.pending_odom.clear()
                self._plan(odom, self.latest_obs)

    def reset(self) -> None:
        self.planner.reset()
        self.guard.reset()
        self.pending_odom.clear()
        self.pending_obs.clear()
        self.pending_target.clear()
        self.latest_obs = None
        self.last_odom = None
        self.odom_gate.reset()
        self.obs_gate.reset()
        self.last_clock_seq = self.last_planned = -1
        self.last_cmd = None
        self._rt_odom = None
        self.counts["resets"] += 1

    def on_target(self, msg: Target) -> None:
        self.target = msg
        if msg.seq >= 0:
            self.pending_target[msg.seq] = msg
            self._trim(self.pending_target)
        if self.lockstep:
            self._plan_ready()

    @property
    def last_odom_seq(self) -> int:
        """Newest odometry seq handled (-1: none)."""
        return -1 if self.odom_gate.last_seq is None else self.odom_gate.last_seq

    @property
    def last_obs_seq(self) -> int:
        """Newest obstacle list seq handled (-1: none)."""
        return -1 if self.obs_gate.last_seq is None else self.obs_gate.last_seq

    def on_obstacles(self, msg: ObstacleList) -> None:
        verdict = self.obs_gate.admit(msg.seq, msg.stamp)
        if verdict == NOT_NEWER:
            self.counts["duplicates"] += 1
            raise Rejected(REASON_NOT_NEWER, f"obstacles seq {msg.seq} after {self.last_obs_seq}")
        if verdict == RESTART:                  # the tracker's stream started again
            self.counts["restarts"] += 1
        self.latest_obs, self.latest_obs_wall = msg, self._clock()
        if msg.seq >= 0:
            # kept whatever the mode: the first clock may come after the first obstacles
            self.pending_obs[msg.seq] = msg
            self._trim(self.pending_obs)
        if self.lockstep and msg.seq >= 0:
            self._plan_ready()
            self._drop_old()

    def on_odom(self, msg: Odometry) -> None:
        try:
            self._on_odom(msg)
        finally:
            # realtime: plan on the newest reading once nothing newer is queued behind it
            # (also when a queued message is then refused as not newer)
            if self._rt_odom is not None and not self._odom_sub.pending:
                odom, self._rt_odom = self._rt_odom, None
                self._plan(odom, self.latest_obs)

    def _on_odom(self, msg: Odometry) -> None:
        verdict = self.odom_gate.admit(msg.seq, msg.stamp)
        if verdict == NOT_NEWER:
            self.counts["duplicates"] += 1
            if (msg.seq == self.last_planned and self.last_cmd is not None
                    and self.last_cmd.seq == msg.seq):
                self.cmd_pub.put(self.last_cmd)                       # the world repeats a step
                self.counts["resends"] += 1
            raise Rejected(REASON_NOT_NEWER, f"odom seq {msg.seq} after {self.last_odom_seq}")
        if verdict == RESTART:
            # the odometry started again (or follows a bogus huge seq): plan its steps
            # afresh; a new episode also resets everything through the clock
            self.counts["restarts"] += 1
            self.planner.reset()
            self.pending_odom.clear()
            self.last_planned = -1
            self.last_cmd = None
            self._rt_odom = None
        self.last_odom = msg
        if self.mode is None and msg.seq >= 0:
            # no clock yet: the mode decides how to plan, so wait for it
            self.pending_odom[msg.seq] = (msg, self._clock())
            self._trim(self.pending_odom)
        elif self.lockstep and msg.seq >= 0:
            self.pending_odom[msg.seq] = (msg, self._clock())
            self._plan_ready()
        else:
            # realtime: planned in on_odom's finally, once no newer reading is queued
            if self._rt_odom is not None:                            # superseded, never planned
                self.counts["stale_odom"] += 1
            self._rt_odom = msg

    # ------------------------------------------------------------------ planning
    def _plan_ready(self) -> None:
        """Lockstep: plan every step k that has odom(k) and obstacles(k), oldest first."""
        if self.target is None:
            return
        for k in sorted(self.pending_odom):
            if k <= self.last_planned:
                continue
            # the target of the same step (a moving target), unless the target publisher
            # does not number its messages (seq -1: then the newest target)
            target = self.pending_target.get(k) if self.target.seq >= 0 else self.target
            if k in self.pending_obs and target is not None:
                odom, _ = self.pending_odom[k]
                self._plan(odom, self.pending_obs[k], target)
        self._drop_old()

    @staticmethod
    def _trim(d: dict, keep: int = 256) -> None:
        """Bound a pending dict: drop the oldest steps beyond ``keep``."""
        if len(d) > keep:
            for k in sorted(d)[: len(d) - keep]:
                del d[k]

    def _drop_old(self) -> None:
        for d in (self.pending_odom, self.pending_obs, self.pending_target):
            for k in [k for k in d if k <= self.last_planned]:
                del d[k]
            for k in sorted(d)[:-MAX_PENDING]:                        # bounded memory
                del d[k]

    def _plan(self, odom: Odometry, obstacles: ObstacleList | None,
              target: Target | None = None) -> None:
        t0 = time.perf_counter()
        try:
            res = self.planner.plan(odom.stamp, odom, target or self.target, obstacles)
        except Exception as exc:   # a planner bug must not leave the robot moving
            self.counts["errors"] += 1
            self._rl.warning("plan", "planner %s raised %s: %s", self.name, type(exc).__name__, exc)
            res = PlanResult(
                cmd=VelocityCommand(stamp=odom.stamp, seq=odom.seq, vx=0.0, vy=0.0,
                                    planner=self.name, status="blocked"),
                debug=PlanDebug(stamp=odom.stamp, seq=odom.seq, planner=self.name, mode="error"),
                events=[Event(stamp=odom.stamp, seq=odom.seq, kind="error", source="planner",
                              detail=f"{type(exc).__name__}: {exc}")])
        ms = (time.perf_counter() - t0) * 1e3
        cmd = res.cmd.model_copy(update={"plan_ms": ms, "seq": odom.seq, "planner": self.name})
        cmd, guarded = for_base(cmd, odom, obstacles, self.guard)   # unicycle, guard
        dbg = res.debug.model_copy(update={"plan_ms": ms, "seq": odom.seq})
        self.cmd_pub.put(cmd)
        self.debug_pub.put(dbg)
        for ev in [*res.events, *guarded]:
            self.event_pub.put(ev)
        self.last_cmd = cmd
        self.last_planned = max(self.last_planned, odom.seq)
        self.counts["planned"] += 1
        self._moving_since_fresh = cmd.vx != 0.0 or cmd.vy != 0.0

    def _zero(self, odom: Odometry, detail: str, now: float) -> None:
        """A zero 'stale' command for odom's step, and a rate-limited event."""
        cmd = VelocityCommand(stamp=odom.stamp, seq=odom.seq, vx=0.0, vy=0.0,
                              planner=self.name, status="stale")
        self.cmd_pub.put(cmd)
        self.last_cmd = cmd
        self.counts["stale_zero"] += 1
        if self._last_stale_wall is None or now - self._last_stale_wall >= self.s.event_period_s:
            self._last_stale_wall = now
            self.event_pub.put(Event(stamp=odom.stamp, seq=odom.seq, kind="stale_inputs",
                                     source="planner", detail=detail))

    def tick(self, now_s: float) -> None:
        """Called by run_node with the wall clock, s. Lockstep: nothing (a step waits for
        its inputs); realtime: the staleness checks."""
        if self.lockstep:
            return
        if self._rt_odom is not None and not self._odom_sub.pending:
            # a deferred reading whose queued successor never reached on_odom (malformed)
            odom, self._rt_odom = self._rt_odom, None
            self._plan(odom, self.latest_obs)
        if self.last_odom is None:
            return
        fresh = (self.latest_obs_wall is not None
                 and now_s - self.latest_obs_wall <= self.s.stale_after_s)
        if not fresh and self._moving_since_fresh:
            self._zero(self.last_odom, "no obstacle list for "
                       f"{self.s.stale_after_s} s (wall)", now_s)
            self._moving_since_fresh = False

    def health_extra(self) -> dict[str, Any]:
        """The run this service serves, for health replies (``goanav status``)."""
        return self.gate.status()

    def status(self) -> dict[str, Any]:
        return {"mode": self.mode, "last_planned": self.last_planned, "seed": self.s.seed,
                **self.gate.status(), **self.counts}


def main(settings: Settings, stop: threading.Event | None = None) -> int:
    """Run the planner service until ``stop`` is set (or SIGINT / SIGTERM). Returns 0
    after a clean stop, 2 for an unknown planner, 1 when Zenoh cannot be opened."""
    slog = setup_logging("planner", settings.log_level)
    try:
        make_planner(settings.planner, settings.model_copy(update={"seed": settings.seed or 0}))
    except (KeyError, ValueError) as exc:
        slog.error("%s", exc)
        return 2
    stop = stop or threading.Event()
    install_stop_signals(stop)
    bus = open_bus(settings, "planner", slog)
    if bus is None:
        return 1
    with bus:
        node = PlannerNode(bus, settings)
        slog.info("planner %s: N=%d, %d iterations, lambda1=%g, lambda2=%g, margin=%g steps, seed=%s",
                  settings.planner, settings.swarm_size, settings.iterations, settings.lambda1,
                  settings.lambda2, settings.safety_margin,
                  "the world's" if settings.seed is None else settings.seed)
        run_node(bus, node, stop, tick_period=settings.tick_period_s)
        slog.info("planner stopped: %s", node.status())
    return 0
