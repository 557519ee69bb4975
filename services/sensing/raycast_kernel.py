"""The laser's ray casting against rotated boxes, compiled (numba): the nearest box hit
of every beam in one pass, bit for bit ``ray_box_distances(...).min(axis=0)`` (the numpy
form stays in services/sensing/core.py: the reference of tests/sensing/test_raycast_kernel.py).

Imported on the first scan with boxes (``import services.sensing.core`` loads no numba).
The circles stay numpy: their ``f @ dirs.T`` is a BLAS product (fused multiply-adds whose
bits a plain loop does not give).

Exactness: each elementwise expression is numpy's in the same order (no fastmath; numpy's
error model: 1 / 0 is inf), ``np.minimum`` / ``np.maximum`` as numpy defines them (the
first operand when equal, NaN propagated), the minimum over boxes in numpy's order of an
axis-0 reduction (box 0, then 1, ...).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from shared.npsum import fmax as _max, fmin as _min


@njit(cache=True, error_model="numpy")
def nearest_box_hits(origin, dirs, centres, half, cos, sin):
    """Per beam (B,), the least of ``ray_box_distances(origin, dirs, centres, half,
    theta)`` over the K >= 1 boxes (cos / sin of theta given)."""
    B, K = dirs.shape[0], centres.shape[0]
    out = np.empty(B)
    for k in range(K):
        c, s = cos[k], sin[k]
        rx = origin[0] - centres[k, 0]
        ry = origin[1] - centres[k, 1]
        ox = c * rx + s * ry                            # o' = R(-theta) (o - c)
        oy = -s * rx + c * ry
        hx, hy = half[k, 0], half[k, 1]
        inside = abs(ox) <= hx and abs(oy) <= hy
        for b in range(B):
            ux, uy = dirs[b, 0], dirs[b, 1]
            if inside:
                t = 0.0
            else:
                ix = 1.0 / (c * ux + s * uy)            # d' = R(-theta) d, slabs
                iy = 1.0 / (-s * ux + c * uy)
                x1, x2 = (-hx - ox) * ix, (hx - ox) * ix
                y1, y2 = (-hy - oy) * iy, (hy - oy) * iy
                t_enter = _max(_min(x1, x2), _min(y1, y2))
                t_exit = _min(_max(x1, x2), _max(y1, y2))
                t = t_enter if (t_enter <= t_exit and t_enter >= 0.0) else np.inf
            out[b] = t if k == 0 else _min(out[b], t)
    return out
