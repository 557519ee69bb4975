"""The ring sensor's per-scan geometry compiled (numba): where the outlines meet the rings,
the 0/1 sensor matrix, the per-ring features and the nearest distances
(``rings.outline_crossings``, ``sensor_matrix``, ``ring_features``,
``nearest_distance``).

The same elementwise expressions as the numpy versions (kept in
``tests/tracking/reference_numpy.py``), the intersection points in numpy's order (the
circles' points, first at phi + alpha ring by ring, then at phi - alpha; then the boxes'
points, first roots then second roots, by box, edge and ring), and the per-ring sums
in that order from 0 (``np.bincount``'s): the same bits (``test_kernels.py``).
Units: the scan's length unit, rad.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin

HALF_PI = 0.5 * math.pi
_SX = (1.0, -1.0, -1.0, 1.0)   # a box's corners, counter-clockwise: signs along / across
_SY = (1.0, 1.0, -1.0, -1.0)


@njit(cache=True, error_model="numpy")
def crossings_arrays(centre, is_circle, radius, length, width, theta, origin, radii):
    """Intersection points of the K outlines with the rings around ``origin``: (obstacle
    (P,), ring (P,), xy (P, 2), bearing (P,))."""
    K, nr = centre.shape[0], radii.size
    ox, oy = origin[0], origin[1]
    cap = K * nr * 8 + 1
    obst, ring = np.empty(cap, np.intp), np.empty(cap, np.intp)
    ang = np.empty(cap)
    P = 0
    # circles: |d - rho| <= R <= d + rho, at bearings phi +- alpha
    nc = 0
    for k in range(K):
        if is_circle[k]:
            nc += 1
    ck = np.empty(nc, np.intp)
    j = 0
    for k in range(K):
        if is_circle[k]:
            ck[j] = k
            j += 1
    alpha = np.empty((nc, nr))
    phi = np.empty(nc)
    hit = np.zeros((nc, nr), np.bool_)
    for j in range(nc):
        k = ck[j]
        dx, dy = centre[k, 0] - ox, centre[k, 1] - oy
        d = math.hypot(dx, dy)
        phi[j] = math.atan2(dy, dx)
        rho = radius[k]
        for i in range(nr):
            R = radii[i]
            cos_a = (d * d + R * R - rho * rho) / (2.0 * d * R if d > 0 else 1.0)
            hit[j, i] = abs(cos_a) <= 1.0 and d > 0
            alpha[j, i] = math.acos(fmin(fmax(cos_a, -1.0), 1.0))
    for j in range(nc):
        for i in range(nr):
            if hit[j, i]:
                obst[P], ring[P], ang[P] = ck[j], i, phi[j] + alpha[j, i]
                P += 1
    for j in range(nc):
        for i in range(nr):
            if hit[j, i] and alpha[j, i] > 1e-12:
                obst[P], ring[P], ang[P] = ck[j], i, phi[j] - alpha[j, i]
                P += 1
    xy = np.empty((cap, 2))
    for p in range(P):
        rr = radii[ring[p]]
        xy[p, 0] = ox + rr * math.cos(ang[p])
        xy[p, 1] = oy + rr * math.sin(ang[p])
    # boxes: on edge a -> b, a + t (b - a) with |a + t (b - a) - o| = R, t in [0, 1)
    for w in range(2):
        for k in range(K):
            if is_circle[k]:
                continue
            c, s = math.cos(theta[k]), math.sin(theta[k])
            hl, hw = 0.5 * length[k], 0.5 * width[k]
            Ax, Ay = np.empty(4), np.empty(4)
            for e in range(4):
                lx, ly = hl * _SX[e], hw * _SY[e]
                Ax[e] = centre[k, 0] + c * lx - s * ly
                Ay[e] = centre[k, 1] + s * lx + c * ly
            for e in range(4):
                gx, gy = Ax[(e + 1) % 4] - Ax[e], Ay[(e + 1) % 4] - Ay[e]
                fx, fy = Ax[e] - ox, Ay[e] - oy
                qa = gx * gx + gy * gy
                qb = 2.0 * (fx * gx + fy * gy)
                for i in range(nr):
                    qc = (fx * fx + fy * fy) - radii[i] * radii[i]
                    disc = qb * qb - 4.0 * qa * qc
                    sq = math.sqrt(fmax(disc, 0.0))
                    den = 2.0 * qa if qa > 0 else 1.0
                    t = (-qb - sq) / den if w == 0 else (-qb + sq) / den
                    ok = disc >= 0.0 and qa > 0 and t >= 0.0 and t < 1.0
                    if w == 1:
                        ok = ok and disc > 0.0
                    if ok:
                        obst[P], ring[P] = k, i
                        xy[P, 0], xy[P, 1] = Ax[e] + t * gx, Ay[e] + t * gy
                        P += 1
    bearing = np.empty(P)
    for p in range(P):
        bearing[p] = math.atan2(xy[p, 1] - oy, xy[p, 0] - ox)
    return obst[:P].copy(), ring[:P].copy(), xy[:P].copy(), bearing


@njit(cache=True, error_model="numpy")
def quadrant_of(a):
    """``rings.quadrant`` of one bearing (rad)."""
    if a > math.pi:
        a = a - 2 * math.pi
    if a < -math.pi:
        a = a + 2 * math.pi
    if a == -math.pi:
        return 1
    if a >= 0.0:
        return 1 if a >= HALF_PI else 0
    return 2 if a < -HALF_PI else 3


@njit(cache=True, error_model="numpy")
def sensor_matrix_arrays(xy, ring, bearing, origin, radii, dist, bear):
    """(matrix, counts) (4, 4) int64 of ``rings.sensor_matrix``: the returns ``xy`` (M, 2)
    and the intersection points (``ring``, ``bearing``). ``dist``, ``bear`` (M,): each
    return's hypot and atan2 of p - origin when the caller has them (the free-space
    evidence's, ``freespace_kernel.polar``: the same expressions), or empty: taken here."""
    given = dist.size == xy.shape[0] and bear.size == xy.shape[0]
    counts = np.zeros((4, 4), np.int64)
    for p in range(ring.size):
        counts[ring[p], quadrant_of(bearing[p])] += 1
    occ = np.zeros((4, 4), np.int64)
    for a in range(4):
        for b in range(4):
            occ[a, b] = 1 if counts[a, b] > 0 else 0
    for p in range(xy.shape[0]):
        dx, dy = xy[p, 0] - origin[0], xy[p, 1] - origin[1]
        rng = dist[p] if given else math.hypot(dx, dy)
        k = 0           # np.searchsorted(radii, rng, side="right"); NaN: after all
        if rng != rng:
            k = radii.size
        else:
            while k < radii.size and radii[k] <= rng:
                k += 1
        if k < 4:
            occ[k, quadrant_of(bear[p] if given else math.atan2(dy, dx))] = 1
    return occ, counts


@njit(cache=True, error_model="numpy")
def features_arrays(obstacle, ring, xy, k):
    """``rings.ring_features``: counts (K, 4) and mean points (K, 4, 2) (NaN where none)."""
    n, s = np.zeros((k, 4)), np.zeros((k, 4, 2))
    for p in range(ring.size):
        o, r = obstacle[p], ring[p]
        n[o, r] += 1.0
        s[o, r, 0] += xy[p, 0]
        s[o, r, 1] += xy[p, 1]
    for o in range(k):
        for r in range(4):
            s[o, r, 0] = s[o, r, 0] / n[o, r]
            s[o, r, 1] = s[o, r, 1] / n[o, r]
    return n, s


@njit(cache=True, error_model="numpy")
def nearest_arrays(centre, is_circle, radius, length, width, theta, origin):
    """``rings.nearest_distance``: (K,) distance from ``origin`` to each outline."""
    K = centre.shape[0]
    out = np.empty(K)
    for k in range(K):
        vx, vy = origin[0] - centre[k, 0], origin[1] - centre[k, 1]
        if is_circle[k]:
            out[k] = fmax(math.hypot(centre[k, 0] - origin[0], centre[k, 1] - origin[1])
                          - radius[k], 0.0)
        else:
            c, s = math.cos(theta[k]), math.sin(theta[k])
            lx = abs(c * vx + s * vy) - 0.5 * length[k]
            ly = abs(-s * vx + c * vy) - 0.5 * width[k]
            out[k] = math.hypot(fmax(lx, 0.0), fmax(ly, 0.0))
    return out


@njit(cache=True, error_model="numpy")
def match_arrays(centre, prev_centre, gate):
    """For each outline (K, 2), the earlier outline (Kp, 2) with the nearest centre
    (``np.argmin``: the first minimum) when within ``gate``, else -1."""
    K, Kp = centre.shape[0], prev_centre.shape[0]
    out = np.full(K, -1, np.int64)
    if Kp == 0:
        return out
    for k in range(K):
        best, bd = 0, 0.0
        for j in range(Kp):
            d = math.hypot(centre[k, 0] - prev_centre[j, 0], centre[k, 1] - prev_centre[j, 1])
            if j == 0:
                bd = d
                if d != d:
                    break
            elif not d >= bd:
                best, bd = j, d
                if d != d:
                    break
        if bd <= gate:
            out[k] = best
    return out


@njit(cache=True, error_model="numpy")
def rule_arrays(jprev, n_pe, m_pe, n_cur, m_cur, total_prev, near_prev, near_cur, tolerance):
    """``rings.ring_rule`` for the outlines matched to an earlier one (``jprev`` >= 0):
    codes (K,) int64 (0 not matched, 1 static, 2 approaching, 3 receding) and
    approaching (K,)."""
    K = jprev.size
    code, appr = np.zeros(K, np.int64), np.zeros(K, np.bool_)
    for k in range(K):
        j = jprev[k]
        if j < 0:
            continue
        unchanged = True
        total = 0.0
        for r in range(n_cur.shape[1]):
            unchanged = unchanged and n_pe[j, r] == n_cur[k, r]
            shift = 0.0
            if n_cur[k, r] > 0:
                shift = math.hypot(m_pe[j, r, 0] - m_cur[k, r, 0], m_pe[j, r, 1] - m_cur[k, r, 1])
            unchanged = unchanged and shift <= tolerance
            total += n_cur[k, r]
        rising, falling = total > total_prev[j], total < total_prev[j]
        closer = near_cur[k] < near_prev[j] - tolerance
        appr[k] = rising or (not falling and closer)
        code[k] = 1 if unchanged else (2 if appr[k] else 3)
    return code, appr
