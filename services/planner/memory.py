"""What a trajectory planner remembers of the movers between obstacle lists: coasting.

A moving track the tracker drops (merged, occluded) is still avoided for ``coast`` s,
predicted from where it was last seen (x + v lag) with its position variance grown by
(|v| lag)^2. A track whose prediction lies in the sector the sensor does not see (a
person the robot overtook, now walking behind it; the list's ``fov``) is not gone, only
unseen: it is coasted for as long as its prediction stays there (at most ``blind_keep``
s), and dropped once the prediction comes back into view, where the sensor would have
seen it. A coasted track whose predicted outline the newest scan saw through (the
beams at its bearing went past it: ``obstacles.ScanView``) is dropped too: nothing is
there. This ends a short-lived mover of a wrong velocity (a leg track born and lost within
a few scans) at once, where coasting it for ``coast`` s with its growing variance would
put a phantom across the robot's way.

Pure: no I/O, no clock (times are the lists' stamps). Lengths in the list's unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.messages import Bounds, ObstacleList

from .obstacles import ScanView, blind_cone, blind_depth, fold


@dataclass
class MoverMemory:
    """Per planner: :meth:`update` folds in one obstacle list and returns it with the
    coasted tracks added. ``coast``: how long a vanished moving track is still avoided,
    s; ``blind_keep``: how long one lost inside the sensor's blind sector is, while its
    prediction stays there, s."""

    coast: float
    blind_keep: float = 0.0
    seen: dict[int, tuple] = field(default_factory=dict)          # id -> (stamp, track)

    def update(self, obstacles: ObstacleList, view: ScanView | None = None,
               near: float = 0.0, fence: Bounds | None = None) -> ObstacleList:
        """The list with the coasted tracks added. ``view``: what this list's scan saw
        (None: no new scan); a coasted track farther than ``near`` from the sensor whose
        predicted outline (centre plus extent) it saw through is dropped. ``fence``: the
        operating area; a coasted track is predicted bouncing off it (as the horizon's
        predictions are, ``obstacles.Movers.centres``): a person who walked into the
        blind sector towards an end of the area comes back from it."""
        now = obstacles.stamp
        ids = {t.id for t in obstacles.obstacles}
        for t in obstacles.obstacles:
            if t.motion == "moving":
                self.seen[t.id] = (now, t)
        cone, sp = blind_cone(obstacles), obstacles.sensor_pose
        lost, keep = [], {}
        for k, (t0, t) in self.seen.items():
            lag = now - t0
            if k in ids or lag <= 0.0:
                keep[k] = (t0, t)
                continue
            x, y, vx, vy = coasted(t, lag, fence)
            unseen = cone is not None and lag <= self.blind_keep and float(
                blind_depth(np.array([x - sp.x, y - sp.y]), cone)) > 0.0
            if lag > self.coast and not unseen:
                continue                                 # the sensor would have seen it
            if view is not None and _seen_through(view, x, y, t, near):
                continue                                 # the scan saw past where it is
            keep[k] = (t0, t)
            grow = (math.hypot(t.vx, t.vy) * lag) ** 2
            lost.append(t.model_copy(update={
                "x": x, "y": y, "vx": vx, "vy": vy,
                "pos_cov": [t.pos_cov[0] + grow, t.pos_cov[1], t.pos_cov[2], t.pos_cov[3] + grow]}))
        self.seen = keep
        if not lost:
            return obstacles
        return obstacles.model_copy(update={"obstacles": obstacles.obstacles + lost})


def coasted(t, lag: float, fence: Bounds | None) -> tuple[float, float, float, float]:
    """(x, y, vx, vy) of track ``t`` predicted ``lag`` s on at its velocity, reflected
    off ``fence`` (its axis-aligned reach inside, as ``Movers.centres``; None: straight)."""
    x, y, vx, vy = t.x + t.vx * lag, t.y + t.vy * lag, t.vx, t.vy
    if fence is None or (vx == 0.0 and vy == 0.0):
        return x, y, vx, vy
    half = (0.5 * math.hypot(t.length, t.width) if t.shape == "box" else t.radius)
    lo = np.array([fence.xmin + half, fence.ymin + half])
    hi = np.maximum(np.array([fence.xmax - half, fence.ymax - half]), lo)
    p = np.array([x, y])
    q = fold(p, lo, hi)
    span = np.maximum(hi - lo, 1e-12)
    flip = np.mod(p - lo, 2.0 * span) > span                    # an odd number of bounces
    v = np.where(flip, -np.array([vx, vy]), np.array([vx, vy]))
    return float(q[0]), float(q[1]), float(v[0]), float(v[1])


def _seen_through(view: ScanView, x: float, y: float, t, near: float) -> bool:
    """True when ``view`` saw past a track ``t`` placed at (x, y): farther than ``near``
    from the sensor, and the first returns at its bearing lie beyond its far side."""
    d = math.hypot(x - view.s[0], y - view.s[1])
    ext = math.hypot(0.5 * t.length, 0.5 * t.width) if t.shape == "box" else t.radius
    if d <= near + ext:
        return False
    return bool(view.seen_through(np.array([[x, y]]), np.array([d + ext]))[0])
