"""Compiled (numba) pieces of services/planner/obstacles.py, bit for bit the numpy forms
they replace (kept there for non-finite inputs and as the tests' reference).

Imported on first use (``import services.planner.obstacles`` loads no numba).

- :func:`segment_points`: points every ``spacing`` along segments, ends included; the
  expressions of ``obstacles.segment_points_numpy`` element by element (``np.hypot``,
  ``np.ceil``, numpy's clip, ``k / n`` of the int64 counts as doubles, ``a + f (b - a)``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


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
