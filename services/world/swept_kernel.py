"""The world's swept clearance, compiled (numba): ``WorldCore._swept`` (robot disc against
every circle and rotated box over the sub-steps of a step) in one pass, bit for bit the
numpy expressions of ``segment_origin_distance`` / ``segment_box_signed`` (kept as
``tests/world/swept_reference.py``).

Imported on the first step of a world (``import services.world.core`` loads no numba).

Exactness: each elementwise expression is numpy's in the same order (no fastmath);
``np.minimum`` / ``np.maximum`` as numpy defines them (the first operand when equal, NaN
propagated), ``np.clip`` as numpy's clip loop (NaN kept, else ``x > lo ? x : lo`` then
``x < hi ? x : hi``); a two-term ``sum(-1)`` is ``0.0 + (x0 + x1)`` as numpy adds it;
the minimum over the four corners does not depend on order.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax as _max, fmin as _min


@njit(cache=True)
def _clip01(x):
    """np.clip(x, 0.0, 1.0) for a float."""
    if x != x:
        return x
    x = x if x > 0.0 else 0.0
    return x if x < 1.0 else 1.0


@njit(cache=True)
def _origin_distance(ax, ay, bx, by):
    """segment_origin_distance of one segment a-b."""
    dx = bx - ax
    dy = by - ay
    dd = 0.0 + (dx * dx + dy * dy)
    s = _clip01(-(0.0 + (ax * dx + ay * dy)) / (dd if dd > 0 else 1.0))
    return math.hypot(ax + s * dx, ay + s * dy)


@njit(cache=True)
def _box_local(px, py, hx, hy):
    """box_sdf_local of one point."""
    qx = abs(px) - hx
    qy = abs(py) - hy
    return math.hypot(_max(qx, 0.0), _max(qy, 0.0)) + _min(_max(qx, qy), 0.0)


@njit(cache=True)
def _slab(a, b, h):
    """(t_lo, t_hi) of one axis of segment_box_signed."""
    d = b - a
    if d == 0.0:
        if abs(a) <= h:
            return -np.inf, np.inf
        return np.inf, -np.inf
    inv = 1.0 / d
    t1 = (-h - a) * inv
    t2 = (h - a) * inv
    return _min(t1, t2), _max(t1, t2)


@njit(cache=True)
def _box_signed(ax, ay, bx, by, hx, hy):
    """segment_box_signed of one segment a-b in the box's frame, half sizes (hx, hy)."""
    lo0, hi0 = _slab(ax, bx, hx)
    lo1, hi1 = _slab(ay, by, hy)
    t_min = _max(_max(lo0, lo1), 0.0)
    t_max = _min(_min(hi0, hi1), 1.0)
    sa = _box_local(ax, ay, hx, hy)
    sb = _box_local(bx, by, hx, hy)
    if t_min <= t_max:
        return _min(0.0, _min(sa, sb))
    corner = np.inf
    for k in range(4):
        cx = hx if k < 2 else -hx                   # signs (1, 1), (1, -1), (-1, -1), (-1, 1)
        cy = hy if (k == 0 or k == 3) else -hy
        corner = _min(corner, _origin_distance(ax - cx, ay - cy, bx - cx, by - cy))
    return _min(_min(sa, sb), corner)


@njit(cache=True)
def swept(R, P, ci, c_rad, bi, b_cos, b_sin, b_half, radius):
    """Signed clearance (n, N) of the robot disc moving through R (n+1, 2) and the
    obstacles through P (n+1, N, 2): circles ci (radii c_rad), boxes bi (rotation
    b_cos / b_sin, half sizes b_half (B, 2)); ``WorldCore._swept``."""
    n = R.shape[0] - 1
    out = np.empty((n, P.shape[1]))
    for k in range(n):
        for j in range(ci.shape[0]):
            i = ci[j]
            ax = R[k, 0] - P[k, i, 0]
            ay = R[k, 1] - P[k, i, 1]
            bx = R[k + 1, 0] - P[k + 1, i, 0]
            by = R[k + 1, 1] - P[k + 1, i, 1]
            out[k, i] = (_origin_distance(ax, ay, bx, by) - c_rad[j]) - radius
        for j in range(bi.shape[0]):
            i = bi[j]
            c, s = b_cos[j], b_sin[j]
            rx = R[k, 0] - P[k, i, 0]
            ry = R[k, 1] - P[k, i, 1]
            ax = c * rx + s * ry                     # R(-theta) (p - c)
            ay = -s * rx + c * ry
            rx = R[k + 1, 0] - P[k + 1, i, 0]
            ry = R[k + 1, 1] - P[k + 1, i, 1]
            bx = c * rx + s * ry
            by = -s * rx + c * ry
            out[k, i] = _box_signed(ax, ay, bx, by, b_half[j, 0], b_half[j, 1]) - radius
    return out
