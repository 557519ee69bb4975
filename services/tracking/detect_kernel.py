"""``segmentation.detect`` compiled (numba): the circle and box fits, the hidden ends and the
measurement covariance of every cluster of one scan in one pass over its points.

The same elementwise expressions as the numpy version (kept in
``tests/tracking/reference_numpy.py``), in the same order, without fast-math; every
per-cluster sum in numpy's ``np.add.reduceat`` order (``pairwise.segment_sum``); maxima
and minima with numpy's ``maximum`` / ``minimum`` (the first of two equal values, NaN
propagated); ``np.argmax``'s first maximum. So the outputs are the numpy version's bits
(``tests/tracking/test_kernels.py`` compares them).

Units: lengths in the scan's length unit, angles in rad.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin, segment_sum


HALF_PI = 0.5 * math.pi


@njit(cache=True, error_model="numpy")
def _argmax(v):
    """``np.argmax`` of a 1-D float array (the first maximum; the first NaN)."""
    best, mp = 0, v[0]
    if mp != mp:
        return 0
    for i in range(1, v.size):
        if not v[i] <= mp:
            mp, best = v[i], i
            if mp != mp:
                break
    return best


@njit(cache=True, error_model="numpy")
def _box_extremes(ux, uy, c, cth, sth, p1, p2):
    """Box axes e1 = (cth, sth), e2 = (-sth, cth) of one cluster's centred points
    (``ux``, ``uy``, ``c`` of them): each point's c1 = u . e1 and c2 = u . e2 in ``p1[:c]``,
    ``p2[:c]``, and their extremes (mn1, mx1, mn2, mx2)."""
    c1 = ux[0] * cth + uy[0] * sth
    c2 = uy[0] * cth - ux[0] * sth
    p1[0], p2[0] = c1, c2
    mx1 = mn1 = c1
    mx2 = mn2 = c2
    for i in range(1, c):
        c1 = ux[i] * cth + uy[i] * sth
        c2 = uy[i] * cth - ux[i] * sth
        p1[i], p2[i] = c1, c2
        mx1, mn1 = fmax(mx1, c1), fmin(mn1, c1)
        mx2, mn2 = fmax(mx2, c2), fmin(mn2, c2)
    return mn1, mx1, mn2, mx2


@njit(cache=True, error_model="numpy")
def _edge(c1, c2, mn1, mx1, mn2, mx2):
    """A point's distance to the nearest edge of the box [mn1, mx1] x [mn2, mx2]."""
    return fmin(fmin(mx1 - c1, c1 - mn1), fmin(mx2 - c2, c2 - mn2))


@njit(cache=True, error_model="numpy")
def _row_sums(T, rows, c, out):
    """out[i] = ``np.add.reduceat``'s sum of T[i, :c] for the first ``rows`` rows (one call
    site of the summation: the kernel compiles faster)."""
    for i in range(rows):
        out[i] = segment_sum(T[i], 0, c)


@njit(cache=True, error_model="numpy")
def _circle(x, y, ux, uy, c, mean_x, mean_y, iterations, T):
    """Kasa start and Gauss-Newton steps of one cluster (``fits.fit_circles``): centre,
    radius, rms. ``T`` (8, >= c) scratch for the per-point terms."""
    nf = float(c)
    for i in range(c):
        t0 = ux[i] * ux[i]
        t1 = uy[i] * uy[i]
        w = t0 + t1
        T[0, i], T[1, i], T[2, i] = t0, t1, ux[i] * uy[i]
        T[3, i], T[4, i] = ux[i] * w, uy[i] * w
    S = np.empty(8)
    _row_sums(T, 5, c, S)
    suu, svv, suv, bu, bv = S[0], S[1], S[2], S[3], S[4]
    det = suu * svv - suv * suv
    q = suu + svv
    eps = 1e-12 * (q * q) + 1e-300
    ok = abs(det) > eps
    det_s = det if ok else 1.0
    a = 0.5 * (svv * bu - suv * bv) / det_s
    b = 0.5 * (suu * bv - suv * bu) / det_s
    if not ok:
        a, b = 0.0, 0.0
    rad = math.sqrt(a * a + b * b + (suu + svv) / nf)
    cx, cy = mean_x + a, mean_y + b
    for _ in range(iterations):
        for i in range(c):
            dx, dy = x[i] - cx, y[i] - cy
            dist = fmax(math.hypot(dx, dy), 1e-12)
            e = dist - rad
            jx, jy = -(dx / dist), -(dy / dist)
            T[0, i], T[1, i], T[2, i] = jx * jx, jx * jy, jy * jy
            T[3, i], T[4, i] = jx, jy
            T[5, i], T[6, i], T[7, i] = jx * e, jy * e, e
        _row_sums(T, 8, c, S)
        sxx, sxy, syy, sx, sy, gx, gy, ge = S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7]
        ridge = 1e-9 * (sxx + syy + nf + 1.0)
        a00, a11, a22 = sxx + ridge, syy + ridge, nf + ridge
        a01, a02, a12 = sxy, -sx, -sy
        r0, r1, r2 = -gx, -gy, ge
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        dt = a00 * c00 + a01 * c01 + a02 * c02
        good = ok and abs(dt) > 1e-300
        if not good:
            dt = 1.0
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        s0 = (c00 * r0 + c01 * r1 + c02 * r2) / dt
        s1 = (c01 * r0 + c11 * r1 + c12 * r2) / dt
        s2 = (c02 * r0 + c12 * r1 + c22 * r2) / dt
        good = good and math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)
        cx = cx + (s0 if good else 0.0)
        cy = cy + (s1 if good else 0.0)
        if good:
            rad = abs(rad + s2)
    for i in range(c):
        e = math.hypot(x[i] - cx, y[i] - cy) - rad
        T[0, i] = e * e
    _row_sums(T, 1, c, S)
    return cx, cy, rad, math.sqrt(S[0] / nf)


@njit(cache=True, error_model="numpy")
def _box(ux, uy, c, mean_x, mean_y, cosv, sinv, d0, score, buf, p1, p2):
    """The L-shape box search of one cluster (``fits.fit_boxes``): centre, length, width,
    theta, rms. ``score`` (A,), ``buf``, ``p1`` and ``p2`` (>= c) scratch. Each point's
    projections are taken once per orientation and its score term 1 / max(edge
    distance, d0) in the same pass (the numpy version's values)."""
    A = cosv.size
    step = 0.5 * math.pi / A
    for k in range(A):
        mn1, mx1, mn2, mx2 = _box_extremes(ux, uy, c, cosv[k], sinv[k], p1, p2)
        for i in range(c):
            buf[i] = 1.0 / fmax(_edge(p1[i], p2[i], mn1, mx1, mn2, mx2), d0)
        score[k] = segment_sum(buf, 0, c)
    best = _argmax(score)
    s0, s1, s2 = score[(best - 1) % A], score[best], score[(best + 1) % A]
    den = s0 - 2.0 * s1 + s2
    off = 0.5 * (s0 - s2) / den if den < 0 else 0.0
    if off < -0.5:
        off = -0.5
    elif off > 0.5:
        off = 0.5
    th = best * step + off * step
    cth, sth = math.cos(th), math.sin(th)
    mn1, mx1, mn2, mx2 = _box_extremes(ux, uy, c, cth, sth, p1, p2)
    for i in range(c):
        e = _edge(p1[i], p2[i], mn1, mx1, mn2, mx2)
        buf[i] = e * e
    rms = math.sqrt(segment_sum(buf, 0, c) / float(c))
    m1, m2 = 0.5 * (mn1 + mx1), 0.5 * (mn2 + mx2)
    cx = mean_x + (m1 * cth - m2 * sth)
    cy = mean_y + (m1 * sth + m2 * cth)
    e1, e2 = mx1 - mn1, mx2 - mn2
    if e2 > e1:
        length, width, theta = e2, e1, th + HALF_PI
    else:
        length, width, theta = e1, e2, th
    t = np.mod(theta + HALF_PI, math.pi) - HALF_PI
    if t <= -HALF_PI:
        t = t + math.pi
    return cx, cy, length, width, t, rms


@njit(cache=True, error_model="numpy")
def occluded_ends_arrays(pxy, pr, pbeam, order, starts, counts, origin, n_beams, full_circle,
                         range_max, max_beam_gap, margin, range_slack, grazing_rad):
    """``segmentation.occluded_ends`` of the clusters (``order``, ``starts``, ``counts``)
    of the scan points (``pxy`` (N, 2), ``pr``, ``pbeam``): two (K,) boolean arrays."""
    K, m, nb = starts.size, pr.size, n_beams
    occ0, occ1 = np.zeros(K, np.bool_), np.zeros(K, np.bool_)
    far = range_max - range_slack
    sin_g = math.sin(grazing_rad)
    for j in range(K):
        s, c = starts[j], counts[j]
        i0, i1 = order[s], order[s + c - 1]
        if full_circle:
            j0, j1 = (i0 - 1) % m, (i1 + 1) % m
            gap0, gap1 = (pbeam[i0] - pbeam[j0]) % nb, (pbeam[j1] - pbeam[i1]) % nb
            edge0 = edge1 = False
        else:
            j0, j1 = max(i0 - 1, 0), min(i1 + 1, m - 1)
            gap0 = pbeam[i0] - pbeam[j0] if i0 > 0 else nb
            gap1 = pbeam[j1] - pbeam[i1] if i1 < m - 1 else nb
            edge0, edge1 = pbeam[i0] == 0, pbeam[i1] == nb - 1
        o0 = edge0 or (0 < gap0 <= max_beam_gap and pr[j0] < pr[i0] - margin)
        o1 = edge1 or (0 < gap1 <= max_beam_gap and pr[j1] < pr[i1] - margin)
        if m == 1:
            o0, o1 = edge0, edge1
        # cut by the range: r_end + max(r_end - r_inner, 0) >= range_max - slack
        two = c >= 2
        n0 = order[s + (1 if two else 0)]
        n1 = order[s + c - (2 if two else 1)]
        o0 = o0 or ((pr[i0] + fmax(pr[i0] - pr[n0], 0.0) >= far) and (gap0 > 1 or m == 1))
        o1 = o1 or ((pr[i1] + fmax(pr[i1] - pr[n1], 0.0) >= far) and (gap1 > 1 or m == 1))
        if grazing_rad > 0.0 and two:
            # sin(incidence) = |ray x seg| / (|ray| |seg|) at each end
            for end, inner, first in ((i0, n0, True), (i1, n1, False)):
                sx, sy = pxy[end, 0] - pxy[inner, 0], pxy[end, 1] - pxy[inner, 1]
                rx, ry = pxy[end, 0] - origin[0], pxy[end, 1] - origin[1]
                cross = abs(rx * sy - ry * sx)
                norm = math.hypot(rx, ry) * math.hypot(sx, sy)
                sin_inc = cross / norm if norm > 0 else 1.0
                if sin_inc < sin_g:
                    if first:
                        o0 = True
                    else:
                        o1 = True
        occ0[j], occ1[j] = o0, o1
    return occ0, occ1


@njit(cache=True, error_model="numpy")
def detect_arrays(pxy, pr, pbeam, order, starts, counts, origin, n_beams, full_circle,
                  range_max, fp):
    """All of ``segmentation.detect`` but the ``Detections`` it builds: ``fp`` the
    ``FitParams`` as a tuple (``fit_tuple``). Returns two buffers that ``unpack`` reads as
    (xy, centre, is_circle, radius, length, width, theta, rms, mean_r, near, R, sig,
    occluded, R_occ)."""
    (min_radius, max_radius, circle_rms_ratio, fit_tol_abs, fit_tol_frac, min_extent,
     meas_std_abs, meas_std_frac, large_extent, large_k, box_angles, rms_k, occluded_k,
     noise_frac, noise_abs, circle_margin, grazing_rad, iterations) = fp
    M, K = order.size, starts.size
    ox, oy = origin[0], origin[1]
    x, y, r = np.empty(M), np.empty(M), np.empty(M)
    for i in range(M):
        x[i], y[i], r[i] = pxy[order[i], 0], pxy[order[i], 1], pr[order[i]]
    # every output in two buffers (one float, one bool: ``unpack``): a compiled function
    # hands each array it returns to Python on its own (some 4 000 instructions each)
    fb, bb = np.empty(2 * M + 18 * K), np.empty(2 * K, np.bool_)
    (xy, centre, is_circle, radius, length, width, theta, rms, mean_r, near, R, sig,
     occluded, R_occ) = _views(fb, bb, M, K)
    R[:] = 0.0
    xy[:, 0], xy[:, 1] = x, y
    cmax = 1
    for j in range(K):
        cmax = max(cmax, counts[j])
    T = np.empty((8, cmax))
    ux, uy, buf = np.empty(cmax), np.empty(cmax), np.empty(cmax)
    p1, p2 = np.empty(cmax), np.empty(cmax)
    A = box_angles
    score = np.empty(A)
    cosv, sinv = np.empty(A), np.empty(A)
    for k in range(A):
        a = k * (0.5 * math.pi / A)
        cosv[k], sinv[k] = math.cos(a), math.sin(a)
    d0 = max(1e-9, 0.01 * fit_tol_abs)
    occ0, occ1 = occluded_ends_arrays(pxy, pr, pbeam, order, starts, counts, origin, n_beams,
                                      full_circle, range_max, 3, 3.0 * fit_tol_abs,
                                      3.0 * (noise_frac * range_max + noise_abs), grazing_rad)
    any_large = False
    for j in range(K):
        s, c = starts[j], counts[j]
        nf = float(c)
        mr = segment_sum(r, s, c) / nf
        nr = r[s]
        for i in range(s + 1, s + c):
            nr = fmin(nr, r[i])
        mx, my = segment_sum(x, s, c) / nf, segment_sum(y, s, c) / nf
        for i in range(c):
            ux[i], uy[i] = x[s + i] - mx, y[s + i] - my
        ccx, ccy, cr, crms = _circle(x[s:s + c], y[s:s + c], ux, uy, c, mx, my, iterations, T)
        bcx, bcy, bl, bw, bt, brms = _box(ux, uy, c, mx, my, cosv, sinv, d0, score, buf, p1, p2)
        # the circle's centre must lie behind the points: farther than their mean
        dc, dm = math.hypot(ccx - ox, ccy - oy), math.hypot(mx - ox, my - oy)
        tol = fit_tol_abs + fit_tol_frac * mr
        plausible = (cr >= min_radius and cr <= max_radius and dc > dm and crms <= tol
                     and c >= 4)
        sigma_r = noise_frac * mr + noise_abs
        circ = plausible and crms + circle_margin * sigma_r <= circle_rms_ratio * brms
        # small clusters: a circle of half the span, behind the points on the mean bearing
        first, last = s, s + c - 1
        span = math.hypot(x[last] - x[first], y[last] - y[first])
        small = c < 4 and bl < 2.0 * max_radius
        rs = fmax(0.5 * span, min_extent)
        bearing = math.atan2(my - oy, mx - ox)
        if small:
            circ = True
            ccx = ox + (nr + rs) * math.cos(bearing)
            ccy = oy + (nr + rs) * math.sin(bearing)
            cr = rs
        bw, bl = fmax(bw, min_extent), fmax(bl, min_extent)
        if circ:
            rad = fmax(cr, min_extent)
            centre[j, 0], centre[j, 1] = ccx, ccy
            radius[j], length[j], width[j] = rad, 2.0 * rad, 2.0 * rad
            theta[j], rms[j] = 0.0, crms
        else:
            centre[j, 0], centre[j, 1] = bcx, bcy
            radius[j], length[j], width[j] = 0.5 * math.hypot(bl, bw), bl, bw
            theta[j], rms[j] = bt, brms
            any_large = any_large or length[j] > large_extent
        is_circle[j], mean_r[j], near[j] = circ, mr, nr
        # R = sigma^2 I (sigma = abs + frac * range + rms_k * fit rms)
        sg = meas_std_abs + meas_std_frac * mr + rms_k * rms[j]
        sig[j] = sg
        # the surface may run on past a hidden end: R_occ = sum_e w_e u_e u_e^T
        back = min(c - 1, 4)
        ubx, uby = -math.sin(bearing), math.cos(bearing)
        wo = occluded_k * span
        wo = wo * wo
        p00 = p01 = p10 = p11 = 0.0
        for e in range(2):
            if e == 0:
                dx, dy = x[first] - x[first + back], y[first] - y[first + back]
                w = wo if occ0[j] else 0.0
            else:
                dx, dy = x[last] - x[last - back], y[last] - y[last - back]
                w = wo if occ1[j] else 0.0
            nu = math.hypot(dx, dy)
            den = fmax(nu, 1e-300)
            ex, ey = (dx / den, dy / den) if nu > 0 else (ubx, uby)
            # einsum "ke,kei,kej->kij": (w u_i) u_j, summed from 0
            p00 = p00 + (w * ex) * ex
            p01 = p01 + (w * ex) * ey
            p10 = p10 + (w * ey) * ex
            p11 = p11 + (w * ey) * ey
        R_occ[j, 0, 0], R_occ[j, 0, 1], R_occ[j, 1, 0], R_occ[j, 1, 1] = p00, p01, p10, p11
        R[j, 0, 0], R[j, 1, 1] = sg * sg + p00, sg * sg + p11
        R[j, 0, 1], R[j, 1, 0] = 0.0 + p01, 0.0 + p10
    if any_large:
        # (large_k * length)^2 along large boxes
        for j in range(K):
            var = 0.0
            if not is_circle[j] and length[j] > large_extent:
                var = large_k * length[j]
                var = var * var
            cs, sn = math.cos(theta[j]), math.sin(theta[j])
            R[j, 0, 0] += var * cs * cs
            R[j, 0, 1] += var * cs * sn
            R[j, 1, 0] += var * cs * sn
            R[j, 1, 1] += var * sn * sn
    for j in range(K):
        occluded[j] = occ0[j] or occ1[j]
    return fb, bb


@njit(cache=True, error_model="numpy")
def _views(fb, bb, M, K):
    """The outputs of ``detect_arrays`` (M points, K clusters) as views of its two
    buffers, the one statement of their layout: (xy, centre, is_circle, radius, length,
    width, theta, rms, mean_r, near, R, sig, occluded, R_occ), each C-contiguous."""
    o, f = 2 * M, 2 * M + 10 * K                 # points; 2 + 4 + 4 values per cluster
    return (fb[:o].reshape((M, 2)), fb[o:o + 2 * K].reshape((K, 2)), bb[:K],
            fb[f:f + K], fb[f + K:f + 2 * K], fb[f + 2 * K:f + 3 * K], fb[f + 3 * K:f + 4 * K],
            fb[f + 4 * K:f + 5 * K], fb[f + 5 * K:f + 6 * K], fb[f + 6 * K:f + 7 * K],
            fb[o + 2 * K:o + 6 * K].reshape((K, 2, 2)), fb[f + 7 * K:f + 8 * K], bb[K:],
            fb[o + 6 * K:o + 10 * K].reshape((K, 2, 2)))


unpack = _views.py_func
"""``_views`` in Python (the service reads the buffers without a compiled call)."""
