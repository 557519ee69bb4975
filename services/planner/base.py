"""The planner plug-in interface: one base class, one options mechanism, one error type,
and the registry of planners by logical name.

A planner is one file: a class built from the planner settings, with one method::

    plan(now, odom, target, obstacles) -> PlanResult(cmd, debug, events)

``now`` is simulation time, s; ``odom`` an :class:`~shared.messages.Odometry`; ``target`` a
:class:`~shared.messages.Target` or None; ``obstacles`` an
:class:`~shared.messages.ObstacleList` or None (none received yet). A planner is pure: no
I/O, no clock, no Zenoh; it may keep state between calls (previous choice, progress);
random draws come from ``shared.seeding.stream_rng(seed, "planner.<name>", seq)``.

Writing one::

    from pydantic import Field
    from services.planner.base import Planner, PlannerOptions, PlanResult, register, scaled

    class MyOptions(PlannerOptions):                 # options.my-planner.<field>
        reach: float = scaled(8.0, "steps", "how far ahead it looks", gt=0.0)
        gain: float = Field(2.0, gt=0.0, description="attraction, 1/s")

    @register("my-planner")
    class MyPlanner(Planner):
        name = "my-planner"
        Options = MyOptions
        def plan(self, now, odom, target, obstacles) -> PlanResult:
            self.rescale(odom)        # self.params, self.opt in this robot's length unit
            ... self.opt.reach ...    # = 8 x max_speed x dt, length unit

then ``planner: my-planner`` in the planner service's settings selects it, after its module
is listed in :data:`PLUGIN_MODULES` (a module that does not exist yet is skipped).

What the base gives every planner (``Planner.__init__(settings)``):

- ``self.config``: the shared settings (:class:`PlannerParams`, robot-relative as declared);
  ``self.config_opt``: its own entry ``settings.options[name]`` validated by ``Options``
  (a :class:`PlannerOptions`; unknown keys refused). Any bad entry raises
  :class:`OptionsError` naming ``options.<planner>.<field>``.
- ``self.rescale(odom)``: ``self.params`` / ``self.opt`` = the same settings with every
  robot-relative length and speed made absolute for the odometry's robot
  (:class:`shared.units.RobotScale`: radius, max speed, control period, unit); cached per
  robot. Before the first call they hold the relative values.
- ``reset()``: forget state between episodes (override; called by ``__init__``).

Robot-relative settings: a field declared with :func:`scaled` (``per`` one of
:data:`SCALES`) is a multiple of a robot scale, so one set of defaults serves a scenario in
cm and the same scenario in m; every other field is dimensionless, in s, rad or a fraction.
The baselines share one front on top of this (services.planner.baselines._plan_common
``BaselinePlanner``: idle / arrived / stale checks, results, events, a step guard).
"""
from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shared.messages import Event, ObstacleList, Odometry, PlanDebug, Target, VelocityCommand
from shared.units import RobotScale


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


# --------------------------------------------------------------------------- options
SCALES: dict[str, tuple[str, Callable[[RobotScale], float]]] = {
    "steps": ("control steps at full speed (x max_speed x dt)", lambda s: s.step),
    "radii": ("robot radii", lambda s: s.radius),
    "per_step": ("per control step at full speed (/ (max_speed x dt))", lambda s: 1.0 / s.step),
    "max_speed": ("fractions of max_speed", lambda s: s.max_speed),
    "max_speed_per_s": ("max_speed per s (acceleration)", lambda s: s.max_speed),
    "steps4_per_s": ("(max_speed x dt)^4 / dt", lambda s: s.step ** 4 / s.dt),
}
"""Robot scales a setting can be a multiple of: name -> (what it means, factor)."""


def scaled(default: Any, per: str, description: str, **kw: Any) -> Any:
    """A pydantic Field whose value is a multiple of the robot scale ``per`` (one of
    :data:`SCALES`); :meth:`PlannerOptions.at` turns it into the data's unit."""
    if per not in SCALES:
        raise ValueError(f"unknown robot scale {per!r} (expected one of {sorted(SCALES)})")
    return Field(default, description=f"{description}; in {SCALES[per][0]}",
                 json_schema_extra={"per": per}, **kw)


def scale_of(model: type[BaseModel], name: str) -> str | None:
    """The robot scale a field of ``model`` is declared in (None: not robot-relative)."""
    extra = model.model_fields[name].json_schema_extra
    return extra.get("per") if isinstance(extra, dict) else None


M = TypeVar("M", bound="PlannerOptions")


class PlannerOptions(BaseModel):
    """Base of every planner's own options model (``options.<name>``): unknown keys
    refused; robot-relative fields declared with :func:`scaled`."""

    model_config = ConfigDict(extra="forbid")

    def at(self: M, scale: RobotScale) -> M:
        """A copy with every :func:`scaled` field in the robot's length unit."""
        return absolute(self, scale)


def absolute(model: Any, scale: RobotScale) -> Any:
    """A copy of the pydantic ``model`` with every :func:`scaled` field multiplied by its
    robot scale (length unit, length unit/s, ...); other fields unchanged."""
    upd = {}
    for name in type(model).model_fields:
        per = scale_of(type(model), name)
        value = getattr(model, name)
        if per is not None and value is not None:
            upd[name] = value * SCALES[per][1](scale)
    return model.model_copy(update=upd)


class OptionsError(ValueError):
    """A bad planner setting: the message names the planner and the field
    (``planner 'apf': options.apf.rho0: Input should be greater than 0``)."""


def options_of(settings: Any, name: str, model: type[M]) -> M:
    """``model`` validated from ``settings.options[name]`` (settings: an object with
    ``options`` or a dict; missing entry: defaults). Raises :class:`OptionsError` naming
    ``options.<name>.<field>``."""
    opts = settings.get("options") if isinstance(settings, dict) else getattr(settings, "options", None)
    raw = opts.get(name, {}) if isinstance(opts, dict) else {}
    if raw is None:
        raw = {}
    if isinstance(raw, BaseModel):
        raw = raw.model_dump()
    if not isinstance(raw, dict):
        raise OptionsError(f"planner {name!r}: options.{name}: expected a mapping of settings, "
                           f"got {type(raw).__name__}")
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        where = "; ".join(f"options.{name}." + ".".join(str(x) for x in e["loc"]) + f": {e['msg']}"
                          for e in exc.errors())
        raise OptionsError(f"planner {name!r}: {where}") from None


class PlannerParams(PlannerOptions):
    """Parameters shared by the planners, with units. Lengths and speeds are robot-relative
    (:func:`scaled`); the defaults equal the former absolute values for the paper's robot
    (radius 1.5 cm, 5 cm/s, dt 0.1 s: one step = 0.5 cm). The planner service's settings
    inherit them; any object with these attribute names can be handed to a planner."""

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
    lambda1: float = scaled(0.2, "steps", "weight of 1 / clearance in eq. (12): eq. (12) "
                            "reads lambda1 / (clearance / step) + lambda2 x distance / step, "
                            "unit-free (paper robot: 0.1 cm)", ge=0.0)
    lambda2: float = scaled(0.05, "per_step", "weight of the distance to the target in eq. "
                            "(12) (paper robot: 0.1 / cm)", ge=0.0)
    search_region: Literal["disc", "box"] = Field(
        "disc", description="candidates: the disc of radius max_speed*dt (square mapped onto "
                            "it) or the square around the robot, corners beyond the step excluded")
    warm_start: bool = Field(True, description="seed the swarm with the previous step "
                                               "(re-scored), the straight step and standing still")
    # --- safety
    safety_margin: float = scaled(1.0, "steps", "extra clearance kept beyond the robot "
                                  "radius (paper robot: 0.5 cm)", ge=0.0)
    goal_first: bool = Field(True, description="near the goal the tolerance wins over the "
                             "margin: when no point of the goal disc keeps safety_margin from "
                             "the still obstacles, the margin there shrinks to half the best "
                             "clearance the disc offers (the robot goes as close as it safely "
                             "can)")
    lookahead_steps: int = Field(10, ge=1, le=200, description="control periods over which a "
                                 "candidate must stay clear of predicted obstacles")
    straight_horizon_s: float = Field(3.0, ge=0.0, description="how far ahead (s) moving "
                                      "obstacles are predicted along the straight path")
    cov_sigma: float = Field(0.0, ge=0.0, description="inflate obstacles by this many standard "
                             "deviations of their position (and velocity x time) covariance")
    max_cov_inflation: float = scaled(4.0, "steps", "cap of that inflation (and of the "
                                      "manoeuvre allowance) (paper robot: 2 cm)", ge=0.0)
    manoeuvre_frac: float = Field(0.5, ge=0.0, description="inflate each obstacle predicted t s "
                                  "ahead by this fraction of its speed x t (unmodelled turns and "
                                  "wall bounces), capped by max_cov_inflation")
    straight_guard: float = scaled(10.0, "steps", "no straight move while a moving obstacle's "
                                   "surface is within this distance of the robot and closing in "
                                   "on it (relative to the straight velocity) (paper robot: 5 cm)",
                                   ge=0.0)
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
    stall_moving_guard: float = scaled(10.0, "steps", "the stall window restarts while a moving "
                                       "obstacle's surface is within this distance of the robot "
                                       "and closing in (avoiding it is not a trap; 0: off) "
                                       "(paper robot: 5 cm)", ge=0.0)
    escape_loop_turns: float = Field(1.0, ge=0.0, description="leave boundary following when the "
                                     "heading has turned this many full turns (a closed obstacle "
                                     "that does not separate the robot from the target; 0: off)")
    debug_swarm: bool = Field(True, description="send the swarm in plan_debug")
    # --- other planners
    options: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="per-planner parameters by logical name (e.g. "
        "options.apf.k_att); each planner validates its own entry with its own model "
        "(docs/baselines-*.md list them with units)")


def params_from(settings: Any) -> PlannerParams:
    """PlannerParams from a PlannerParams (or subclass), a dict, or any object with
    attributes of the same names (missing ones keep their defaults). A bad value raises
    :class:`OptionsError` naming the field."""
    if settings is None:
        return PlannerParams()
    if isinstance(settings, PlannerParams):
        return settings
    if isinstance(settings, dict):
        raw = {k: v for k, v in settings.items() if k in PlannerParams.model_fields}
    else:
        raw = {k: getattr(settings, k) for k in PlannerParams.model_fields if hasattr(settings, k)}
    try:
        return PlannerParams(**raw)
    except ValidationError as exc:
        where = "; ".join(".".join(str(x) for x in e["loc"]) + f": {e['msg']}" for e in exc.errors())
        raise OptionsError(f"planner settings: {where}") from None


# --------------------------------------------------------------------------- the base
class Planner(ABC):
    """Base of every planner plug-in (module doc). Subclasses set ``name`` and, when they
    have options of their own, ``Options`` (default: none, an ``options.<name>`` entry with
    any key is refused); they implement :meth:`plan`."""

    name: str = ""
    Options: type[PlannerOptions] = PlannerOptions     # none of its own: any entry refused

    def __init__(self, settings: Any = None):
        self.config = params_from(settings)
        self.config_opt = options_of(self.config if settings is None else settings, self.name,
                                     self.Options)
        self.params = self.config
        self.opt = self.config_opt
        self.scale: RobotScale | None = None
        self.reset()

    def rescale(self, odom: Odometry) -> RobotScale:
        """Make ``self.params`` / ``self.opt`` absolute for the odometry's robot (radius,
        max speed, dt, unit); recomputed only when the robot changes."""
        sc = RobotScale.of(odom)
        if sc != self.scale:
            self.scale = sc
            self.params = self.config.at(sc)
            self.opt = self.config_opt.at(sc)
        return sc

    @abstractmethod
    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        """One control cycle at simulation time ``now`` (s)."""

    def reset(self) -> None:
        """Forget state between episodes (default: nothing kept)."""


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
