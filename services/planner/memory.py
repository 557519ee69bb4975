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

from shared.messages import ObstacleList

from .obstacles import ScanView, blind_cone, blind_depth


@dataclass
class MoverMemory:
    """Per planner: :meth:`update` folds in one obstacle list and returns it with the
    coasted tracks added. ``coast``: how long a vanished moving track is still avoided,
    s; ``blind_keep``: how long one lost inside the sensor's blind sector is, while its
    prediction stays there, s."""

    coast: float
    blind_keep: float = 0.0
    seen: dict[int, tuple] = field(default_factory=dict)          # id -> (stamp, track)
    blind_speed: float = 0.0       # fastest track coasted in the blind sector now, length/s

    def update(self, obstacles: ObstacleList, view: ScanView | None = None,
               near: float = 0.0) -> ObstacleList:
        """The list with the coasted tracks added. ``view``: what this list's scan saw
        (None: no new scan); a coasted track farther than ``near`` from the sensor whose
        predicted outline (centre plus extent) it saw through is dropped."""
        now = obstacles.stamp
        ids = {t.id for t in obstacles.obstacles}
        for t in obstacles.obstacles:
            if t.motion == "moving":
                self.seen[t.id] = (now, t)
        cone, sp = blind_cone(obstacles), obstacles.sensor_pose
        lost, keep = [], {}
        self.blind_speed = 0.0
        for k, (t0, t) in self.seen.items():
            lag = now - t0
            if k in ids or lag <= 0.0:
                keep[k] = (t0, t)
                continue
            x, y = t.x + t.vx * lag, t.y + t.vy * lag
            unseen = cone is not None and lag <= self.blind_keep and float(
                blind_depth(np.array([x - sp.x, y - sp.y]), cone)) > 0.0
            if lag > self.coast and not unseen:
                continue                                 # the sensor would have seen it
            if view is not None and _seen_through(view, x, y, t, near):
                continue                                 # the scan saw past where it is
            keep[k] = (t0, t)
            if unseen:
                self.blind_speed = max(self.blind_speed, math.hypot(t.vx, t.vy))
            grow = (math.hypot(t.vx, t.vy) * lag) ** 2
            lost.append(t.model_copy(update={
                "x": x, "y": y,
                "pos_cov": [t.pos_cov[0] + grow, t.pos_cov[1], t.pos_cov[2], t.pos_cov[3] + grow]}))
        self.seen = keep
        if not lost:
            return obstacles
        return obstacles.model_copy(update={"obstacles": obstacles.obstacles + lost})


def _seen_through(view: ScanView, x: float, y: float, t, near: float) -> bool:
    """True when ``view`` saw past a track ``t`` placed at (x, y): farther than ``near``
    from the sensor, and the first returns at its bearing lie beyond its far side."""
    d = math.hypot(x - view.s[0], y - view.s[1])
    ext = math.hypot(0.5 * t.length, 0.5 * t.width) if t.shape == "box" else t.radius
    if d <= near + ext:
        return False
    return bool(view.seen_through(np.array([[x, y]]), np.array([d + ext]))[0])
