"""Replaying recorded laser scans (ROS 1 or ROS 2 bags) as goanav LaserScan messages.

:func:`iter_bag_scans` is a pure generator over a bag file (read with
``rosbags.highlevel.AnyReader``); :func:`publish_scans` is the thin loop that paces and
publishes them on ``goanav/<robot>/scan``.

Stamps are relative to the first scan (sim time >= 0) and ``seq`` counts the scans from 0.
The sensor pose comes from the bag's odometry (``nav_msgs/msg/Odometry``, the sample
nearest in time; the odometry pose is taken as the laser's pose, no mount offset), or is
the fixed ``pose`` when the bag has none. Lengths stay in the bag's unit (metres, and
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
SCAN_TYPE = "sensor_msgs/msg/LaserScan"


class ReplayError(ValueError):
    """A bag that cannot be replayed (missing file or topic, unreadable)."""


@dataclass
class ReplayStats:
    scans: int = 0                 # scans yielded
    skipped: dict[str, int] = field(default_factory=dict)  # refused messages, by reason
    odom_topic: str | None = None  # where the pose came from (None: fixed pose)
    odom_messages: int = 0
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


def _odometry(reader, topic: str | None) -> tuple[str | None, np.ndarray, np.ndarray]:
    """(topic, times (N,) s, poses (N, 3)) of the odometry to use; topic None when none.
    ``topic``: a topic name, "auto" (the first Odometry topic, if any) or None (none)."""
    if topic is None:
        return None, np.zeros(0), np.zeros((0, 3))
    conns = [c for c in reader.connections if c.msgtype == ODOM_TYPE
             and (topic == "auto" or c.topic == topic)]
    if not conns:
        if topic != "auto":
            raise ReplayError(f"no {ODOM_TYPE} topic {topic!r} in the bag "
                              f"(topics: {sorted({c.topic for c in reader.connections})})")
        return None, np.zeros(0), np.zeros((0, 3))
    use = conns[0].topic
    times, poses = [], []
    for conn, t_ns, raw in reader.messages(connections=[c for c in conns if c.topic == use]):
        msg = reader.deserialize(raw, conn.msgtype)
        p = msg.pose.pose
        times.append(_stamp_s(msg, t_ns))
        poses.append((p.position.x, p.position.y, yaw_of(p.orientation)))
    order = np.argsort(times)
    return use, np.asarray(times)[order], np.asarray(poses, float).reshape(-1, 3)[order]


def _nearest(times: np.ndarray, t: float) -> int:
    i = int(np.searchsorted(times, t))
    if i <= 0:
        return 0
    if i >= times.size:
        return times.size - 1
    return i if times[i] - t < t - times[i - 1] else i - 1


def iter_bag_scans(path: str | Path, topic: str = "/scan",
                   pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   odom_topic: str | None = "auto",
                   stats: ReplayStats | None = None) -> Iterator[LaserScan]:
    """The LaserScan messages of ``topic`` in the bag at ``path``, in bag order.

    ``pose`` (x, y, theta): the fixed sensor pose when there is no odometry;
    ``odom_topic``: "auto" (use the bag's odometry if it has one), a topic, or None (never).
    Stamps are relative to the first scan, seq counts from 0. Messages that do not make a
    valid LaserScan (e.g. negative ranges) are skipped and counted in ``stats.skipped``.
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
        otopic, otimes, oposes = _odometry(reader, odom_topic)
        stats.odom_topic, stats.odom_messages = otopic, int(otimes.size)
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
            if otimes.size:
                x, y, th = oposes[_nearest(otimes, t)]
            else:
                x, y, th = pose
            ranges = np.asarray(msg.ranges, dtype=float)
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
                    pose=Pose2D(x=float(x), y=float(y), theta=float(th)))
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
