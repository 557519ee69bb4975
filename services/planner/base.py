"""The planner plug-in interface, the parameters every planner reads, and the registry of
planners by logical name.

A planner is a class built from settings, with one method::

    plan(now, odom, target, obstacles) -> PlanResult(cmd, debug, events)

``now`` is simulation time, s; ``odom`` an :class:`~shared.messages.Odometry`; ``target`` a
:class:`~shared.messages.Target` or None; ``obstacles`` an
:class:`~shared.messages.ObstacleList` or None (none received yet). A planner is pure: no
I/O, no clock, no Zenoh; it may keep state between calls (previous choice, progress);
random draws come from ``shared.seeding.stream_rng(seed, "planner.<name>", seq)``.

Adding a planner (e.g. a baseline)::

    from services.planner.base import Planner, PlanResult, register

    @register("apf")
    class APFPlanner(Planner):
        name = "apf"
        def __init__(self, settings): ...
        def plan(self, now, odom, target, obstacles) -> PlanResult: ...

then ``planner: apf`` in the planner service's settings selects it. Modules that register
planners are imported by :func:`make_planner` from :data:`PLUGIN_MODULES` (a module that
does not exist yet is skipped).
"""
from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, Literal

from pydantic import BaseModel, ConfigDict, Field

from shared.messages import Event, ObstacleList, Odometry, PlanDebug, Target, VelocityCommand


@dataclass
class PlanResult:
    """What one planning cycle returns: the command, what to show, events to publish."""

    cmd: VelocityCommand
    debug: PlanDebug
    events: list[Event] = field(default_factory=list)


class EventGate:
    """Rate limit of a planner's events: at most one per ``period_s`` (sim s) of the same
    kind while the command status stays the same; a new status lets an event through."""

    def __init__(self, period_s: float):
        self.period_s = period_s
        self.last: dict[str, float] = {}   # kind -> sim s of its last event
        self.status = ""                   # status of the last command sent

    def event(self, now: float, seq: int, kind: str, detail: str,
              data: dict | None = None, status: str = "") -> list[Event]:
        """[the event] or [] when the same kind went out less than period_s ago."""
        last = self.last.get(kind)
        if last is not None and self.status == status and now - last < self.period_s:
            return []
        self.last[kind] = now
        return [Event(stamp=max(now, 0.0), seq=seq, kind=kind, source="planner",
                      detail=detail, data=data or {})]


class Planner(ABC):
    """Base of every planner plug-in."""

    name: str = ""

    @abstractmethod
    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        """One control cycle at simulation time ``now`` (s)."""

    def reset(self) -> None:
        """Forget state between episodes (default: nothing kept)."""


class PlannerParams(BaseModel):
    """Parameters of the planners, with units. The planner service's settings inherit
    them; any object with these attribute names can be handed to a planner."""

    model_config = ConfigDict(extra="forbid")

    seed: int = Field(0, description="run seed; each cycle draws from stream_rng(seed, 'planner.goa', seq)")
    # --- GOA (the paper, Table 1)
    swarm_size: int = Field(100, ge=2, le=10_000,
                            description="grasshoppers N per cycle (Table 1: 100)")
    iterations: int = Field(5, ge=0, le=10_000,
                            description="GOA position updates per control cycle")
    goa_variant: Literal["reference", "paper"] = Field(
        "paper", description="GOA variant (services.planner.goa): distance map and c_min")
    c_max: float = Field(1.0, gt=0.0, description="c_max of eq. (8) (Table 1: 1)")
    c_min: float | None = Field(None, gt=0.0,
                                description="c_min of eq. (8); None: the variant's (paper 1e-5)")
    lambda1: float = Field(0.1, ge=0.0,
                           description="weight of 1 / clearance in eq. (12), length unit")
    lambda2: float = Field(0.1, ge=0.0, description="weight of the distance to the target "
                                                    "in eq. (12), 1/length unit")
    search_region: Literal["disc", "box"] = Field(
        "disc", description="candidates: the disc of radius max_speed*dt (square mapped onto "
                            "it) or the square around the robot, corners beyond the step excluded")
    warm_start: bool = Field(True, description="seed the swarm with the previous step "
                                               "(re-scored), the straight step and standing still")
    # --- safety
    safety_margin: float = Field(0.5, ge=0.0, description="extra clearance kept beyond the "
                                                          "robot radius, length unit")
    lookahead_steps: int = Field(10, ge=1, le=200, description="control periods over which a "
                                 "candidate must stay clear of predicted obstacles")
    straight_horizon_s: float = Field(3.0, ge=0.0, description="how far ahead (s) moving "
                                      "obstacles are predicted along the straight path")
    cov_sigma: float = Field(0.0, ge=0.0, description="inflate obstacles by this many standard "
                             "deviations of their position (and velocity x time) covariance")
    max_cov_inflation: float = Field(2.0, ge=0.0, description="cap of that inflation (and of "
                                     "the manoeuvre allowance), length unit")
    manoeuvre_frac: float = Field(0.5, ge=0.0, description="inflate each obstacle predicted t s "
                                  "ahead by this fraction of its speed x t (unmodelled turns and "
                                  "wall bounces), capped by max_cov_inflation")
    straight_guard: float = Field(5.0, ge=0.0, description="no straight move while a moving "
                                  "obstacle's surface is within this distance of the robot and "
                                  "closing in on it (relative to the straight velocity), length unit")
    contingency: Literal["hold", "hold_or_continue"] = Field(
        "hold_or_continue", description="look-ahead test of a candidate: the robot holds it (hold), or "
        "either holds it or keeps its velocity, whichever stays clear longer")
    recovery_flee: bool = Field(True, description="when no candidate is safe, rank the "
                                "fallback tiers by lambda1 / clearance - lambda2 x look-ahead "
                                "clearance (move away) instead of eq. (12)'s pull to the target")
    objective_lookahead: int = Field(5, ge=1, le=200, description="eq. (12)'s clearance is the "
                                     "minimum over this many look-ahead steps (1: one step)")
    predict_bounce: bool = Field(True, description="predict moving obstacles reflected off the "
                                 "geofence (odometry's geofence; mirror bounce with their "
                                 "axis-aligned half extents) instead of through it")
    use_unconfirmed: bool = Field(True, description="also avoid tracks not yet confirmed")
    # --- inputs
    stale_after_s: float = Field(0.5, gt=0.0, description="obstacles older than this (sim s, "
                                                          "vs odom) stop the robot")
    event_period_s: float = Field(2.0, ge=0.0, description="minimum sim time between two "
                                                           "events of the same kind, s")
    # --- local minima
    escape_enabled: bool = Field(True, description="detect lack of progress and follow the boundary")
    stall_window_s: float = Field(3.0, gt=0.0, description="progress window for detecting a "
                                                           "trap, sim s")
    stall_progress: float = Field(0.1, ge=0.0, le=1.0, description="trap if the distance to the "
                                  "target fell by less than this fraction of max_speed * window")
    escape_timeout_s: float = Field(20.0, gt=0.0, description="boundary following on one side "
                                                              "for at most this long, sim s")
    escape_lookahead: float = Field(4.0, gt=0.0, description="sub-goal distance along the escape "
                                    "direction, in steps of max_speed*dt")
    escape_probe: float = Field(8.0, gt=0.0, description="length of the rays that must be clear "
                                "for an escape direction, in steps of max_speed*dt")
    escape_weight: float = Field(10.0, gt=0.0, description="multiplies lambda2 while following "
                                                           "a boundary")
    escape_static_only: bool = Field(True, description="boundary following (trap side, rays, "
                                     "leave test) follows only obstacles tracked slower than 0.1 "
                                     "max_speed; moving ones are left to the optimiser's "
                                     "feasibility; a trap needs such an obstacle within the rays")
    stall_moving_guard: float = Field(5.0, ge=0.0, description="the stall window restarts while a "
                                      "moving obstacle's surface is within this distance of the "
                                      "robot and closing in (avoiding it is not a trap), length "
                                      "unit (0: off)")
    escape_loop_turns: float = Field(1.0, ge=0.0, description="leave boundary following when the "
                                     "heading has turned this many full turns (a closed obstacle "
                                     "that does not separate the robot from the target; 0: off)")
    debug_swarm: bool = Field(True, description="send the swarm in plan_debug")
    # --- other planners
    options: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="per-planner parameters by logical name (e.g. "
        "options.apf.k_att); each planner validates its own entry with its own model "
        "(docs/baselines.md lists them with units)")


# --------------------------------------------------------------------------- registry
PLANNERS: dict[str, Callable[[Any], Planner]] = {}
"""Logical name -> planner class (a callable taking the settings)."""

PLUGIN_MODULES: list[str] = [
    "services.planner.core",        # goa
    "services.planner.baselines",   # pso, ga, apf, dwa, orca ... (when written)
    "services.planner.goa_mpc",     # goa-mpc
]


def register(name: str) -> Callable[[type[Planner]], type[Planner]]:
    """Class decorator: make a planner available as ``name``."""

    def deco(cls: type[Planner]) -> type[Planner]:
        if name in PLANNERS and PLANNERS[name] is not cls:
            raise ValueError(f"planner {name!r} is already registered")
        PLANNERS[name] = cls
        return cls

    return deco


def load_plugins() -> None:
    """Import every module of :data:`PLUGIN_MODULES` that exists (they register)."""
    for mod in PLUGIN_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name and mod.startswith(exc.name):
                continue
            raise


def make_planner(name: str, settings: Any = None) -> Planner:
    """Build the planner registered as ``name`` from ``settings`` (PlannerParams-like;
    None: defaults). Unknown names raise KeyError listing the known ones."""
    load_plugins()
    if name not in PLANNERS:
        raise KeyError(f"unknown planner {name!r}; known: {', '.join(sorted(PLANNERS))}")
    return PLANNERS[name](settings if settings is not None else PlannerParams())
