"""The own-extent tests compiled (numba): ``ownership.clip_to_own`` and ``ownership.crowded``
in one pass over the (return, outline) pairs each, instead of some 150 numpy calls a scan.

The same elementwise expressions, in the same order, as the numpy versions (kept in
``tests/tracking/reference_ownership.py``): numpy's ``maximum`` / ``minimum`` of arrays (NaN
propagated, of two equal values the second), ``argmax`` (the first of equal values),
``clip``, ``mod`` and ``rint``; ``math.cos`` / ``sin`` / ``hypot`` / ``atan2`` are the
libm functions numpy calls; no fast-math. The same bits
(``tests/tracking/test_ownership_kernel.py``). Units: the scan's length unit, rad.

``measure_all`` is the whole of ``extent.measure`` in one call: the cut, the crowding and
``extent_kernel.measure_pairs`` (one call instead of three, the detections' arrays passed
once, none of the numpy between them).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .extent_kernel import measure_pairs

TWO_PI = 2.0 * math.pi
TURN = 1.5 * math.pi        # theta + pi / 2, wrapped: mod(theta + TURN, 2 pi) - pi
GROW = 1.0 + 1e-9           # the disc test's tolerance (near_pairs)
BIG = 1e300
FAR = 1.0 + 1e-12           # _near: a squared distance this far beyond lim^2 is beyond lim


@njit(cache=True, error_model="numpy")
def _mx(a, b):
    """``np.maximum`` of two floats in an array loop: NaN propagated, of equal ones the
    second."""
    return a if (a > b or a != a) else b


@njit(cache=True, error_model="numpy")
def _mn(a, b):
    """``np.minimum`` of two floats in an array loop (as ``_mx``)."""
    return a if (a < b or a != a) else b


@njit(cache=True, error_model="numpy")
def _clip(x, lo, hi):
    """``np.clip(x, lo, hi)`` of floats: min(max(x, lo), hi), NaN propagated."""
    t = x if (x != x or x > lo) else lo
    return t if (t != t or t < hi) else hi


@njit(cache=True, error_model="numpy")
def labels(n, starts, counts):
    """(n,) the detection of each return (-1: none), later detections written last
    (``ownership.point_labels``)."""
    lab = np.full(n, -1, np.intp)
    for j in range(starts.size):
        for p in range(starts[j], starts[j] + counts[j]):
            lab[p] = j
    return lab


@njit(cache=True, error_model="numpy")
def det_reach(xy, starts, counts, centre):
    """(K,) each detection's farthest return from its centre (0: none; its disc)."""
    K = starts.size
    r = np.zeros(K)
    for j in range(K):
        if counts[j] > 0:
            s = starts[j]
            acc = math.hypot(xy[s, 0] - centre[j, 0], xy[s, 1] - centre[j, 1])
            for p in range(s + 1, s + counts[j]):
                acc = _mx(acc, math.hypot(xy[p, 0] - centre[j, 0], xy[p, 1] - centre[j, 1]))
            r[j] = acc
    return r


@njit(cache=True, error_model="numpy")
def _near(dc, rd, cx, cy, reach):
    """Whether a detection (centre ``dc``, disc radius ``rd``) may hold a return within
    ``reach`` of (cx, cy): hypot(d) <= lim, the hypot taken only where the squared
    distance does not already exceed lim^2 by far more than the rounding of either (the
    same answer; NaN, overflow and a lim too small to square go to the hypot)."""
    dx, dy = dc[0] - cx, dc[1] - cy
    lim = (reach + rd) * GROW
    if lim > 1e-150 and dx * dx + dy * dy > (lim * lim) * FAR:
        return False
    return math.hypot(dx, dy) <= lim


@njit(cache=True, error_model="numpy")
def _held(q0, q1, is_c, radius, s0, s1, m, o0, o1):
    """``ownership.held`` of one point (q0, q1) in an outline's axes, the sensor at (o0, o1)."""
    n = math.hypot(q0, q1)
    if is_c:
        if n < radius - m:
            return True
        t0, t1 = o0 - q0, o1 - q1
        nt = math.hypot(t0, t1)
        return abs(n - radius) <= m and (q0 * t0 + q1 * t1) > 0.5 * n * nt
    h0, h1 = 0.5 * s0, 0.5 * s1
    a0, a1 = abs(q0), abs(q1)
    if a0 < 0.5 * s0 - m and a1 < 0.5 * s1 - m:
        return True
    g0 = 1.0 if q0 >= 0.0 else -1.0
    g1 = 1.0 if q1 >= 0.0 else -1.0
    f0 = abs(a0 - h0) <= m and g0 * o0 > h0 and a1 < h1 - m
    f1 = abs(a1 - h1) <= m and g1 * o1 > h1 and a0 < h0 - m
    return f0 or f1


@njit(cache=True, error_model="numpy")
def _free(x, y, m, origin, angle0, inc, ranges, range_max, full_circle):
    """``ownership.free_in_view`` of one point."""
    dx, dy = x - origin[0], y - origin[1]
    dist = math.hypot(dx, dy)
    b = math.atan2(dy, dx)
    n = ranges.size
    if inc > 0:
        fi = np.mod(b - angle0, TWO_PI) / inc
    else:
        fi = -np.mod(angle0 - b, TWO_PI) / inc
    i = np.int64(np.rint(fi))
    far = 0.0
    for d in range(-1, 2):
        if full_circle:
            ix = (i + d) % n
        else:
            ix = min(max(i + d, 0), n - 1)
        far = ranges[ix] if d == -1 else _mn(far, ranges[ix])
    ok = full_circle or (i >= 1 and i < n - 1)
    return ok and (dist + m < range_max) and (far > dist + m)


@njit(cache=True, error_model="numpy")
def _own_box(xy, s, cnt, xp0, xp1, c, sn):
    """The interval (lo0, lo1, hi0, hi1) of returns s .. s + cnt in a box's axes about
    (xp0, xp1) turned by (c, sn) = cos, sin of its angle."""
    lo0 = lo1 = hi0 = hi1 = 0.0
    for p in range(s, s + cnt):
        r0, r1 = xy[p, 0] - xp0, xy[p, 1] - xp1
        q0, q1 = r0 * c + r1 * sn, r1 * c - r0 * sn
        if p == s:
            lo0, lo1, hi0, hi1 = q0, q1, q0, q1
        else:
            lo0, lo1, hi0, hi1 = _mn(lo0, q0), _mn(lo1, q1), _mx(hi0, q0), _mx(hi1, q1)
    return lo0, lo1, hi0, hi1


@njit(cache=True, error_model="numpy")
def clip_rows(is_c, radius, size, theta, js, xy, starts, counts, centre, d_circle, d_radius,
              d_length, d_width, origin, xp, margin, large_extent, rigid_min_extent, min_cut,
              thin_frac, grid, ring, has_view, v_origin, angle0, inc, ranges, range_max,
              full_circle):
    """``ownership.clip_to_own`` for S pairs (track, detection ``js``): the track's
    ``is_c``, ``radius``, ``size`` (S, 2), ``theta`` (S,) (copies of its rows), the
    detections' returns and fits, the predictions ``xp`` (S, 2), ``margin`` (S,), the
    sample points ``grid`` (G, 2) and ``ring`` (R, 2) and the view (``has_view``). Returns
    cut (S,) and the new radius, size and theta (the old where not cut)."""
    return _clip_rows(is_c, radius, size, theta, js, xy, starts, counts, centre, d_circle,
                      d_radius, d_length, d_width, origin, xp, margin, large_extent,
                      rigid_min_extent, min_cut, thin_frac, grid, ring, has_view, v_origin,
                      angle0, inc, ranges, range_max, full_circle,
                      labels(xy.shape[0], starts, counts),
                      det_reach(xy, starts, counts, centre))


@njit(cache=True, error_model="numpy")
def _clip_rows(is_c, radius, size, theta, js, xy, starts, counts, centre, d_circle, d_radius,
               d_length, d_width, origin, xp, margin, large_extent, rigid_min_extent, min_cut,
               thin_frac, grid, ring, has_view, v_origin, angle0, inc, ranges, range_max,
               full_circle, lab, rdet):
    """``clip_rows`` with the returns' ``labels`` and the detections' ``det_reach``."""
    S = js.size
    cut = np.zeros(S, np.bool_)
    new_rad, new_size, new_th = radius.copy(), size.copy(), theta.copy()
    K = starts.size
    for i in range(S):
        j = js[i]
        circ = is_c[i]
        rad, s0, s1, m = radius[i], size[i, 0], size[i, 1], margin[i]
        ext = 2.0 * rad if circ else s0
        if not (ext <= large_extent and ext >= rigid_min_extent and counts[j] > 0):
            continue
        th = 0.0 if circ else theta[i]
        c, sn = math.cos(th), math.sin(th)
        x0, x1 = xp[i, 0], xp[i, 1]
        lo0, lo1, hi0, hi1 = _own_box(xy, starts[j], counts[j], x0, x1, c, sn)
        r_own = d_radius[j] if d_circle[j] else 0.5 * _mx(d_length[j], d_width[j])
        if circ:
            can = _mx(r_own, 0.5 * _mx(hi0 - lo0, hi1 - lo1)) < rad - m
        else:
            can = (hi0 - lo0 < s0 - m) or (hi1 - lo1 < s1 - m)
        if not can:
            continue
        # the least shift (box axes) that puts the own returns inside the outline
        h0, h1 = (rad, rad) if circ else (0.5 * s0, 0.5 * s1)
        o0 = o1 = 0.0
        if not circ:
            a0, b0, a1, b1 = hi0 - h0, lo0 + h0, hi1 - h1, lo1 + h1
            o0 = _clip(0.0, a0, b0) if a0 <= b0 else 0.5 * (lo0 + hi0)
            o1 = _clip(0.0, a1, b1) if a1 <= b1 else 0.5 * (lo1 + hi1)
        cx, cy = x0 + (c * o0 - sn * o1), x1 + (sn * o0 + c * o1)
        reach = (rad if circ else 0.5 * math.hypot(s0, s1)) + 2.0 * m
        lo0, lo1, hi0, hi1 = lo0 - o0, lo1 - o1, hi0 - o0, hi1 - o1
        r0, r1 = origin[0] - x0, origin[1] - x1
        oq0, oq1 = (r0 * c + r1 * sn) - o0, (r1 * c - r0 * sn) - o1
        # per pair: held (returns) or free (sample points), the side it lies beyond
        any_hold = any_ok = False
        side = np.zeros(4, np.bool_)
        near = np.array([-BIG, -BIG, BIG, BIG])
        n_pts = 0
        for jj in range(K + 1 + grid.shape[0]):
            if jj < K:                          # near_pairs: the returns within reach
                if counts[jj] == 0 or not _near(centre[jj], rdet[jj], cx, cy, reach):
                    continue
                p0, p1 = starts[jj], starts[jj] + counts[jj]
            elif jj == K:                       # and the own returns
                p0, p1 = starts[j], starts[j] + counts[j]
            else:                               # the outline's sample points
                if not has_view:
                    break
                p0, p1 = 0, 1
            for p in range(p0, p1):
                if jj <= K:
                    if jj < K:
                        d0, d1 = xy[p, 0] - cx, xy[p, 1] - cy
                        if not d0 * d0 + d1 * d1 <= reach * reach:
                            continue
                    r0, r1 = xy[p, 0] - x0, xy[p, 1] - x1
                    q0, q1 = (r0 * c + r1 * sn) - o0, (r1 * c - r0 * sn) - o1
                    hold = lab[p] >= 0 and lab[p] != j and _held(
                        q0, q1, circ, rad, s0, s1, m, oq0, oq1)
                else:
                    g = jj - K - 1
                    hs0, hs1 = _mx(h0 - m, 0.0), _mx(h1 - m, 0.0)
                    if circ:
                        if g >= ring.shape[0]:
                            continue            # the circles' padding: never free
                        q0, q1 = ring[g, 0] * hs0, ring[g, 1] * hs0
                    else:
                        q0, q1 = grid[g, 0] * hs0, grid[g, 1] * hs1
                    w0, w1 = q0 + o0, q1 + o1
                    hold = _free((x0 + c * w0) - sn * w1, (x1 + sn * w0) + c * w1, m,
                                 v_origin, angle0, inc, ranges, range_max, full_circle)
                n_pts += 1
                if not hold:
                    continue
                any_hold = True
                ex = (lo0 - q0, lo1 - q1, q0 - hi0, q1 - hi1)
                best, top = 0, ex[0]
                for e in range(1, 4):
                    if ex[e] > top or (ex[e] != ex[e] and top == top):
                        best, top = e, ex[e]
                if not top > m:
                    continue
                any_ok = True
                side[best] = True
                qb = q0 if best % 2 == 0 else q1
                near[best] = _mx(near[best], qb) if best < 2 else _mn(near[best], qb)
        if not any_hold:
            continue
        near[0], near[1] = near[0] + m, near[1] + m
        near[2], near[3] = near[2] - m, near[3] - m
        # never the depth of a box seen as a face (its own returns thinner than thin_frac)
        depth = abs(oq0) >= abs(oq1)
        if depth and hi0 - lo0 < thin_frac * s0:
            side[0] = side[2] = False
        if (not depth) and hi1 - lo1 < thin_frac * s1:
            side[1] = side[3] = False
        if circ:
            nr = _mn(rad, _mx(r_own, 0.5 * _mx(hi0 - lo0, hi1 - lo1)))
            if any_ok and nr < _mn(rad - m, (1.0 - min_cut) * rad):
                cut[i] = True
                new_rad[i] = nr
                new_size[i, 0] = new_size[i, 1] = 2.0 * nr
            continue
        l0 = _mn(lo0, near[0]) if side[0] else _mn(-(0.5 * s0), lo0)
        l1 = _mn(lo1, near[1]) if side[1] else _mn(-(0.5 * s1), lo1)
        u0 = _mx(hi0, near[2]) if side[2] else _mx(0.5 * s0, hi0)
        u1 = _mx(hi1, near[3]) if side[3] else _mx(0.5 * s1, hi1)
        z0, z1 = _mn(u0 - l0, s0), _mn(u1 - l1, s1)
        if (side[0] or side[1] or side[2] or side[3]) and (
                z0 < _mn(s0 - m, (1.0 - min_cut) * s0) or z1 < _mn(s1 - m, (1.0 - min_cut) * s1)):
            cut[i] = True
            if z1 > z0:                         # the longer side first
                new_th[i] = np.mod(th + TURN, TWO_PI) - math.pi
                z0, z1 = z1, z0
            new_size[i, 0], new_size[i, 1] = z0, z1
            new_rad[i] = 0.5 * math.hypot(z0, z1)
    return cut, new_rad, new_size, new_th


@njit(cache=True, error_model="numpy")
def crowded_rows(rows, js, score, radius, size, theta, xp_all, margin, xy, starts, counts,
                 centre):
    """``ownership.crowded`` for S pairs (track ``rows``, detection ``js``) of a table of T
    tracks (``score``, ``radius``, ``size``, ``theta``, predictions ``xp_all`` (T, 2)):
    (S,) whether the detection has a return inside another track's outline."""
    return _crowded_rows(rows, js, score, radius, size, theta, xp_all, margin, xy, starts,
                         counts, centre, labels(xy.shape[0], starts, counts),
                         det_reach(xy, starts, counts, centre))


@njit(cache=True, error_model="numpy")
def _crowded_rows(rows, js, score, radius, size, theta, xp_all, margin, xy, starts, counts,
                  centre, lab, rdet):
    """``crowded_rows`` with the returns' ``labels`` and the detections' ``det_reach``."""
    S, T, K = rows.size, score.size, starts.size
    out = np.zeros(S, np.bool_)
    pair = np.full(K, -1, np.intp)
    for s in range(S):
        pair[js[s]] = s
    paired = False
    for p in range(xy.shape[0]):
        paired = paired or (lab[p] >= 0 and pair[lab[p]] >= 0)
    if not paired:
        return out
    for t in range(T):
        circ = score[t] > 0
        rad, s0, s1 = radius[t], size[t, 0], size[t, 1]
        reach = rad if circ else 0.5 * math.hypot(s0, s1)
        th = 0.0 if circ else theta[t]
        c, sn = math.cos(th), math.sin(th)
        x0, x1 = xp_all[t, 0], xp_all[t, 1]
        for s_ in range(S):
            j = js[s_]
            if counts[j] == 0 or not _near(centre[j], rdet[j], x0, x1, reach):
                continue
            for p in range(starts[j], starts[j] + counts[j]):
                d0, d1 = xy[p, 0] - x0, xy[p, 1] - x1
                if not d0 * d0 + d1 * d1 <= reach * reach:
                    continue
                ps = pair[lab[p]] if lab[p] >= 0 else -1
                if ps < 0:
                    ps += S                     # numpy's index -1: the last pair
                if t == rows[ps]:
                    continue                    # its own track
                m = margin[ps]
                r0, r1 = xy[p, 0] - x0, xy[p, 1] - x1
                q0, q1 = r0 * c + r1 * sn, r1 * c - r0 * sn
                if circ:
                    hold = math.hypot(q0, q1) < rad - m
                else:
                    hold = abs(q0) < 0.5 * s0 - m and abs(q1) < 0.5 * s1 - m
                if hold:
                    out[ps] = True
    return out


@njit(cache=True, error_model="numpy")
def measure_all(score_t, radius_t, size_t, theta_t, x_t, xm, x_last, moving, rows, js, xp,
                d_circle, d_n, d_radius, d_length, d_width, d_theta, d_centre, d_R, d_sigma,
                d_occluded, d_nearest, d_R_occ, xy, starts, counts, has_pts, origin, own,
                own_k, min_cut, grid, ring, has_view, v_origin, angle0, inc, ranges,
                range_max, full_circle, shape_votes, radius_alpha, theta_alpha, extent_alpha,
                rigid_min_extent, large_extent, large_angle, thin_frac, face_frac, partial_k,
                depth_k, extent_decay, anchor_movers):
    """All of ``extent.measure`` in one call: with ``own`` (``own_extent``) the ownership
    cut (``ownership_kernel.clip_rows``, written into the table and re-anchoring the cut
    tracks) and the crowding (``crowded_rows``, only of rigid tracks) first, then
    ``measure_pairs``; the fields of the track table as ``*_t`` and ``x_t`` (its states),
    the margin ``own_k`` noise sigmas of each cluster. Returns what ``measure_pairs``
    returns, ``changed`` including the cut tracks."""
    S, T = rows.size, score_t.size
    cut = np.zeros(S, np.bool_)
    crowd = np.zeros(S, np.bool_)
    r_old, s_old = np.zeros(S), np.zeros((S, 2))
    if own:
        margin = np.empty(S)
        for s in range(S):
            margin[s] = own_k * d_sigma[js[s]]
        # (the returns' labels and the detections' reach: once for both tests)
        lab = labels(xy.shape[0], starts, counts)
        rdet = det_reach(xy, starts, counts, d_centre)
        if S > 0 and has_pts:
            is_c = np.empty(S, np.bool_)
            rad, size, th = np.empty(S), np.empty((S, 2)), np.empty(S)
            for s in range(S):
                t = rows[s]
                is_c[s] = score_t[t] > 0
                rad[s], size[s, 0], size[s, 1], th[s] = (radius_t[t], size_t[t, 0],
                                                         size_t[t, 1], theta_t[t])
            cut, r, sz, th = _clip_rows(is_c, rad, size, th, js, xy, starts, counts,
                                        d_centre, d_circle, d_radius, d_length, d_width,
                                        origin, xp, margin, large_extent, rigid_min_extent,
                                        min_cut, thin_frac, grid, ring, has_view, v_origin,
                                        angle0, inc, ranges, range_max, full_circle, lab,
                                        rdet)
            for s in range(S):
                if cut[s]:
                    t = rows[s]
                    radius_t[t], size_t[t, 0], size_t[t, 1] = r[s], sz[s, 0], sz[s, 1]
                    theta_t[t] = th[s]
        if S > 0 and T >= 2 and has_pts:
            crowd = _crowded_rows(rows, js, score_t, radius_t, size_t, theta_t, x_t[:, :2],
                                  margin, xy, starts, counts, d_centre, lab, rdet)
        for s in range(S):
            t = rows[s]
            circ = score_t[t] > 0
            # (what is not rigid, people, has no memory of hidden parts to keep)
            crowd[s] = crowd[s] and (2.0 * radius_t[t] if circ else size_t[t, 0]) >= \
                rigid_min_extent
            if crowd[s]:
                r_old[s] = radius_t[t] if circ else 0.5 * size_t[t, 0]
                s_old[s, 0] = 2.0 * radius_t[t] if circ else size_t[t, 0]
                s_old[s, 1] = 2.0 * radius_t[t] if circ else size_t[t, 1]
    z, R, shift, changed, zs = measure_pairs(
        score_t, radius_t, size_t, theta_t, xm, x_last, moving, rows, js, xp, d_circle, d_n,
        d_radius, d_length, d_width, d_theta, d_centre, d_R, d_sigma, d_occluded, d_nearest,
        d_R_occ, xy, starts, counts, has_pts, origin, crowd, r_old, s_old, shape_votes,
        radius_alpha, theta_alpha, extent_alpha, rigid_min_extent, large_extent, large_angle,
        thin_frac, face_frac, partial_k, depth_k, extent_decay, anchor_movers)
    for s in range(S):
        changed[s] = changed[s] or cut[s]
    return z, R, shift, changed, zs
