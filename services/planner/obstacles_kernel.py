"""Compiled (numba) pieces of services/planner/obstacles.py, bit for bit the numpy forms
they replace (kept there for non-finite inputs and as the tests' reference).

Imported on first use (``import services.planner.obstacles`` loads no numba).

- :func:`segment_points`: points every ``spacing`` along segments, ends included; the
  expressions of ``obstacles.segment_points_numpy`` element by element (``np.hypot``,
  ``np.ceil``, numpy's clip, ``k / n`` of the int64 counts as doubles, ``a + f (b - a)``).
- :func:`movers_from_table`: ``Movers.from_message`` from the list's flat table
  (obstacle_table), its numpy form kept in tests/planner/setup_reference.py.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .setup_kernels import _lam_max


@njit(cache=True)
def segment_points(S, spacing):
    """Points (P, 2) every ``spacing`` along the finite segments S (K, 4) [x1, y1, x2, y2],
    ends included, at most 1000 intervals a segment."""
    K = S.shape[0]
    step = spacing if spacing > 1e-12 else 1e-12                  # max(spacing, 1e-12)
    n = np.empty(K, np.int64)
    total = 0
    for i in range(K):
        L = math.hypot(S[i, 2] - S[i, 0], S[i, 3] - S[i, 1])
        c = np.ceil(L / step)
        c = c if c > 1.0 else 1.0                                  # np.clip(., 1, 1000)
        c = c if c < 1000.0 else 1000.0
        n[i] = int(c)
        total += n[i] + 1
    out = np.empty((total, 2))
    j = 0
    for i in range(K):
        ax, ay = S[i, 0], S[i, 1]
        dx, dy = S[i, 2] - ax, S[i, 3] - ay
        fn = float(n[i])
        for k in range(n[i] + 1):
            f = float(k) / fn
            out[j, 0] = ax + f * dx
            out[j, 1] = ay + f * dy
            j += 1
    return out


@njit(cache=True)
def movers_from_table(A, lag, use_unconfirmed, velocity_hits, moving_only):
    """``Movers.from_message``'s arrays from a track table A (n, 21) (obstacle_table):
    c, v, h (M, 2), theta, r, var_p, var_v (M,), static (M,) bool; a moving row seen in
    fewer than ``velocity_hits`` scans keeps its place, its speed squared added to its
    velocity variance. ``moving_only``: the rows not called static only."""
    n = A.shape[0]
    M = 0
    for i in range(n):
        if (use_unconfirmed or A[i, 17] != 0.0) and not (moving_only and A[i, 18] != 0.0):
            M += 1
    c, v, h = np.empty((M, 2)), np.empty((M, 2)), np.empty((M, 2))
    theta, r, var_p, var_v = np.empty(M), np.empty(M), np.empty(M), np.empty(M)
    static = np.empty(M, np.bool_)
    j = 0
    for i in range(n):
        if not (use_unconfirmed or A[i, 17] != 0.0) or (moving_only and A[i, 18] != 0.0):
            continue
        vx, vy = A[i, 3], A[i, 4]
        young = A[i, 19] != 0.0 and 0.0 < A[i, 20] and A[i, 20] < velocity_hits
        lam = _lam_max(A[i, 13], A[i, 14], A[i, 15], A[i, 16])
        var_v[j] = lam + (vx * vx + vy * vy) if young else lam + 0.0
        if young:
            vx = vy = 0.0
        v[j, 0], v[j, 1] = vx, vy
        c[j, 0] = A[i, 1] + vx * lag
        c[j, 1] = A[i, 2] + vy * lag
        box = A[i, 0] == 2.0
        h[j, 0] = 0.5 * A[i, 6] if box else 0.0
        h[j, 1] = 0.5 * A[i, 7] if box else 0.0
        r[j] = 0.0 if box else A[i, 5]
        theta[j] = A[i, 8]
        var_p[j] = _lam_max(A[i, 9], A[i, 10], A[i, 11], A[i, 12])
        static[j] = A[i, 18] != 0.0
        j += 1
    return c, v, h, theta, r, var_p, var_v, static
