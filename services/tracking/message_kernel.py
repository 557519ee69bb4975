"""The numbers of the track messages compiled (numba): one pass over the published rows of
the track table instead of a dozen numpy calls. Copies only (no arithmetic), so the
published numbers are the table's bits; ``tests/tracking/test_track_kernels.py`` compares
the messages with the numpy version's (``tests/tracking/reference_tracks.py``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def obstacle_numbers(x, P, radius, size, theta, score, moving, ids, age, hits, approaching,
                     confirmed):
    """Per row: x y vx vy pos_cov(4) vel_cov(4) radius length width theta (T, 16) (a
    static track's velocity 0; a circle's length, width and theta 0), id age hits and the
    flags moving, circle, approaching, confirmed as 0 / 1 (T, 7), and whether every number
    is finite and every extent, id, age and count >= 0."""
    T = x.shape[0]
    num = np.empty((T, 16))
    ints = np.empty((T, 7), np.int64)
    ok = True
    for t in range(T):
        num[t, 0], num[t, 1] = x[t, 0], x[t, 1]
        if moving[t]:
            num[t, 2], num[t, 3] = x[t, 2], x[t, 3]
        else:
            num[t, 2], num[t, 3] = 0.0, 0.0
        for a in range(2):
            for b in range(2):
                num[t, 4 + 2 * a + b] = P[t, a, b]
                num[t, 8 + 2 * a + b] = P[t, 2 + a, 2 + b]
        num[t, 12] = radius[t]
        if score[t] > 0:
            num[t, 13], num[t, 14], num[t, 15] = 0.0, 0.0, 0.0
        else:
            num[t, 13], num[t, 14], num[t, 15] = size[t, 0], size[t, 1], theta[t]
        ints[t, 0], ints[t, 1], ints[t, 2] = ids[t], age[t], hits[t]
        ints[t, 3] = 1 if moving[t] else 0
        ints[t, 4] = 1 if score[t] > 0 else 0
        ints[t, 5] = 1 if approaching[t] else 0
        ints[t, 6] = 1 if confirmed[t] else 0
        for k in range(16):
            ok = ok and math.isfinite(num[t, k])
        ok = ok and num[t, 12] >= 0.0 and num[t, 13] >= 0.0 and num[t, 14] >= 0.0
        ok = ok and ids[t] >= 0 and age[t] >= 0 and hits[t] >= 0
    return num, ints, ok
