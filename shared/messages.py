"""Message models of every goanav topic (pydantic v2).

Units: lengths in the scenario's length unit (the paper's scenarios use centimetres; a
real sensor: metres, REP 103), declared by ``unit`` on the scan and the odometry (see
:mod:`shared.units`), times in simulation seconds, angles in radians, velocities in length
unit per second.
Every message carries ``v`` (schema version) and ``stamp`` (simulation time of the data)
and ``seq`` (the world step it belongs to; -1 when not tied to a step).

The msgpack layout of each message is its ``model_dump()``: a map from field name to
value, nested models as maps, lists as arrays; except the float array fields declared
below with :class:`shared.packed.PackedFloats` (``Ranges``, ``Points``, ``Segments``),
which from ``shared.packed.PACK_MIN_VALUES`` values on are written as packed little-endian
bytes with their dtype and shape (either form is read). See README "Message layouts".
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .packed import PackedFloats

SCHEMA_VERSION = 1

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]

# Float arrays carried as packed bytes on the wire (shared/packed.py); lists in Python.
Ranges = Annotated[list[Annotated[float, Field(allow_inf_nan=True)]], PackedFloats(0, finite=False)]
Points = Annotated[list[list[float]], PackedFloats(2)]         # [[x, y], ...]
Segments = Annotated[list[list[float]], PackedFloats(4)]       # [[x1, y1, x2, y2], ...]


class Message(BaseModel):
    """Base of all messages: strict types, unknown keys ignored (forward compatible)."""

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=False)

    v: int = Field(SCHEMA_VERSION, description="schema version of this message")
    stamp: float = Field(..., ge=0.0, description="simulation time of the data, s")
    seq: int = Field(-1, ge=-1, description="world step index this message belongs to; -1 if none")
    run: str = Field("", description="run id of the world this message belongs to; a service "
                     "bound to one run refuses (and counts) another run's; empty = not tied to a run")


class Part(BaseModel):
    """Base of nested parts of messages."""

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=False)


LengthUnit = Literal["m", "cm", "mm"]


class Pose2D(Part):
    x: float = Field(..., description="position x in the world frame, length unit")
    y: float = Field(..., description="position y in the world frame, length unit")
    theta: float = Field(0.0, description="heading in the world frame, rad (0 = +x, counter-clockwise)")


class Bounds(Part):
    xmin: float = Field(..., description="length unit")
    xmax: float = Field(..., description="length unit")
    ymin: float = Field(..., description="length unit")
    ymax: float = Field(..., description="length unit")

    @model_validator(mode="after")
    def _ordered(self) -> "Bounds":
        if not (self.xmin < self.xmax and self.ymin < self.ymax):
            raise ValueError("bounds need xmin < xmax and ymin < ymax")
        return self


# --------------------------------------------------------------------------- clock
class Clock(Message):
    """goanav/clock: simulation time, published by the world once per step."""

    dt: float = Field(..., gt=0.0, description="world time step, s")
    mode: Literal["realtime", "lockstep"] = Field(..., description="clock mode of the world")
    seed: int | None = Field(None, description="run seed of the world: services without a "
                             "seed of their own draw from it; nil: not announced")


# --------------------------------------------------------------------------- truth
class ObstacleTruth(Part):
    id: int = Field(..., ge=0, description="obstacle id in the scenario")
    shape: Literal["circle", "rect"]
    x: float = Field(..., description="centre x, length unit")
    y: float = Field(..., description="centre y, length unit")
    theta: float = Field(0.0, description="rectangle rotation, rad (0 for circles)")
    radius: float = Field(0.0, ge=0.0, description="circle radius, length unit (0 for rectangles)")
    width: float = Field(0.0, ge=0.0, description="rectangle extent along its own x axis, length unit")
    height: float = Field(0.0, ge=0.0, description="rectangle extent along its own y axis, length unit")
    vx: float = Field(0.0, description="velocity x, length unit/s")
    vy: float = Field(0.0, description="velocity y, length unit/s")
    moving: bool = Field(False, description="true when the obstacle's motion model is not static")


class RobotTruth(Part):
    x: float = Field(..., description="length unit")
    y: float = Field(..., description="length unit")
    vx: float = Field(0.0, description="length unit/s")
    vy: float = Field(0.0, description="length unit/s")
    radius: float = Field(..., gt=0.0, description="robot disc radius, length unit")
    theta: float = Field(0.0, description="heading, world frame, rad (a laser mounted on the "
                         "robot turns with it)")


class TargetTruth(Part):
    x: float = Field(..., description="length unit")
    y: float = Field(..., description="length unit")
    vx: float = Field(0.0, description="length unit/s")
    vy: float = Field(0.0, description="length unit/s")
    tolerance: float = Field(..., gt=0.0, description="goal reached within this distance, length unit")


class WorldTruth(Message):
    """goanav/world/truth: full world state. For sensing, viewers and metrics ONLY."""

    bounds: Bounds = Field(..., description="the arena, length unit")
    robot: RobotTruth = Field(..., description="true robot state")
    target: TargetTruth = Field(..., description="true target state")
    obstacles: list[ObstacleTruth] = Field(default_factory=list, fail_fast=True, description="every obstacle")
    status: Literal["running", "success", "collision", "timeout", "blocked"] = Field(
        "running", description="episode status")
    unit: LengthUnit = Field("m", description="length unit of every length in this message")
    seed: int | None = Field(None, description="run seed of the world: services without a "
                             "seed of their own draw from it; nil: not announced")


# --------------------------------------------------------------------------- odom
class Odometry(Message):
    """goanav/<robot>/odom: the robot's own state, as its base would report it.

    The base also reports its own description (radius, maximum speed, drive type) and its
    geofence (the operating area): these are properties of the robot, not of the obstacles.
    ``theta``/``omega`` are the heading and its rate; a ``holonomic`` base takes world-frame
    (vx, vy) commands, a ``unicycle`` (differential-drive) base body-frame (v, omega).
    """

    x: float = Field(..., description="position x, world frame, length unit")
    y: float = Field(..., description="position y, world frame, length unit")
    vx: float = Field(0.0, description="velocity x, length unit/s")
    vy: float = Field(0.0, description="velocity y, length unit/s")
    radius: float = Field(..., gt=0.0, description="robot disc radius, length unit")
    max_speed: float = Field(..., gt=0.0, description="maximum speed, length unit/s")
    dt: float = Field(..., gt=0.0, description="control period the base expects, s")
    geofence: Bounds | None = Field(None, description="operating area, length unit")
    unit: LengthUnit = Field("m", description="length unit of every length in this message")
    theta: float = Field(0.0, description="heading in the world frame, rad")
    omega: float = Field(0.0, description="heading rate, rad/s")
    drive: Literal["holonomic", "unicycle"] = Field(
        "holonomic", description="base type: holonomic disc or differential drive (unicycle)")
    max_omega: float = Field(0.0, ge=0.0, description="maximum heading rate, rad/s (0: no limit, "
                             "or a holonomic base whose heading does not turn)")
    max_accel: float = Field(0.0, ge=0.0, description="maximum linear acceleration, length unit/s^2 (0: no limit)")
    forward: float = Field(0.0, description="body frame: forward speed (unicycle), length unit/s")


# --------------------------------------------------------------------------- scan
class LaserScan(Message):
    """goanav/<robot>/scan: a 2D laser scan in the layout of ROS sensor_msgs/LaserScan,
    plus the sensor pose in the world frame at ``stamp``.

    Beam i has angle ``angle_min + i * angle_increment`` in the sensor frame. ``ranges``
    may hold +inf (no return), NaN or 0 (invalid, treated as no return); values below
    ``range_min`` or above ``range_max`` are also no return. Negative ranges are refused.
    """

    frame_id: str = Field("laser", description="sensor frame name")
    angle_min: float = Field(..., description="angle of the first beam, rad")
    angle_max: float = Field(..., description="angle of the last beam, rad")
    angle_increment: float = Field(..., description="angle between beams, rad (non-zero)")
    time_increment: float = Field(0.0, ge=0.0, description="time between beams, s")
    scan_time: float = Field(0.0, ge=0.0, description="time between scans, s")
    range_min: float = Field(..., ge=0.0, description="minimum valid range, length unit")
    range_max: float = Field(..., gt=0.0, description="maximum valid range, length unit")
    ranges: Ranges = Field(
        ..., fail_fast=True, description="measured ranges, length unit; +inf = no return"
    )
    intensities: Ranges = Field(
        default_factory=list, fail_fast=True, description="beam intensities, sensor units (optional)")
    pose: Pose2D = Field(..., description="sensor pose in the world frame at stamp")
    unit: LengthUnit = Field("m", description="length unit of ranges and pose (default metres, "
                             "as ROS; the simulated sensor says its scenario's unit)")

    @model_validator(mode="after")
    def _consistent(self) -> "LaserScan":
        n = len(self.ranges)
        if n == 0:
            raise ValueError("ranges is empty")
        if self.angle_increment == 0.0:
            raise ValueError("angle_increment is zero")
        if self.range_min >= self.range_max:
            raise ValueError("range_min must be below range_max")
        expected = (self.angle_max - self.angle_min) / self.angle_increment + 1.0
        # ROS drivers differ by one beam in how they state angle_max: allow +-1.
        if not math.isfinite(expected) or abs(expected - n) > 1.01:
            raise ValueError(
                f"ranges has {n} values but the angles give {expected:.1f} beams"
            )
        if any(r < 0.0 for r in self.ranges):
            raise ValueError("negative range")
        if self.intensities and len(self.intensities) != n:
            raise ValueError("intensities and ranges differ in length")
        return self


# --------------------------------------------------------------------------- target
class Target(Message):
    """goanav/<robot>/target: where the robot should go (may move)."""

    x: float = Field(..., description="length unit")
    y: float = Field(..., description="length unit")
    vx: float = Field(0.0, description="length unit/s")
    vy: float = Field(0.0, description="length unit/s")
    tolerance: float = Field(..., gt=0.0, description="goal reached within this distance, length unit")


# --------------------------------------------------------------------------- obstacles
class TrackedObstacle(Part):
    id: int = Field(..., ge=0, description="track id, stable over the track's life")
    x: float = Field(..., description="estimated centre x, world frame, length unit")
    y: float = Field(..., description="estimated centre y, world frame, length unit")
    vx: float = Field(0.0, description="estimated velocity x, length unit/s")
    vy: float = Field(0.0, description="estimated velocity y, length unit/s")
    pos_cov: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0, 0.0], min_length=4, max_length=4,
        description="2x2 position covariance, row major, length unit^2",
    )
    vel_cov: list[float] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0, 0.0], min_length=4, max_length=4,
        description="2x2 velocity covariance, row major, (length unit/s)^2",
    )
    shape: Literal["circle", "box"] = Field("circle", description="fitted extent")
    radius: float = Field(0.0, ge=0.0, description="circle radius (or box circumradius), length unit")
    length: float = Field(0.0, ge=0.0, description="box extent along theta, length unit")
    width: float = Field(0.0, ge=0.0, description="box extent across theta, length unit")
    theta: float = Field(0.0, description="box orientation, rad")
    motion: Literal["static", "moving"] = "static"
    approaching: bool = Field(False, description="true when closing in on the robot")
    age: int = Field(0, ge=0, description="scans since the track was born")
    hits: int = Field(0, ge=0, description="scans in which it was detected")
    confirmed: bool = True       # (a covariance's 4 values: checked by the schema itself)


class ObstacleList(Message):
    """goanav/<robot>/obstacles: tracked obstacles, once per scan.

    ``obstacles`` are the tracks (fitted shapes; the movers' velocities). ``static_points``
    is the static part of the same scan as the laser saw it: world-frame [x, y] returns
    that belong to no moving track, each known to ``static_sigma`` (1-sigma, length unit),
    so a planner can keep clearance from the true outline of static structure rather than
    from fitted shapes. ``static_segments`` optionally joins neighbouring static returns
    ([x1, y1, x2, y2]: the surface between them was seen).
    """

    classifier: str = Field("kalman", description="which classifier set `motion`: kalman or rings")
    sensor_pose: Pose2D | None = Field(None, description="sensor pose of the scan these come from")
    range_max: float = Field(0.0, ge=0.0, description="sensing range of that scan, length unit")
    fov: list[float] = Field(default_factory=list, max_length=2, description="[angle_min, "
                             "angle_max] of that scan, rad, sensor frame; empty: unknown "
                             "(taken as all round)")
    obstacles: list[TrackedObstacle] = Field(default_factory=list, fail_fast=True,
                                             description="tracked obstacles")
    unit: LengthUnit = Field("m", description="length unit of every length in this message")
    static_points: Points = Field(
        default_factory=list, fail_fast=True,
        description="static returns of the scan, [[x, y], ...], world frame, length unit")
    static_sigma: float = Field(0.0, ge=0.0, description="1-sigma position uncertainty of a static point, length unit")
    static_segments: Segments = Field(
        default_factory=list, fail_fast=True,
        description="seen static surface between neighbouring returns, [[x1, y1, x2, y2], ...], length unit")


class RingSensorState(Message):
    """goanav/<robot>/rings: the paper's four-ring sensor model, for viewing."""

    radii: list[float] = Field(..., description="R1 < R2 < R3 < R4, length unit")
    matrix: list[list[int]] = Field(..., description="4 rings x 4 quadrants, 0/1 occupancy")
    counts: list[list[int]] = Field(..., description="4 rings x 4 quadrants, intersection counts")
    verdicts: list[str] = Field(default_factory=list, description="per detected obstacle: static/approaching/receding")


# --------------------------------------------------------------------------- cmd
class VelocityCommand(Message):
    """goanav/<robot>/cmd: velocity command for step ``seq``.

    ``frame="world"``: holonomic world-frame (vx, vy), and ``omega`` the heading's turn
    rate (0: the heading is kept). ``frame="body"``: a differential drive's forward speed
    ``forward`` and turn rate ``omega`` (vx, vy ignored).
    """

    vx: float = Field(0.0, description="commanded velocity x, world frame, length unit/s")
    vy: float = Field(0.0, description="commanded velocity y, world frame, length unit/s")
    frame: Literal["world", "body"] = Field("world", description="which fields command the base")
    forward: float = Field(0.0, description="body frame: forward speed, length unit/s")
    omega: float = Field(0.0, description="turn rate, rad/s (counter-clockwise); world frame: "
                         "a holonomic base turns its heading at this rate (its translation is vx, vy)")
    planner: str = Field("", description="logical name of the planner that made it")
    status: Literal["straight", "optimised", "blocked", "stale", "arrived", "idle"] = "straight"
    plan_ms: float = Field(0.0, ge=0.0, description="wall time the planner took for this command, ms")


# --------------------------------------------------------------------------- events
EventKind = Literal[
    "episode_start", "success", "collision", "timeout", "blocked", "stale_inputs", "info", "error",
    "guard",
]


class Event(Message):
    """goanav/<robot>/events: episode outcomes and notable happenings."""

    kind: EventKind
    source: str = Field("", description="service that raised it")
    detail: str = ""
    data: dict[str, Any] = Field(default_factory=dict, description="free-form, JSON-like")

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=True)


# --------------------------------------------------------------------------- plan debug
class PlanDebug(Message):
    """goanav/<robot>/plan_debug: the swarm and the chosen point, for viewing."""

    planner: str
    mode: str = Field(..., description="straight / optimised / blocked / stale")
    swarm: list[list[float]] = Field(default_factory=list, fail_fast=True, description="candidate points [[x, y], ...]")
    fitness: list[float] = Field(default_factory=list, fail_fast=True, description="objective per candidate (inf = infeasible)")
    chosen: list[float] = Field(default_factory=list, description="[x, y] of the chosen next position")
    best_fitness: float | None = None
    plan_ms: float = Field(0.0, ge=0.0, description="wall time of this planning cycle, ms")

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=True)


# --------------------------------------------------------------------------- health
# Not a topic: the reply of a service's health queryable (goanav/<robot>/health/<service>,
# see shared.topics.HEALTH). Wall-clock figures, not simulation time.
class TopicHealth(Part):
    """Counters of one key expression a service subscribes to or publishes on."""

    received: int = Field(0, ge=0, description="messages in: payloads received on this key expression, count")
    handled: int = Field(0, ge=0, description="messages decoded and handled without error, count")
    published: int = Field(0, ge=0, description="messages out: payloads published on this key expression, count")
    stale_dropped: int = Field(0, ge=0, description="pending messages dropped for newer ones (subscription depth), count")
    malformed: dict[str, int] = Field(default_factory=dict, description="payloads refused by the decoder, count by reason (msgpack, not_a_map, version, validation, too_large; ROS 2 CDR: cdr, invalid, no_transform)")
    rejected: dict[str, int] = Field(default_factory=dict, description="decoded messages the handler refused (shared.bus.Rejected), count by reason (e.g. seq_not_newer)")
    handler_errors: int = Field(0, ge=0, description="handler exceptions, count")


class Health(BaseModel):
    """Reply to a health query: who the service is and its Bus counters (wall clock)."""

    model_config = ConfigDict(strict=True, extra="ignore", allow_inf_nan=False)

    v: int = Field(SCHEMA_VERSION, description="schema version of this message")
    service: str = Field(..., description="service name (the last chunk of its health and alive keys)")
    robot: str = Field(..., description="robot id of the service's keys")
    pid: int = Field(..., ge=0, description="operating-system process id")
    host: str = Field(..., description="host name the service runs on")
    uptime_s: float = Field(..., ge=0.0, description="wall time since the service's bus was opened, s")
    wall_time_s: float = Field(..., ge=0.0, description="wall clock (Unix time) when this reply was made, s")
    loop_age_s: float | None = Field(None, ge=0.0, description="wall time since the service loop (run_node) last turned, s; nil before it starts")
    messages_in: int = Field(0, ge=0, description="payloads received, all key expressions, count")
    messages_out: int = Field(0, ge=0, description="payloads published, all key expressions, count")
    stale_dropped: int = Field(0, ge=0, description="pending messages dropped for newer ones, all key expressions, count")
    malformed: dict[str, int] = Field(default_factory=dict, description="payloads refused by the decoder, all key expressions, count by reason")
    rejected: dict[str, int] = Field(default_factory=dict, description="decoded messages refused by handlers, all key expressions, count by reason")
    handler_errors: int = Field(0, ge=0, description="handler exceptions, count")
    tick_errors: int = Field(0, ge=0, description="exceptions raised by the node's tick, count")
    last_error: str = Field("", description="the last error seen (decoder, handler or tick), empty if none")
    topics: dict[str, TopicHealth] = Field(default_factory=dict, description="counters per key expression")
    extra: dict[str, Any] = Field(default_factory=dict, description="service-specific figures, JSON-like (from the node's health_extra())")
