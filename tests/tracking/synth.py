"""Synthetic laser scans for the tracking tests: ray casting circles and boxes (numpy)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.messages import LaserScan, Pose2D


@dataclass
class Circle:
    x: float
    y: float
    r: float
    vx: float = 0.0
    vy: float = 0.0

    def at(self, t: float) -> "Circle":
        return Circle(self.x + self.vx * t, self.y + self.vy * t, self.r, self.vx, self.vy)


@dataclass
class Box:
    x: float
    y: float
    length: float
    width: float
    theta: float = 0.0
    vx: float = 0.0
    vy: float = 0.0

    def at(self, t: float) -> "Box":
        return Box(self.x + self.vx * t, self.y + self.vy * t, self.length, self.width,
                   self.theta, self.vx, self.vy)


def ray_cast(ox: float, oy: float, angles: np.ndarray, shapes) -> np.ndarray:
    """Distance along each world-frame ray to the nearest shape (inf when none)."""
    dx, dy = np.cos(angles), np.sin(angles)
    best = np.full(angles.shape, np.inf)
    for s in shapes:
        if isinstance(s, Circle):
            fx, fy = s.x - ox, s.y - oy
            b = fx * dx + fy * dy
            c2 = fx * fx + fy * fy - s.r * s.r
            disc = b * b - c2
            t = b - np.sqrt(np.maximum(disc, 0.0))
            ok = (disc >= 0) & (t > 0)
        else:
            c, sn = math.cos(s.theta), math.sin(s.theta)
            # ray in the box frame
            px, py = c * (ox - s.x) + sn * (oy - s.y), -sn * (ox - s.x) + c * (oy - s.y)
            ux, uy = c * dx + sn * dy, -sn * dx + c * dy
            hx, hy = s.length / 2, s.width / 2
            with np.errstate(divide="ignore", invalid="ignore"):
                t1x, t2x = (-hx - px) / ux, (hx - px) / ux
                t1y, t2y = (-hy - py) / uy, (hy - py) / uy
            tmin = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
            tmax = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
            t = tmin
            ok = (tmax >= tmin) & (tmin > 0) & np.isfinite(tmin)
        best = np.where(ok & (t < best), t, best)
    return best


def make_scan(shapes, pose=(0.0, 0.0, 0.0), stamp=0.0, seq=0, beams=360, fov_deg=360.0,
              range_min=0.1, range_max=25.0, noise=0.0, rng=None) -> LaserScan:
    """A LaserScan of ``shapes`` seen from ``pose``; ``noise``: range std as a fraction."""
    fov = math.radians(fov_deg)
    if fov_deg >= 360.0:
        inc = 2 * math.pi / beams
        amin = -math.pi
    else:
        inc = fov / (beams - 1)
        amin = -fov / 2
    amax = amin + (beams - 1) * inc
    ang = amin + np.arange(beams) * inc
    r = ray_cast(pose[0], pose[1], ang + pose[2], shapes)
    if noise and rng is not None:
        r = r * (1.0 + noise * rng.standard_normal(beams))
    r = np.where(r >= range_max, np.inf, r)
    return LaserScan(stamp=float(stamp), seq=int(seq), angle_min=amin, angle_max=amax,
                     angle_increment=inc, range_min=range_min, range_max=range_max,
                     ranges=[float(v) for v in r],
                     pose=Pose2D(x=float(pose[0]), y=float(pose[1]), theta=float(pose[2])))


def circle_detections(centres, radius=1.0, std=0.05, origin=(0.0, 0.0)):
    """Circle Detections at ``centres`` with R = std^2 I (no returns kept)."""
    from services.tracking.segmentation import Clusters, Detections

    c = np.asarray(centres, float).reshape(-1, 2)
    k = c.shape[0]
    e = np.zeros(0, np.intp)
    R = np.tile(np.eye(2) * std * std, (k, 1, 1))
    r = np.broadcast_to(np.asarray(radius, float), (k,)).copy()
    o = np.asarray(origin, float)
    rng = np.hypot(*(c - o).T)
    return Detections(centre=c, is_circle=np.ones(k, bool), radius=r, length=2 * r,
                      width=2 * r, theta=np.zeros(k), rms=np.zeros(k), n=np.full(k, 10),
                      range=rng, nearest=rng - r, R=R, clusters=Clusters(e, e, e, e),
                      xy=np.zeros((0, 2)), origin=o)


def cm_params(**kw):
    """Tracker settings for the synthetic scenes (the paper's scale: a robot of radius 1.5
    and maximum speed 5 length units/s), every default filled."""
    from services.tracking.core import TrackingParams
    return TrackingParams(**{"robot_radius": 1.5, "robot_max_speed": 5.0, **kw}).resolved()[0]
