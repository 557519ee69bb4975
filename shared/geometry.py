"""Vectorised planar geometry: signed distances from points to circles and to rotated
rectangles (boxes). Negative inside, zero on the boundary, positive outside.

Shapes are given as arrays so that many points x many shapes are one numpy expression:
points (P, 2); circles centres (C, 2) and radii (C,); boxes centres (B, 2), half extents
(B, 2) along the box's own axes, and rotation theta (B,), rad. Results are (P, C) / (P, B).
"""
from __future__ import annotations

import numpy as np


def circle_sdf(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Signed distance (P, C) from each point to each circle's boundary."""
    p = np.asarray(points, float).reshape(-1, 2)
    c = np.asarray(centres, float).reshape(-1, 2)
    d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1])
    return d - np.asarray(radii, float).reshape(1, -1)


def box_sdf(points: np.ndarray, centres: np.ndarray, half: np.ndarray,
            theta: np.ndarray) -> np.ndarray:
    """Signed distance (P, B) from each point to each rotated box's boundary."""
    p = np.asarray(points, float).reshape(-1, 2)
    c = np.asarray(centres, float).reshape(-1, 2)
    h = np.asarray(half, float).reshape(-1, 2)
    th = np.asarray(theta, float).reshape(-1)
    cos, sin = np.cos(th)[None, :], np.sin(th)[None, :]
    dx = p[:, None, 0] - c[None, :, 0]
    dy = p[:, None, 1] - c[None, :, 1]
    # rotate into each box's frame: R(-theta) @ (p - c)
    lx = np.abs(cos * dx + sin * dy) - h[None, :, 0]
    ly = np.abs(-sin * dx + cos * dy) - h[None, :, 1]
    outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    inside = np.minimum(np.maximum(lx, ly), 0.0)
    return outside + inside


def bounds_sdf(points: np.ndarray, xmin: float, xmax: float, ymin: float,
               ymax: float) -> np.ndarray:
    """Distance (P,) from each point to the nearest wall of the box [xmin,xmax]x[ymin,ymax],
    positive inside the area, negative outside."""
    p = np.asarray(points, float).reshape(-1, 2)
    return np.minimum.reduce([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin, ymax - p[:, 1]])


def segment_point_distance(a: np.ndarray, b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance (P,) from each point to the segment a-b (a, b of shape (2,))."""
    a = np.asarray(a, float)
    ab = np.asarray(b, float) - a
    p = np.asarray(points, float).reshape(-1, 2)
    denom = float(ab @ ab)
    t = np.zeros(len(p)) if denom == 0.0 else np.clip(((p - a) @ ab) / denom, 0.0, 1.0)
    closest = a[None, :] + t[:, None] * ab[None, :]
    return np.hypot(*(p - closest).T)
