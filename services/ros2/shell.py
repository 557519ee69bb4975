"""ROS 2 bridge service: a robot running rmw_zenoh on one side, goanav on the other.

    goanav run ros2 --router tcp/ROBOT:7447 --set target='[3.0, 1.5]'

Subscribes (CDR, rmw_zenoh key layout of :mod:`shared.ros_keys`, any type hash, so Humble
and Jazzy robots alike) /scan, /odom, /tf, /tf_static (history: the transforms latched
before the bridge started) and /goal_pose; publishes goanav's clock (realtime), odom,
scan (sensor pose = odometry (x) laser mount, metres) and target; subscribes goanav's cmd
and publishes it as geometry_msgs/msg/Twist on /cmd_vel in the base frame, with
rmw_zenoh's attachment. Declares the rmw_zenoh graph tokens of its node, publisher and
subscriptions (``ros2 node list`` / ``ros2 topic info`` see the bridge). When goanav's
commands stop (a planner gone) for ``cmd_timeout_s``, one zero Twist stops the base.
Malformed CDR is
dropped and counted by the Bus (health ``malformed``: ``cdr`` / ``invalid``). Topic names,
frames, domain, the robot's description and the laser offset fallback are settings.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any, ClassVar, Literal

from pydantic import Field

from shared import ros_keys as rk
from shared.bus import Bus
from shared.log import setup_logging
from shared.messages import Clock, VelocityCommand
from shared.node import install_stop_signals, open_bus, run_node
from shared.settings import ServiceSettings
from shared.topics import CLOCK, CMD, ODOM, SCAN, TARGET

from .core import BridgeCore, BridgeParams, CdrError

log = logging.getLogger("goanav.ros2")


class Settings(ServiceSettings):
    """Settings of the ros2 bridge. ROS units: metres, radians (degrees where named)."""

    service: ClassVar[str] = "ros2"

    domain_id: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID of the robot")
    distro: Literal["jazzy", "humble"] = Field("jazzy", description="type-hash chunk of the keys "
                                               "the bridge publishes and declares (humble: none)")
    node_name: str = Field("goanav_bridge", description="ROS node name of the bridge")
    namespace: str = Field("/", description="ROS namespace of the bridge node")
    scan_topic: str = Field("/scan", description="sensor_msgs/msg/LaserScan in")
    odom_topic: str = Field("/odom", description="nav_msgs/msg/Odometry in")
    tf_topic: str = Field("/tf", description="tf2_msgs/msg/TFMessage in")
    tf_static_topic: str = Field("/tf_static", description="tf2_msgs/msg/TFMessage in (latched)")
    goal_topic: str = Field("/goal_pose", description="geometry_msgs/msg/PoseStamped in: the target")
    cmd_vel_topic: str = Field("/cmd_vel", description="geometry_msgs/msg/Twist out, base frame")
    odom_frame: str = Field("odom", description="odometry frame = goanav's world frame")
    base_frame: str = Field("base_link", description="the robot's base frame")
    laser_offset: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="laser mount in the base frame when tf has none: x m, y m, yaw deg")
    drive: Literal["unicycle", "holonomic"] = Field("unicycle", description="base type")
    radius: float = Field(0.2, gt=0.0, description="robot disc radius, m")
    max_speed: float = Field(0.5, gt=0.0, description="maximum forward speed, m/s")
    max_omega: float | None = Field(None, gt=0.0, description="maximum turn rate, rad/s "
                                    "(default max_speed / radius)")
    max_accel: float | None = Field(None, gt=0.0, description="maximum acceleration, m/s^2 (default none)")
    control_period_s: float = Field(0.1, gt=0.0, description="control period the planner plans for, s")
    goal_tolerance: float = Field(0.2, gt=0.0, description="target reached within, m")
    target: tuple[float, float] | None = Field(None, description="fixed target [x, y] in the "
                                               "odometry frame, m (else from goal_topic)")
    geofence: tuple[float, float, float, float] | None = Field(
        None, description="operating area [xmin, xmax, ymin, ymax] in the odometry frame, m")
    graph: bool = Field(True, description="declare rmw_zenoh graph (liveliness) tokens")
    cmd_timeout_s: float | None = Field(None, gt=0.0, description="wall s without a goanav "
                                        "command after which one zero Twist stops the base "
                                        "(default two control periods)")
    key_layout: rk.KeyLayout = Field("rmw_zenoh", description="ROS data keys: rmw_zenoh, or "
                                     "ros2dds (a DDS robot behind zenoh-bridge-ros2dds)")
    key_prefix: str = Field("", description="ros2dds layout: the bridge's namespace option, if any")


def bridge_params(s: Settings) -> BridgeParams:
    x, y, yaw_deg = s.laser_offset
    return BridgeParams(
        odom_frame=s.odom_frame, base_frame=s.base_frame, laser_offset=(x, y, math.radians(yaw_deg)),
        radius=s.radius, max_speed=s.max_speed, dt=s.control_period_s, drive=s.drive,
        max_omega=s.max_omega if s.max_omega is not None else s.max_speed / s.radius,
        max_accel=s.max_accel or 0.0, goal_tolerance=s.goal_tolerance, geofence=s.geofence)


class Ros2Bridge:
    """The bridge on a Bus (a ZenohBus also gets the graph tokens)."""

    def __init__(self, bus: Bus, settings: Settings, clock=time.monotonic):
        self.bus, self.s = bus, settings
        self._clock = clock
        self.cmd_timeout = settings.cmd_timeout_s or 2.0 * settings.control_period_s
        self.last_cmd_at: float | None = None   # wall s of the last command
        self.moving = False                     # the last Twist sent was not zero
        self.stops = 0                          # zero Twists sent for lack of commands
        self.core = BridgeCore(bridge_params(settings))
        d = settings.domain_id
        self.hash = {t: rk.type_hash(t, settings.distro) for t in
                     (rk.LASER_SCAN, rk.ODOMETRY, rk.TF_MESSAGE, rk.POSE_STAMPED, rk.TWIST)}
        self.target = None if settings.target is None else self.core.target(*settings.target)
        self.inputs = [  # (ROS topic, type, handler, depth, history, qos of the token)
            (settings.odom_topic, rk.ODOMETRY, self.on_odom, 16, False, rk.DEFAULT_QOS),
            (settings.scan_topic, rk.LASER_SCAN, self.on_scan, 1, False, rk.SENSOR_QOS),
            (settings.tf_topic, rk.TF_MESSAGE, self.on_tf, 64, False, rk.DEFAULT_QOS),
            (settings.tf_static_topic, rk.TF_MESSAGE, self.on_tf, 64, True, rk.STATIC_QOS),
            (settings.goal_topic, rk.POSE_STAMPED, self.on_goal, 4, False, rk.DEFAULT_QOS),
        ]
        layout = dict(layout=settings.key_layout, prefix=settings.key_prefix)
        self.scan_key = rk.topic_key(d, settings.scan_topic, rk.LASER_SCAN, **layout)
        for topic, typ, handler, depth, history, _ in self.inputs:
            key = rk.topic_key(d, topic, typ, **layout)
            bus.subscribe(rk.bus_topic(key, typ), self._guard(key, handler), raw=True, key=key,
                          depth=depth, history=history)
        twist_key = rk.topic_key(d, settings.cmd_vel_topic, rk.TWIST, self.hash[rk.TWIST], **layout)
        self.twist_pub = bus.publisher(rk.bus_topic(twist_key, rk.TWIST, block=True))
        self.pubs = {t.name: bus.publisher(t) for t in (CLOCK, ODOM, SCAN, TARGET)}
        bus.subscribe(CMD, self.on_cmd, depth=1)
        self.twist_seq = 0
        self.tokens: list[Any] = []
        self.gid = rk.gid_of(twist_key)   # replaced by the publisher token's gid (graph)
        session = getattr(bus, "session", None)
        self.rmw_zenoh = settings.key_layout == "rmw_zenoh"
        if settings.graph and self.rmw_zenoh and session is not None:
            self._declare_graph(session)

    # -- graph ----------------------------------------------------------------------
    def graph_keys(self, zid: str) -> list[str]:
        """The node token, then the /cmd_vel publisher, then every subscription."""
        s, d = self.s, self.s.domain_id
        node = dict(node=s.node_name, namespace=s.namespace)
        keys = [rk.graph_token(d, zid, 0, 0, "NN", **node)]
        keys.append(rk.graph_token(d, zid, 0, 1, "MP", topic=s.cmd_vel_topic, msgtype=rk.TWIST,
                                   hash_chunk=self.hash[rk.TWIST], **node))
        for i, (topic, typ, _, _, _, qos) in enumerate(self.inputs):
            keys.append(rk.graph_token(d, zid, 0, 2 + i, "MS", topic=topic, msgtype=typ,
                                       hash_chunk=self.hash[typ], qos=qos, **node))
        return keys

    def _declare_graph(self, session: Any) -> None:
        keys = self.graph_keys(str(session.zid()))
        self.gid = rk.gid_of(keys[1])
        for k in keys:
            self.tokens.append(session.liveliness().declare_token(k))

    def close(self) -> None:
        for t in self.tokens:
            try:
                t.undeclare()
            except Exception:
                pass
        self.tokens.clear()

    # -- handlers -------------------------------------------------------------------
    def _guard(self, key: str, handler):
        def run(payload: bytes) -> None:
            try:
                handler(payload)
            except CdrError as exc:   # dropped, counted as malformed on the ROS key
                self.bus.count_malformed(key, exc.reason, str(exc))
        return run

    def on_odom(self, payload: bytes) -> None:
        odom = self.core.on_odometry(payload)
        self.pubs["clock"].put(Clock(stamp=odom.stamp, seq=odom.seq, dt=odom.dt, mode="realtime"))
        self.pubs["odom"].put(odom)
        if self.target is not None:
            self.pubs["target"].put(self.target.model_copy(update={"stamp": odom.stamp}))
        try:
            scan = self.core.ready_scan()       # a scan that waited for this odometry
        except CdrError as exc:
            self.bus.count_malformed(self.scan_key, exc.reason, str(exc))
            return
        if scan is not None:
            self.pubs["scan"].put(scan)

    def on_scan(self, payload: bytes) -> None:
        scan = self.core.on_scan(payload)
        if scan is not None:
            self.pubs["scan"].put(scan)

    def on_tf(self, payload: bytes) -> None:
        self.core.on_tf(payload)

    def on_goal(self, payload: bytes) -> None:
        self.target = self.core.on_goal(payload)
        self.pubs["target"].put(self.target)

    def on_cmd(self, cmd: VelocityCommand) -> None:
        self.last_cmd_at = self._clock()
        self._send(cmd)

    def tick(self, now: float) -> None:
        """Stop the base once when commands stopped coming (``cmd_timeout_s``)."""
        if self.moving and self.last_cmd_at is not None and now - self.last_cmd_at > self.cmd_timeout:
            self._send(VelocityCommand(stamp=self.core.odom.stamp if self.core.odom else 0.0,
                                       status="stale"))
            self.stops += 1

    def _send(self, cmd: VelocityCommand) -> None:
        payload = self.core.twist(cmd)
        self.moving = any(abs(v) > 0.0 for v in self.core.twist_fields(cmd))
        self.twist_seq += 1
        att = rk.attachment(self.twist_seq, time.time_ns(), self.gid) if self.rmw_zenoh else None
        self.twist_pub.put_bytes(payload, att)

    def health_extra(self) -> dict[str, Any]:
        return {"counts": dict(self.core.counts), "graph_tokens": len(self.tokens),
                "stops_for_lack_of_commands": self.stops,
                "laser_frames_known": sorted(self.core.tf.edges)}


def main(settings: Settings, stop: threading.Event | None = None) -> int:
    """Run the bridge until ``stop`` (or SIGINT / SIGTERM). 0 after a clean stop, 1 when
    Zenoh cannot be opened."""
    slog = setup_logging("ros2", settings.log_level)
    stop = stop or threading.Event()
    install_stop_signals(stop)
    bus = open_bus(settings, "ros2", slog)
    if bus is None:
        return 1
    with bus:
        node = Ros2Bridge(bus, settings)
        try:
            slog.info("ros2 bridge: domain %d, %s %s -> scan/odom, cmd -> %s (%s)",
                      settings.domain_id, settings.scan_topic, settings.odom_topic,
                      settings.cmd_vel_topic, settings.drive)
            run_node(bus, node, stop)
        finally:
            node.close()
        slog.info("ros2 bridge stopped: %s", node.core.counts)
    return 0
