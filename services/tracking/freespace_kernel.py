"""The free-space test compiled (numba): ``freespace.in_free_space`` and the nearest track
outline of each point (``freespace.outline_distance`` and its argmin), in one pass over
the points.

The same elementwise expressions as the numpy versions (kept in
``tests/tracking/reference_numpy.py``; the signed distances of ``shared.geometry``'s
``circle_sdf`` and ``box_sdf``), numpy's ``maximum`` / ``minimum`` and ``argmin``
semantics (the first of equal values, NaN propagated), no fast-math: the same bits
(``tests/tracking/test_kernels.py``). Units: the scan's length unit, rad.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin

TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def _fill(r, fill):
    """A reading, or ``fill`` where there was no return (not finite)."""
    return r if math.isfinite(r) else fill


@njit(cache=True, error_model="numpy")
def free_mask(ranges, origin, angle0, inc, range_max, full_circle, xy, k, noise_frac,
              noise_abs, no_return_free):
    """``freespace.in_free_space`` of the points ``xy`` (N, 2) against one scan's view
    (``ranges`` (n,), +inf for no return; ``angle0``, ``inc``, ``range_max``,
    ``full_circle``): (N,) booleans."""
    N, n = xy.shape[0], ranges.size
    out = np.zeros(N, np.bool_)
    if N == 0 or n == 0 or inc == 0:
        return out
    fill = range_max if no_return_free else 0.0
    km = k * math.sqrt(2.0)
    for p in range(N):
        dx, dy = xy[p, 0] - origin[0], xy[p, 1] - origin[1]
        dist = math.hypot(dx, dy)
        b = math.atan2(dy, dx)
        if inc > 0:
            fi = np.mod(b - angle0, TWO_PI) / inc
        else:
            fi = -np.mod(angle0 - b, TWO_PI) / inc
        i0 = np.int64(math.floor(fi))
        inside = True
        if not full_circle:
            inside = i0 - 1 >= 0 and i0 + 2 < n
        # the nearest of the four beams bracketing the bearing (no return: fill)
        if i0 >= 1 and i0 + 2 < n:
            rmin = _fill(ranges[i0 - 1], fill)
            rmin = fmin(rmin, _fill(ranges[i0], fill))
            rmin = fmin(rmin, _fill(ranges[i0 + 1], fill))
            rmin = fmin(rmin, _fill(ranges[i0 + 2], fill))
        else:
            rmin = 0.0
            for o in range(4):
                i = i0 - 1 + o
                if full_circle:
                    i = i % n
                else:
                    i = min(max(i, 0), n - 1)
                r = _fill(ranges[i], fill)
                rmin = r if o == 0 else fmin(rmin, r)
        sig = noise_frac * dist + noise_abs
        out[p] = inside and dist + km * sig < rmin and dist + k * sig < range_max
    return out


@njit(cache=True, error_model="numpy")
def _signed(px, py, cx, cy, radius, hx, hy, cs, sn, circle):
    """Signed distance of (px, py) to one outline (``circle_sdf`` / ``box_sdf``)."""
    dx, dy = px - cx, py - cy
    if circle:
        return math.hypot(dx, dy) - radius
    lx = abs(cs * dx + sn * dy) - hx
    ly = abs(-sn * dx + cs * dy) - hy
    return math.hypot(fmax(lx, 0.0), fmax(ly, 0.0)) + fmin(fmax(lx, ly), 0.0)


@njit(cache=True, error_model="numpy")
def _prepare(radius, hx, hy, theta, circle):
    """cos, sin of each track's theta and the radius of its outline's circumcircle."""
    T = radius.size
    cs, sn, rc = np.empty(T), np.empty(T), np.empty(T)
    for t in range(T):
        cs[t], sn[t] = math.cos(theta[t]), math.sin(theta[t])
        rc[t] = radius[t] if circle[t] else math.hypot(hx[t], hy[t])
    return cs, sn, rc


@njit(cache=True, error_model="numpy")
def _nearest_one(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle):
    """(track, signed distance) of the outline nearest to (px, py) (``nearest_outline``)."""
    T = cx.size
    ts, qs = 0, math.inf
    for t in range(T):
        dx, dy = px - cx[t], py - cy[t]
        q = dx * dx + dy * dy
        if q < qs:
            ts, qs = t, q
    bound = abs(_signed(px, py, cx[ts], cy[ts], radius[ts], hx[ts], hy[ts], cs[ts], sn[ts],
                        circle[ts]))
    bi, bd, ba = -1, 0.0, 0.0
    for t in range(T):
        dx, dy = px - cx[t], py - cy[t]
        lim = (bound + rc[t]) * (1.0 + 1e-9)
        if dx * dx + dy * dy > lim * lim:
            continue
        d = _signed(px, py, cx[t], cy[t], radius[t], hx[t], hy[t], cs[t], sn[t], circle[t])
        a = abs(d)
        if bi < 0 or not a >= ba:       # np.argmin: the first minimum, the first NaN
            bi, bd, ba = t, d, a
            if a != a:
                break
    return max(bi, 0), bd


@njit(cache=True, error_model="numpy")
def nearest_outline(points, cx, cy, radius, hx, hy, theta, circle):
    """For each point (V, 2): the track whose outline is nearest (``argmin`` of the
    absolute signed distance over T >= 1 tracks: circles of ``radius`` where ``circle``,
    else boxes of half extents ``hx``, ``hy`` rotated by ``theta``) and the signed
    distance to it. Returns (best (V,) int64, distance (V,)).

    An outline lies within its circumcircle (radius Rc), so |d| >= |p - c| - Rc: a track
    whose centre is farther than (bound + Rc) (1 + 1e-9) from the point, the bound being
    the distance to the outline of the nearest centre, cannot be the nearest outline and
    is skipped (the margin covers rounding; NaN is never skipped). The others are
    compared in order as ``np.argmin`` does (the first minimum, the first NaN)."""
    V = points.shape[0]
    best, dbest = np.zeros(V, np.int64), np.empty(V)
    cs, sn, rc = _prepare(radius, hx, hy, theta, circle)
    for p in range(V):
        best[p], dbest[p] = _nearest_one(points[p, 0], points[p, 1], cx, cy, radius, hx, hy,
                                         cs, sn, rc, circle)
    return best, dbest


@njit(cache=True, error_model="numpy")
def own_returns(xy, starts, counts, det_of_track, track_ids, cx, cy, radius, hx, hy, theta,
                circle, origin, k, noise_frac, noise_abs):
    """``FreeSpace.remember``'s returns: those of the detections held by a track
    (``det_of_track`` >= 0), track by track, whose nearest outline is that track's and
    that are not deeper inside it than k range sigmas. Returns (xy (N, 2), ids (N,))."""
    T = det_of_track.size
    cs, sn, rc = _prepare(radius, hx, hy, theta, circle)
    n = 0
    for t in range(T):
        if det_of_track[t] >= 0:
            n += counts[det_of_track[t]]
    out, ids = np.empty((n, 2)), np.empty(n, track_ids.dtype)
    N = 0
    for t in range(T):
        j = det_of_track[t]
        if j < 0:
            continue
        for i in range(starts[j], starts[j] + counts[j]):
            px, py = xy[i, 0], xy[i, 1]
            bi, bd = _nearest_one(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle)
            tol = k * (noise_frac * math.hypot(px - origin[0], py - origin[1]) + noise_abs)
            if bi == t and bd >= -tol:
                out[N, 0], out[N, 1], ids[N] = px, py, track_ids[t]
                N += 1
    return out[:N].copy(), ids[:N].copy()
