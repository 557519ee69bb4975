"""The numpy form of ``cast_unit_rays`` before its boxes were compiled: the reference of
tests/sensing/test_raycast_kernel.py."""
from __future__ import annotations

import numpy as np

from services.sensing.core import ray_box_distances, ray_circle_distances


def cast_unit_rays(origin, dirs, circles, boxes, range_max: float) -> np.ndarray:
    o = np.asarray(origin, float).reshape(2)
    best = np.full(dirs.shape[0], np.inf)
    if circles is not None and len(circles[1]):
        c, r = np.asarray(circles[0], float).reshape(-1, 2), np.asarray(circles[1], float).reshape(-1)
        near = np.hypot(*(c - o).T) - r <= range_max
        if near.any():
            best = np.minimum(best, ray_circle_distances(o, dirs, c[near], r[near]).min(axis=0))
    if boxes is not None and len(boxes[2]):
        c = np.asarray(boxes[0], float).reshape(-1, 2)
        h = np.asarray(boxes[1], float).reshape(-1, 2)
        th = np.asarray(boxes[2], float).reshape(-1)
        near = np.hypot(*(c - o).T) - np.hypot(*h.T) <= range_max
        if near.any():
            best = np.minimum(best, ray_box_distances(o, dirs, c[near], h[near], th[near]).min(axis=0))
    return np.where(best <= range_max, best, np.inf)
