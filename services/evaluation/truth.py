"""True perception for evaluation: the obstacle list a perfect tracker would give.

``goanav bench --perception truth`` hands the planner this list, built from the world's
WorldTruth, instead of the tracker's. It is an evaluation tool only (no service has it as
a default): comparing the same seeds with tracked and with true perception splits the
failures into those the tracker caused and those the planner caused.

Each true obstacle becomes a confirmed track with its exact centre and velocity (zero
covariance): a circle as a circle, a rectangle as a box (length along theta = its width,
across = its height, radius = its circumradius); ``motion`` is "moving" when the truth
says the obstacle's motion model is not static. Like the laser, it sees only obstacles
whose surface is within the scan's ``range_max`` of the sensor (no occlusion: what a
tracker could have seen at best).
"""
from __future__ import annotations

import math

from shared import messages as m

PERCEPTIONS = ("tracked", "truth")
"""What the planner is given: the tracker's obstacle list, or :func:`obstacles_from_truth`."""

SEEN_ALL_ALONG = 1_000_000
"""``age`` and ``hits`` of a true obstacle: a perfect tracker has seen it all along, so a
planner that distrusts the velocity of a young track (goa-mpc's ``velocity_hits``) follows
the exact one."""


def _track(o: m.ObstacleTruth) -> m.TrackedObstacle:
    common = dict(id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy,
                  motion="moving" if o.moving else "static", age=SEEN_ALL_ALONG,
                  hits=SEEN_ALL_ALONG, confirmed=True)
    if o.shape == "circle":
        return m.TrackedObstacle.model_construct(shape="circle", radius=o.radius, **common,
                                                 pos_cov=[0.0] * 4, vel_cov=[0.0] * 4)
    return m.TrackedObstacle.model_construct(
        shape="box", radius=0.5 * math.hypot(o.width, o.height), length=o.width,
        width=o.height, theta=o.theta, pos_cov=[0.0] * 4, vel_cov=[0.0] * 4, **common)


def _surface_distance(o: m.ObstacleTruth, x: float, y: float) -> float:
    """Distance from (x, y) to the obstacle's surface (0 inside), length unit."""
    dx, dy = x - o.x, y - o.y
    if o.shape == "circle":
        return max(0.0, math.hypot(dx, dy) - o.radius)
    c, s = math.cos(o.theta), math.sin(o.theta)
    u, v = abs(c * dx + s * dy) - 0.5 * o.width, abs(-s * dx + c * dy) - 0.5 * o.height
    return math.hypot(max(u, 0.0), max(v, 0.0))


def obstacles_from_truth(truth: m.WorldTruth, scan: m.LaserScan) -> m.ObstacleList:
    """The ObstacleList of ``truth`` as seen from ``scan``'s pose (stamp, frame, range)."""
    px, py = scan.pose.x, scan.pose.y
    tracks = [_track(o) for o in truth.obstacles
              if _surface_distance(o, px, py) <= scan.range_max]
    return m.ObstacleList(run=scan.run, stamp=scan.stamp, seq=scan.seq, classifier="truth",
                          sensor_pose=scan.pose, range_max=scan.range_max, obstacles=tracks,
                          unit=truth.unit)
