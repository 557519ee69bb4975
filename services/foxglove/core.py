"""goanav messages -> Foxglove well-known schemas (pure: no I/O, no clock).

:class:`ViewCore` takes the system's messages one by one and returns what to show, as
``(channel, message)`` pairs: a ``foxglove.messages`` object (protobuf schemas that the
3D panel understands with no set-up) or a ``dict`` for the JSON plot channel. Lengths
are converted to metres with each message's declared ``unit`` (Foxglove is metres,
REP 103); angles stay radians; timestamps are simulation time.

Channels (Foxglove topic names, not Zenoh keys):

* ``/world``  SceneUpdate: the arena outline and the true obstacles, faint (truth: a viewer)
* ``/robot``  SceneUpdate: the robot disc with its heading, its path, the target
* ``/tracks`` SceneUpdate: tracked obstacles coloured static/moving, velocity arrows,
  2-sigma position covariance ellipses
* ``/plan``   SceneUpdate: the planner's swarm (plan_debug) and the chosen next position
* ``/scan``   LaserScan in the sensor frame (``scan.frame_id``)
* ``/tf``     FrameTransforms world -> robot (odometry) and robot -> laser (scan pose)
* ``/plots``  JSON: speed, clearance, plan time, distance to the target, track counts
"""
from __future__ import annotations

import json
import math
from typing import Any, Iterable, Union

import foxglove.messages as fm

from shared import messages as m
from shared.units import metres_per

WORLD_FRAME = "world"
ROBOT_FRAME = "robot"

CH_WORLD, CH_ROBOT, CH_TRACKS, CH_PLAN = "/world", "/robot", "/tracks", "/plan"
CH_SCAN, CH_TF, CH_PLOTS = "/scan", "/tf", "/plots"
CHANNELS = (CH_WORLD, CH_ROBOT, CH_TRACKS, CH_PLAN, CH_SCAN, CH_TF, CH_PLOTS)

PLOTS_SCHEMA: dict[str, Any] = {
    "title": "goanav.Plots", "type": "object",
    "properties": {
        "t": {"type": "number", "description": "simulation time, s"},
        "seq": {"type": "integer", "description": "world step"},
        "speed": {"type": "number", "description": "robot speed from odometry, m/s"},
        "clearance": {"type": ["number", "null"], "description": "true distance from the robot's edge to the nearest obstacle, m"},
        "plan_ms": {"type": ["number", "null"], "description": "wall time of the last planning cycle, ms"},
        "distance_to_target": {"type": ["number", "null"], "description": "robot centre to target, m"},
        "tracks": {"type": "integer", "description": "tracked obstacles, count"},
        "moving_tracks": {"type": "integer", "description": "tracked obstacles classified moving, count"},
    },
}

Out = tuple[str, Union[Any, dict]]

# colours (r, g, b, a)
ARENA = (0.1, 0.1, 0.1, 1.0)
TRUTH_STATIC = (0.4, 0.4, 0.4, 0.25)
TRUTH_MOVING = (1.0, 0.55, 0.0, 0.25)
TRACK_STATIC = (0.2, 0.45, 0.9, 0.8)
TRACK_MOVING = (0.95, 0.3, 0.1, 0.9)
ROBOT = (0.1, 0.35, 0.95, 1.0)
PATH = (0.1, 0.35, 0.95, 0.8)
TARGET = (0.1, 0.7, 0.2, 1.0)
SWARM = (0.6, 0.2, 0.8, 0.7)
INFEASIBLE = (0.6, 0.6, 0.6, 0.4)
CHOSEN = (0.9, 0.1, 0.6, 1.0)

LINE_RADII = 0.1        # line thickness, robot radii
DEFAULT_RADIUS_M = 0.2  # robot radius assumed before any odometry or truth, m (display only)
SIGMAS = 2.0            # covariance ellipses at 2 sigma
ELLIPSE_POINTS = 24
PATH_STEP_RADII = 0.25  # a path point is kept when the robot moved this many radii since the last


# ------------------------------------------------------------------ small builders
def timestamp(t: float) -> fm.Timestamp:
    """Simulation time (s) as a Foxglove timestamp."""
    sec = math.floor(max(0.0, t))
    return fm.Timestamp(int(sec), int(round((t - sec) * 1e9)) % 1_000_000_000)


def colour(c: tuple[float, float, float, float]) -> fm.Color:
    return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])


def yaw(theta: float) -> fm.Quaternion:
    """A rotation of ``theta`` rad about +z."""
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0))


def pose(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> fm.Pose:
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=yaw(theta))


def line(points: Iterable[tuple[float, float]], c, thickness: float, loop: bool = False,
         z: float = 0.0) -> fm.LinePrimitive:
    kind = fm.LinePrimitiveLineType.LineLoop if loop else fm.LinePrimitiveLineType.LineStrip
    return fm.LinePrimitive(type=kind, pose=pose(0.0, 0.0), thickness=thickness,
                            points=[fm.Point3(x=x, y=y, z=z) for x, y in points], color=colour(c))


def disc(x: float, y: float, r: float, c, height: float, theta: float = 0.0) -> fm.CylinderPrimitive:
    """An upright cylinder of radius ``r`` (m) standing on z = 0."""
    return fm.CylinderPrimitive(pose=pose(x, y, theta, height / 2.0),
                                size=fm.Vector3(x=2 * r, y=2 * r, z=height),
                                bottom_scale=1.0, top_scale=1.0, color=colour(c))


def box(x: float, y: float, length: float, width: float, theta: float, c, height: float) -> fm.CubePrimitive:
    return fm.CubePrimitive(pose=pose(x, y, theta, height / 2.0),
                            size=fm.Vector3(x=length, y=width, z=height), color=colour(c))


def arrow(x: float, y: float, vx: float, vy: float, c, scale_m: float) -> fm.ArrowPrimitive:
    """An arrow from (x, y) along (vx, vy), as long as one second of that motion (m)."""
    speed = math.hypot(vx, vy)
    head = min(speed, 2.0 * scale_m)
    return fm.ArrowPrimitive(pose=pose(x, y, math.atan2(vy, vx), scale_m),
                             shaft_length=max(speed - head, 0.0), shaft_diameter=scale_m / 2.0,
                             head_length=head, head_diameter=scale_m * 1.5, color=colour(c))


def sphere(x: float, y: float, d: float, c, z: float = 0.0) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=pose(x, y, 0.0, z), size=fm.Vector3(x=d, y=d, z=d), color=colour(c))


def entity(eid: str, t: float, **prims: Any) -> fm.SceneEntity:
    return fm.SceneEntity(timestamp=timestamp(t), frame_id=WORLD_FRAME, id=eid, **prims)


def scene(t: float, entities: list[fm.SceneEntity], replace: bool = False) -> fm.SceneUpdate:
    """A SceneUpdate; ``replace``: delete every entity of the channel first."""
    dels = [fm.SceneEntityDeletion(timestamp=timestamp(t), type=fm.SceneEntityDeletionType.All)] if replace else []
    return fm.SceneUpdate(deletions=dels, entities=entities)


def ellipse(x: float, y: float, cov: list[float], sigmas: float = SIGMAS,
            n: int = ELLIPSE_POINTS) -> list[tuple[float, float]]:
    """Points of the ``sigmas``-sigma ellipse of a 2x2 row-major covariance around (x, y)."""
    a, b, d = cov[0], 0.5 * (cov[1] + cov[2]), cov[3]
    half_tr, det = 0.5 * (a + d), a * d - b * b
    disc_ = math.sqrt(max(half_tr * half_tr - det, 0.0))
    l1, l2 = max(half_tr + disc_, 0.0), max(half_tr - disc_, 0.0)
    phi = 0.5 * math.atan2(2.0 * b, a - d)
    r1, r2 = sigmas * math.sqrt(l1), sigmas * math.sqrt(l2)
    c, s = math.cos(phi), math.sin(phi)
    out = []
    for i in range(n):
        u = 2.0 * math.pi * i / n
        ex, ey = r1 * math.cos(u), r2 * math.sin(u)
        out.append((x + c * ex - s * ey, y + s * ex + c * ey))
    return out


def surface_distance(px: float, py: float, o: m.ObstacleTruth) -> float:
    """Distance from (px, py) to the surface of a true obstacle (0 inside), length unit."""
    if o.shape == "circle":
        return max(math.hypot(px - o.x, py - o.y) - o.radius, 0.0)
    c, s = math.cos(o.theta), math.sin(o.theta)
    lx, ly = c * (px - o.x) + s * (py - o.y), -s * (px - o.x) + c * (py - o.y)
    return math.hypot(max(abs(lx) - o.width / 2.0, 0.0), max(abs(ly) - o.height / 2.0, 0.0))


def clearance(truth: m.WorldTruth) -> float | None:
    """True distance from the robot's edge to the nearest obstacle, length unit (None: none)."""
    r = truth.robot
    if not truth.obstacles:
        return None
    return min(surface_distance(r.x, r.y, o) for o in truth.obstacles) - r.radius


# ------------------------------------------------------------------ the view
class ViewCore:
    """Latest state of the run and its conversion to Foxglove messages."""

    def __init__(self, full_every: int = 10) -> None:
        # truths between two full /world updates, odometries between two /robot paths
        self.full_every = max(1, int(full_every))
        self._since_full = 0
        self._odoms = 0
        self.truth: m.WorldTruth | None = None
        self.odom: m.Odometry | None = None
        self.cmd: m.VelocityCommand | None = None
        self.obstacles: m.ObstacleList | None = None
        self.path: list[tuple[float, float]] = []   # m

    @property
    def radius_m(self) -> float:
        """The robot's radius in metres (odometry, else truth): the scale of the drawing."""
        if self.odom is not None:
            return self.odom.radius * metres_per(self.odom.unit)
        if self.truth is not None:
            return self.truth.robot.radius * metres_per(self.truth.unit)
        return DEFAULT_RADIUS_M

    @property
    def thin(self) -> float:
        """Line thickness, m."""
        return LINE_RADII * self.radius_m

    # -- per message ------------------------------------------------------------
    def on_truth(self, msg: m.WorldTruth) -> list[Out]:
        """The arena, obstacles and target. Every ``full_every``-th truth (and whenever the
        arena or the set of obstacles changes) is a full update, so that a client joining
        late or a reader seeking in a recording sees everything; in between only what
        moved is sent (entities keep their ids)."""
        prev, self.truth = self.truth, msg
        full = (prev is None or self._since_full + 1 >= self.full_every or prev.bounds != msg.bounds
                or prev.unit != msg.unit or [o.id for o in prev.obstacles] != [o.id for o in msg.obstacles])
        self._since_full = 0 if full else self._since_full + 1
        k = metres_per(msg.unit)
        b = msg.bounds
        ents = []
        if full:
            ents.append(entity("arena", msg.stamp, lines=[line(
                [(b.xmin * k, b.ymin * k), (b.xmax * k, b.ymin * k), (b.xmax * k, b.ymax * k),
                 (b.xmin * k, b.ymax * k)], ARENA, 2 * self.thin, loop=True)]))
        height = msg.robot.radius * k
        before = {} if full else {o.id: o for o in prev.obstacles}
        for o in msg.obstacles:
            if before.get(o.id) == o:
                continue
            c = TRUTH_MOVING if o.moving else TRUTH_STATIC
            if o.shape == "circle":
                prim = {"cylinders": [disc(o.x * k, o.y * k, o.radius * k, c, height)]}
            else:
                prim = {"cubes": [box(o.x * k, o.y * k, o.width * k, o.height * k, o.theta, c, height)]}
            ents.append(entity(f"obstacle/{o.id}", msg.stamp, **prim))
        g = msg.target
        if full or prev.target != g:
            tol = (g.tolerance * k) ** 2
            ents.append(entity("target", msg.stamp,
                               spheres=[sphere(g.x * k, g.y * k, height, TARGET, height / 2)],
                               lines=[line(ellipse(g.x * k, g.y * k, [tol, 0, 0, tol], 1.0), TARGET, self.thin, loop=True)]))
        return [(CH_WORLD, scene(msg.stamp, ents, replace=full))]

    def on_odom(self, msg: m.Odometry) -> list[Out]:
        self.odom = msg
        k = metres_per(msg.unit)
        x, y, r = msg.x * k, msg.y * k, msg.radius * k
        step = PATH_STEP_RADII * r
        if not self.path or math.hypot(x - self.path[-1][0], y - self.path[-1][1]) >= step:
            self.path.append((x, y))
        heading = msg.theta if msg.drive == "unicycle" or (msg.vx == 0 and msg.vy == 0) \
            else math.atan2(msg.vy, msg.vx)
        robot = entity("robot", msg.stamp, cylinders=[disc(x, y, r, ROBOT, r / 2)],
                       arrows=[arrow(x, y, r * math.cos(heading) * 1.5, r * math.sin(heading) * 1.5,
                                     (1, 1, 1, 1), r / 4)])
        ents = [robot]
        self._odoms += 1
        if self._odoms % self.full_every == 1 or self.full_every == 1:   # the path: now and then
            ents.append(entity("path", msg.stamp, lines=[line(self.path + [(x, y)], PATH, self.thin)]))
        tf = fm.FrameTransform(timestamp=timestamp(msg.stamp), parent_frame_id=WORLD_FRAME,
                               child_frame_id=ROBOT_FRAME, translation=fm.Vector3(x=x, y=y, z=0.0),
                               rotation=yaw(msg.theta))
        return [(CH_ROBOT, scene(msg.stamp, ents)),
                (CH_TF, fm.FrameTransforms(transforms=[tf])),
                (CH_PLOTS, self.plots(msg))]

    def on_scan(self, msg: m.LaserScan) -> list[Out]:
        """The scan in its own frame, and robot -> laser from the sensor pose and the
        newest odometry (identity placement under world when there is none yet)."""
        k = metres_per(msg.unit)
        rmin, rmax = msg.range_min, msg.range_max
        ranges = [r * k if math.isfinite(r) and r > 0 and rmin <= r <= rmax else math.nan
                  for r in msg.ranges]
        n = len(msg.ranges)
        scan = fm.LaserScan(timestamp=timestamp(msg.stamp), frame_id=msg.frame_id, pose=pose(0.0, 0.0),
                            start_angle=msg.angle_min,
                            end_angle=msg.angle_min + (n - 1) * msg.angle_increment,
                            ranges=ranges, intensities=list(msg.intensities))
        sx, sy, st = msg.pose.x * k, msg.pose.y * k, msg.pose.theta
        parent, (px, py, pt) = WORLD_FRAME, (sx, sy, st)
        if self.odom is not None:
            ko = metres_per(self.odom.unit)
            ox, oy, ot = self.odom.x * ko, self.odom.y * ko, self.odom.theta
            c, s = math.cos(ot), math.sin(ot)
            parent = ROBOT_FRAME
            px, py, pt = c * (sx - ox) + s * (sy - oy), -s * (sx - ox) + c * (sy - oy), st - ot
        tf = fm.FrameTransform(timestamp=timestamp(msg.stamp), parent_frame_id=parent,
                               child_frame_id=msg.frame_id, translation=fm.Vector3(x=px, y=py, z=0.0),
                               rotation=yaw(pt))
        return [(CH_TF, fm.FrameTransforms(transforms=[tf])), (CH_SCAN, scan)]

    def on_obstacles(self, msg: m.ObstacleList) -> list[Out]:
        self.obstacles = msg
        k = metres_per(msg.unit)
        height, thin = self.radius_m * 0.8, self.thin
        ents = []
        for o in msg.obstacles:
            c = TRACK_MOVING if o.motion == "moving" else TRACK_STATIC
            x, y = o.x * k, o.y * k
            prim: dict[str, list] = {}
            if o.shape == "box" and o.length > 0 and o.width > 0:
                prim["cubes"] = [box(x, y, o.length * k, o.width * k, o.theta, c, height)]
            else:
                prim["cylinders"] = [disc(x, y, max(o.radius * k, thin), c, height)]
            prim["lines"] = [line(ellipse(x, y, [v * k * k for v in o.pos_cov]), c, thin, loop=True, z=height)]
            if o.motion == "moving" and (o.vx or o.vy):
                prim["arrows"] = [arrow(x, y, o.vx * k, o.vy * k, c, max(height / 4, thin))]
            ents.append(entity(f"track/{o.id}", msg.stamp, **prim))
        if msg.static_points:
            d = max(msg.static_sigma * k * 2, thin)
            ents.append(entity("static_points", msg.stamp, spheres=[
                sphere(p[0] * k, p[1] * k, d, TRACK_STATIC) for p in msg.static_points if len(p) >= 2]))
        return [(CH_TRACKS, scene(msg.stamp, ents, replace=True))]

    def on_plan_debug(self, msg: m.PlanDebug) -> list[Out]:
        """The swarm and the chosen point; PlanDebug has no unit: the odometry's is used."""
        k = metres_per(self.odom.unit) if self.odom is not None else 1.0
        r = self.radius_m
        spheres = []
        for i, p in enumerate(msg.swarm):
            if len(p) < 2:
                continue
            f = msg.fitness[i] if i < len(msg.fitness) else 0.0
            spheres.append(sphere(p[0] * k, p[1] * k, r / 3, SWARM if math.isfinite(f) else INFEASIBLE, r))
        ents = [entity("swarm", msg.stamp, spheres=spheres)]
        if len(msg.chosen) >= 2:
            ents.append(entity("chosen", msg.stamp,
                               spheres=[sphere(msg.chosen[0] * k, msg.chosen[1] * k, r / 1.5, CHOSEN, r)]))
        return [(CH_PLAN, scene(msg.stamp, ents, replace=True))]

    def on_cmd(self, msg: m.VelocityCommand) -> list[Out]:
        self.cmd = msg
        return []

    # -- plots ------------------------------------------------------------------
    def plots(self, odom: m.Odometry) -> dict[str, Any]:
        k = metres_per(odom.unit)
        speed = math.hypot(odom.vx, odom.vy) * k
        out: dict[str, Any] = {"t": odom.stamp, "seq": odom.seq, "speed": speed, "clearance": None,
                               "plan_ms": self.cmd.plan_ms if self.cmd is not None else None,
                               "distance_to_target": None, "tracks": 0, "moving_tracks": 0}
        if self.truth is not None:
            kt = metres_per(self.truth.unit)
            cl = clearance(self.truth)
            out["clearance"] = None if cl is None else cl * kt
            g = self.truth.target
            out["distance_to_target"] = math.hypot(g.x * kt - odom.x * k, g.y * kt - odom.y * k)
        if self.obstacles is not None:
            out["tracks"] = len(self.obstacles.obstacles)
            out["moving_tracks"] = sum(o.motion == "moving" for o in self.obstacles.obstacles)
        return out


def encode(msg: Any) -> bytes:
    """A Foxglove message (protobuf) or a plot dict (JSON) as bytes."""
    if isinstance(msg, dict):
        return json.dumps(msg, allow_nan=False).encode()
    return msg.encode()


def schema_of(msg: Any) -> tuple[str, str, str, bytes]:
    """(message encoding, schema name, schema encoding, schema data) of a ViewCore output
    (or of its type)."""
    kind = msg if isinstance(msg, type) else type(msg)
    if kind is dict:
        return "json", PLOTS_SCHEMA["title"], "jsonschema", json.dumps(PLOTS_SCHEMA).encode()
    s = kind.get_schema()
    return "protobuf", s.name, s.encoding, bytes(s.data)


CHANNEL_TYPES: dict[str, type] = {
    CH_WORLD: fm.SceneUpdate, CH_ROBOT: fm.SceneUpdate, CH_TRACKS: fm.SceneUpdate,
    CH_PLAN: fm.SceneUpdate, CH_SCAN: fm.LaserScan, CH_TF: fm.FrameTransforms, CH_PLOTS: dict}
"""What each channel carries (a client sees every channel advertised from the start)."""


HANDLERS = {"truth": ViewCore.on_truth, "odom": ViewCore.on_odom, "scan": ViewCore.on_scan,
            "obstacles": ViewCore.on_obstacles, "plan_debug": ViewCore.on_plan_debug,
            "cmd": ViewCore.on_cmd}
"""Registry topic name -> the ViewCore method that converts it."""
