"""Tracking service shell: subscribes to the scan (newest only), publishes obstacles and
the ring sensor state. All logic is in :mod:`services.tracking.core`.

Run (shared/run.py): scans of another run are refused (``foreign_run``), never reset on;
what it publishes carries the run of the scan. A re-bind (a service started without a run
id whose run went silent) starts the tracker afresh."""
from __future__ import annotations

import logging
import threading
from typing import Any, ClassVar

from pydantic import Field

from shared.bus import Bus
from shared.log import setup_logging
from shared.messages import LaserScan, Odometry
from shared.node import install_stop_signals, open_bus, run_node
from shared.run import RunGate
from shared.settings import ServiceSettings
from shared.topics import OBSTACLES, ODOM, RINGS, SCAN

from .core import TrackingCore, TrackingParams

log = logging.getLogger("goanav.tracking")


class Settings(ServiceSettings, TrackingParams):
    """Tracking service settings: the robot, Zenoh, and every tracker parameter
    (:class:`services.tracking.core.TrackingParams`; units in docs/tracking.md)."""

    service: ClassVar[str] = "tracking"
    robot_wait_scans: int = Field(
        5, ge=0, description="scans (distinct seq) held back until the robot's odometry "
        "says its scale, before tracking without it (a sensor with no odometry); counted "
        "in scans, not in wall time, so a lockstep run does not depend on the load")


class TrackingNode:
    """Runs the core on each scan and publishes what it returns."""

    def __init__(self, bus: Bus, settings: Settings | TrackingParams | None = None):
        self.bus = bus
        self.params = settings if settings is not None else TrackingParams()
        self.core = TrackingCore(self.params)
        self.gate = RunGate(getattr(self.params, "run", ""),
                            silence_s=getattr(self.params, "run_silence_s", 10.0),
                            on_rebind=lambda old, new: self.restart())
        self.pub_obstacles = self.gate.publisher(bus, OBSTACLES)
        self.pub_rings = (self.gate.publisher(bus, RINGS) if self.core.params.publish_rings
                          else None)
        self.sub = bus.subscribe(SCAN, self.gate.guard(self.on_scan), depth=1)  # newest only
        # the robot's radius and speed: the length settings' scale (services/tracking/scale.py)
        self.sub_odom = bus.subscribe(ODOM, self.gate.guard(self.on_odom), depth=1)
        self._last = None  # the last ObstacleList published
        self._wait_scans = int(getattr(self.params, "robot_wait_scans", 0))
        self._robot_known = self.params.robot_scale() is not None
        self._held: LaserScan | None = None   # the newest scan, before the robot is known
        self._held_seqs: set[tuple[int, float]] = set()   # (seq, stamp) of held scans

    def restart(self) -> None:
        """A new run: a fresh tracker."""
        self.core = TrackingCore(self.params)
        self._last = None
        self._robot_known = self.params.robot_scale() is not None
        self._held, self._held_seqs = None, set()

    def on_odom(self, odom: Odometry) -> None:
        self.core.set_robot(odom)
        self._robot_known = True
        held, self._held = self._held, None
        if held is not None:
            self._track(held)

    def on_scan(self, scan: LaserScan) -> None:
        """Track the scan; until the robot's scale is known (its odometry), hold the newest
        scan back, for at most ``robot_wait_scans`` distinct scans: the first scans of a
        run are then tracked as the composed cores track them, whichever of odometry and
        scan arrived first."""
        key = (scan.seq, scan.stamp)                    # a repeated step is one scan
        if not self._robot_known and len(self._held_seqs | {key}) <= self._wait_scans:
            self._held_seqs.add(key)
            self._held = scan
            return
        self._held = None
        self._track(scan)

    def _track(self, scan: LaserScan) -> None:
        res = self.core.step(scan)
        if res is None:
            # not newer than the last one: counted in core.stats.stale. A repeat of the
            # step just handled (lockstep start-up, where the world repeats step 0) is
            # answered with the same obstacles again, so that a late planner is not
            # left waiting; the tracks are not updated twice.
            last = self._last
            if last is not None and scan.seq >= 0 and scan.seq == last.seq:
                self.pub_obstacles.put(last)
            return
        self._last = res.obstacles
        self.pub_obstacles.put(res.obstacles)
        if self.pub_rings is not None and res.rings is not None:
            self.pub_rings.put(res.rings)

    def health_extra(self) -> dict[str, Any]:
        """The run this service serves, for health replies (``goanav status``)."""
        return self.gate.status()

    def stats(self) -> dict:
        return {"core": self.core.stats.as_dict(), "tracker": dict(self.core.tracker.stats),
                "run": self.gate.status(), "bus": self.bus.stats.as_dict()}


def main(settings: Settings | None = None, stop: threading.Event | None = None) -> int:
    """Run the tracking service until ``stop`` is set (or SIGINT / SIGTERM). Returns 0
    after a clean stop, 1 when the Zenoh session cannot be opened."""
    settings = settings or Settings()
    setup_logging("tracking", settings.log_level)
    stop = stop or threading.Event()
    install_stop_signals(stop)
    bus = open_bus(settings, "tracking", log)
    if bus is None:
        return 1
    with bus:
        node = TrackingNode(bus, settings)
        log.info("tracking %s: classifier %s, defaults from the data%s", SCAN.key(settings.robot),
                 settings.classifier, f" (deprecated preset {settings.preset})"
                 if settings.preset else "")
        run_node(bus, node, stop)
        log.info("tracking stopped: %s", node.stats()["core"])
    return 0
