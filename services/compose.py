"""The cores composed in one process, without Zenoh: the same pipeline as the services
in lockstep (world -> sensing -> tracking -> planner -> world), step for step.

This is what the lockstep determinism test compares the Zenoh pipeline against, and what
benchmarks and batch evaluations run (fast, parallel over processes).

    from services.compose import run_episode
    ep = run_episode("deploy/scenarios/static30.yaml", seed=1)
    ep.result["outcome"], ep.trajectory[:3]
"""
from __future__ import annotations

import copy
import json
import math
import os
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

from shared import codec, messages as m
from shared.scenario import Scenario, SensorSpec, load_scenario
from shared.settings import merge_settings
from shared.topics import CLOCK, CMD, OBSTACLES, ODOM, SCAN, TARGET, TRUTH

from . import registry
from .planner.guard import CommandGuard, for_base
from .world.drive import body_of, turn_of

RESULT_KEYS = ("outcome", "path_length", "arrival_time", "straight_distance", "min_clearance",
               "steps", "plan_ms_p50", "plan_ms_p99")


@dataclass
class Episode:
    """One episode: the robot's state at every step, the commands, and the outcome."""

    scenario: str
    seed: int
    planner: str
    trajectory: list[tuple[int, float, float]] = field(default_factory=list)  # (seq, x, y)
    commands: list[tuple[int, float, float, str]] = field(default_factory=list)  # (seq, vx, vy, status)
    outcome: m.Event | None = None
    events: list[m.Event] = field(default_factory=list)
    truths: list[m.WorldTruth] = field(default_factory=list)
    # keep_perception: per step (as trajectory, without its final point) the latest scan
    # and obstacle list the planner had (None before the first)
    scans: list[m.LaserScan | None] = field(default_factory=list)
    obstacle_lists: list[m.ObstacleList | None] = field(default_factory=list)

    @property
    def result(self) -> dict[str, Any]:
        """The episode line: RESULT_KEYS first, then every other metric."""
        assert self.outcome is not None
        d = dict(self.outcome.data)
        d["outcome"] = self.outcome.kind
        out = {k: d.get(k) for k in RESULT_KEYS}
        out.update({k: v for k, v in d.items() if k not in out})
        out.update(scenario=self.scenario, planner=self.planner, seed=self.seed)
        return out


def _rt(topic, msg):
    """Through the codec, exactly as a message goes over Zenoh."""
    return codec.decode(topic, codec.encode(msg))


IN_PROCESS_DEFAULTS: dict[str, dict[str, Any]] = {"tracking": {"publish_rings": False},
                                                   "planner": {"debug_swarm": False}}
"""Settings :func:`run_episode` starts from (``overrides`` win): what an episode in this
process never reads is not made. The ring sensor's state (``publish_rings``; the default
tracker, ``classifier: kalman``, does not read its verdicts) and the swarm in plan_debug
(``debug_swarm``). The obstacle lists and commands are the same bits."""


@lru_cache(maxsize=32)
def _settings_built(service: str, fields: str, env: tuple) -> Any:
    return registry.load(service).Settings(**json.loads(fields))


def service_settings(service: str, fields: dict[str, Any]) -> Any:
    """``Settings(**fields)`` of ``service``, built once per process for the same fields
    and ``GOANAV_*`` environment (a pydantic-settings build looks up every field's
    variables: some 6 ms for the tracker's), each call given its own deep copy."""
    env = tuple(sorted((k, v) for k, v in os.environ.items() if k.upper().startswith("GOANAV_")))
    try:
        key = json.dumps(fields, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):   # not JSON: built each time
        return registry.load(service).Settings(**fields)
    return _settings_built(service, key, env).model_copy(deep=True)


def build_cores(scenario: Scenario, seed: int, planner: str = "goa",
                overrides: dict[str, dict[str, Any]] | None = None, tracker: bool = True,
                plan_settings: Any = None):
    """(world, sensing, tracking, planner) cores configured as the services would be.

    ``overrides``: per service name, settings fields (as ``--set`` would give them).
    ``tracker``: False gives no tracking core (None): true perception has no tracker.
    ``plan_settings``: :func:`planner_settings` of these, when the caller has them."""
    from services.sensing.core import SensingCore
    from services.tracking.core import TrackingCore
    from services.world.core import WorldCore
    from services.planner.base import make_planner

    ov = overrides or {}
    wov = dict(ov.get("world", {}))
    world = WorldCore(scenario, seed, **{k: wov[k] for k in ("blocked_timeout", "safety_distance") if k in wov})
    sens_ov = dict(ov.get("sensing", {}))
    spec = scenario.sensor
    if "sensor" in sens_ov:
        spec = SensorSpec.model_validate({**spec.model_dump(), **sens_ov.pop("sensor")})
    sensing = SensingCore(spec, seed=seed, heading=math.radians(sens_ov.get("heading_deg", 0.0)))
    tracking = (TrackingCore(service_settings("tracking", ov.get("tracking", {})))
                if tracker else None)
    plan_settings = plan_settings or planner_settings(seed, planner, ov)
    plan = make_planner(plan_settings.planner, plan_settings)
    return world, sensing, tracking, plan


def planner_settings(seed: int, planner: str, overrides: dict[str, dict[str, Any]] | None):
    """The planner service's settings for this run, as the service would have them."""
    ov = (overrides or {}).get("planner", {})
    return registry.load("planner").Settings(**{"seed": seed, "planner": planner, **ov})


def run_episode(scenario: str | Path | Scenario, seed: int | None = None, planner: str = "goa",
                overrides: dict[str, dict[str, Any]] | None = None, keep_truth: bool = False,
                roundtrip: bool = True, on_step: Callable[[int], None] | None = None,
                perception: str = "tracked", keep_perception: bool = False) -> Episode:
    """Run one lockstep episode in this process.

    ``roundtrip``: pass every message through msgpack encode/decode as Zenoh would (so the
    cores see exactly the bytes the services see). ``keep_truth``: keep every WorldTruth.
    ``perception``: "tracked" (the tracker's obstacle list, as the services) or "truth"
    (evaluation only: the true obstacles at each scan, services.evaluation.truth).
    ``keep_perception``: keep, per step, the latest scan and obstacle list (for the GIF's
    knowledge panel; off by default: memory).
    """
    if perception not in ("tracked", "truth"):
        raise ValueError(f"perception {perception!r}: expected 'tracked' or 'truth'")
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    seed = sc.seed if seed is None else int(seed)
    ov = merge_settings(copy.deepcopy(IN_PROCESS_DEFAULTS), overrides or {})
    plan_settings = planner_settings(seed, planner, ov)
    world, sensing, tracking, plan = build_cores(sc, seed, planner, ov, plan_settings=plan_settings,
                                                 tracker=perception == "tracked")
    guard = CommandGuard(plan_settings.guard)
    name = getattr(sc, "name", None) or (Path(scenario).stem if not isinstance(scenario, Scenario) else "scenario")
    ep = Episode(scenario=str(name), seed=seed, planner=planner)
    rt = _rt if roundtrip else (lambda topic, msg: msg)
    obstacles: m.ObstacleList | None = None
    last_scan: m.LaserScan | None = None
    while not world.done:
        k = world.k
        if roundtrip:   # through the codec as the services would send it; no core reads it here
            rt(CLOCK, world.clock("lockstep"))
        # the obstacles' messages only where something reads them (the codec, kept truths,
        # true perception); else sensing reads their geometry from the world's arrays
        shapes = None if roundtrip or keep_truth or perception == "truth" else world.shapes()
        truth = rt(TRUTH, world.truth(obstacles=shapes is None))
        odom = rt(ODOM, world.odom())
        target = rt(TARGET, world.target())
        if keep_truth:
            ep.truths.append(truth)
        ep.trajectory.append((k, odom.x, odom.y))
        scan = sensing.scan(truth, shapes)
        last_scan = scan if scan is not None else last_scan
        if scan is not None and perception == "truth":
            from services.evaluation.truth import obstacles_from_truth

            obstacles = rt(OBSTACLES, obstacles_from_truth(truth, scan))
        elif scan is not None:
            tracking.set_robot(odom)   # the tracker's lengths are relative to the robot
            res = tracking.step(rt(SCAN, scan))
            if res is not None:
                obstacles = rt(OBSTACLES, res.obstacles)
        if keep_perception:
            ep.scans.append(last_scan)
            ep.obstacle_lists.append(obstacles)
        t0 = time.perf_counter()
        out = plan.plan(odom.stamp, odom, target, obstacles)
        plan_ms = (time.perf_counter() - t0) * 1e3
        cmd, guarded = for_base(out.cmd.model_copy(update={"seq": k, "plan_ms": plan_ms}), odom,
                                obstacles, guard)   # unicycle base, command guard
        cmd = rt(CMD, cmd)
        ep.events.extend([*out.events, *guarded])
        ep.commands.append((k, cmd.vx, cmd.vy, cmd.status))
        world.step(cmd.vx, cmd.vy, cmd_status=cmd.status, plan_ms=cmd.plan_ms, body=body_of(cmd),
                   turn=turn_of(cmd))
        if on_step is not None:
            on_step(k)
    ep.trajectory.append((world.k, *map(float, world.p)))
    ep.outcome = world.outcome_event()
    return ep
