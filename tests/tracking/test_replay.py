"""Bag replay: the pure generator (a ROS 2 bag written here), pacing, the real recording."""
from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from services.tracking.evaluation import bag_summary
from services.tracking.replay import (ReplayError, ReplayStats, iter_bag_scans,
                                      publish_scans, yaw_of)
from tests.conftest import DATA

LEG_BAG = DATA / "leg_tracker_demo" / "demo_stationary_simple_environment.bag"


def _write_bag(path, scans, odoms, storage="sqlite3"):
    """A ROS 2 bag with /scan (t_s, ranges) and /odom (t_s, x, y, yaw) messages, stored
    as sqlite3 or MCAP."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]

    def header(t):
        sec = int(t)
        return Header(stamp=Time(sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id="laser")

    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        cs = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        msgs = []
        for t, ranges in scans:
            r = np.asarray(ranges, np.float32)
            m = T["sensor_msgs/msg/LaserScan"](
                header=header(t), angle_min=-0.5, angle_max=0.5,
                angle_increment=1.0 / (len(r) - 1), time_increment=0.0, scan_time=0.1,
                range_min=0.1, range_max=10.0, ranges=r, intensities=np.zeros(0, np.float32))
            msgs.append((t, cs, ts.serialize_cdr(m, "sensor_msgs/msg/LaserScan")))
        for t, x, y, yaw in odoms:
            P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
            pose = T["geometry_msgs/msg/Pose"](
                position=P(x=x, y=y, z=0.0),
                orientation=Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
            m = T["nav_msgs/msg/Odometry"](
                header=header(t), child_frame_id="base",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                      angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)))
            msgs.append((t, co, ts.serialize_cdr(m, "nav_msgs/msg/Odometry")))
        for t, c, raw in sorted(msgs, key=lambda m: m[0]):
            w.write(c, int(t * 1e9), raw)


def test_a_ros2_mcap_bag_replays_like_a_sqlite3_one(tmp_path):
    scans = [(10.0, [1.0, 2.0, 3.0]), (10.1, [1.5, float("inf"), 2.5])]
    odoms = [(9.95, 0.0, 0.0, 0.0), (10.2, 1.0, 0.0, 0.2)]
    _write_bag(tmp_path / "s", scans, odoms, "sqlite3")
    _write_bag(tmp_path / "m", scans, odoms, "mcap")
    assert list((tmp_path / "m").glob("*.mcap")), "rosbags wrote an MCAP storage file"
    a = [s.model_dump() for s in iter_bag_scans(tmp_path / "s", "/scan")]
    b = [s.model_dump() for s in iter_bag_scans(tmp_path / "m", "/scan")]
    assert len(a) == 2 and a == b


def test_generator_stamps_seq_odometry_and_bad_messages(tmp_path):
    bag = tmp_path / "b"
    scans = [(100.0, [1.0, 2.0, float("inf")]), (100.1, [1.0, float("nan"), 0.0]),
             (100.2, [1.0, -1.0, 2.0]),            # a negative reading: no return, counted
             (100.35, [3.0, 3.0, 3.0])]
    odoms = [(99.9, 0.0, 0.0, 0.0), (100.12, 1.0, 2.0, 0.5), (100.3, 5.0, 5.0, -1.0)]
    _write_bag(bag, scans, odoms)
    st = ReplayStats()
    out = list(iter_bag_scans(bag, "/scan", stats=st))
    assert [s.seq for s in out] == [0, 1, 2, 3]
    np.testing.assert_allclose([s.stamp for s in out], [0.0, 0.1, 0.2, 0.35], atol=1e-6)
    assert st.odom_topic == "/odom" and st.odom_messages == 3 and st.scans == 4
    assert sum(st.skipped.values()) == 0 and st.negative_ranges == 1
    assert out[2].ranges[1] == math.inf
    out = [out[0], out[1], out[3]]
    # odometry interpolated to the scan's stamp: 100.0 is 0.1 / 0.22 of the way from 99.9
    # to 100.12, 100.1 0.2 / 0.22; 100.35 is after the last sample
    u0, u1 = 0.1 / 0.22, 0.2 / 0.22
    assert [(s.pose.x, s.pose.y) for s in out] == [pytest.approx((u0, 2 * u0)),
                                                   pytest.approx((u1, 2 * u1)), (5.0, 5.0)]
    assert out[1].pose.theta == pytest.approx(0.5 * u1) and out[2].pose.theta == pytest.approx(-1.0)
    assert math.isinf(out[0].ranges[2]) and math.isnan(out[1].ranges[1])
    # without odometry: the fixed pose
    fixed = list(iter_bag_scans(bag, "/scan", pose=(1.0, 2.0, 3.0), odom_topic=None))
    assert {(s.pose.x, s.pose.y, s.pose.theta) for s in fixed} == {(1.0, 2.0, 3.0)}


def test_missing_bag_or_topic_is_a_clear_error(tmp_path):
    with pytest.raises(ReplayError, match="no such bag"):
        list(iter_bag_scans(tmp_path / "none.bag"))
    bag = tmp_path / "b"
    _write_bag(bag, [(1.0, [1.0, 2.0, 3.0])], [])
    with pytest.raises(ReplayError, match="no topic '/laser'"):
        list(iter_bag_scans(bag, "/laser"))
    with pytest.raises(ReplayError, match="odom"):
        list(iter_bag_scans(bag, "/scan", odom_topic="/odometry"))  # asked for, not there


def test_yaw_of_a_quaternion():
    class Q:
        x, y, z, w = 0.0, 0.0, math.sin(0.6), math.cos(0.6)
    assert yaw_of(Q) == pytest.approx(1.2)


class FakeClock:
    def __init__(self):
        self.t = 0.0
        self.sleeps = []

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.sleeps.append(dt)
        self.t += dt


def _stamped(stamps):
    class S:
        def __init__(self, stamp):
            self.stamp = stamp
    return [S(t) for t in stamps]


def test_publish_paces_at_the_recorded_rate():
    clock = FakeClock()
    sent = []
    n = publish_scans(iter(_stamped([0.0, 0.5, 1.0])), lambda s: sent.append((clock.t, s.stamp)),
                      rate=2.0, clock=clock, sleep=clock.sleep)
    assert n == 3
    assert [round(t, 6) for t, _ in sent] == [0.0, 0.25, 0.5]  # twice the recorded speed


def test_publish_fast_does_not_sleep_and_stops_when_asked():
    clock = FakeClock()
    stop = threading.Event()
    sent = []

    def pub(s):
        sent.append(s)
        if len(sent) == 2:
            stop.set()

    n = publish_scans(iter(_stamped([0.0, 5.0, 10.0])), pub, fast=True, stop=stop,
                      clock=clock, sleep=clock.sleep)
    assert n == 2 and clock.sleeps == []


@pytest.mark.skipif(not LEG_BAG.exists(), reason=f"real recording not found at {LEG_BAG} "
                    "(set GOANAV_DATA to the folder that holds leg_tracker_demo/)")
def test_the_real_recording_walls_static_people_moving():
    st = ReplayStats()
    res = bag_summary(iter_bag_scans(LEG_BAG, "/scan", stats=st))
    assert st.scans == 1265 and st.skipped == {} and st.odom_topic is None
    assert res["scans"] == 1265 and res["stale_scans"] == 0 and res["resets"] == 0
    # walls and furniture (extent > 1 m): static nearly all the time
    assert res["large_samples"] > 1000
    assert res["large_static_fraction"] >= 0.95
    # people walking past: confirmed moving tracks at walking speed
    assert res["moving_tracks_in_band"] >= 5


def _write_tf_bag(path, odoms, offset=None):
    """A ROS 2 bag: /scan (frame "laser") at 0.05, 0.15, ...; /odom (child "base") at
    ``odoms`` (t, x, y, yaw); /tf_static base -> mount -> laser when ``offset`` (x, y, yaw)
    is given (split in two links)."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def header(t, frame):
        sec = int(t)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id=frame)

    def quat(yaw):
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    V3 = T["geometry_msgs/msg/Vector3"]
    with Writer(path, version=8) as w:
        cs = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        msgs = []
        if offset is not None:
            ct = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
            links = [("base", "mount", (offset[0], 0.0, 0.0)), ("mount", "laser", (0.0, offset[1], offset[2]))]
            trs = [T["geometry_msgs/msg/TransformStamped"](
                header=header(0.0, parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](translation=V3(x=x, y=y, z=0.0), rotation=quat(yaw)))
                for parent, child, (x, y, yaw) in links]
            msgs.append((0.0, ct, ts.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=trs),
                                                   "tf2_msgs/msg/TFMessage")))
        for k in range(4):
            t = 0.05 + 0.1 * k
            m = T["sensor_msgs/msg/LaserScan"](
                header=header(t, "laser"), angle_min=-0.5, angle_max=0.5, angle_increment=0.5,
                time_increment=0.0, scan_time=0.1, range_min=0.1, range_max=10.0,
                ranges=np.full(3, 2.0, np.float32), intensities=np.zeros(0, np.float32))
            msgs.append((t, cs, ts.serialize_cdr(m, "sensor_msgs/msg/LaserScan")))
        for t, x, y, yaw in odoms:
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                               orientation=quat(yaw))
            m = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"), child_frame_id="base",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0),
                                                      angular=V3(x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)))
            msgs.append((t, co, ts.serialize_cdr(m, "nav_msgs/msg/Odometry")))
        for t, c, raw in sorted(msgs, key=lambda m: m[0]):
            w.write(c, int(t * 1e9), raw)


def test_the_laser_pose_is_odometry_interpolated_composed_with_the_mount(tmp_path):
    # the robot drives along x at 1 m/s facing +y (yaw pi/2), odometry every 0.1 s
    odoms = [(0.1 * k, 0.1 * k, 0.0, math.pi / 2) for k in range(6)]
    for offset, arg, source in (((0.3, 0.1, 0.2), None, "tf"), (None, (0.3, 0.1, 0.2), "argument")):
        bag = tmp_path / f"tf_{source}"
        _write_tf_bag(bag, odoms, offset)
        stats = ReplayStats()
        scans = list(iter_bag_scans(bag, "/scan", stats=stats, laser_offset=arg))
        assert stats.offset_from == source and stats.base_frame == "base"
        assert stats.laser_offset == pytest.approx((0.3, 0.1, 0.2))
        for k, s in enumerate(scans):
            t = 0.05 + 0.1 * k
            # base at (t, 0) facing +y: the mount's +x is world +y, its +y is world -x
            assert (s.pose.x, s.pose.y) == pytest.approx((t - 0.1, 0.3), abs=1e-6)
            assert s.pose.theta == pytest.approx(math.pi / 2 + 0.2)
            assert s.unit == "m"
    # without tf nor argument: the odometry pose itself
    bag = tmp_path / "plain"
    _write_tf_bag(bag, odoms)
    s = next(iter(iter_bag_scans(bag, "/scan")))
    assert (s.pose.x, s.pose.y, s.pose.theta) == pytest.approx((0.05, 0.0, math.pi / 2))
