"""ROS 2 bridge core: CDR <-> goanav messages and the laser's pose. Pure: no I/O, no clock.

In (CDR, as a ROS 2 robot publishes it; metres and radians, REP 103 / REP 105):

* ``nav_msgs/msg/Odometry``: pose of ``child_frame_id`` (the base) in ``header.frame_id``
  (the odometry frame, which is goanav's world frame); twist in the base frame
  (linear.x forward, angular.z turn rate) -> goanav :class:`~shared.messages.Odometry`.
* ``tf2_msgs/msg/TFMessage`` on /tf and /tf_static -> a 2D transform tree
  (:class:`TfTree`), planar part only (x, y, yaw).
* ``sensor_msgs/msg/LaserScan`` -> goanav :class:`~shared.messages.LaserScan` with the
  sensor pose in the world frame = odometry pose at the scan's stamp (x) the laser's
  mounting transform (base frame -> ``header.frame_id``, from tf, else the
  ``laser_offset`` fallback), unit m. The odometry pose at the stamp is interpolated
  between the two readings around it. A scan newer than the newest odometry waits for
  the next odometry reading (as a tf2 message filter would; :meth:`BridgeCore.ready_scan`),
  then is placed by interpolation, or by extrapolation along the newest twist (for at
  most ``max_extrapolation_s``) when the odometry is still older. Scans and odometry
  arrive independently, and a pose off by one reading of a turning base would rotate the
  whole scan (static obstacles would seem to move).
* ``geometry_msgs/msg/PoseStamped`` (a goal, e.g. RViz's /goal_pose) -> goanav Target,
  expressed in the odometry frame through tf when it is given in another frame.

Out: a goanav :class:`~shared.messages.VelocityCommand` -> ``geometry_msgs/msg/Twist``
in the base frame (a world-frame command is followed by pure pursuit, as the world's
unicycle would follow it).

Payloads that rosbags cannot deserialise, or whose content breaks goanav's message
contract, raise :class:`CdrError` (the shell drops and counts them).
"""
from __future__ import annotations

import collections
import functools
import math
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from services.world.drive import arc_poses, pursue
from shared import messages as m
from shared.ros_keys import LASER_SCAN, ODOMETRY, POSE_STAMPED, TF_MESSAGE, TWIST


class CdrError(ValueError):
    """A payload that is not a valid CDR message of the expected type (``reason``)."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' ROS 2 types (Jazzy; these messages are the same in Humble)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def decode(msgtype: str, payload: bytes) -> Any:
    """The rosbags message of ``msgtype`` in ``payload`` (CDR with its 4-byte header)."""
    if len(payload) < 4 or payload[0] != 0 or payload[1] not in (0, 1):
        raise CdrError("cdr", f"{msgtype}: no CDR encapsulation header")
    try:
        return typestore().deserialize_cdr(bytes(payload), msgtype)
    except Exception as exc:   # rosbags raises SerdeError, struct.error, UnicodeDecodeError...
        raise CdrError("cdr", f"{msgtype}: {type(exc).__name__}: {exc}") from None


def encode(msg: Any, msgtype: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, msgtype))


# ----------------------------------------------------------------------------- 2D poses
def yaw_of(q: Any) -> float:
    """Yaw (rad) of a quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def compose(a: m.Pose2D, b: m.Pose2D) -> m.Pose2D:
    """a (x) b: pose b given in frame a, expressed in a's parent frame."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return m.Pose2D(x=a.x + c * b.x - s * b.y, y=a.y + s * b.x + c * b.y,
                    theta=math.remainder(a.theta + b.theta, 2.0 * math.pi))


def invert(a: m.Pose2D) -> m.Pose2D:
    c, s = math.cos(a.theta), math.sin(a.theta)
    return m.Pose2D(x=-(c * a.x + s * a.y), y=s * a.x - c * a.y, theta=-a.theta)


IDENTITY = m.Pose2D(x=0.0, y=0.0, theta=0.0)


@dataclass
class TfTree:
    """Planar transforms child -> (parent, pose of the child in the parent). Frame names
    are compared without a leading "/"."""

    edges: dict[str, tuple[str, m.Pose2D]] = field(default_factory=dict)

    def update(self, msg: Any) -> int:
        """Add the transforms of a TFMessage; returns how many."""
        n = 0
        for t in msg.transforms:
            tr = t.transform
            pose = m.Pose2D(x=float(tr.translation.x), y=float(tr.translation.y),
                            theta=yaw_of(tr.rotation))
            if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.theta)):
                raise CdrError("invalid", f"non-finite transform {t.child_frame_id}")
            self.edges[_frame(t.child_frame_id)] = (_frame(t.header.frame_id), pose)
            n += 1
        return n

    def _chain(self, frame: str) -> list[str]:
        out = [frame]
        while out[-1] in self.edges and len(out) < 64:
            out.append(self.edges[out[-1]][0])
        return out

    def _to_root(self, frame: str, root: str) -> m.Pose2D:
        pose = IDENTITY
        while frame != root:
            parent, p = self.edges[frame]
            pose = compose(p, pose)
            frame = parent
        return pose

    def lookup(self, target: str, source: str) -> m.Pose2D | None:
        """Pose of frame ``source`` in frame ``target`` (None: not connected)."""
        target, source = _frame(target), _frame(source)
        if target == source:
            return IDENTITY
        up_t, up_s = self._chain(target), self._chain(source)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            return None
        return compose(invert(self._to_root(target, common)), self._to_root(source, common))


def _frame(name: str) -> str:
    return name.lstrip("/")


def ros_time(stamp: Any) -> float:
    """builtin_interfaces/Time -> s."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


# ----------------------------------------------------------------------------- the core
@dataclass
class BridgeParams:
    """What the bridge knows of the robot (metres, radians, seconds)."""

    odom_frame: str = "odom"
    base_frame: str = "base_link"
    laser_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)   # x m, y m, yaw rad
    radius: float = 0.2
    max_speed: float = 0.5
    dt: float = 0.1
    drive: str = "unicycle"
    max_omega: float = 0.0
    max_accel: float = 0.0
    goal_tolerance: float = 0.2
    geofence: tuple[float, float, float, float] | None = None     # xmin, xmax, ymin, ymax
    max_extrapolation_s: float = 0.5   # s: a scan newer than the odometry by more is placed there
    history: int = 64                  # odometry readings kept for interpolation


class BridgeCore:
    """The conversions with their state: the newest odometry, the tf tree, counters."""

    def __init__(self, params: BridgeParams | None = None):
        self.p = params or BridgeParams()
        self.tf = TfTree()
        self.odom: m.Odometry | None = None
        self.poses: collections.deque[m.Odometry] = collections.deque(maxlen=self.p.history)
        self.pending_scan: Any = None     # a scan newer than the newest odometry
        self.odom_seq = -1
        self.scan_seq = -1
        self.counts = {"odom": 0, "scans": 0, "scans_without_odom": 0, "scans_tf_fallback": 0,
                       "scans_waited": 0, "scans_superseded": 0, "scans_extrapolated": 0,
                       "tf": 0, "goals": 0, "twists": 0}

    # -- in -------------------------------------------------------------------------
    def on_odometry(self, payload: bytes) -> m.Odometry:
        msg = decode(ODOMETRY, payload)
        pose, tw = msg.pose.pose, msg.twist.twist
        theta = yaw_of(pose.orientation)
        fwd, lat = float(tw.linear.x), float(tw.linear.y)
        c, s = math.cos(theta), math.sin(theta)
        p = self.p
        fence = None if p.geofence is None else m.Bounds(
            xmin=p.geofence[0], xmax=p.geofence[1], ymin=p.geofence[2], ymax=p.geofence[3])
        try:
            odom = m.Odometry(
                stamp=max(0.0, ros_time(msg.header.stamp)), seq=self.odom_seq + 1,
                x=float(pose.position.x), y=float(pose.position.y),
                vx=c * fwd - s * lat, vy=s * fwd + c * lat, theta=theta,
                omega=float(tw.angular.z), forward=fwd, radius=p.radius, max_speed=p.max_speed,
                dt=p.dt, geofence=fence, unit="m", drive=p.drive, max_omega=p.max_omega,
                max_accel=p.max_accel)
        except ValidationError as exc:
            raise CdrError("invalid", f"odometry: {exc.errors()[0]['msg']}") from None
        if self.poses and odom.stamp < self.poses[-1].stamp:
            self.poses.clear()                    # time went back: a restarted robot / bag
        self.odom, self.odom_seq = odom, odom.seq
        self.poses.append(odom)
        self.counts["odom"] += 1
        return odom

    def on_tf(self, payload: bytes) -> int:
        n = self.tf.update(decode(TF_MESSAGE, payload))
        self.counts["tf"] += n
        return n

    def laser_mount(self, frame_id: str) -> m.Pose2D:
        """Pose of the laser frame in the base frame: tf, else the configured offset."""
        pose = self.tf.lookup(self.p.base_frame, frame_id)
        if pose is not None:
            return pose
        self.counts["scans_tf_fallback"] += 1
        x, y, yaw = self.p.laser_offset
        return m.Pose2D(x=x, y=y, theta=yaw)

    def on_scan(self, payload: bytes) -> m.LaserScan | None:
        """The goanav scan; None before any odometry (counted) or while it waits for the
        odometry of its time (:meth:`ready_scan` gives it then)."""
        msg = decode(LASER_SCAN, payload)
        if self.odom is None:
            self.counts["scans_without_odom"] += 1
            return None
        if ros_time(msg.header.stamp) > self.poses[-1].stamp:
            if self.pending_scan is not None:
                self.counts["scans_superseded"] += 1
            self.pending_scan = msg
            self.counts["scans_waited"] += 1
            return None
        return self._place(msg)

    def ready_scan(self) -> m.LaserScan | None:
        """The waiting scan, placed with the odometry received since (call after each
        :meth:`on_odometry`); None if no scan waits."""
        msg, self.pending_scan = self.pending_scan, None
        if msg is None:
            return None
        if ros_time(msg.header.stamp) > self.poses[-1].stamp:
            self.counts["scans_extrapolated"] += 1
        return self._place(msg)

    def _place(self, msg: Any) -> m.LaserScan:
        base = self.pose_at(ros_time(msg.header.stamp))
        pose = compose(base, self.laser_mount(msg.header.frame_id))
        try:
            scan = m.LaserScan(
                stamp=max(0.0, ros_time(msg.header.stamp)), seq=self.scan_seq + 1,
                frame_id=msg.header.frame_id or "laser", angle_min=float(msg.angle_min),
                angle_max=float(msg.angle_max), angle_increment=float(msg.angle_increment),
                time_increment=max(0.0, float(msg.time_increment)),
                scan_time=max(0.0, float(msg.scan_time)), range_min=float(msg.range_min),
                range_max=float(msg.range_max), ranges=[float(r) for r in msg.ranges],
                intensities=[float(i) for i in msg.intensities], pose=pose, unit="m")
        except ValidationError as exc:
            raise CdrError("invalid", f"scan: {exc.errors()[0]['msg']}") from None
        self.scan_seq = scan.seq
        self.counts["scans"] += 1
        return scan

    def pose_at(self, stamp: float) -> m.Pose2D:
        """The base pose (odometry frame) at ``stamp`` s, from the odometry history."""
        h = self.poses
        new = h[-1]
        if stamp >= new.stamp:                    # newer: along the newest twist
            dt = min(stamp - new.stamp, self.p.max_extrapolation_s)
            p, th = arc_poses(new.x, new.y, new.theta, new.forward, new.omega, [dt])
            return m.Pose2D(x=float(p[0, 0]), y=float(p[0, 1]),
                            theta=math.remainder(float(th[0]), 2 * math.pi))
        for a, b in zip(reversed(list(h)[:-1]), reversed(h)):
            if a.stamp <= stamp:                  # a <= stamp < b: linear in x, y, heading
                f = (stamp - a.stamp) / (b.stamp - a.stamp)
                dth = math.remainder(b.theta - a.theta, 2 * math.pi)
                return m.Pose2D(x=a.x + f * (b.x - a.x), y=a.y + f * (b.y - a.y),
                                theta=math.remainder(a.theta + f * dth, 2 * math.pi))
        old = h[0]                                # older than the history: its oldest pose
        return m.Pose2D(x=old.x, y=old.y, theta=old.theta)

    def on_goal(self, payload: bytes) -> m.Target:
        """A goal pose -> Target in the odometry frame (CdrError when tf cannot place it)."""
        msg = decode(POSE_STAMPED, payload)
        goal = m.Pose2D(x=float(msg.pose.position.x), y=float(msg.pose.position.y),
                        theta=yaw_of(msg.pose.orientation))
        frame = msg.header.frame_id or self.p.odom_frame
        to_odom = self.tf.lookup(self.p.odom_frame, frame)
        if to_odom is None:
            raise CdrError("no_transform", f"goal in frame {frame!r}, no tf to {self.p.odom_frame!r}")
        g = compose(to_odom, goal)
        self.counts["goals"] += 1
        return self.target(g.x, g.y, max(0.0, ros_time(msg.header.stamp)))

    def target(self, x: float, y: float, stamp: float | None = None) -> m.Target:
        """A fixed target (odometry frame, m) stamped with the newest odometry."""
        if stamp is None:
            stamp = self.odom.stamp if self.odom is not None else 0.0
        # seq -1: not tied to a step (the planner takes the newest target)
        return m.Target(stamp=stamp, seq=-1, x=x, y=y, tolerance=self.p.goal_tolerance)

    # -- out ------------------------------------------------------------------------
    def body_command(self, cmd: m.VelocityCommand) -> tuple[float, float]:
        """(forward m/s, turn rate rad/s) for the base; world-frame commands by pursuit of
        the point (vx, vy) dt ahead from the newest odometry (0, 0 without odometry)."""
        if cmd.frame == "body":
            v, w = cmd.forward, cmd.omega
        elif self.odom is None:
            return 0.0, 0.0
        else:
            o = self.odom
            v, w = pursue(cmd.vx * o.dt, cmd.vy * o.dt, o.theta, o.dt, o.max_speed, o.max_omega)
        if not (math.isfinite(v) and math.isfinite(w)):
            return 0.0, 0.0
        return float(v), float(w)

    def twist(self, cmd: m.VelocityCommand) -> bytes:
        """CDR geometry_msgs/msg/Twist (base frame) of a goanav command. A holonomic base
        (``drive: holonomic``) gets a world-frame command as (linear.x, linear.y) in its
        base frame and the command's heading rate as angular.z (within ``max_omega``; a
        planner that does not turn the robot sends 0); a unicycle gets (forward, turn rate)."""
        ts = typestore()
        T, V = ts.types[TWIST], ts.types["geometry_msgs/msg/Vector3"]
        lx, ly, w = self.twist_fields(cmd)
        self.counts["twists"] += 1
        return encode(T(linear=V(x=lx, y=ly, z=0.0), angular=V(x=0.0, y=0.0, z=w)), TWIST)

    def twist_fields(self, cmd: m.VelocityCommand) -> tuple[float, float, float]:
        if self.p.drive == "holonomic" and cmd.frame == "world":
            th = self.odom.theta if self.odom is not None else 0.0
            c, s = math.cos(th), math.sin(th)
            lx, ly = c * cmd.vx + s * cmd.vy, -s * cmd.vx + c * cmd.vy    # R(-theta) v
            if not (math.isfinite(lx) and math.isfinite(ly)):
                return 0.0, 0.0, 0.0
            w = cmd.omega                                                  # rad/s, heading rate
            if self.p.max_omega > 0.0:
                w = min(max(w, -self.p.max_omega), self.p.max_omega)
            return lx, ly, w
        v, w = self.body_command(cmd)
        return v, 0.0, w
