"""ROS 2 messages as a robot would publish them, built with rosbags' CDR only."""
from __future__ import annotations

import math

from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types


def _time(t: float):
    sec = int(math.floor(t))
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def _header(t: float, frame: str):
    return T["std_msgs/msg/Header"](stamp=_time(t), frame_id=frame)


def _quat(yaw: float):
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _vec(x=0.0, y=0.0, z=0.0):
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def ser(msg, typ: str) -> bytes:
    return bytes(TS.serialize_cdr(msg, typ))


def odometry(t: float, x: float, y: float, yaw: float, v: float, w: float,
             frame: str = "odom", child: str = "base_link") -> bytes:
    import numpy as np

    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=_quat(yaw))
    twist = T["geometry_msgs/msg/Twist"](linear=_vec(v), angular=_vec(z=w))
    msg = T["nav_msgs/msg/Odometry"](
        header=_header(t, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
    return ser(msg, "nav_msgs/msg/Odometry")


def tf(t: float, edges: list[tuple[str, str, float, float, float]]) -> bytes:
    """edges: (parent, child, x, y, yaw)."""
    ts = [T["geometry_msgs/msg/TransformStamped"](
        header=_header(t, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=_vec(x, y), rotation=_quat(yaw)))
        for parent, child, x, y, yaw in edges]
    return ser(T["tf2_msgs/msg/TFMessage"](transforms=ts), "tf2_msgs/msg/TFMessage")


def laser_scan(t: float, ranges, angle_min: float, angle_increment: float, range_min: float,
               range_max: float, frame: str = "laser") -> bytes:
    import numpy as np

    r = np.asarray(ranges, np.float32)
    msg = T["sensor_msgs/msg/LaserScan"](
        header=_header(t, frame), angle_min=angle_min,
        angle_max=angle_min + (len(r) - 1) * angle_increment, angle_increment=angle_increment,
        time_increment=0.0, scan_time=0.1, range_min=range_min, range_max=range_max,
        ranges=r, intensities=np.zeros(0, np.float32))
    return ser(msg, "sensor_msgs/msg/LaserScan")


def goal(t: float, x: float, y: float, frame: str = "map") -> bytes:
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=_quat(0.0))
    return ser(T["geometry_msgs/msg/PoseStamped"](header=_header(t, frame), pose=pose),
               "geometry_msgs/msg/PoseStamped")


def twist_of(payload: bytes) -> tuple[float, float, float]:
    """(linear.x, linear.y, angular.z) of a CDR Twist."""
    m = TS.deserialize_cdr(payload, "geometry_msgs/msg/Twist")
    return float(m.linear.x), float(m.linear.y), float(m.angular.z)
