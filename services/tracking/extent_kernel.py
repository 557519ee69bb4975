"""The extent measurement's per-pair stages compiled (numba): the centre of a circle of
known radius through a cluster's returns (Gauss-Newton) and the rigid-box measurement
(``extent.measure_boxes``), one pass over the pairs and their returns.

The same elementwise expressions as the numpy versions (kept in
``tests/tracking/reference_extent.py``), in the same order, without fast-math; the sums
over a cluster's returns in ``np.add.reduceat``'s order (:func:`shared.npsum.segment_sum`),
a sum over two columns in order, minima and maxima as ``np.minimum`` / ``np.maximum``
(NaN propagated). ``tests/tracking/test_track_kernels.py`` compares them bit for bit.

Units: lengths in the scan's length unit, angles in rad.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import segment_sum

from .filter_kernel import fmax, fmin

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def wrap_pi(a):
    """Angle into [-pi, pi), rad (numpy's ``%``)."""
    return np.mod(a + math.pi, TWO_PI) - math.pi


@njit(cache=True, error_model="numpy")
def align(theta_t, theta_d, length_d, width_d):
    """``extent.align_box`` of one pair: (delta, size along theta_t, size across)."""
    delta = wrap_pi(theta_d - theta_t)
    k = np.rint(delta / HALF_PI)
    delta = delta - k * HALF_PI
    odd = (k == k) and abs(k) < 9.2e18 and (int(k) % 2) != 0
    if odd:
        return delta, width_d, length_d
    return delta, length_d, width_d


@njit(cache=True, error_model="numpy")
def known_radius_centres(xy, starts, counts, radius, c0, origin, iterations):
    """Centres (K, 2) of circles of known ``radius`` (K,) through the returns
    xy[starts[k]: starts[k] + counts[k]] from the start centres c0 (K, 2): pushed behind
    the returns as seen from ``origin`` if in front of them, then Gauss-Newton on
    e_i = |p_i - c| - r."""
    K = starts.size
    out = np.empty((K, 2))
    o0, o1 = origin[0], origin[1]
    nmax = 0
    for k in range(K):
        nmax = max(nmax, counts[k])
    J = np.empty((5, max(nmax, 1)))
    for k in range(K):
        s, n, r = starts[k], counts[k], radius[k]
        c0x, c0y = c0[k, 0], c0[k, 1]
        nf = float(n)
        m0 = segment_sum(xy[:, 0], s, n) / nf
        m1 = segment_sum(xy[:, 1], s, n) / nf
        dm0, dm1 = m0 - o0, m1 - o1
        nm = math.hypot(dm0, dm1)
        safe = nm if nm > 0 else 1.0
        ahead = ((c0x - o0) * dm0 + (c0y - o1) * dm1) / safe
        cx, cy = c0x, c0y
        if nm > 0 and ahead < nm:
            # a circle's centre lies behind its visible arc
            cx = o0 + dm0 / safe * (nm + r)
            cy = o1 + dm1 / safe * (nm + r)
        for _ in range(iterations):
            for i in range(n):
                d0 = xy[s + i, 0] - cx
                d1 = xy[s + i, 1] - cy
                dist = fmax(math.hypot(d0, d1), 1e-12)
                e = dist - r
                jx, jy = -d0 / dist, -d1 / dist
                J[0, i], J[1, i], J[2, i], J[3, i], J[4, i] = jx * jx, jx * jy, jy * jy, jx * e, jy * e
            a = segment_sum(J[0], 0, n) + 1e-9
            b = segment_sum(J[1], 0, n)
            dd = segment_sum(J[2], 0, n) + 1e-9
            g0 = segment_sum(J[3], 0, n)
            g1 = segment_sum(J[4], 0, n)
            det = a * dd - b * b
            # (J^T J) delta = -J^T e, 2x2 in closed form
            cx = cx + -(dd * g0 - b * g1) / det
            cy = cy + -(a * g1 - b * g0) / det
        out[k, 0], out[k, 1] = cx, cy
    return out


@njit(cache=True, error_model="numpy")
def boxes(theta_in, size, dc, thd, ld0, wd0, zc, xp, x_last, origin, xy, starts, counts,
          sigma, occluded, moving, R_occ, large_extent, large_angle, theta_alpha,
          extent_alpha, thin_frac, face_frac, partial_k, depth_k, extent_decay):
    """``extent.measure_boxes`` of B pairs (see there): returns (z (B, 2), R (B, 2, 2),
    shift (B, 2), theta (B,), size (B, 2), pinned (B, 2), theta of the axes used (B,))."""
    B = theta_in.size
    z_out = np.empty((B, 2))
    R = np.empty((B, 2, 2))
    sh_out = np.empty((B, 2))
    th_out = np.empty(B)
    new_out = np.empty((B, 2))
    pin = np.zeros((B, 2), np.bool_)
    th_used = np.empty(B)
    zl = np.empty(2)
    pl = np.empty(2)
    al = np.empty(2)
    to = np.empty(2)
    sd = np.empty(2)
    st = np.empty(2)
    wall = np.zeros(2, np.bool_)
    rev = np.zeros(2, np.bool_)
    larger = np.zeros(2, np.bool_)
    face = np.zeros(2, np.bool_)
    inpart = np.zeros(2, np.bool_)
    slack = np.empty(2)
    new = np.empty(2)
    shift = np.empty(2)
    zn = np.empty(2)
    var = np.empty(2)
    for b in range(B):
        delta, ld, _w = align(theta_in[b], thd[b], ld0[b], wd0[b])
        if dc[b]:
            delta = 0.0
        st[0], st[1] = size[b, 0], size[b, 1]
        # a wall: only views of much of it turn it, slowly
        if st[0] > large_extent:
            alpha = theta_alpha * 0.3 * fmin(1.0, ld / st[0]) if abs(delta) < large_angle else 0.0
        else:
            alpha = theta_alpha
        theta = wrap_pi(theta_in[b] + alpha * delta)
        c, sn = math.cos(theta), math.sin(theta)
        # the vectors in the box axes e1 = (c, s), e2 = (-s, c): R^T v
        v0, v1 = zc[b, 0], zc[b, 1]
        zl[0], zl[1] = c * v0 + sn * v1, c * v1 - sn * v0
        v0, v1 = xp[b, 0], xp[b, 1]
        pl[0], pl[1] = c * v0 + sn * v1, c * v1 - sn * v0
        v0, v1 = x_last[b, 0], x_last[b, 1]
        al[0], al[1] = c * v0 + sn * v1, c * v1 - sn * v0
        v0, v1 = zc[b, 0] - origin[0], zc[b, 1] - origin[1]
        to[0], to[1] = c * v0 + sn * v1, c * v1 - sn * v0
        # without returns: the detection's box in the track's axes
        _d, ldn, wdn = align(theta, thd[b], ld0[b], wd0[b])
        sd[0], sd[1] = fmax(ldn, 0.0), fmax(wdn, 0.0)
        if counts[b] >= 2:
            s0 = starts[b]
            lo0 = hi0 = xy[s0, 0] * c + xy[s0, 1] * sn      # the returns in the box axes
            lo1 = hi1 = xy[s0, 1] * c - xy[s0, 0] * sn
            for i in range(s0 + 1, s0 + counts[b]):
                q0 = xy[i, 0] * c + xy[i, 1] * sn
                q1 = xy[i, 1] * c - xy[i, 0] * sn
                lo0, hi0 = fmin(lo0, q0), fmax(hi0, q0)
                lo1, hi1 = fmin(lo1, q1), fmax(hi1, q1)
            zl[0], zl[1] = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1)   # the visible centre
            sd[0], sd[1] = hi0 - lo0, hi1 - lo1                  # and its extent
        sig = sigma[b]
        tol = 3.0 * sig
        # an end hidden (occluder, range, grazing): smaller growth counts as revealed
        grow_tol = (0.5 if occluded[b] else 1.0) * tol
        still = not moving[b]
        # a view of the same wall: on its line, and aligned with it
        wall[0] = (still and st[0] > large_extent
                   and (abs(delta) < large_angle or sd[0] < 0.5 * st[0])
                   and abs(zl[1] - al[1]) <= 0.5 * st[1] + 0.5 * sd[1] + tol)
        wall[1] = False
        for a in range(2):
            hs_t, hs_d = 0.5 * st[a], 0.5 * sd[a]
            # the wall: union with what was seen, "where it was plus the growth"
            lo = fmin(al[a] - hs_t, zl[a] - hs_d)
            hi = fmax(al[a] + hs_t, zl[a] + hs_d)
            w_size, w_shift = hi - lo, 0.5 * (lo + hi) - al[a]
            # a hidden part revealed: the union of the predicted box and the detection
            grow_hi = (zl[a] + 0.5 * sd[a]) - (pl[a] + 0.5 * st[a])
            grow_lo = (pl[a] - 0.5 * st[a]) - (zl[a] - 0.5 * sd[a])
            revd = (fmax(grow_hi, grow_lo) > grow_tol) and (abs(fmin(grow_hi, grow_lo)) <= grow_tol)
            rev[a] = (not wall[a]) and still and revd
            lo = fmin(pl[a] - hs_t, zl[a] - hs_d)
            hi = fmax(pl[a] + hs_t, zl[a] + hs_d)
            r_size, r_shift = hi - lo, 0.5 * (lo + hi) - pl[a]
            larger[a] = (not wall[a]) and (not rev[a]) and sd[a] > st[a]
            l_size = st[a] + (1.0 if sd[a] <= st[a] + tol else extent_alpha) * (sd[a] - st[a])
            slack[a] = st[a] - sd[a]
            if wall[a]:
                new[a], shift[a] = w_size, w_shift
            elif rev[a]:
                new[a], shift[a] = r_size, r_shift
            elif larger[a]:
                new[a], shift[a] = l_size, 0.0
            else:
                new[a], shift[a] = st[a], 0.0
        for a in range(2):
            part = (not wall[a]) and (not rev[a]) and (not larger[a])
            o = 1 - a
            face[a] = part and sd[a] < thin_frac * st[a] and sd[o] >= face_frac * st[o]
            inpart[a] = part and not face[a]
        for a in range(2):
            # seen in part: the centre nearest the prediction within the slack
            z_part = fmin(fmax(pl[a], zl[a] - 0.5 * slack[a]), zl[a] + 0.5 * slack[a])
            var_part = (partial_k * slack[a]) * (partial_k * slack[a])
            if inpart[a]:
                new[a] = st[a] - extent_decay * slack[a]
            away = 1.0 if to[a] >= 0.0 else -1.0
            if wall[a]:
                zn[a] = al[a] + shift[a]
            elif rev[a]:
                zn[a] = pl[a] + shift[a]
            elif face[a]:
                zn[a] = zl[a] + away * 0.5 * slack[a]
            elif inpart[a]:
                zn[a] = z_part
            else:
                zn[a] = zl[a]
            if face[a]:
                var[a] = (depth_k * slack[a]) * (depth_k * slack[a])
            elif inpart[a]:
                var[a] = var_part
            else:
                var[a] = 0.0
            pin[b, a] = wall[a] or rev[a]
        # back to the world frame: z = R zn, shift likewise
        z_out[b, 0], z_out[b, 1] = c * zn[0] - sn * zn[1], sn * zn[0] + c * zn[1]
        sh_out[b, 0], sh_out[b, 1] = c * shift[0] - sn * shift[1], sn * shift[0] + c * shift[1]
        # R = sigma^2 I + R_occ + R_t diag(var) R_t^T: the box axes carry their inflation
        s2 = sig * sig
        w0, w1 = var[0], var[1]
        cross = (w0 - w1) * c * sn
        R[b, 0, 0] = R_occ[b, 0, 0] + (s2 + w0 * c * c + w1 * sn * sn)
        R[b, 1, 1] = R_occ[b, 1, 1] + (s2 + w0 * sn * sn + w1 * c * c)
        R[b, 0, 1] = R_occ[b, 0, 1] + cross
        R[b, 1, 0] = R_occ[b, 1, 0] + cross
        # keep size[0] the longer side: swap axes if needed
        if new[1] > new[0]:
            th_out[b] = wrap_pi(theta + HALF_PI)
            new_out[b, 0], new_out[b, 1] = new[1], new[0]
        else:
            th_out[b] = theta
            new_out[b, 0], new_out[b, 1] = new[0], new[1]
        th_used[b] = theta
    return z_out, R, sh_out, th_out, new_out, pin, th_used
