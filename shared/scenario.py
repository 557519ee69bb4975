"""Scenario files: the world a run takes place in (YAML, validated by pydantic).

Lengths in the scenario's unit (the paper's scenarios: cm), times in s, angles in degrees
where the field name says ``_deg``, else radians. Every model refuses unknown keys.

    sc = load_scenario("deploy/scenarios/static30.yaml")   # ScenarioError on bad input
    world = sc.resolve(seed=3)       # populations and random speeds made concrete

:class:`ScenarioError` messages name the file and the field path, e.g.
``deploy/scenarios/x.yaml: obstacles.3.radius: Input should be greater than 0``.
The reference of every field is docs/world.md.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import yaml
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, PlainValidator,
                      PrivateAttr, ValidationError, WithJsonSchema, model_validator)

from .geometry import box_sdf, circle_sdf
from .seeding import stream_rng


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SensorSpec(Strict):
    """The simulated 2D laser (also the default for the tracker's expectations)."""

    beams: int = Field(360, ge=1, le=100_000, description="beams per scan")
    fov_deg: float = Field(360.0, gt=0.0, le=360.0, description="field of view, degrees, centred on the heading")
    range_min: float | None = Field(None, ge=0.0, description="minimum range, length unit; "
                                    "None: a third of the robot radius (only the robot's own "
                                    "body is hidden: 0.5 cm for the paper's 1.5 cm robot, 0.1 m "
                                    "for a 0.3 m robot)")
    range_max: float = Field(25.0, gt=0.0, description="maximum range, length unit")
    noise_std: float = Field(0.0, ge=0.0, description="range noise std as a fraction of the range (0.01 = 1 %)")
    noise_std_abs: float = Field(0.0, ge=0.0, description="additive range noise std, length unit")
    dropout: float = Field(0.0, ge=0.0, le=1.0, description="probability a beam returns nothing")
    rate_hz: float | None = Field(None, gt=0.0, description="scans per second; None = one per world step")
    mount: Literal["world", "robot"] = Field(
        "world", description="world: the laser keeps a fixed heading in the world frame "
        "(sensing's heading_deg); robot: it turns with the robot's heading (heading_deg is then "
        "its yaw on the robot)")

    def min_range(self, robot_radius: float) -> float:
        """The minimum range in force for a robot of this radius (length unit)."""
        return float(self.range_min) if self.range_min is not None else robot_radius / 3.0


# =========================================================================== basics
class ScenarioError(ValueError):
    """A scenario that cannot be used: the message names the file and the field."""


class _Model(Strict):
    """Base of the scenario models: unknown keys refused, no inf / NaN."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


Point = tuple[float, float]          # [x, y], length unit
MOTION_KINDS = ("static", "constant_velocity", "orbit", "patrol", "trajectory")
LAYOUT_KINDS = ("circle", "regions")                     # people layouts
GENERATOR_KINDS = ("cylinder_field", "walls", "u_trap")  # static generators
RANDOM = "random"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive_or_random(v: Any) -> float | str:
    if isinstance(v, str) and v.strip().lower() == RANDOM:
        return RANDOM
    if not _is_number(v) or v <= 0:
        raise ValueError("expected a number > 0 or 'random'")
    return float(v)


def _number_or_random(v: Any) -> float | str:
    if isinstance(v, str) and v.strip().lower() == RANDOM:
        return RANDOM
    if not _is_number(v):
        raise ValueError("expected a finite number or 'random'")
    return float(v)


def _speed_choice(v: Any) -> float | str | tuple[float, float]:
    if isinstance(v, (list, tuple)):
        return _range(v)
    return _positive_or_random(v)


def _range(v: Any) -> tuple[float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 2 or not all(_is_number(x) for x in v):
        raise ValueError("expected [low, high] (two finite numbers)")
    lo, hi = float(v[0]), float(v[1])
    if lo > hi:
        raise ValueError(f"low {lo:g} is above high {hi:g}")
    return lo, hi


def _nonneg_range(v: Any) -> tuple[float, float]:
    lo, hi = _range(v)
    if lo < 0:
        raise ValueError("a size range cannot be negative")
    return lo, hi


_NUM_OR_RANDOM_SCHEMA = {"anyOf": [{"type": "number"}, {"const": RANDOM}]}
_RANGE_SCHEMA = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
Speed = Annotated[Union[float, str], PlainValidator(_positive_or_random),
                  WithJsonSchema(_NUM_OR_RANDOM_SCHEMA)]
AngleDeg = Annotated[Union[float, str], PlainValidator(_number_or_random),
                     WithJsonSchema(_NUM_OR_RANDOM_SCHEMA)]
SpeedChoice = Annotated[Union[float, str, tuple[float, float]], PlainValidator(_speed_choice),
                        WithJsonSchema({"anyOf": [_NUM_OR_RANDOM_SCHEMA, _RANGE_SCHEMA]})]
Range = Annotated[tuple[float, float], PlainValidator(_range), WithJsonSchema(_RANGE_SCHEMA)]
SizeRange = Annotated[tuple[float, float], PlainValidator(_nonneg_range),
                      WithJsonSchema(_RANGE_SCHEMA)]


class BoundsSpec(_Model):
    """The operating area (walls), length unit."""

    xmin: float
    xmax: float
    ymin: float
    ymax: float

    @model_validator(mode="after")
    def _ordered(self) -> "BoundsSpec":
        if not (self.xmin < self.xmax and self.ymin < self.ymax):
            raise ValueError("bounds need xmin < xmax and ymin < ymax")
        return self

    def as_message(self):
        from .messages import Bounds

        return Bounds(xmin=float(self.xmin), xmax=float(self.xmax), ymin=float(self.ymin),
                      ymax=float(self.ymax))


# =========================================================================== motions
class StaticMotion(_Model):
    """Does not move."""

    kind: Literal["static"] = "static"

    @property
    def resolved(self) -> bool:
        return True


class ConstantVelocityMotion(_Model):
    """A straight line at constant velocity, reflected (mirror bounce) off the bounds.

    Give ``vx`` and ``vy`` (length unit/s), or ``speed`` (length unit/s or 'random') with
    ``heading_deg`` (degrees from +x, counter-clockwise, or 'random'; default random).
    """

    kind: Literal["constant_velocity"]
    vx: float | None = Field(None, description="length unit/s")
    vy: float | None = Field(None, description="length unit/s")
    speed: Speed | None = Field(None, description="length unit/s, or 'random'")
    heading_deg: AngleDeg | None = Field(None, description="degrees, or 'random' (default with speed)")

    @model_validator(mode="after")
    def _one_way(self) -> "ConstantVelocityMotion":
        has_v = self.vx is not None or self.vy is not None
        if has_v and self.speed is not None:
            raise ValueError("give either vx, vy or speed (with heading_deg), not both")
        if has_v and (self.vx is None or self.vy is None):
            raise ValueError("give both vx and vy")
        if not has_v and self.speed is None:
            raise ValueError("give vx and vy, or speed (a number or 'random')")
        if self.heading_deg is not None and self.speed is None:
            raise ValueError("heading_deg goes with speed")
        return self

    @property
    def resolved(self) -> bool:
        return self.vx is not None


class OrbitMotion(_Model):
    """A circle about ``centre`` of radius ``radius``, at ``omega`` (rad/s, > 0 counter-
    clockwise) or at ``speed`` (length unit/s along the circle, or 'random') in the
    direction ``clockwise``; ``phase_deg``: angle of the position at t = 0 about the
    centre (degrees from +x, or 'random')."""

    kind: Literal["orbit"]
    centre: Point
    radius: float = Field(..., gt=0.0, description="orbit radius, length unit")
    omega: float | None = Field(None, description="angular speed, rad/s, > 0 counter-clockwise")
    speed: Speed | None = Field(None, description="speed along the circle, length unit/s, or 'random'")
    clockwise: bool = Field(False, description="direction when speed is given")
    phase_deg: AngleDeg = Field(0.0, description="start angle about the centre, degrees, or 'random'")

    @model_validator(mode="after")
    def _one_way(self) -> "OrbitMotion":
        if (self.omega is None) == (self.speed is None):
            raise ValueError("give exactly one of omega (rad/s) or speed")
        if self.omega is not None and self.omega == 0.0:
            raise ValueError("omega is 0: use kind: static")
        if self.omega is not None and self.clockwise:
            raise ValueError("clockwise goes with speed; with omega use its sign")
        return self

    @property
    def resolved(self) -> bool:
        return self.omega is not None and self.phase_deg != RANDOM


class PatrolMotion(_Model):
    """Along the polyline ``waypoints`` at ``speed``: ``loop`` returns from the last
    waypoint to the first, ``back_and_forth`` reverses at both ends."""

    kind: Literal["patrol"]
    waypoints: list[Point] = Field(..., min_length=2, description="[[x, y], ...], length unit")
    speed: Speed = Field(..., description="length unit/s, or 'random'")
    mode: Literal["loop", "back_and_forth"] = "loop"

    @model_validator(mode="after")
    def _distinct(self) -> "PatrolMotion":
        for i in range(1, len(self.waypoints)):
            if self.waypoints[i] == self.waypoints[i - 1]:
                raise ValueError(f"waypoints {i - 1} and {i} are the same point")
        return self

    @property
    def resolved(self) -> bool:
        return self.speed != RANDOM


class TrajectoryMotion(_Model):
    """Replays recorded motion: ``points`` [[t, x, y], ...] (s, length unit), linearly
    interpolated; holds the first point before its time and the last point after."""

    kind: Literal["trajectory"]
    points: list[tuple[float, float, float]] = Field(..., min_length=1,
                                                     description="[[t, x, y], ...]: s, length unit")

    @model_validator(mode="after")
    def _increasing(self) -> "TrajectoryMotion":
        if self.points[0][0] < 0:
            raise ValueError("times must be >= 0")
        for i in range(1, len(self.points)):
            if self.points[i][0] <= self.points[i - 1][0]:
                raise ValueError(f"points.{i}: times must increase strictly")
        return self

    @property
    def resolved(self) -> bool:
        return True


def _motion_shorthand(v: Any) -> Any:
    """``motion: static`` means ``motion: {kind: static}``."""
    return {"kind": v} if isinstance(v, str) else v


Motion = Annotated[
    Union[StaticMotion, ConstantVelocityMotion, OrbitMotion, PatrolMotion, TrajectoryMotion],
    Field(discriminator="kind"), BeforeValidator(_motion_shorthand)]


def motion_start(motion: Any, at: Point | None) -> Point | None:
    """Position at t = 0 (None while an orbit's phase is still 'random')."""
    if isinstance(motion, (StaticMotion, ConstantVelocityMotion)):
        return at
    if isinstance(motion, OrbitMotion):
        if motion.phase_deg == RANDOM:
            return None
        a = math.radians(motion.phase_deg)
        return (motion.centre[0] + motion.radius * math.cos(a),
                motion.centre[1] + motion.radius * math.sin(a))
    if isinstance(motion, PatrolMotion):
        return motion.waypoints[0]
    if isinstance(motion, TrajectoryMotion):
        return (motion.points[0][1], motion.points[0][2])
    raise TypeError(type(motion).__name__)


class _Placed(_Model):
    """Something with a position: ``at`` for static and constant_velocity motion; the
    other motions give the position themselves."""

    at: Point | None = Field(None, description="[x, y] at t = 0, length unit")
    motion: Motion = Field(default_factory=StaticMotion)

    @model_validator(mode="after")
    def _position(self) -> "_Placed":
        k = self.motion.kind
        if k in ("static", "constant_velocity") and self.at is None:
            raise ValueError(f"needs at: [x, y] (with {k} motion)")
        if k in ("orbit", "patrol", "trajectory") and self.at is not None:
            raise ValueError(f"at: not allowed with {k} motion (the motion gives the position)")
        return self


class ObstacleSpec(_Placed):
    """One obstacle: a circle (``radius``) or a rotated rectangle (``width`` along its own
    x axis, ``height`` along its own y axis, ``theta_deg``), with a motion."""

    name: str = Field("", description="optional label")
    shape: Literal["circle", "rect"]
    radius: float | None = Field(None, gt=0.0, description="circle radius, length unit")
    width: float | None = Field(None, gt=0.0, description="rectangle extent along its x axis, length unit")
    height: float | None = Field(None, gt=0.0, description="rectangle extent along its y axis, length unit")
    theta_deg: float = Field(0.0, description="rectangle rotation, degrees counter-clockwise")

    @model_validator(mode="after")
    def _dims(self) -> "ObstacleSpec":
        if self.shape == "circle":
            if self.radius is None:
                raise ValueError("a circle needs radius")
            if self.width is not None or self.height is not None or self.theta_deg != 0.0:
                raise ValueError("a circle has radius only (width, height, theta_deg are for rect)")
        else:
            if self.width is None or self.height is None:
                raise ValueError("a rect needs width and height")
            if self.radius is not None:
                raise ValueError("a rect has width and height, not radius")
        return self


class RobotSpec(_Model):
    """The robot: a disc with a holonomic velocity command (vx, vy), clamped to max_speed,
    or (``drive: unicycle``) a differential-drive base commanded by forward speed and turn
    rate (services/world/drive.py)."""

    start: Point = Field(..., description="[x, y] at t = 0, length unit")
    radius: float = Field(..., gt=0.0, description="disc radius, length unit")
    max_speed: float = Field(..., gt=0.0, description="length unit/s")
    drive: Literal["holonomic", "unicycle"] = Field(
        "holonomic", description="velocity command model: holonomic disc or differential drive")
    max_omega: float | None = Field(None, gt=0.0, description="maximum turn rate, rad/s "
                                    "(default max_speed / radius: wheels at the disc's rim); "
                                    "holonomic: of its heading, turned by the command's omega")
    max_accel: float | None = Field(None, gt=0.0, description="unicycle: maximum linear "
                                    "acceleration, length unit/s^2 (default: no limit)")
    start_heading_deg: float = Field(0.0, description="heading at t = 0, degrees "
                                     "counter-clockwise from +x")


class TargetSpec(_Placed):
    """The goal: static (``at``) or moving (any motion; the paper uses waypoints or a
    recorded trajectory)."""


# =========================================================================== populations
class PopStatic(_Model):
    kind: Literal["static"] = "static"


class PopConstantVelocity(_Model):
    kind: Literal["constant_velocity"]
    speed: SpeedChoice = Field(RANDOM, description="length unit/s, [low, high] or 'random'")
    heading_deg: AngleDeg = Field(RANDOM, description="degrees or 'random'")


class PopOrbit(_Model):
    kind: Literal["orbit"]
    radius: SizeRange = Field(..., description="orbit radius range [low, high], length unit")
    speed: SpeedChoice = Field(RANDOM, description="length unit/s, [low, high] or 'random'")
    direction: Literal["ccw", "cw", "random"] = "random"


class PopPatrol(_Model):
    kind: Literal["patrol"]
    waypoints: int = Field(2, ge=2, le=32, description="number of waypoints")
    leg_length: SizeRange = Field(..., description="distance between waypoints [low, high], length unit")
    speed: SpeedChoice = Field(RANDOM, description="length unit/s, [low, high] or 'random'")
    mode: Literal["loop", "back_and_forth", "random"] = "back_and_forth"


PopMotion = Annotated[Union[PopStatic, PopConstantVelocity, PopOrbit, PopPatrol],
                      Field(discriminator="kind"), BeforeValidator(_motion_shorthand)]


class Population(_Model):
    """``count`` random obstacles, placed by rejection sampling (seeded) so that they keep
    ``separation`` from every obstacle placed before them, ``clearance`` from the robot
    disc at its start and at the target, and ``wall_clearance`` from the bounds."""

    name: str = Field("", description="optional label")
    count: int = Field(..., ge=0, le=10_000)
    shapes: dict[Literal["circle", "rect"], Annotated[float, Field(ge=0.0)]] = Field(
        default_factory=lambda: {"circle": 0.5, "rect": 0.5}, description="shape mix weights")
    circle_radius: SizeRange = Field((1.5, 4.0), description="length unit")
    rect_width: SizeRange = Field((2.0, 8.0), description="length unit")
    rect_height: SizeRange = Field((2.0, 6.0), description="length unit")
    rect_theta_deg: Range = Field((0.0, 180.0), description="degrees")
    motion: PopMotion = Field(default_factory=PopStatic)
    separation: float | None = Field(None, ge=0.0, description="surface-to-surface gap to "
                                     "other obstacles, length unit; default 3 robot diameters")
    clearance: float | None = Field(None, ge=0.0, description="gap to the robot disc at the "
                                    "start and at the target, length unit; default 2 robot diameters")
    wall_clearance: float | None = Field(None, ge=0.0, description="gap to the bounds, "
                                         "length unit; default = separation")
    region: BoundsSpec | None = Field(None, description="where centres are drawn; default the bounds")
    max_tries: int = Field(20_000, ge=1, le=10_000_000, description="rejection-sampling budget")

    @model_validator(mode="after")
    def _sizes(self) -> "Population":
        if sum(self.shapes.values()) <= 0:
            raise ValueError("shapes: the weights sum to 0")
        if self.shapes.get("circle", 0) > 0 and self.circle_radius[0] <= 0:
            raise ValueError("circle_radius: must be > 0")
        if self.shapes.get("rect", 0) > 0 and (self.rect_width[0] <= 0 or self.rect_height[0] <= 0):
            raise ValueError("rect_width, rect_height: must be > 0")
        return self


# =========================================================================== people
def _count_choice(v: Any) -> int | tuple[int, int]:
    if isinstance(v, (list, tuple)):
        lo, hi = _range(v)
        if lo < 0 or lo != int(lo) or hi != int(hi):
            raise ValueError("expected [low, high] of whole numbers >= 0")
        return int(lo), int(hi)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError("expected a whole number >= 0 or [low, high]")
    return int(v)


Count = Annotated[Union[int, tuple[int, int]], PlainValidator(_count_choice),
                  WithJsonSchema({"anyOf": [{"type": "integer"}, _RANGE_SCHEMA]})]


class CircleLayout(_Model):
    """People on a circle, each walking to the opposite point (the crowd-crossing protocol)."""

    kind: Literal["circle"]
    centre: Point = Field((0.0, 0.0), description="[x, y], length unit")
    radius: float = Field(..., gt=0.0, description="circle radius, length unit")
    jitter: float = Field(0.0, ge=0.0, description="uniform noise (+-) on each coordinate of "
                          "every start and goal, length unit")


class RegionsLayout(_Model):
    """Starts drawn uniformly in ``start``; each person's first goal in one of ``goals``
    (drawn at random); with ``at_goal: cycle`` the next goal is drawn in the next region."""

    kind: Literal["regions"]
    start: BoundsSpec = Field(..., description="where starts are drawn")
    goals: list[BoundsSpec] = Field(..., min_length=1, description="goal regions")


PeopleLayout = Annotated[Union[CircleLayout, RegionsLayout], Field(discriminator="kind")]


class LegsSpec(_Model):
    """Two legs with a walking gait: what a laser at shin height sees of a person. The
    stance leg stays put while the other swings forward at twice the walking speed."""

    radius: float = Field(..., gt=0.0, description="leg radius, length unit (about 0.04-0.05 m)")
    spacing: float = Field(..., gt=0.0, description="side-to-side distance of the leg centres, "
                           "length unit (about 0.2 m)")
    step: float = Field(..., gt=0.0, description="step length (half a stride), length unit "
                        "(about 0.3 m)")


class PeopleSpec(_Model):
    """A group of walking people: a body disc at a walking speed with heading wander,
    avoiding each other (ORCA, rvo2) and the static obstacles and walls. Their paths are
    simulated when the scenario is resolved (the robot is invisible to them) and replayed
    as trajectories; see docs/world.md."""

    name: str = Field("", description="optional label")
    count: Count = Field(..., description="people, or [low, high] drawn per seed")
    radius: float = Field(..., gt=0.0, description="body radius, length unit")
    speed: SpeedChoice = Field(..., description="preferred walking speed, length unit/s, "
                               "[low, high] (drawn per person) or 'random'")
    layout: PeopleLayout
    at_goal: Literal["stop", "cycle"] = Field("stop", description="stop at the goal, or walk "
                                              "on to the next one (circle: back to the start)")
    avoid: Literal["orca", "none"] = Field("orca", description="orca: avoid each other and the "
                                           "static obstacles (rvo2); none: walk straight through")
    heading_noise_deg: float = Field(0.0, ge=0.0, description="heading wander: std of the "
                                     "stationary random heading offset, degrees")
    wander_time: float = Field(2.0, gt=0.0, description="correlation time of the wander, s")
    time_horizon: float = Field(5.0, gt=0.0, description="ORCA look-ahead among people, s")
    separation: float | None = Field(None, ge=0.0, description="start and goal gap between "
                                     "bodies, length unit; default one body radius")
    clearance: float | None = Field(None, ge=0.0, description="start gap to the robot disc at "
                                    "its start and at the target, length unit; default one robot diameter")
    legs: LegsSpec | None = Field(None, description="two legs with a gait in place of the body "
                                  "disc (what the laser sees and what the robot can hit)")
    max_tries: int = Field(20_000, ge=1, le=10_000_000, description="placement budget")


# =========================================================================== generators
class CylinderField(_Model):
    """Dense clutter: cylinders filling random cells of a square grid (neighbours touch
    when the cell is a diameter), with a passable route carved by construction: a seeded
    polyline from the robot start to the target along which no cylinder comes closer than
    ``route_radii`` robot radii."""

    kind: Literal["cylinder_field"]
    region: BoundsSpec = Field(..., description="the grid's extent")
    cell: float = Field(..., gt=0.0, description="grid cell, length unit")
    cylinder_radius: float = Field(..., gt=0.0, description="length unit")
    fill: Range = Field((0.15, 0.3), description="[low, high] share of filled cells, drawn per seed")
    smooth: int = Field(0, ge=0, le=10, description="cellular-automaton passes that grow clumps "
                        "(a cell is filled with >= 5 filled neighbours, kept with >= 4)")
    bends: int = Field(3, ge=0, le=20, description="random waypoints of the carved route")
    route_radii: float = Field(1.5, gt=1.0, description="half width of the carved route, robot radii")


class WallsWithDoors(_Model):
    """Walls across the straight line start -> target, each with one door at a random
    lateral position; a thick wall makes its door a corridor."""

    kind: Literal["walls"]
    count: Count = Field((2, 3), description="walls, or [low, high] per seed")
    door_robot_widths: float = Field(1.5, gt=1.0, description="door width, robot diameters")
    thickness: Range = Field(..., description="[low, high] wall thickness along the line, "
                             "length unit (thin: a door, thick: a corridor)")
    span: Range = Field((0.25, 0.75), description="[first, last] wall position, fraction of "
                        "the straight line")


class UTrap(_Model):
    """A U-shaped dead end across the straight line, opening towards the robot."""

    kind: Literal["u_trap"]
    at: Range = Field((0.5, 0.6), description="back wall position, fraction of the straight line")
    offset: Range = Field((0.0, 0.0), description="lateral offset of the U's axis, length unit")
    inner_width: Range = Field(..., description="[low, high] inner width, length unit")
    depth: Range = Field(..., description="[low, high] arm length, length unit")
    thickness: float = Field(..., gt=0.0, description="wall thickness, length unit")


Generator = Annotated[Union[CylinderField, WallsWithDoors, UTrap], Field(discriminator="kind")]


# =========================================================================== resolved
class ResolvedObstacle(_Model):
    """A concrete obstacle: every random draw made, angles in rad."""

    id: int = Field(..., ge=0)
    source: str = Field(..., description="where it comes from: obstacles.I or populations.G[J]")
    shape: Literal["circle", "rect"]
    radius: float = Field(0.0, ge=0.0, description="length unit (circles)")
    width: float = Field(0.0, ge=0.0, description="length unit (rects)")
    height: float = Field(0.0, ge=0.0, description="length unit (rects)")
    theta: float = Field(0.0, description="rad (rects)")
    start: Point = Field(..., description="centre at t = 0, length unit")
    motion: Motion

    @property
    def moving(self) -> bool:
        return self.motion.kind != "static"

    def half_extents(self) -> tuple[float, float]:
        """Half sizes of the axis-aligned bounding box, length unit."""
        return half_extents(self.shape, self.radius, self.width, self.height, self.theta)


class ResolvedTarget(_Model):
    start: Point = Field(..., description="position at t = 0, length unit")
    motion: Motion


class ResolvedWorld(_Model):
    """A scenario made concrete for one seed (what the world simulates)."""

    scenario: "Scenario"
    seed: int
    target: ResolvedTarget
    obstacles: list[ResolvedObstacle]

    @property
    def straight_distance(self) -> float:
        """Start to the target's initial position, length unit."""
        (x0, y0), (x1, y1) = self.scenario.robot.start, self.target.start
        return math.hypot(x1 - x0, y1 - y0)

    def summary(self) -> str:
        sc = self.scenario
        n_mov = sum(o.moving for o in self.obstacles)
        tgt = "static" if self.target.motion.kind == "static" else self.target.motion.kind
        return (f"{sc.name}: {len(self.obstacles)} obstacles ({len(self.obstacles) - n_mov} static, "
                f"{n_mov} moving), start {_pt(sc.robot.start)} -> target {_pt(self.target.start)} "
                f"({tgt}), straight {self.straight_distance:.2f} {sc.units}, dt {sc.dt:g} s, "
                f"limit {sc.time_limit:g} s, seed {self.seed}")


def _pt(p: Point) -> str:
    return f"({p[0]:g}, {p[1]:g})"


# =========================================================================== scenario
class Scenario(_Model):
    """A scenario file (see docs/world.md for every field)."""

    name: str = Field(..., min_length=1)
    description: str = ""
    units: Literal["m", "cm", "mm"] = Field(
        "cm", description="the length unit of every length in the file; the world declares it "
        "on odometry and truth, sensing on its scans (shared.units)")
    seed: int = Field(0, ge=0, description="default run seed")
    layout_seed: int | None = Field(None, ge=0, description="if set, the random layout "
                                    "(populations, random speeds) uses this seed, not the run seed")
    bounds: BoundsSpec
    dt: float = Field(..., gt=0.0, description="world time step, s")
    time_limit: float = Field(..., gt=0.0, description="episode time limit, s")
    goal_tolerance: float = Field(..., gt=0.0, description="length unit")
    speed_fraction_min: float = Field(0.1, ge=0.0, le=1.0, description="random speeds: lowest, "
                                      "as a fraction of robot.max_speed")
    speed_fraction_max: float = Field(0.8, gt=0.0, le=1.0, description="random speeds: highest, "
                                      "as a fraction of robot.max_speed")
    robot: RobotSpec
    target: TargetSpec
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    populations: list[Population] = Field(default_factory=list)
    generators: list[Generator] = Field(default_factory=list, description="seeded static "
                                        "layouts (clutter, doors, dead ends), placed before "
                                        "the populations")
    people: list[PeopleSpec] = Field(default_factory=list, description="walking people, "
                                     "simulated after every static obstacle is placed")
    sensor: SensorSpec = Field(default_factory=SensorSpec)

    _source: str = PrivateAttr("scenario")

    @property
    def source(self) -> str:
        """The file it was loaded from (used in error messages)."""
        return self._source

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        issues: list[str] = []
        if self.speed_fraction_min > self.speed_fraction_max:
            issues.append("speed_fraction_min: above speed_fraction_max")
        if self.dt > self.time_limit:
            issues.append("dt: longer than time_limit")
        r = self.robot.radius
        if _point_wall_gap(self.robot.start, self.bounds) < r:
            issues.append(f"robot.start: the robot disc (radius {r:g}) at {_pt(self.robot.start)} "
                          "is not inside the bounds")
        tgt = motion_start(self.target.motion, self.target.at)
        if tgt is not None and _point_wall_gap(tgt, self.bounds) < 0:
            issues.append(f"target: starts at {_pt(tgt)}, outside the bounds")
        for i, ob in enumerate(self.obstacles):
            issues += _overlap_issues(f"obstacles.{i}", ob, motion_start(ob.motion, ob.at),
                                      self.robot, tgt)
        if issues:
            raise ValueError("\n".join(issues))
        return self

    # -- resolution --------------------------------------------------------------------
    def resolve(self, seed: int | None = None) -> ResolvedWorld:
        """Expand populations and random speeds into concrete obstacles, deterministically
        for ``seed`` (default: the scenario's seed; ``layout_seed`` overrides it for the
        layout). Raises ScenarioError (naming the file) when placement is impossible."""
        run_seed = self.seed if seed is None else int(seed)
        lay_seed = run_seed if self.layout_seed is None else self.layout_seed
        try:
            return _resolve(self, run_seed, lay_seed)
        except _PlaceError as exc:
            raise ScenarioError(f"{self._source}: {exc}") from None


class _PlaceError(ValueError):
    pass


# =========================================================================== loading
class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys (PyYAML silently keeps the last)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    seen: set = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:
            continue
        if dup:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}",
                                                    key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def _clean_loc(loc: tuple) -> str:
    """Field path without pydantic's union tags (``motion.orbit.radius`` -> ``motion.radius``)."""
    out: list[str] = []
    for i, part in enumerate(loc):
        if i > 0 and loc[i - 1] in ("motion", "layout") and part in MOTION_KINDS + LAYOUT_KINDS:
            continue
        if i > 1 and loc[i - 2] == "generators" and part in GENERATOR_KINDS:
            continue
        out.append(str(part))
    return ".".join(out)


def format_validation_error(source: str, exc: ValidationError) -> str:
    """One line per error: ``SOURCE: FIELD.PATH: message``."""
    lines = []
    for e in exc.errors():
        loc = _clean_loc(tuple(e["loc"]))
        msg = str(e["msg"])
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        elif e["type"] == "union_tag_not_found":
            msg = f"needs kind: one of {', '.join(MOTION_KINDS)}"
        for part in msg.split("\n"):
            lines.append(f"{source}: {loc}: {part}" if loc else f"{source}: {part}")
    return "\n".join(lines)


def scenario_from_dict(data: Any, source: str = "scenario") -> Scenario:
    """Validate a parsed mapping; ScenarioError naming ``source`` and the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a mapping, not {type(data).__name__}")
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc)) from None
    sc._source = source
    return sc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; ScenarioError naming the file and field."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if b"\x00" in raw:
        raise ScenarioError(f"{p}: not a text file (binary content); a scenario is YAML")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text (byte {exc.start}: {raw[exc.start]:#04x}); "
                            "a scenario is UTF-8 YAML") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = " ".join(x for x in (exc.context, exc.problem) if x)
        raise ScenarioError(f"{p}: {where}YAML error: {what}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{p}: YAML error: {exc}") from None
    return scenario_from_dict(data, str(p))


# =========================================================================== geometry
def half_extents(shape: str, radius: float, width: float, height: float,
                 theta: float) -> tuple[float, float]:
    """Half sizes (length unit) of the axis-aligned box around a circle or rotated rect."""
    if shape == "circle":
        return radius, radius
    c, s = abs(math.cos(theta)), abs(math.sin(theta))
    return 0.5 * (width * c + height * s), 0.5 * (width * s + height * c)


def _point_wall_gap(p: Point, b: BoundsSpec) -> float:
    return min(p[0] - b.xmin, b.xmax - p[0], p[1] - b.ymin, b.ymax - p[1])


class _Shape:
    """A circle or rotated rect at a position (length unit, rad)."""

    __slots__ = ("shape", "c", "r", "half", "theta")

    def __init__(self, shape: str, centre: Point, radius: float = 0.0, width: float = 0.0,
                 height: float = 0.0, theta: float = 0.0):
        self.shape = shape
        self.c = np.asarray(centre, float)
        self.r = float(radius)
        self.half = np.array([0.5 * width, 0.5 * height])
        self.theta = float(theta)

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (P,) from points (P, 2) to this shape's boundary."""
        if self.shape == "circle":
            return circle_sdf(points, self.c[None], np.array([self.r]))[:, 0]
        return box_sdf(points, self.c[None], self.half[None], np.array([self.theta]))[:, 0]

    def circumradius(self) -> float:
        return self.r if self.shape == "circle" else float(np.hypot(*self.half))

    def inradius(self) -> float:
        return self.r if self.shape == "circle" else float(self.half.min())

    def clear_of(self, p: np.ndarray, gap: float) -> bool:
        """True when every point (P, 2) is at least ``gap`` from this shape's surface."""
        d = np.hypot(p[:, 0] - self.c[0], p[:, 1] - self.c[1])
        if np.all(d - self.circumradius() >= gap):
            return True
        return bool(self.sdf(p).min() >= gap)

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.theta), math.sin(self.theta)
        u, v = np.array([c, s]) * self.half[0], np.array([-s, c]) * self.half[1]
        return self.c + np.array([u + v, u - v, -u - v, -u + v])


def shape_gap(a: _Shape, b: _Shape) -> float:
    """Surface-to-surface distance between two shapes (length unit); negative (not the
    exact depth) when they overlap. Exact when they do not."""
    if a.shape == "circle" and b.shape == "circle":
        return float(np.hypot(*(a.c - b.c)) - a.r - b.r)
    if a.shape == "circle":
        return float(b.sdf(a.c[None])[0] - a.r)
    if b.shape == "circle":
        return float(a.sdf(b.c[None])[0] - b.r)
    # two rects: separating axis test, then the nearest vertex-to-polygon distance
    sep = -math.inf
    for th in (a.theta, a.theta + math.pi / 2, b.theta, b.theta + math.pi / 2):
        ax = np.array([math.cos(th), math.sin(th)])
        pa, pb = a.corners() @ ax, b.corners() @ ax
        sep = max(sep, max(pa.min() - pb.max(), pb.min() - pa.max()))
    if sep <= 0:
        return float(sep)   # overlapping (or touching)
    return float(min(b.sdf(a.corners()).min(), a.sdf(b.corners()).min()))


class _ShapeSet:
    """Many placed shapes, for vectorised gap queries (length unit)."""

    def __init__(self) -> None:
        self.cc: list[np.ndarray] = []      # circle centres
        self.cr: list[float] = []           # circle radii
        self.bc: list[np.ndarray] = []      # rect centres
        self.bh: list[np.ndarray] = []      # rect half sizes
        self.bt: list[float] = []           # rect rotations, rad
        self.bk: list[np.ndarray] = []      # rect corners (4, 2)
        self.all_c: list[np.ndarray] = []   # every centre
        self.all_out: list[float] = []      # circumradii
        self.all_in: list[float] = []       # inradii
        self._arrays: tuple | None = None
        self._bounds: tuple | None = None

    def add(self, s: _Shape) -> None:
        self.all_c.append(s.c)
        self.all_out.append(s.circumradius())
        self.all_in.append(s.inradius())
        self._bounds = None
        if s.shape == "circle":
            self.cc.append(s.c)
            self.cr.append(s.r)
        else:
            self.bc.append(s.c)
            self.bh.append(s.half)
            self.bt.append(s.theta)
            self.bk.append(s.corners())
        self._arrays = None

    def _arr(self) -> tuple:
        if self._arrays is None:
            self._arrays = (np.asarray(self.cc, float).reshape(-1, 2), np.asarray(self.cr, float),
                            np.asarray(self.bc, float).reshape(-1, 2),
                            np.asarray(self.bh, float).reshape(-1, 2), np.asarray(self.bt, float),
                            np.asarray(self.bk, float).reshape(-1, 4, 2))
        return self._arrays

    def keeps_gap(self, s: _Shape, gap: float) -> bool:
        """True when ``s`` is at least ``gap`` from every shape of the set. Bounding and
        inscribed circles decide most cases; the exact gaps are computed otherwise."""
        if not self.all_c:
            return True
        if self._bounds is None:
            self._bounds = (np.asarray(self.all_c, float), np.asarray(self.all_out, float),
                            np.asarray(self.all_in, float))
        c, r_out, r_in = self._bounds
        d = np.hypot(c[:, 0] - s.c[0], c[:, 1] - s.c[1])
        if np.any(d - r_in - s.inradius() < gap):      # inscribed discs already too close
            return False
        if np.all(d - r_out - s.circumradius() >= gap):   # bounding discs far enough
            return True
        return self.min_gap(s) >= gap

    def min_gap(self, s: _Shape) -> float:
        """Smallest surface-to-surface gap from ``s`` to the set (+inf when empty);
        negative when overlapping. Same values as :func:`shape_gap`, vectorised."""
        cc, cr, bc, bh, bt, bk = self._arr()
        best = math.inf
        if s.shape == "circle":
            if len(cr):
                best = min(best, float((np.hypot(*(cc - s.c).T) - cr - s.r).min()))
            if len(bt):
                best = min(best, float(box_sdf(s.c[None], bc, bh, bt)[0].min() - s.r))
            return best
        if len(cr):
            best = min(best, float((s.sdf(cc) - cr).min()))
        if len(bt):
            ca = s.corners()                                              # (4, 2)
            th = np.stack([np.full(len(bt), s.theta), np.full(len(bt), s.theta + math.pi / 2),
                           bt, bt + math.pi / 2], axis=1)                 # (B, 4) axis angles
            axes = np.stack([np.cos(th), np.sin(th)], axis=-1)            # (B, 4, 2)
            pa = np.einsum("ck,bak->bac", ca, axes)                       # (B, 4 axes, 4 corners)
            pb = np.einsum("bck,bak->bac", bk, axes)
            sep = np.maximum(pa.min(-1) - pb.max(-1), pb.min(-1) - pa.max(-1)).max(-1)   # (B,)
            near = np.minimum(box_sdf(ca, bc, bh, bt).min(0),
                              s.sdf(bk.reshape(-1, 2)).reshape(-1, 4).min(1))
            best = min(best, float(np.where(sep > 0, near, sep).min()))
        return best


def _spec_shape(ob: ObstacleSpec, at: Point) -> _Shape:
    return _Shape(ob.shape, at, ob.radius or 0.0, ob.width or 0.0, ob.height or 0.0,
                  math.radians(ob.theta_deg))


def _overlap_issues(label: str, ob: ObstacleSpec, at: Point | None, robot: RobotSpec,
                    target: Point | None) -> list[str]:
    """Does obstacle ``ob`` at ``at`` overlap the robot disc at the start or the target?"""
    if at is None:
        return []
    sh = _spec_shape(ob, at)
    desc = (f"{ob.shape} r={ob.radius:g}" if ob.shape == "circle"
            else f"rect {ob.width:g}x{ob.height:g}") + f" at {_pt(at)}"
    if ob.name:
        desc = f"{ob.name!r} ({desc})"
    out = []
    for what, p in (("the robot start", robot.start), ("the target", target)):
        if p is None:
            continue
        gap = float(sh.sdf(np.asarray(p, float)[None])[0]) - robot.radius
        if gap < 0:
            out.append(f"{label}: obstacle {desc} overlaps {what} {_pt(p)} (robot radius "
                       f"{robot.radius:g}): gap {gap:.3g}")
    return out


# =========================================================================== resolving
def _draw_speed(rng: np.random.Generator, spec: Any, sc: Scenario) -> float:
    """A concrete speed (length unit/s) from a number, [low, high] or 'random'."""
    if spec == RANDOM:
        lo, hi = sc.speed_fraction_min, sc.speed_fraction_max
        return float(rng.uniform(lo, hi) * sc.robot.max_speed)
    if isinstance(spec, tuple):
        return float(rng.uniform(*spec))
    return float(spec)


def _draw_angle_deg(rng: np.random.Generator, spec: Any) -> float:
    return float(rng.uniform(0.0, 360.0)) if spec == RANDOM else float(spec)


def _resolve_motion(m: Any, rng: np.random.Generator, sc: Scenario) -> Any:
    """The same motion with every 'random' replaced by a draw."""
    if isinstance(m, ConstantVelocityMotion) and not m.resolved:
        v = _draw_speed(rng, m.speed, sc)
        h = math.radians(_draw_angle_deg(rng, RANDOM if m.heading_deg is None else m.heading_deg))
        return ConstantVelocityMotion(kind="constant_velocity", vx=v * math.cos(h), vy=v * math.sin(h))
    if isinstance(m, OrbitMotion) and not m.resolved:
        if m.omega is None:
            v = _draw_speed(rng, m.speed, sc)
            omega = (-1.0 if m.clockwise else 1.0) * v / m.radius
        else:
            omega = m.omega
        return OrbitMotion(kind="orbit", centre=m.centre, radius=m.radius, omega=omega,
                           phase_deg=_draw_angle_deg(rng, m.phase_deg))
    if isinstance(m, PatrolMotion) and not m.resolved:
        return m.model_copy(update={"speed": _draw_speed(rng, m.speed, sc)})
    return m


def _obstacle_inside(ob: ResolvedObstacle, b: BoundsSpec) -> bool:
    hx, hy = ob.half_extents()
    x, y = ob.start
    eps = 1e-9
    return (b.xmin + hx - eps <= x <= b.xmax - hx + eps and
            b.ymin + hy - eps <= y <= b.ymax - hy + eps)


def _target_path(target: ResolvedTarget, spacing: float) -> np.ndarray:
    """Points (P, 2) along the target's path, at most ``spacing`` apart (constant-velocity
    targets: the start only)."""
    m = target.motion

    def densify(pts: np.ndarray) -> np.ndarray:
        out = [pts[:1]]
        for a, b in zip(pts[:-1], pts[1:]):
            n = max(1, int(math.ceil(np.hypot(*(b - a)) / spacing)))
            out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
        return np.concatenate(out)

    if isinstance(m, PatrolMotion):
        pts = np.asarray(m.waypoints, float)
        return densify(np.vstack([pts, pts[:1]]) if m.mode == "loop" else pts)
    if isinstance(m, TrajectoryMotion):
        return densify(np.asarray(m.points, float)[:, 1:])
    if isinstance(m, OrbitMotion):
        n = max(16, int(math.ceil(2 * math.pi * m.radius / spacing)))
        a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        return np.asarray(m.centre, float) + m.radius * np.c_[np.cos(a), np.sin(a)]
    return np.asarray([target.start], float)


def _resolve(sc: Scenario, run_seed: int, seed: int) -> ResolvedWorld:
    src = sc._source
    trng = stream_rng(seed, "scenario.target")
    tmotion = _resolve_motion(sc.target.motion, trng, sc)
    target = ResolvedTarget(start=motion_start(tmotion, sc.target.at), motion=tmotion)
    obstacles: list[ResolvedObstacle] = []
    for i, spec in enumerate(sc.obstacles):
        rng = stream_rng(seed, "scenario.obstacle", i)
        motion = _resolve_motion(spec.motion, rng, sc)
        start = motion_start(motion, spec.at)
        issues = _overlap_issues(f"obstacles.{i}", spec, start, sc.robot, target.start)
        if issues:
            raise _PlaceError(issues[0])
        ob = ResolvedObstacle(id=len(obstacles), source=f"obstacles.{i}", shape=spec.shape,
                              radius=spec.radius or 0.0, width=spec.width or 0.0,
                              height=spec.height or 0.0, theta=math.radians(spec.theta_deg),
                              start=start, motion=motion)
        if motion.kind == "constant_velocity" and not _obstacle_inside(ob, sc.bounds):
            raise _PlaceError(f"obstacles.{i}: a bouncing (constant_velocity) obstacle must "
                              "start inside the bounds, its whole extent included")
        obstacles.append(ob)
    placed = _ShapeSet()
    for o in obstacles:
        placed.add(_Shape(o.shape, o.start, o.radius, o.width, o.height, o.theta))
    from .placement import place_generators, place_people

    place_generators(sc, seed, obstacles, placed, target)
    tpath = _target_path(target, max(sc.robot.radius / 4.0, 1e-3))
    for g, pop in enumerate(sc.populations):
        rng = stream_rng(seed, "scenario.population", g)
        _place_population(sc, g, pop, rng, obstacles, placed, target, tpath)
    place_people(sc, seed, obstacles, placed, target)
    return ResolvedWorld(scenario=sc, seed=run_seed, target=target, obstacles=obstacles)


def _place_population(sc: Scenario, g: int, pop: Population, rng: np.random.Generator,
                      obstacles: list[ResolvedObstacle], placed: _ShapeSet,
                      target: ResolvedTarget, tpath: np.ndarray) -> None:
    """Rejection sampling of ``pop.count`` obstacles (appended to ``obstacles``)."""
    diam = 2.0 * sc.robot.radius
    sep = 3.0 * diam if pop.separation is None else pop.separation
    clear = 2.0 * diam if pop.clearance is None else pop.clearance
    wall = sep if pop.wall_clearance is None else pop.wall_clearance
    b, reg = sc.bounds, pop.region or sc.bounds
    kinds = list(pop.shapes)
    w = np.array([pop.shapes[k] for k in kinds], float)
    cum = np.cumsum(w / w.sum())
    start = np.asarray([sc.robot.start], float)
    tgt0 = np.asarray([target.start], float)
    r = sc.robot.radius
    done, tries = 0, 0
    while done < pop.count:
        if tries >= pop.max_tries:
            raise _PlaceError(
                f"populations.{g}: placed only {done} of {pop.count} obstacles in "
                f"{pop.max_tries} tries (separation {sep:g}, clearance {clear:g}, wall_clearance "
                f"{wall:g}): lower count, sizes or separation, or enlarge region/bounds")
        tries += 1
        shape = kinds[min(int(np.searchsorted(cum, rng.random(), side="right")), len(kinds) - 1)]
        if shape == "circle":
            radius, width, height, theta = float(rng.uniform(*pop.circle_radius)), 0.0, 0.0, 0.0
        else:
            radius = 0.0
            width, height = float(rng.uniform(*pop.rect_width)), float(rng.uniform(*pop.rect_height))
            theta = math.radians(float(rng.uniform(*pop.rect_theta_deg)))
        hx, hy = half_extents(shape, radius, width, height, theta)
        lo = (max(reg.xmin, b.xmin + hx + wall), max(reg.ymin, b.ymin + hy + wall))
        hi = (min(reg.xmax, b.xmax - hx - wall), min(reg.ymax, b.ymax - hy - wall))
        if lo[0] > hi[0] or lo[1] > hi[1]:
            continue
        p0 = (float(rng.uniform(lo[0], hi[0])), float(rng.uniform(lo[1], hi[1])))
        motion = _draw_pop_motion(pop.motion, rng, sc, p0, (hx, hy), wall)
        if motion is None:
            continue
        cand = _Shape(shape, p0, radius, width, height, theta)
        if not (cand.clear_of(start, r + clear) and cand.clear_of(tgt0, r + clear)):
            continue
        if motion.kind == "static" and not cand.clear_of(tpath, r + clear):
            continue
        if not placed.keeps_gap(cand, sep):
            continue
        obstacles.append(ResolvedObstacle(
            id=len(obstacles), source=f"populations.{g}[{done}]", shape=shape, radius=radius,
            width=width, height=height, theta=theta, start=p0, motion=motion))
        placed.add(cand)
        done += 1


def _draw_pop_motion(pm: Any, rng: np.random.Generator, sc: Scenario, p0: Point,
                     half: tuple[float, float], wall: float) -> Any | None:
    """A concrete motion starting at ``p0`` whose whole path keeps the obstacle (half
    extents ``half``) ``wall`` inside the bounds; None when the draw does not fit."""
    b = sc.bounds
    lo = np.array([b.xmin + half[0] + wall, b.ymin + half[1] + wall])
    hi = np.array([b.xmax - half[0] - wall, b.ymax - half[1] - wall])
    if isinstance(pm, PopStatic):
        return StaticMotion()
    if isinstance(pm, PopConstantVelocity):
        v = _draw_speed(rng, pm.speed, sc)
        h = math.radians(_draw_angle_deg(rng, pm.heading_deg))
        return ConstantVelocityMotion(kind="constant_velocity", vx=v * math.cos(h), vy=v * math.sin(h))
    if isinstance(pm, PopOrbit):
        radius = float(rng.uniform(*pm.radius))
        phase = float(rng.uniform(0.0, 2 * math.pi))
        v = _draw_speed(rng, pm.speed, sc)
        cw = pm.direction == "cw" or (pm.direction == "random" and rng.random() < 0.5)
        centre = np.asarray(p0) - radius * np.array([math.cos(phase), math.sin(phase)])
        if np.any(centre - radius < lo) or np.any(centre + radius > hi) or radius <= 0:
            return None
        return OrbitMotion(kind="orbit", centre=(float(centre[0]), float(centre[1])),
                           radius=radius, omega=(-v if cw else v) / radius,
                           phase_deg=math.degrees(phase))
    if isinstance(pm, PopPatrol):
        v = _draw_speed(rng, pm.speed, sc)
        mode = pm.mode if pm.mode != "random" else ("loop" if rng.random() < 0.5 else "back_and_forth")
        pts = [np.asarray(p0, float)]
        for _ in range(pm.waypoints - 1):
            for _attempt in range(20):
                leg = float(rng.uniform(*pm.leg_length))
                h = float(rng.uniform(0.0, 2 * math.pi))
                q = pts[-1] + leg * np.array([math.cos(h), math.sin(h)])
                if leg > 0 and np.all(q >= lo) and np.all(q <= hi):
                    pts.append(q)
                    break
            else:
                return None
        return PatrolMotion(kind="patrol", waypoints=[(float(p[0]), float(p[1])) for p in pts],
                            speed=v, mode=mode)
    raise TypeError(type(pm).__name__)


ResolvedWorld.model_rebuild()


# =========================================================================== unit change
LENGTH_KEYS = frozenset({
    "at", "start", "radius", "width", "height", "xmin", "xmax", "ymin", "ymax",
    "goal_tolerance", "centre", "waypoints", "circle_radius", "rect_width", "rect_height",
    "separation", "clearance", "wall_clearance", "leg_length", "range_min", "range_max",
    "noise_std_abs"})
"""Scenario keys whose values (numbers, pairs, lists of points) are lengths."""
SPEED_KEYS = frozenset({"max_speed", "vx", "vy", "speed"})
"""Scenario keys whose values are speeds (length unit/s; 'random' stays)."""


def _times(v: Any, k: float) -> Any:
    """Every number in v (nested lists) multiplied by k; strings and None unchanged."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return float(v) * k
    if isinstance(v, (list, tuple)):
        return [_times(x, k) for x in v]
    return v


def _scale_tree(node: Any, k: float) -> Any:
    if isinstance(node, list):
        return [_scale_tree(x, k) for x in node]
    if not isinstance(node, dict):
        return node
    out = {}
    for key, v in node.items():
        if key == "waypoints" and not isinstance(v, (list, tuple)):     # a population's count
            out[key] = v
        elif key in LENGTH_KEYS or key in SPEED_KEYS:
            out[key] = _times(v, k)
        elif key == "points" and node.get("kind") == "trajectory":   # [[t, x, y], ...]
            out[key] = [[p[0], *_times(list(p[1:]), k)] for p in v]
        else:
            out[key] = _scale_tree(v, k)
    return out


def rescale_scenario(sc: Scenario, units: str) -> Scenario:
    """The same scenario with every length and speed expressed in ``units`` ("m", "cm",
    "mm"): e.g. the paper's cm scenarios in metres (every length x 0.01). Times, angles,
    counts, fractions and seeds are unchanged, so the same seed resolves to the same world
    (up to rounding)."""
    from .units import metres_per

    k = metres_per(sc.units) / metres_per(units)
    data = _scale_tree(sc.model_dump(exclude_none=True), k)
    data["units"] = units
    out = scenario_from_dict(data, source=f"{sc.source} (in {units})")
    return out
