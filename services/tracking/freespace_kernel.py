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
    dist, bear = polar(xy, origin)
    return free_mask_polar(dist, bear, ranges, angle0, inc, range_max, full_circle, k,
                           noise_frac, noise_abs, no_return_free)


@njit(cache=True, error_model="numpy")
def polar(xy, origin):
    """Distance and bearing (N,) each of the points ``xy`` (N, 2) from ``origin``:
    hypot and atan2 of p - o (length unit, rad)."""
    N = xy.shape[0]
    dist, bear = np.empty(N), np.empty(N)
    for p in range(N):
        dx, dy = xy[p, 0] - origin[0], xy[p, 1] - origin[1]
        dist[p] = math.hypot(dx, dy)
        bear[p] = math.atan2(dy, dx)
    return dist, bear


@njit(cache=True, error_model="numpy")
def _beam(b, angle0, inc):
    """The beam index just below the bearing ``b`` (rad) in a view whose beam 0 looks
    along ``angle0`` with ``inc`` between beams (may lie outside the scan)."""
    if inc > 0:
        fi = np.mod(b - angle0, TWO_PI) / inc
    else:
        fi = -np.mod(angle0 - b, TWO_PI) / inc
    return np.int64(math.floor(fi))


@njit(cache=True, error_model="numpy")
def beams_of(bear, angle0, inc):
    """``_beam`` of every bearing (N,): the index the free-space test starts from, which
    depends on the view only through its origin (the bearings), angle0 and inc."""
    out = np.empty(bear.size, np.int64)
    for p in range(bear.size):
        out[p] = _beam(bear[p], angle0, inc)
    return out


@njit(cache=True, error_model="numpy")
def _free_at(dist, i0, ranges, range_max, full_circle, k, km, noise_frac, noise_abs, fill):
    """Is a point at ``dist`` whose bearing falls after beam ``i0`` in the free space?

    Inside the view (a part-circle scan: beams i0 - 1 .. i0 + 2 in it), nearer than
    range_max by k sigmas, and nearer by km sigmas than each of the four beams bracketing
    the bearing (no return: ``fill``). The readings are never NaN once filled, so "nearer
    than their minimum" is "nearer than each": the tests stop at the first that fails
    (the same booleans as testing the minimum, ``tests/tracking/reference_numpy.py``)."""
    n = ranges.size
    if not full_circle and not (i0 - 1 >= 0 and i0 + 2 < n):
        return False
    sig = noise_frac * dist + noise_abs
    if not dist + k * sig < range_max:
        return False
    t = dist + km * sig
    for o in range(4):
        i = i0 - 1 + o
        if i < 0 or i >= n:          # a full circle's seam (a part circle stays inside)
            i = i % n
        if not t < _fill(ranges[i], fill):
            return False
    return True


@njit(cache=True, error_model="numpy")
def free_mask_polar(dist, bear, ranges, angle0, inc, range_max, full_circle, k, noise_frac,
                    noise_abs, no_return_free):
    """``free_mask`` of points given by their distance and bearing from the view's origin
    (``polar``): (N,) booleans."""
    N, n = dist.size, ranges.size
    out = np.zeros(N, np.bool_)
    if N == 0 or n == 0 or inc == 0:
        return out
    fill = range_max if no_return_free else 0.0
    km = k * math.sqrt(2.0)
    for p in range(N):
        out[p] = _free_at(dist[p], _beam(bear[p], angle0, inc), ranges, range_max,
                          full_circle, k, km, noise_frac, noise_abs, fill)
    return out


@njit(cache=True, error_model="numpy")
def _free_beams(dist, i0, ranges, range_max, full_circle, k, noise_frac, noise_abs):
    """(N,) the free-space test of points at ``dist`` after beams ``i0`` (``beams_of``)
    of a view with a non-empty scan and inc != 0 (a beam without a return is free)."""
    out = np.zeros(dist.size, np.bool_)
    km = k * math.sqrt(2.0)
    for p in range(dist.size):
        out[p] = _free_at(dist[p], i0[p], ranges, range_max, full_circle, k, km, noise_frac,
                          noise_abs, range_max)
    return out


@njit(cache=True, error_model="numpy")
def free_or(fwd, dist, i0, ranges, range_max, full_circle, k, noise_frac, noise_abs):
    """``fwd |= in_free_space(view, points)`` in place, the points given by their distance
    from the view's origin and their beams ``i0`` in it (``beams_of``)."""
    km = k * math.sqrt(2.0)
    for p in range(fwd.size):
        if not fwd[p]:               # a point already in free space stays so
            fwd[p] = _free_at(dist[p], i0[p], ranges, range_max, full_circle, k, km,
                              noise_frac, noise_abs, range_max)


@njit(cache=True, error_model="numpy")
def left_ids(dist, i0, inv, ids, need, ranges, range_max, full_circle, k, noise_frac,
             noise_abs):
    """The ids of the tracks whose earlier returns (distance from this view's origin and
    beams in it; ``inv`` (N,) the index into ``ids`` (U,) of each) are in this view's free
    space, at least ``need`` (U,) of them: ``ids[bincount(inv[free]) >= need]``."""
    free = _free_beams(dist, i0, ranges, range_max, full_circle, k, noise_frac, noise_abs)
    hit = np.zeros(ids.size, np.int64)
    for p in range(free.size):
        if free[p]:
            hit[inv[p]] += 1
    n = 0
    for u in range(ids.size):
        if hit[u] >= need[u]:
            n += 1
    out = np.empty(n, ids.dtype)
    n = 0
    for u in range(ids.size):
        if hit[u] >= need[u]:
            out[n] = ids[u]
            n += 1
    return out


@njit(cache=True, error_model="numpy")
def free_points(xy, fwd, dist, k, noise_frac, noise_abs):
    """The points ``xy[fwd]`` (V, 2) and their tolerance k (noise_frac |p - o| +
    noise_abs) (V,) (``dist``: |p - o| of every point)."""
    V = 0
    for p in range(fwd.size):
        if fwd[p]:
            V += 1
    out, tol = np.empty((V, 2)), np.empty(V)
    V = 0
    for p in range(fwd.size):
        if fwd[p]:
            out[V, 0], out[V, 1] = xy[p, 0], xy[p, 1]
            tol[V] = k * (noise_frac * dist[p] + noise_abs)
            V += 1
    return out, tol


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
    return _nearest_within(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle, ts)


@njit(cache=True, error_model="numpy")
def _nearest_within(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle, t0):
    """``_nearest_one`` with the distance to track ``t0``'s outline as the bound: any
    outline's distance bounds the nearest one's, so the result does not depend on which
    (a looser bound only skips fewer tracks)."""
    bound = abs(_signed(px, py, cx[t0], cy[t0], radius[t0], hx[t0], hy[t0], cs[t0], sn[t0],
                        circle[t0]))
    bi, bd, ba = -1, 0.0, 0.0
    for t in range(cx.size):
        if _beyond(px, py, cx[t], cy[t], bound, rc[t]):
            continue
        d = _signed(px, py, cx[t], cy[t], radius[t], hx[t], hy[t], cs[t], sn[t], circle[t])
        bi, bd, ba, nan = _first_least(bi, bd, ba, t, d)
        if nan:
            break
    return max(bi, 0), bd


@njit(cache=True, error_model="numpy")
def _beyond(px, py, cx, cy, bound, rc):
    """The outline of a track centred at (cx, cy) with circumradius rc cannot be nearer
    than ``bound`` to (px, py) (a relative 1e-9 margin for rounding; NaN never beyond)."""
    dx, dy = px - cx, py - cy
    lim = (bound + rc) * (1.0 + 1e-9)
    return dx * dx + dy * dy > lim * lim


@njit(cache=True, error_model="numpy")
def _first_least(bi, bd, ba, t, d):
    """One step of np.argmin over |d| (the first minimum, the first NaN): the best so far
    (bi, bd, ba = |bd|) with track t at signed distance d; and whether |d| is NaN (stop)."""
    a = abs(d)
    if bi < 0 or not a >= ba:
        return t, d, a, a != a
    return bi, bd, ba, False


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
def _nearest_among(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle, t0, d0, cand, nc):
    """``_nearest_within`` over the tracks ``cand[:nc]`` (ascending), a set that holds
    every track ``_nearest_within`` does not skip: the same result. ``d0``: the signed
    distance to track ``t0``'s outline (the bound), not measured again."""
    bound = abs(d0)
    bi, bd, ba = -1, 0.0, 0.0
    for q in range(nc):
        t = cand[q]
        if _beyond(px, py, cx[t], cy[t], bound, rc[t]):
            continue
        d = d0 if t == t0 else _signed(px, py, cx[t], cy[t], radius[t], hx[t], hy[t], cs[t],
                                       sn[t], circle[t])
        bi, bd, ba, nan = _first_least(bi, bd, ba, t, d)
        if nan:
            break
    return max(bi, 0), bd


@njit(cache=True, error_model="numpy")
def _candidates(xy, s, c, t0, cx, cy, radius, hx, hy, cs, sn, rc, circle, signed, cand):
    """The tracks (ascending, in ``cand``; their number returned) that ``_nearest_within``
    may test for some point of the run xy[s:s + c] with track ``t0``'s outline as the
    bound (``signed[:c]`` set to each point's signed distance to that outline): all but
    those whose centre is farther from the run's bounding circle than (the largest bound
    + Rc) (1 + 1e-9), by a relative 1e-6 more (and 1e-150) for rounding: no point of the
    run reaches them, ``_nearest_within`` skips them for each. Any value not finite keeps
    every track."""
    T = cx.size
    x0 = x1 = xy[s, 0]
    y0 = y1 = xy[s, 1]
    B = 0.0
    finite = True
    for i in range(c):
        px, py = xy[s + i, 0], xy[s + i, 1]
        d = _signed(px, py, cx[t0], cy[t0], radius[t0], hx[t0], hy[t0], cs[t0], sn[t0],
                    circle[t0])
        signed[i] = d
        finite = finite and math.isfinite(d) and math.isfinite(px) and math.isfinite(py)
        B = max(B, abs(d))
        x0, x1, y0, y1 = min(x0, px), max(x1, px), min(y0, py), max(y1, py)
    mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    rho2 = 0.0
    for i in range(c):
        dx, dy = xy[s + i, 0] - mx, xy[s + i, 1] - my
        rho2 = max(rho2, dx * dx + dy * dy)
    rho = math.sqrt(rho2)
    n = 0
    for t in range(T):
        dx, dy = cx[t] - mx, cy[t] - my
        reach = rho + (B + rc[t]) * (1.0 + 1e-9) * (1.0 + 1e-6) + 1e-150
        if not (finite and dx * dx + dy * dy > reach * reach):
            cand[n] = t
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def own_returns(xy, starts, counts, det_of_track, track_ids, cx, cy, radius, hx, hy, theta,
                circle, origin, dist, k, noise_frac, noise_abs):
    """``FreeSpace.remember``'s returns: those of the detections held by a track
    (``det_of_track`` >= 0), track by track, whose nearest outline is that track's and
    that are not deeper inside it than k range sigmas (the track's own outline bounds the
    search for the nearest, ``_nearest_within``, among the tracks near the detection,
    ``_candidates``). ``dist`` (N,): |p - origin| of every point (``polar``), or empty:
    measured here. Returns (index into ``xy`` (N,), the sorted track ids among them (U,),
    the index into those of each return (N,), the returns of each (U,)): what
    ``np.unique(ids, return_inverse=True)`` and ``np.bincount`` give of the returns' ids
    (N,)."""
    T = det_of_track.size
    cs, sn, rc = _prepare(radius, hx, hy, theta, circle)
    n = 0
    cmax = 1
    for t in range(T):
        if det_of_track[t] >= 0:
            n += counts[det_of_track[t]]
            cmax = max(cmax, counts[det_of_track[t]])
    idx, row = np.empty(n, np.int64), np.empty(n, np.int64)
    per = np.zeros(T, np.int64)
    cand, signed = np.empty(T, np.int64), np.empty(cmax)
    have_dist = dist.size == xy.shape[0]
    N = 0
    for t in range(T):
        j = det_of_track[t]
        if j < 0:
            continue
        s, c = starts[j], counts[j]
        nc = _candidates(xy, s, c, t, cx, cy, radius, hx, hy, cs, sn, rc, circle, signed,
                         cand)
        for i in range(s, s + c):
            px, py = xy[i, 0], xy[i, 1]
            bi, bd = _nearest_among(px, py, cx, cy, radius, hx, hy, cs, sn, rc, circle, t,
                                    signed[i - s], cand, nc)
            r = dist[i] if have_dist else math.hypot(px - origin[0], py - origin[1])
            tol = k * (noise_frac * r + noise_abs)
            if bi == t and bd >= -tol:
                idx[N], row[N] = i, t
                per[t] += 1
                N += 1
    # the tracks with returns in the order of their ids (distinct: no ties)
    held = np.flatnonzero(per > 0)
    order = held[np.argsort(track_ids[held])]
    U = order.size
    rank = np.empty(T, np.int64)
    ids, cnt = np.empty(U, track_ids.dtype), np.empty(U, np.int64)
    for u in range(U):
        rank[order[u]] = u
        ids[u], cnt[u] = track_ids[order[u]], per[order[u]]
    inv = np.empty(N, np.int64)
    for p in range(N):
        inv[p] = rank[row[p]]
    return idx[:N].copy(), ids, inv, cnt


@njit(cache=True, error_model="numpy")
def _mean_in_order(a, n):
    """numpy's ``mean(axis=1)`` of a row of n < 8 terms: their sum in order, over n."""
    acc = a[0]
    for j in range(1, n):
        acc += a[j]
    return acc / n


@njit(cache=True, error_model="numpy")
def side_line(r, s, e, side, inc, x, y):
    """The smaller eigenvalue of the covariance of the ``side`` returns before the run
    [s, e) and the ``side`` after it, in the sensor frame (beam i at i inc): their mean
    squared distance to their total-least-squares line (``fill_dropouts``' line test; the
    same bits as its numpy version for side <= 3). NaN when one of them is not finite.
    ``x``, ``y`` (>= 2 side) scratch."""
    m = 2 * side
    for j in range(m):
        i = s - side + j if j < side else e + j - side
        ri = r[i]
        if not math.isfinite(ri):
            return np.nan
        phi = i * inc
        x[j], y[j] = ri * math.cos(phi), ri * math.sin(phi)
    mx, my = _mean_in_order(x, m), _mean_in_order(y, m)
    for j in range(m):
        x[j], y[j] = x[j] - mx, y[j] - my
    sxx, syy, sxy = x[0] * x[0], y[0] * y[0], x[0] * y[0]
    for j in range(1, m):
        sxx += x[j] * x[j]
        syy += y[j] * y[j]
        sxy += x[j] * y[j]
    sxx, syy, sxy = sxx / m, syy / m, sxy / m
    d = sxx - syy
    return 0.5 * (sxx + syy) - math.sqrt(0.25 * (d * d) + sxy * sxy)


@njit(cache=True, error_model="numpy")
def dropout_ranges(r, inc, beams, k, noise_frac, noise_abs, side):
    """``freespace.fill_dropouts`` of the readings ``r`` (n,) (+inf or NaN: no return):
    each run of at most ``beams`` beams without a return, ``side`` (1 to 3) returns on
    each side inside the scan, whose ``2 side`` side returns lie on one line
    (``side_line`` at most sigma^2) and whose two returns around it differ by at most
    k sqrt(2) sigma (sigma = noise_frac x the farther + noise_abs), set to the farther of
    those two. A copy of ``r`` and True when a run was filled; else ``r`` itself and
    False. The numpy version: ``tests/tracking/reference_glue.fill_dropouts``."""
    n = r.size
    x, y = np.empty(2 * side), np.empty(2 * side)
    kk = k * math.sqrt(2.0)
    out = r
    filled = False
    s = 0
    while s < n:
        if math.isfinite(r[s]):
            s += 1
            continue
        e = s
        while e < n and not math.isfinite(r[e]):
            e += 1                                       # the run [s, e)
        if s >= side and e + side <= n and e - s <= beams:
            lam = side_line(r, s, e, side, inc, x, y)    # NaN: a side return missing
            a, b = r[s - 1], r[e]
            top = fmax(a, b)
            sig = noise_frac * top + noise_abs
            if math.sqrt(fmax(lam, 0.0)) <= sig and abs(a - b) <= kk * sig:
                if not filled:
                    out, filled = r.copy(), True
                for i in range(s, e):
                    out[i] = top
        s = e
    return out, filled
