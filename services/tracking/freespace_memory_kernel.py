"""``FreeSpace.remember``'s returns compiled in one call (numba): the outlines of the track
table, ``freespace_kernel.own_returns`` over them, the kept returns and their distance and
beam in the view (``Frames.of``), instead of a dozen numpy calls and three gathers around
two compiled ones; and ``freespace.attribute`` (the outlines, ``nearest_outline``, the
gate and the count) in one.

The same values as those steps (copies, ``0.5 * size``, ``score > 0``, the same kernels):
the same bits (``tests/tracking/test_kernels.py``). Units: the scan's length unit, rad.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .freespace_kernel import beams_of, nearest_outline, own_returns, polar


@njit(cache=True, error_model="numpy")
def outlines(centres, radius, size, theta, score):
    """The outlines of the table's fields placed at ``centres`` (T, >= 2), as the
    free-space kernels take them (``freespace._outline_args``): centre x, y, radius, half
    extents, theta, circle (T,) each."""
    T = centres.shape[0]
    cx, cy, rad, th = np.empty(T), np.empty(T), np.empty(T), np.empty(T)
    hx, hy = np.empty(T), np.empty(T)
    circle = np.empty(T, np.bool_)
    for t in range(T):
        cx[t], cy[t], rad[t], th[t] = centres[t, 0], centres[t, 1], radius[t], theta[t]
        hx[t], hy[t] = 0.5 * size[t, 0], 0.5 * size[t, 1]
        circle[t] = score[t] > 0
    return cx, cy, rad, hx, hy, th, circle


@njit(cache=True, error_model="numpy")
def remembered(xy, starts, counts, last_detection, track_id, x, radius, size, theta, score,
               origin, dist, bear, angle0, inc, k, noise_frac, noise_abs):
    """The returns of the detections ``xy`` (``starts``, ``counts``) that ``own_returns``
    keeps for the tracks of the table (its fields ``last_detection``, ``id``, ``x``,
    ``radius``, ``size``, ``theta``, ``score``; the outlines at their states' centres),
    seen from ``origin``; ``dist``, ``bear`` (N,): the points' ``polar`` from it, or empty
    (measured here). Returns (the returns (N', 2), the track ids (U,), the index into them
    of each return (N',), the returns of each (U,), each return's distance (N',) and beam
    index in the view of ``angle0``, ``inc`` (N',))."""
    T = x.shape[0]
    cx, cy, rad, hx, hy, th, circle = outlines(x, radius, size, theta, score)
    held, ids = np.empty(T, last_detection.dtype), np.empty(T, track_id.dtype)
    for t in range(T):
        held[t], ids[t] = last_detection[t], track_id[t]
    idx, u, inv, cnt = own_returns(xy, starts, counts, held, ids, cx, cy, rad, hx, hy, th,
                                   circle, origin, dist, k, noise_frac, noise_abs)
    N = idx.size
    own = np.empty((N, 2))
    for p in range(N):
        own[p, 0], own[p, 1] = xy[idx[p], 0], xy[idx[p], 1]
    if dist.size == xy.shape[0]:
        d, b = np.empty(N), np.empty(N)
        for p in range(N):
            d[p], b[p] = dist[idx[p]], bear[idx[p]]
    else:
        d, b = polar(own, origin)
    return own, u, inv, cnt, d, beams_of(b, angle0, inc)


@njit(cache=True, error_model="numpy")
def attributed(points, tol, centres, radius, size, theta, score, gate, min_points):
    """``freespace.attribute`` of the free-space ``points`` (V, 2) (``tol`` (V,)) to the
    outlines of the table's fields placed at ``centres`` (T, 2), T >= 1: (T,) whether at
    least ``min_points`` of them are nearest to the track's outline
    (``freespace_kernel.nearest_outline``), within ``gate`` outside it and not deeper
    inside than their ``tol``."""
    T = centres.shape[0]
    cx, cy, rad, hx, hy, th, circle = outlines(centres, radius, size, theta, score)
    best, db = nearest_outline(points, cx, cy, rad, hx, hy, th, circle)
    n = np.zeros(T, np.int64)
    for v in range(best.size):
        if db[v] <= gate and db[v] >= -tol[v]:
            n[best[v]] += 1
    return n >= min_points
