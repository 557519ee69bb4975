"""A fake ROS 2 robot (zenoh + rosbags CDR only) driven to its target through the bridge,
tracking and the GOA planner over a Zenoh router on a free loopback port; the bridge's
graph tokens as ROS 2 tools would see them; malformed CDR dropped and counted."""
from __future__ import annotations

import time

import pytest

from services.planner.shell import PlannerNode, Settings as PlannerSettings
from services.ros2.shell import Ros2Bridge, Settings as BridgeSettings
from services.tracking.shell import Settings as TrackingSettings, TrackingNode
from shared import ros_keys as rk
from shared.node import run_node
from shared.scenario import scenario_from_dict

from ..conftest import run_in_thread
from .fake_robot import FakeRobot

SCENE = {  # metres, as ROS is
    "name": "ros2-room", "units": "m", "seed": 0, "dt": 0.1, "time_limit": 60.0,
    "bounds": {"xmin": 0.0, "xmax": 6.0, "ymin": 0.0, "ymax": 4.0}, "goal_tolerance": 0.2,
    "robot": {"start": [0.6, 2.0], "radius": 0.2, "max_speed": 0.5, "drive": "unicycle",
              "max_omega": 2.0, "start_heading_deg": 30.0},
    "target": {"at": [5.2, 2.2]},
    "obstacles": [{"shape": "circle", "radius": 0.3, "at": [2.6, 2.05]},
                  {"shape": "rect", "width": 0.4, "height": 0.6, "at": [4.0, 1.3]}],
    "sensor": {"beams": 180, "fov_deg": 360, "range_min": 0.05, "range_max": 3.0, "noise_std": 0.0},
}


def graph_tokens(session, domain: int = 0, wait_s: float = 5.0, want: int = 1) -> set[str]:
    end = time.monotonic() + wait_s
    while True:
        got = {str(r.ok.key_expr) for r in session.liveliness().get(rk.graph_every(domain), timeout=1.0)
               if r.ok is not None}
        if len(got) >= want or time.monotonic() > end:
            return got
        time.sleep(0.05)


@pytest.mark.slow
def test_fake_ros2_robot_reaches_its_target_through_bridge_tracking_and_planner(router_endpoint, zbus):
    robot = FakeRobot(router_endpoint, scenario_from_dict(SCENE, "ros2-room.yaml"))
    threads = []
    try:
        robot.publish_static()                  # latched before the bridge exists
        bus = zbus("ros2")
        bridge = Ros2Bridge(bus, BridgeSettings(radius=0.2, max_speed=0.5, max_omega=2.0,
                                                goal_tolerance=0.2))
        zid = str(bus.session.zid())
        tokens = graph_tokens(robot.session, want=7)
        hashes = {t: rk.type_hash(t) for t in (rk.TWIST, rk.LASER_SCAN, rk.TF_MESSAGE)}
        assert tokens == set(bridge.graph_keys(zid))
        assert f"@ros2_lv/0/{zid}/0/0/NN/%/%/goanav_bridge" in tokens
        assert (f"@ros2_lv/0/{zid}/0/1/MP/%/%/goanav_bridge/%cmd_vel/geometry_msgs::msg::dds_::"
                f"Twist_/{hashes[rk.TWIST]}/::,10:,:,:,,") in tokens
        assert (f"@ros2_lv/0/{zid}/0/3/MS/%/%/goanav_bridge/%scan/sensor_msgs::msg::dds_::"
                f"LaserScan_/{hashes[rk.LASER_SCAN]}/2::,5:,:,:,,") in tokens
        assert (f"@ros2_lv/0/{zid}/0/5/MS/%/%/goanav_bridge/%tf_static/tf2_msgs::msg::dds_::"
                f"TFMessage_/{hashes[rk.TF_MESSAGE]}/:1:,1:,:,:,,") in tokens
        tracking = TrackingNode(zbus("tracking"), TrackingSettings())
        planner = PlannerNode(zbus("planner"), PlannerSettings(seed=1))
        for b, node in ((bus, bridge), (tracking.bus, tracking), (planner.bus, planner)):
            threads.append(run_in_thread(run_node, b, node))
        scan_key = rk.topic_key(0, "/scan", rk.LASER_SCAN)
        odom_key = rk.topic_key(0, "/odom", rk.ODOMETRY)

        def bad_counts():
            h = bus.health()
            return tuple(h.topics[k].malformed.get("cdr", 0) if k in h.topics else 0
                         for k in (scan_key, odom_key))

        sent = 0                                # dropped and counted, once the bridge's
        while min(bad_counts()) == 0 and sent < 100:   # subscriptions reach the router
            robot.put_raw("scan", b"\x00\x01\x00\x00 not a laser scan")
            robot.put_raw("odom", b"\x07garbage")
            sent += 1
            time.sleep(0.1)
        robot.publish_goal()                    # once, in the map frame, as RViz does
        status = robot.run(max_steps=900)
        d = float(((robot.world.p - robot.world.tgt_p) ** 2).sum() ** 0.5)
        assert status == "success", (status, robot.world.detail, d, robot.steps, robot.holds)
        assert robot.world.min_clearance > 0.0
        # the laser mount came from /tf_static, latched before the bridge started
        assert bridge.core.counts["scans_tf_fallback"] == 0 and bridge.core.counts["goals"] == 1
        # every Twist carried rmw_zenoh's attachment with the publisher's gid, in sequence
        atts = [rk.parse_attachment(a) for a in robot.attachments]
        assert [a[0] for a in atts[:3]] == [1, 2, 3] and {a[2] for a in atts} == {bridge.gid}
        assert bridge.gid == rk.gid_of(bridge.graph_keys(zid)[1])
        h = bus.health()
        for key in (scan_key, odom_key):        # every garbage payload that arrived, no more
            assert set(h.topics[key].malformed) == {"cdr"}
            assert 1 <= h.topics[key].malformed["cdr"] <= sent
        assert h.topics[scan_key].handled >= robot.steps
    finally:
        for t, stop in threads:
            stop.set()
        for t, _ in threads:
            t.join(5.0)
        robot.close()
