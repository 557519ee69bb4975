"""Replaying recorded laser scans (ROS 1 or ROS 2 bags) as goanav LaserScan messages.

:func:`iter_bag_scans` is a pure generator over a bag file (read with
``rosbags.highlevel.AnyReader``); :func:`publish_scans` is the thin loop that paces and
publishes them on ``goanav/<robot>/scan``.

Stamps are relative to the first scan (sim time >= 0) and ``seq`` counts the scans from 0.
The sensor pose is the bag's odometry (``nav_msgs/msg/Odometry``, interpolated to the
scan's stamp) composed with the laser's mounting offset on the robot: the bag's /tf and
/tf_static chain from the odometry's ``child_frame_id`` (the base) to the scan's
``frame_id``, or ``laser_offset`` (x, y, yaw) where the bag has no tf; without odometry it
is the fixed ``pose`` (composed with the offset likewise). Lengths stay in the bag's unit (metres, and
the scans say so: ``unit="m"``).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
from pydantic import ValidationError

from shared.messages import LaserScan, Pose2D

ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
SCAN_TYPE = "sensor_msgs/msg/LaserScan"


class ReplayError(ValueError):
    """A bag that cannot be replayed (missing file or topic, unreadable)."""


@dataclass
class ReplayStats:
    scans: int = 0                 # scans yielded
    skipped: dict[str, int] = field(default_factory=dict)  # refused messages, by reason
    odom_topic: str | None = None  # where the pose came from (None: fixed pose)
    odom_messages: int = 0
    base_frame: str | None = None  # the odometry's child frame
    laser_offset: tuple[float, float, float] | None = None  # base -> scan frame (m, m, rad)
    offset_from: str = "none"      # "tf", "argument" or "none"
    negative_ranges: int = 0       # negative readings taken as no return (beams)
    duration_s: float = 0.0        # stamp of the last scan yielded

    def skip(self, reason: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1


def _stamp_s(msg, bag_time_ns: int) -> float:
    """Header stamp in s, or the bag's receive time when the header has none."""
    h = getattr(msg, "header", None)
    st = getattr(h, "stamp", None)
    if st is not None:
        t = float(st.sec) + 1e-9 * float(st.nanosec)
        if t > 0.0:
            return t
    return 1e-9 * float(bag_time_ns)


def yaw_of(q) -> float:
    """Heading (rad) of a quaternion (x, y, z, w): atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _reader(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise ReplayError(f"{path}: no such bag")
    try:
        return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as exc:  # rosbags raises several types
        raise ReplayError(f"{path}: cannot open bag: {exc}") from None


def _odometry(reader, topic: str | None
              ) -> tuple[str | None, np.ndarray, np.ndarray, str | None]:
    """(topic, times (N,) s, poses (N, 3), child frame) of the odometry to use; topic None
    when none. ``topic``: a topic name, "auto" (the first Odometry topic, if any) or None."""
    if topic is None:
        return None, np.zeros(0), np.zeros((0, 3)), None
    conns = [c for c in reader.connections if c.msgtype == ODOM_TYPE
             and (topic == "auto" or c.topic == topic)]
    if not conns:
        if topic != "auto":
            raise ReplayError(f"no {ODOM_TYPE} topic {topic!r} in the bag "
                              f"(topics: {sorted({c.topic for c in reader.connections})})")
        return None, np.zeros(0), np.zeros((0, 3)), None
    use = conns[0].topic
    times, poses, child = [], [], None
    for conn, t_ns, raw in reader.messages(connections=[c for c in conns if c.topic == use]):
        msg = reader.deserialize(raw, conn.msgtype)
        p = msg.pose.pose
        child = child or (str(msg.child_frame_id) or None)
        times.append(_stamp_s(msg, t_ns))
        poses.append((p.position.x, p.position.y, yaw_of(p.orientation)))
    order = np.argsort(times)
    return use, np.asarray(times)[order], np.asarray(poses, float).reshape(-1, 3)[order], child


def compose(a, b) -> tuple[float, float, float]:
    """Pose b (x, y, yaw) given in the frame of pose a, in a's parent frame: a (+) b."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1],
            math.atan2(math.sin(a[2] + b[2]), math.cos(a[2] + b[2])))


def _transforms(reader) -> dict[str, tuple[str, tuple[float, float, float]]]:
    """child frame -> (parent frame, planar transform) from /tf_static and /tf (the first
    one seen per child: mounting offsets do not change)."""
    out: dict[str, tuple[str, tuple[float, float, float]]] = {}
    conns = [c for c in reader.connections if c.msgtype == TF_TYPE]
    if not conns:
        return out
    for conn, _, raw in reader.messages(connections=conns):
        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception:
            continue
        for tr in msg.transforms:
            child = str(tr.child_frame_id).lstrip("/")
            if child not in out:
                t = tr.transform.translation
                out[child] = (str(tr.header.frame_id).lstrip("/"),
                              (float(t.x), float(t.y), yaw_of(tr.transform.rotation)))
    return out


def mount_offset(tf: dict, base: str, frame: str) -> tuple[float, float, float] | None:
    """The pose of ``frame`` in ``base`` along the tf chain (None when not connected)."""
    chain, f = [], frame.lstrip("/")
    base = base.lstrip("/")
    for _ in range(32):
        if f == base:
            off = (0.0, 0.0, 0.0)
            for t in reversed(chain):
                off = compose(off, t)
            return off
        if f not in tf:
            return None
        parent, t = tf[f]
        chain.append(t)
        f = parent
    return None


def interpolate_pose(times: np.ndarray, poses: np.ndarray, t: float) -> tuple[float, ...]:
    """Odometry pose at ``t`` s: linear between the samples around it (heading along the
    shorter arc), the end sample outside."""
    i = int(np.searchsorted(times, t))
    if i <= 0 or i >= times.size:
        x, y, th = poses[0 if i <= 0 else -1]
        return float(x), float(y), float(th)
    t0, t1 = times[i - 1], times[i]
    u = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
    a, b = poses[i - 1], poses[i]
    dth = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
    return (float(a[0] + u * (b[0] - a[0])), float(a[1] + u * (b[1] - a[1])),
            float(math.atan2(math.sin(a[2] + u * dth), math.cos(a[2] + u * dth))))


def iter_bag_scans(path: str | Path, topic: str = "/scan",
                   pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   odom_topic: str | None = "auto",
                   stats: ReplayStats | None = None,
                   laser_offset: tuple[float, float, float] | None = None) -> Iterator[LaserScan]:
    """The LaserScan messages of ``topic`` in the bag at ``path``, in bag order.

    ``pose`` (x, y, theta): the fixed sensor pose when there is no odometry;
    ``odom_topic``: "auto" (use the bag's odometry if it has one), a topic, or None (never);
    ``laser_offset`` (x, y, yaw; m, m, rad): the laser's pose on the robot where the bag has
    no tf from the odometry's base frame to the scan's frame (the tf wins when present).
    Stamps are relative to the first scan, seq counts from 0. Messages that do not make a
    valid LaserScan are skipped and counted in ``stats.skipped``; negative readings are "no
    return" (+inf), counted in ``stats.negative_ranges``.
    """
    stats = stats if stats is not None else ReplayStats()
    path = Path(path)
    reader = _reader(path)
    try:
        reader.open()
    except Exception as exc:
        raise ReplayError(f"{path}: cannot read bag: {exc}") from None
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            raise ReplayError(f"{path}: no topic {topic!r} (topics: "
                              f"{sorted({c.topic for c in reader.connections})})")
        if any(c.msgtype != SCAN_TYPE for c in conns):
            raise ReplayError(f"{path}: {topic} is {conns[0].msgtype}, not {SCAN_TYPE}")
        otopic, otimes, oposes, base = _odometry(reader, odom_topic)
        stats.odom_topic, stats.odom_messages = otopic, int(otimes.size)
        stats.base_frame = base
        tf = _transforms(reader)
        offsets: dict[str, tuple[float, float, float] | None] = {}
        t0: float | None = None
        seq = 0
        for conn, t_ns, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception:
                stats.skip("deserialize")
                continue
            t = _stamp_s(msg, t_ns)
            if t0 is None:
                t0 = t
            stamp = max(0.0, t - t0)
            base_pose = interpolate_pose(otimes, oposes, t) if otimes.size else tuple(pose)
            frame = str(msg.header.frame_id or "laser")
            if frame not in offsets:
                off = mount_offset(tf, base, frame) if base else None
                stats.offset_from = "tf" if off is not None else (
                    "argument" if laser_offset is not None else "none")
                offsets[frame] = off if off is not None else laser_offset
                stats.laser_offset = offsets[frame]
            off = offsets[frame]
            x, y, th = compose(base_pose, off) if off is not None else base_pose
            ranges = np.asarray(msg.ranges, dtype=float)
            neg = ranges < 0.0
            if neg.any():
                # some drivers write negative readings for "no return": outside
                # [range_min, range_max], as ROS says, so no return (counted)
                stats.negative_ranges += int(neg.sum())
                ranges = np.where(neg, np.inf, ranges)
            inten = np.asarray(getattr(msg, "intensities", []), dtype=float)
            try:
                scan = LaserScan(
                    stamp=stamp, seq=seq, frame_id=str(msg.header.frame_id or "laser"),
                    angle_min=float(msg.angle_min), angle_max=float(msg.angle_max),
                    angle_increment=float(msg.angle_increment),
                    time_increment=max(0.0, float(msg.time_increment)),
                    scan_time=max(0.0, float(msg.scan_time)),
                    range_min=float(msg.range_min), range_max=float(msg.range_max),
                    ranges=ranges.tolist(),
                    intensities=inten.tolist() if inten.size == ranges.size else [],
                    pose=Pose2D(x=float(x), y=float(y), theta=float(th)), unit="m")
            except ValidationError as exc:
                stats.skip(str(exc.errors()[0]["msg"])[:60])
                continue
            seq += 1
            stats.scans += 1
            stats.duration_s = stamp
            yield scan
    finally:
        reader.close()


def publish_scans(scans: Iterator[LaserScan], publish: Callable[[LaserScan], None],
                  rate: float = 1.0, fast: bool = False, stop: threading.Event | None = None,
                  clock: Callable[[], float] = time.monotonic,
                  sleep: Callable[[float], None] = time.sleep) -> int:
    """Publish ``scans`` at ``rate`` times the recorded speed (or as fast as possible with
    ``fast``). Returns how many were published; stops early when ``stop`` is set."""
    if not fast and rate <= 0.0:
        raise ValueError("rate must be > 0")
    start = clock()
    n = 0
    for scan in scans:
        if stop is not None and stop.is_set():
            break
        if not fast:
            due = start + scan.stamp / rate
            while True:
                left = due - clock()
                if left <= 0 or (stop is not None and stop.is_set()):
                    break
                sleep(min(left, 0.05))
        publish(scan)
        n += 1
    return n


def first_scan_topic(path: str | Path) -> str:
    """The bag's first LaserScan topic."""
    reader = _reader(Path(path))
    with reader:
        topics = [c.topic for c in reader.connections if c.msgtype == SCAN_TYPE]
    if not topics:
        raise ReplayError(f"{path}: no {SCAN_TYPE} topic")
    return topics[0]


def first_scan_stamp(path: str | Path, topic: str) -> float:
    """The header stamp of the first scan of ``topic``, s (the origin of the replayed
    stamps)."""
    reader = _reader(Path(path))
    with reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, t_ns, raw in reader.messages(connections=conns):
            return _stamp_s(reader.deserialize(raw, conn.msgtype), t_ns)
    raise ReplayError(f"{path}: no scans on {topic!r}")
