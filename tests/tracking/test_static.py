"""The static part of each scan keeps its outline: the published static returns and
segments cover every visible cylinder surface of a dense field to within one beam spacing,
and nothing of them lies in free space farther than that."""
from __future__ import annotations

import math

import numpy as np

from services.sensing.core import cast_rays, ray_circle_distances
from services.tracking.core import TrackingCore, TrackingParams
from shared.messages import LaserScan, Pose2D
from shared.seeding import stream_rng

R_CYL, CELL = 0.075, 0.15          # m: cylinders filling cells of a grid, neighbours touch
BEAMS, RANGE_MAX, NOISE = 720, 3.0, 0.002   # 0.5 degree beams; range noise std, m


def field(seed: int) -> np.ndarray:
    """Centres (C, 2) of cylinders in a random third of the cells of a 4 x 4 m grid, none
    within 0.6 m of the sensor."""
    rng = stream_rng(seed, "test.static.field")
    g = (np.arange(-13, 14) * CELL)
    cx, cy = np.meshgrid(g, g)
    c = np.stack([cx.ravel(), cy.ravel()], axis=1)
    c = c[np.hypot(c[:, 0], c[:, 1]) > 0.6]
    return c[rng.random(len(c)) < 0.33]


def scan_of(centres: np.ndarray, pose, k: int, rng, beams: int = BEAMS) -> LaserScan:
    inc = 2 * math.pi / beams
    ang = -math.pi + inc * np.arange(beams)
    r = cast_rays(np.array(pose[:2]), ang + pose[2], (centres, np.full(len(centres), R_CYL)), None, 2 * RANGE_MAX)
    r = r + NOISE * rng.standard_normal(beams)
    r = np.where(r >= RANGE_MAX, np.inf, r)
    return LaserScan(stamp=0.1 * k, seq=k, angle_min=-math.pi, angle_max=math.pi - inc,
                     angle_increment=inc, range_min=0.05, range_max=RANGE_MAX,
                     ranges=[float(v) for v in r], unit="m",
                     pose=Pose2D(x=float(pose[0]), y=float(pose[1]), theta=float(pose[2])))


def seg_distance(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(P,) distance of each point to the nearest segment (S, 4)."""
    a, b = seg[:, :2], seg[:, 2:]
    ab = b - a
    t = np.clip(((p[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0, 1)
    q = a[None] + t[..., None] * ab[None]
    return np.hypot(*(p[:, None] - q).transpose(2, 0, 1)).min(axis=1)


def test_static_returns_keep_the_outline_of_touching_cylinders():
    centres = field(1)
    core = TrackingCore(TrackingParams())
    rng = stream_rng(1, "test.static.noise")
    pose = (0.05, 0.02, 0.3)
    for k in range(8):
        res = core.step(scan_of(centres, pose, k, rng))
    ol = res.obstacles
    assert not any(o.motion == "moving" for o in ol.obstacles)
    assert all(o.vx == 0.0 and o.vy == 0.0 for o in ol.obstacles)   # static: no velocity
    pts, seg = np.array(ol.static_points), np.array(ol.static_segments)
    assert len(pts) > 100 and len(seg) > 50 and 0 < ol.static_sigma < 0.05
    o = np.array(pose[:2])
    spacing = 2 * math.pi / BEAMS
    # every surface point seen (rays 8x denser than the beams, between two beams that hit
    # the same cylinder: a surface the laser saw, not a sliver behind an occluding edge)
    # is near the published geometry
    fine = 8 * BEAMS
    ang = -math.pi + 2 * math.pi / fine * np.arange(fine) + pose[2]
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    dist = ray_circle_distances(o, dirs, centres, np.full(len(centres), R_CYL))   # (C, F)
    r, hit = dist.min(axis=0), dist.argmin(axis=0)
    lo, hi = hit[(np.arange(fine) // 8) * 8], hit[((np.arange(fine) // 8 + 1) % BEAMS) * 8]
    seen = (r < RANGE_MAX * 0.98) & (lo == hit) & (hi == hit)
    seen &= r[(np.arange(fine) // 8) * 8] < RANGE_MAX * 0.98
    surf = o + r[seen, None] * dirs[seen]
    d = np.minimum(np.hypot(*(surf[:, None] - pts[None]).transpose(2, 0, 1)).min(axis=1),
                   seg_distance(surf, seg))
    assert seen.sum() > 1000
    assert np.all(d <= spacing * r[seen] + 3 * NOISE), float(np.max(d / (spacing * r[seen])))
    # nothing published in free space: points and segments (sampled) near a cylinder
    samples = np.concatenate([pts] + [seg[:, :2] + f * (seg[:, 2:] - seg[:, :2])
                                      for f in (0.25, 0.5, 0.75)])
    gap = np.abs(np.hypot(*(samples[:, None] - centres[None]).transpose(2, 0, 1)) - R_CYL).min(axis=1)
    rng_s = np.hypot(*(samples - o).T)
    assert np.all(gap <= spacing * rng_s + 3 * NOISE), float(np.max(gap - spacing * rng_s))
