"""The command guard's clearance, compiled (numba): ``guard.Scene.clearance`` in one pass,
bit for bit the numpy expressions it replaces (kept as ``tests/planner/guard_reference.py``).

Imported on the guard's first check (``import services.planner.guard`` loads no numba).

Exactness: every elementwise expression is numpy's in the same order (no fastmath, so no
fused multiply-add); ``np.minimum`` / ``np.maximum`` are written as numpy defines them
(the first operand when equal, NaN propagated); the two-term sum ``(d * d).sum(-1)`` is
``0.0 + (d0 * d0 + d1 * d1)`` as numpy adds it; minima do not depend on order.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax as _max, fmin as _min


@njit(cache=True)
def clearance(Q, points, C, h, cos, sin, r, fence, radius):
    """Least clearance (N,) of the robot disc at Q (N, S, 2) over its S samples.

    points (P, 2): static points; C (S, M, 2): the movers' centres at the samples' times,
    h (M, 2) half extents, cos / sin (M,) of their rotations, r (S, M) rounding; fence
    (4,) xmin, xmax, ymin, ymax or (0,) without one; radius: the robot's."""
    N, S = Q.shape[0], Q.shape[1]
    P, M = points.shape[0], h.shape[0]
    out = np.empty(N)
    for n in range(N):
        least = np.inf
        for s in range(S):
            x, y = Q[n, s, 0], Q[n, s, 1]
            c = np.inf
            if P:
                m = np.inf
                for p in range(P):
                    dx = x - points[p, 0]
                    dy = y - points[p, 1]
                    m = _min(m, math.sqrt(0.0 + (dx * dx + dy * dy)))
                c = _min(c, m)
            if M:
                m = np.inf
                for k in range(M):
                    dx = x - C[s, k, 0]
                    dy = y - C[s, k, 1]
                    lx = abs(cos[k] * dx + sin[k] * dy) - h[k, 0]
                    ly = abs(cos[k] * dy - sin[k] * dx) - h[k, 1]
                    v = (math.hypot(_max(lx, 0.0), _max(ly, 0.0))
                         + _min(_max(lx, ly), 0.0)) - r[s, k]
                    m = _min(m, v)
                c = _min(c, m)
            if fence.shape[0]:
                f = _min(_min(x - fence[0], fence[1] - x), _min(y - fence[2], fence[3] - y))
                c = _min(c, f)
            least = _min(least, c - radius)
        out[n] = least
    return out


@njit(cache=True)
def clearance_at(Q, points, c, v, t, h, cos, sin, r, fence, radius):
    """:func:`clearance` with the movers given at the odometry time: centres c (M, 2),
    velocities v (M, 2), rounding r (M,); at the samples' times t (S,) they are at
    c + t v (numpy's ``c[None] + t[:, None, None] * v[None]``), rounded by r + 0."""
    S, M = t.shape[0], c.shape[0]
    C = np.empty((S, M, 2))
    R = np.empty((S, M))
    for s in range(S):
        for k in range(M):
            C[s, k, 0] = c[k, 0] + t[s] * v[k, 0]
            C[s, k, 1] = c[k, 1] + t[s] * v[k, 1]
            R[s, k] = r[k] + 0.0
    return clearance(Q, points, C, h, cos, sin, R, fence, radius)
