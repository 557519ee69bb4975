"""A fake ROS 2 robot as rmw_zenoh puts one on Zenoh, written with zenoh and rosbags' CDR
only: a unicycle base in a simulated world (services.world.core for the physics), a 2D
laser mounted off the base centre (services.sensing.core ray casting from the laser's
pose), odometry on /odom, tf on /tf (odom -> base_link) and /tf_static (map -> odom,
base_link -> laser; a cached "transient local" publisher, as rmw_zenoh makes it), a goal
on /goal_pose (map frame), and a base that follows the Twist it receives on /cmd_vel.

It steps when a Twist has answered its last odometry (or after ``hold_s`` wall s without
one, holding still), so a test runs faster than real time and does not depend on timing.
"""
from __future__ import annotations

import math
import threading

import numpy as np

from services.sensing.core import cast_rays, truth_shapes
from services.world.core import WorldCore
from shared import ros_keys as rk
from shared.scenario import Scenario
from shared.zconfig import build_config, client_settings

from . import cdr

T0 = 1_000.0   # s: ROS time of step 0


class FakeRobot:
    def __init__(self, endpoint: str, scenario: Scenario, laser=(0.15, 0.05, 0.0),
                 map_offset=(1.0, -0.5), beams: int = 180, domain: int = 0):
        import zenoh

        self.zenoh = zenoh
        self.world = WorldCore(scenario, seed=0)
        self.laser, self.map_offset, self.domain = laser, map_offset, domain
        self.range_max = float(scenario.sensor.range_max)
        self.inc = 2 * math.pi / beams
        self.angles = -math.pi + self.inc * np.arange(beams)
        # rmw_zenoh sessions time-stamp their samples (a cached publisher needs it)
        self.session = zenoh.open(build_config(client_settings(
            endpoint, extra={"timestamping.enabled": True})))
        key = lambda topic, typ: rk.topic_key(domain, topic, typ, rk.type_hash(typ))  # noqa: E731
        self.keys = {"odom": key("/odom", rk.ODOMETRY), "scan": key("/scan", rk.LASER_SCAN),
                     "tf": key("/tf", rk.TF_MESSAGE), "goal": key("/goal_pose", rk.POSE_STAMPED)}
        self.pubs = {n: self.session.declare_publisher(k) for n, k in self.keys.items()}
        self.static_pub = zenoh.ext.declare_advanced_publisher(
            self.session, key("/tf_static", rk.TF_MESSAGE),
            cache=zenoh.ext.CacheConfig(max_samples=1), publisher_detection=True)
        self.twist: tuple[float, float] | None = None
        self.attachments: list[bytes | None] = []
        self.got = threading.Event()
        self.sub = self.session.declare_subscriber(rk.topic_key(domain, "/cmd_vel", rk.TWIST),
                                                   self._on_twist)
        self.steps = self.holds = 0

    def _on_twist(self, sample) -> None:
        v, _, w = cdr.twist_of(sample.payload.to_bytes())
        att = sample.attachment
        self.attachments.append(None if att is None else att.to_bytes())
        self.twist = (v, w)
        self.got.set()

    # -- what the robot publishes ------------------------------------------------------
    def publish_static(self) -> None:
        mx, my = self.map_offset
        x, y, yaw = self.laser
        self.static_pub.put(cdr.tf(T0, [("map", "odom", mx, my, 0.0),
                                        ("base_link", "laser", x, y, yaw)]))

    def publish_goal(self) -> None:
        tx, ty = self.world.tgt_p
        self.pubs["goal"].put(cdr.goal(T0, tx + self.map_offset[0], ty + self.map_offset[1]))

    def publish_state(self) -> None:
        w, t = self.world, T0 + self.world.t
        b = w.base
        x, y = map(float, w.p)
        lx, ly, lyaw = self.laser
        c, s = math.cos(b.theta), math.sin(b.theta)
        origin = np.array([x + c * lx - s * ly, y + s * lx + c * ly])
        circles, boxes = truth_shapes(w.truth())
        r = cast_rays(origin, self.angles + b.theta + lyaw, circles, boxes, self.range_max)
        self.pubs["scan"].put(cdr.laser_scan(t, r, -math.pi, self.inc, 0.05, self.range_max))
        self.pubs["tf"].put(cdr.tf(t, [("odom", "base_link", x, y, b.theta)]))
        self.pubs["odom"].put(cdr.odometry(t, x, y, b.theta, b.v, b.omega))

    # -- the loop ----------------------------------------------------------------------
    def run(self, max_steps: int, hold_s: float = 2.0, stop: threading.Event | None = None) -> str:
        while not self.world.done and self.steps + self.holds < max_steps:
            if stop is not None and stop.is_set():
                break
            self.got.clear()
            self.publish_state()
            if self.got.wait(hold_s) and self.twist is not None:
                self.world.step(0.0, 0.0, cmd_status="optimised", body=self.twist)
                self.steps += 1
            else:
                self.holds += 1
        return self.world.status

    def put_raw(self, name: str, payload: bytes) -> None:
        self.pubs[name].put(payload)

    def close(self) -> None:
        self.session.close()
