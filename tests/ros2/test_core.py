"""The bridge on a MemoryBus: CDR in, goanav messages out, Twist back; malformed CDR
dropped and counted."""
from __future__ import annotations

import math

import pytest

from services.ros2.core import BridgeCore, BridgeParams, TfTree, compose, invert
from services.ros2.shell import Ros2Bridge, Settings
from shared import messages as m
from shared import ros_keys as rk
from shared.topics import CMD, ODOM, SCAN, TARGET

from . import cdr

KEYS = {name: rk.topic_key(0, "/" + name, typ, rk.type_hash(typ)) for name, typ in
        (("odom", rk.ODOMETRY), ("scan", rk.LASER_SCAN), ("tf", rk.TF_MESSAGE),
         ("tf_static", rk.TF_MESSAGE), ("goal_pose", rk.POSE_STAMPED))}
TWIST = rk.topic_key(0, "/cmd_vel", rk.TWIST)


def test_pose_algebra_and_tf_lookup():
    a = m.Pose2D(x=1.0, y=2.0, theta=0.5)
    b = m.Pose2D(x=-0.3, y=0.7, theta=-1.2)
    ab = compose(compose(a, b), invert(b))
    assert (ab.x, ab.y, ab.theta) == pytest.approx((1.0, 2.0, 0.5))
    tree = TfTree()
    tree.update(cdr.TS.deserialize_cdr(cdr.tf(0.0, [
        ("map", "odom", 1.0, 0.0, math.pi / 2), ("odom", "base_link", 2.0, 0.0, 0.0),
        ("base_link", "laser", 0.1, 0.0, math.pi)]), rk.TF_MESSAGE))
    p = tree.lookup("map", "laser")                       # map (x) odom (x) base (x) laser
    assert (p.x, p.y) == pytest.approx((1.0, 2.1))
    assert math.remainder(p.theta - 1.5 * math.pi, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    q = tree.lookup("laser", "map")
    back = compose(p, q)
    assert (back.x, back.y, back.theta) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert tree.lookup("base_link", "camera") is None


def bridge(hub, **over):
    bus = hub.bus(name="ros2")
    node = Ros2Bridge(bus, Settings(**over))
    return bus, node


def collect(hub, *topics, raw=False, key=None):
    """A probe bus and one list of received messages per topic."""
    bus = hub.bus(name="probe")
    outs: list[list] = []
    for topic in topics:
        outs.append([])
        bus.subscribe(topic, outs[-1].append, raw=raw, key=key)
    return (bus, *outs)


def test_scan_pose_is_odometry_composed_with_the_laser_mount(hub):
    bus, node = bridge(hub)
    probe, scans, odoms = collect(hub, SCAN, ODOM)
    for key, payload in [
            ("tf_static", cdr.tf(0.0, [("base_link", "laser", 0.2, 0.05, math.pi / 2)])),
            ("scan", cdr.laser_scan(100.0, [1.0] * 8, -math.pi, math.pi / 4, 0.1, 8.0)),
            ("odom", cdr.odometry(100.0, 3.0, 1.0, math.pi / 2, 0.4, 0.3)),
            ("scan", cdr.laser_scan(100.05, [1.0, 2.0, math.inf] + [3.0] * 5,
                                    -math.pi, math.pi / 4, 0.1, 8.0))]:
        hub.deliver(KEYS[key], payload)
        bus.drain()
    probe.drain()
    assert node.core.counts["scans_without_odom"] == 1
    assert scans == []                                   # newer than the odometry: it waits
    o = odoms[-1]
    assert (o.x, o.y, o.theta, o.forward, o.omega) == pytest.approx((3.0, 1.0, math.pi / 2, 0.4, 0.3))
    assert (o.vx, o.vy) == pytest.approx((0.0, 0.4), abs=1e-12) and o.drive == "unicycle"
    assert o.unit == "m" and o.max_omega == pytest.approx(0.5 / 0.2)
    hub.deliver(KEYS["odom"], cdr.odometry(100.1, 3.0, 1.04, math.pi / 2 + 0.03, 0.4, 0.3))
    bus.drain(); probe.drain()
    s = scans[-1]
    assert s.unit == "m" and s.ranges[:3] == [1.0, 2.0, math.inf] and s.stamp == pytest.approx(100.05)
    # the base at the scan's time, half way: (3, 1.02) heading 90 deg + 0.015 rad; the
    # laser 0.2 ahead of it and 0.05 to its left, turned a further 90 deg
    th = math.pi / 2 + 0.015
    assert (s.pose.x, s.pose.y) == pytest.approx(
        (3.0 + 0.2 * math.cos(th) - 0.05 * math.sin(th), 1.02 + 0.2 * math.sin(th) + 0.05 * math.cos(th)))
    assert math.remainder(s.pose.theta - th - math.pi / 2, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_laser_offset_fallback_without_tf(hub):
    bus, node = bridge(hub, laser_offset=(0.1, 0.0, 90.0))
    probe, scans = collect(hub, SCAN)
    hub.deliver(KEYS["odom"], cdr.odometry(1.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    bus.drain()
    hub.deliver(KEYS["scan"], cdr.laser_scan(0.9, [1.0] * 4, 0.0, 0.5, 0.1, 8.0, frame="base_scan"))
    bus.drain(); probe.drain()
    assert (scans[0].pose.x, scans[0].pose.y, scans[0].pose.theta) == pytest.approx((1.1, 1.0, math.pi / 2))
    assert node.core.counts["scans_tf_fallback"] == 1


def test_goal_in_the_map_frame_becomes_a_target_in_the_odometry_frame(hub):
    bus, node = bridge(hub, goal_tolerance=0.3)
    probe, targets = collect(hub, TARGET)
    hub.deliver(KEYS["goal_pose"], cdr.goal(5.0, 4.0, 2.0))            # no tf yet: refused
    bus.drain()
    hub.deliver(KEYS["tf_static"], cdr.tf(0.0, [("map", "odom", 1.0, 0.5, 0.0)]))
    bus.drain()
    hub.deliver(KEYS["goal_pose"], cdr.goal(5.0, 4.0, 2.0))
    bus.drain(); probe.drain()
    assert [(t.x, t.y, t.tolerance) for t in targets] == [pytest.approx((3.0, 1.5, 0.3))]
    h = bus.health()
    assert h.topics[KEYS["goal_pose"].rsplit("/", 1)[0] + "/*"].malformed == {"no_transform": 1}


def test_commands_go_out_as_body_frame_twists(hub):
    bus, node = bridge(hub)
    probe, twists = collect(hub, rk.bus_topic(TWIST, rk.TWIST), raw=True, key=TWIST)
    cmd_bus = hub.bus(name="planner")
    cmd_bus.publish(CMD, m.VelocityCommand(stamp=1.0, frame="body", forward=0.3, omega=-0.2))
    bus.drain()
    hub.deliver(KEYS["odom"], cdr.odometry(1.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0))
    bus.drain()
    cmd_bus.publish(CMD, m.VelocityCommand(stamp=1.1, vx=0.0, vy=0.4))   # world: straight ahead
    bus.drain()
    cmd_bus.publish(CMD, m.VelocityCommand(stamp=1.2, vx=0.4, vy=0.0))   # 90 deg off: turn
    bus.drain(); probe.drain()
    got = [cdr.twist_of(p) for p in twists]
    assert got[0] == pytest.approx((0.3, 0.0, -0.2))
    assert got[1] == pytest.approx((0.4, 0.0, 0.0), abs=1e-9)
    assert got[2][0] == 0.0 and got[2][2] < 0.0                          # turns right, on the spot


def test_malformed_cdr_is_dropped_and_counted_and_the_bridge_goes_on(hub):
    bus, node = bridge(hub)
    probe, odoms = collect(hub, ODOM)
    good = cdr.odometry(1.0, 1.0, 2.0, 0.0, 0.1, 0.0)
    hub.deliver(KEYS["odom"], b"\x00\x01\x00\x00garbage")
    hub.deliver(KEYS["odom"], b"not cdr at all")
    hub.deliver(KEYS["odom"], good[:20])                                 # truncated
    bus.drain()
    hub.deliver(KEYS["odom"], good)
    bus.drain()
    hub.deliver(KEYS["scan"], cdr.laser_scan(1.0, [1.0] * 4, 0.0, 0.5, 5.0, 1.0))  # min > max
    bus.drain(); probe.drain()
    assert len(odoms) == 1 and odoms[0].seq == 0
    h = bus.health()
    sub = lambda k: k.rsplit("/", 1)[0] + "/*"                            # noqa: E731
    assert h.topics[sub(KEYS["odom"])].malformed == {"cdr": 3}
    assert h.topics[sub(KEYS["scan"])].malformed == {"invalid": 1}
    assert h.handler_errors == 0 and sum(h.malformed.values()) == 4


def test_holonomic_base_gets_its_world_command_in_the_base_frame(hub):
    bus, node = bridge(hub, drive="holonomic")
    probe, twists = collect(hub, rk.bus_topic(TWIST, rk.TWIST), raw=True, key=TWIST)
    hub.deliver(KEYS["odom"], cdr.odometry(1.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0))
    bus.drain()
    hub.bus(name="planner").publish(CMD, m.VelocityCommand(stamp=1.1, vx=0.3, vy=0.1))
    bus.drain(); probe.drain()
    assert cdr.twist_of(twists[0]) == pytest.approx((0.1, -0.3, 0.0))   # facing +y


def test_holonomic_base_turns_at_the_commands_heading_rate_within_its_limit(hub):
    bus, node = bridge(hub, drive="holonomic", max_omega=1.5)
    probe, twists = collect(hub, rk.bus_topic(TWIST, rk.TWIST), raw=True, key=TWIST)
    hub.deliver(KEYS["odom"], cdr.odometry(1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    bus.drain()
    planner = hub.bus(name="planner")
    for k, omega in enumerate((0.8, -4.0, 0.0)):
        planner.publish(CMD, m.VelocityCommand(stamp=1.1 + 0.1 * k, vx=0.3, vy=0.0, omega=omega))
        bus.drain(); probe.drain()
    assert [cdr.twist_of(t) for t in twists] == [
        pytest.approx((0.3, 0.0, 0.8)), pytest.approx((0.3, 0.0, -1.5)),
        pytest.approx((0.3, 0.0, 0.0))]


def test_ros2dds_layout_uses_plain_topic_keys_and_no_graph(hub):
    bus, node = bridge(hub, key_layout="ros2dds", key_prefix="bot1")
    probe, odoms = collect(hub, ODOM)
    hub.deliver("bot1/odom", cdr.odometry(1.0, 2.0, 3.0, 0.0, 0.0, 0.0))
    bus.drain(); probe.drain()
    assert [(o.x, o.y) for o in odoms] == [(2.0, 3.0)] and node.tokens == []


def test_the_base_is_stopped_once_when_commands_stop(hub):
    now = [10.0]
    bus = hub.bus(name="ros2")
    node = Ros2Bridge(bus, Settings(control_period_s=0.1), clock=lambda: now[0])
    probe, twists = collect(hub, rk.bus_topic(TWIST, rk.TWIST), raw=True, key=TWIST)
    hub.bus(name="planner").publish(CMD, m.VelocityCommand(stamp=1.0, frame="body", forward=0.3))
    bus.drain()
    node.tick(10.15)                                       # within 2 control periods
    now[0] = 10.3
    node.tick(10.3)                                        # 0.3 s without a command: stop
    node.tick(10.5)                                        # once
    probe.drain()
    assert [cdr.twist_of(p) for p in twists] == [(0.3, 0.0, 0.0), (0.0, 0.0, 0.0)]
    assert node.stops == 1
