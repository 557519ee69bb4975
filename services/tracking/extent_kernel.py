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

from shared.npsum import fmax, fmin

HALF_PI = 0.5 * math.pi
TWO_PI = 2.0 * math.pi


# returns a near face needs (on its plane, within 3 noise sigmas) to place a box's centre
FACE_POINTS = 3


@njit(cache=True, error_model="numpy")
def wrap_pi(a):
    """Angle into [-pi, pi), rad (numpy's ``%``)."""
    return np.mod(a + math.pi, TWO_PI) - math.pi


@njit(cache=True, error_model="numpy")
def align(theta_t, theta_d, length_d, width_d):
    """``align_box`` of one pair (its numpy version: tests/tracking/reference_extent.py):
    (delta, size along theta_t, size across)."""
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
                J[0, i], J[1, i], J[2, i] = jx * jx, jx * jy, jy * jy
                J[3, i], J[4, i] = jx * e, jy * e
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
          extent_alpha, thin_frac, face_frac, partial_k, depth_k, extent_decay,
          anchor_movers):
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
    os = np.empty(2)
    nf = np.zeros(2, np.int64)
    spread = np.zeros(2)
    sd = np.empty(2)
    st = np.empty(2)
    wall = np.zeros(2, np.bool_)
    rev = np.zeros(2, np.bool_)
    larger = np.zeros(2, np.bool_)
    mrev = np.zeros(2, np.bool_)
    grow_dir = np.zeros(2)
    face = np.zeros(2, np.bool_)
    anch = np.zeros(2, np.bool_)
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
        # the sensor in the box axes
        os[0], os[1] = zl[0] - to[0], zl[1] - to[1]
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
        # per axis, the returns on the near end's plane (within tol of it): how many, and
        # how far across they spread (a face seen, not the cut end of a side)
        nf[0] = nf[1] = 0
        spread[0] = spread[1] = 0.0
        if counts[b] >= 2:
            s0 = starts[b]
            for a in range(2):
                near = lo0 if a == 0 else lo1
                if to[a] < 0.0:
                    near = hi0 if a == 0 else hi1
                f_lo, f_hi = np.inf, -np.inf
                for i in range(s0, s0 + counts[b]):
                    q0 = xy[i, 0] * c + xy[i, 1] * sn
                    q1 = xy[i, 1] * c - xy[i, 0] * sn
                    qa, qo = (q0, q1) if a == 0 else (q1, q0)
                    if abs(qa - near) <= tol:
                        nf[a] += 1
                        f_lo, f_hi = fmin(f_lo, qo), fmax(f_hi, qo)
                if nf[a] >= 2:
                    spread[a] = f_hi - f_lo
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
            # a mover longer than remembered, one end where predicted and the other
            # beyond it by more than the noise (a part revealed or a neighbour merged
            # in): anchored at the end that stays, the side grows as before and the
            # state moves with the growth (not a velocity)
            mrev[a] = (anchor_movers and (not wall[a]) and (not still) and revd
                       and sd[a] > st[a] + tol)
            grow_dir[a] = 1.0 if grow_hi > grow_lo else -1.0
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
            elif mrev[a]:
                new[a], shift[a] = l_size, grow_dir[a] * 0.5 * (l_size - st[a])
            elif larger[a]:
                new[a], shift[a] = l_size, 0.0
            else:
                new[a], shift[a] = st[a], 0.0
        for a in range(2):
            part = (not wall[a]) and (not rev[a]) and (not larger[a])
            o = 1 - a
            # the near face across the axis seen whole: only a face (thin along the
            # axis), or, for a mover, with the sensor beyond that face's plane and returns
            # spread across it (the far end is what is hidden: a box driving along its
            # length toward the sensor; nearest the prediction, its motion along the axis
            # would be lost within the slack)
            away = 1.0 if to[a] >= 0.0 else -1.0
            beyond = (moving[b] and away * (zl[a] - away * 0.5 * sd[a] - os[a]) > tol
                      and nf[a] >= FACE_POINTS and st[o] > 2.0 * tol
                      and spread[a] >= face_frac * st[o])
            thin = sd[a] < thin_frac * st[a]
            face[a] = part and sd[o] >= face_frac * st[o] and (thin or beyond)
            anch[a] = face[a] and not thin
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
            elif mrev[a]:
                # the end that stays, plus half the (grown) side toward the other
                zn[a] = zl[a] - grow_dir[a] * 0.5 * (sd[a] - new[a])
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
        # R = sigma^2 I + R_occ + R_t diag(var) R_t^T: the box axes carry their inflation;
        # along an axis placed by a mover's near face beyond which the sensor is, no
        # hidden-end inflation (R_occ in the box axes without that row and column)
        s2 = sig * sig
        w0, w1 = var[0], var[1]
        cross = (w0 - w1) * c * sn
        o00 = c * c * R_occ[b, 0, 0] + 2.0 * c * sn * R_occ[b, 0, 1] + sn * sn * R_occ[b, 1, 1]
        o11 = sn * sn * R_occ[b, 0, 0] - 2.0 * c * sn * R_occ[b, 0, 1] + c * c * R_occ[b, 1, 1]
        o01 = c * sn * (R_occ[b, 1, 1] - R_occ[b, 0, 0]) + (c * c - sn * sn) * R_occ[b, 0, 1]
        if anch[0] or anch[1]:
            if anch[0]:
                o00, o01 = 0.0, 0.0
            if anch[1]:
                o11, o01 = 0.0, 0.0
            q00 = c * c * o00 - 2.0 * c * sn * o01 + sn * sn * o11
            q11 = sn * sn * o00 + 2.0 * c * sn * o01 + c * c * o11
            q01 = c * sn * (o00 - o11) + (c * c - sn * sn) * o01
        else:
            q00, q11, q01 = R_occ[b, 0, 0], R_occ[b, 1, 1], R_occ[b, 0, 1]
        R[b, 0, 0] = q00 + (s2 + w0 * c * c + w1 * sn * sn)
        R[b, 1, 1] = q11 + (s2 + w0 * sn * sn + w1 * c * c)
        R[b, 0, 1] = q01 + cross
        R[b, 1, 0] = q01 + cross
        # keep size[0] the longer side: swap axes if needed
        if new[1] > new[0]:
            th_out[b] = wrap_pi(theta + HALF_PI)
            new_out[b, 0], new_out[b, 1] = new[1], new[0]
        else:
            th_out[b] = theta
            new_out[b, 0], new_out[b, 1] = new[0], new[1]
        th_used[b] = theta
    return z_out, R, sh_out, th_out, new_out, pin, th_used


@njit(cache=True, error_model="numpy")
def _clip(a, lo, hi):
    """``np.clip`` of a float (NaN propagated)."""
    return fmin(fmax(a, lo), hi)


@njit(cache=True, error_model="numpy")
def measure_pairs(score_t, radius_t, size_t, theta_t, xm, x_last, moving, rows, js, xp,
                  d_circle, d_n, d_radius, d_length, d_width, d_theta, d_centre, d_R,
                  d_sigma, d_occluded, d_nearest, d_R_occ, xy, starts, counts, has_pts,
                  origin, crowd, r_old, s_old, shape_votes, radius_alpha, theta_alpha,
                  extent_alpha, rigid_min_extent, large_extent, large_angle, thin_frac,
                  face_frac, partial_k, depth_k, extent_decay, anchor_movers):
    """``extent.measure`` after the ownership cut (see there) for S pairs (track row,
    detection): the shape vote and the extent update written into the track table's
    fields ``score_t``, ``radius_t``, ``size_t``, ``theta_t``; returns (z (S, 2),
    R (S, 2, 2), shift (S, 2), changed (S,), zs (S, 2))."""
    S = rows.size
    z = np.empty((S, 2))
    R = np.empty((S, 2, 2))
    shift = np.zeros((S, 2))
    changed = np.zeros(S, np.bool_)
    is_c = np.zeros(S, np.bool_)
    disagree = np.zeros(S, np.bool_)
    known = np.zeros(S, np.bool_)
    rigid = np.zeros(S, np.bool_)
    radius = np.empty(S)
    size = np.empty((S, 2))
    theta = np.empty(S)
    npts = np.zeros(S, np.int64)
    for s in range(S):
        t, j = rows[s], js[s]
        dc = d_circle[j]
        if has_pts:
            npts[s] = counts[j]
        # shape vote: + circle, - box, weighted by the returns seen (n / 10 in [0.2, 2])
        w = _clip(float(d_n[j]) / 10.0, 0.2, 2.0)
        score0 = score_t[t]
        was_c = score0 > 0
        sc = _clip(score0 + (w if dc else -w), -shape_votes, shape_votes)
        if sc == 0.0:
            sc = 1e-3 if dc else -1e-3
        ic = sc > 0
        score_t[t] = sc
        is_c[s] = ic
        changed[s] = ic != was_c
        disagree[s] = dc != ic
        rad, th = radius_t[t], theta_t[t]
        s0, s1 = size_t[t, 0], size_t[t, 1]
        # the track changed shape: its remembered extent was of the other shape
        if changed[s] and ic:
            rad = d_radius[j]
        if changed[s] and not ic:
            th = d_theta[j]
            s0, s1 = d_length[j], d_width[j]
        z[s, 0], z[s, 1] = d_centre[j, 0], d_centre[j, 1]
        for a in range(2):
            for b in range(2):
                R[s, a, b] = d_R[j, a, b]
        known[s] = ic and (d_occluded[j] or not dc) and npts[s] >= 3
        if ic and not known[s] and dc:
            rad = rad + radius_alpha * (d_radius[j] - rad)
        if ic and not known[s] and not dc:
            # a circle track seen as a box: centre behind the nearest return, one radius
            # away along the bearing of the visible part
            b0, b1 = d_centre[j, 0] - origin[0], d_centre[j, 1] - origin[1]
            nb = math.hypot(b0, b1)
            if nb > 0:
                f = d_nearest[j] + rad
                z[s, 0] = origin[0] + b0 / nb * f
                z[s, 1] = origin[1] + b1 / nb * f
        if ic:
            s0, s1 = 2.0 * rad, 2.0 * rad
        elif fmax(s0, s1) < rigid_min_extent:
            # small boxes, not rigid: the extent follows what is seen
            delta, ld, wd = align(th, d_theta[j], d_length[j], d_width[j])
            th2 = th if dc else wrap_pi(th + theta_alpha * delta)
            z0 = s0 + extent_alpha * (ld - s0)
            z1 = s1 + extent_alpha * (wd - s1)
            if z1 > z0:
                th, s0, s1 = wrap_pi(th2 + HALF_PI), z1, z0
            else:
                th, s0, s1 = th2, z0, z1
            rad = 0.5 * math.hypot(s0, s1)
        else:
            rigid[s] = True
        radius[s], theta[s] = rad, th
        size[s, 0], size[s, 1] = s0, s1
    pinned = np.zeros(S, np.bool_)
    pz = np.empty((S, 2))
    k = np.nonzero(known)[0]
    if k.size:
        # partly hidden or badly fitted: the centre at the track's radius from the returns
        c0 = np.empty((k.size, 2))
        jk = js[k]
        for i in range(k.size):
            s = k[i]
            src = d_centre[js[s]] if d_circle[js[s]] else xp[s]
            c0[i, 0], c0[i, 1] = src[0], src[1]
        zk = known_radius_centres(xy, starts[jk], counts[jk], radius[k], c0, origin, 4)
        for i in range(k.size):
            s = k[i]
            v = d_sigma[js[s]] * d_sigma[js[s]]
            z[s, 0], z[s, 1] = zk[i, 0], zk[i, 1]
            R[s, 0, 0], R[s, 1, 1] = v, v
            R[s, 0, 1], R[s, 1, 0] = 0.0 * v, 0.0 * v
    k = np.nonzero(rigid)[0]
    if k.size:
        jk = js[k]
        rk = rows[k]
        zb, Rb, sh, th, sz, pin, th_m = boxes(
            theta[k], size[k], d_circle[jk], d_theta[jk], d_length[jk], d_width[jk],
            d_centre[jk], xp[k], x_last[rk], origin, xy, starts[jk],
            counts[jk] if has_pts else np.zeros(k.size, np.int64), d_sigma[jk],
            d_occluded[jk], moving[rk], d_R_occ[jk], large_extent, large_angle,
            theta_alpha, extent_alpha, thin_frac, face_frac, partial_k, depth_k,
            extent_decay, anchor_movers)
        M = xm.shape[1] - 1
        for i in range(k.size):
            s = k[i]
            z[s, 0], z[s, 1] = zb[i, 0], zb[i, 1]
            for a in range(2):
                for b in range(2):
                    R[s, a, b] = Rb[i, a, b]
            shift[s, 0], shift[s, 1] = sh[i, 0], sh[i, 1]
            theta[s] = th[i]
            size[s, 0], size[s, 1] = sz[i, 0], sz[i, 1]
            if pin[i, 0] or pin[i, 1]:
                # the static filter's own position on the axes measured from the track's
                # state (a wall along itself, a revealed part): in the box axes and back
                c, sn = math.cos(th_m[i]), math.sin(th_m[i])
                xs0 = xm[rows[s], M, 0] + sh[i, 0]
                xs1 = xm[rows[s], M, 1] + sh[i, 1]
                zq0, zq1 = zb[i, 0], zb[i, 1]
                a1 = c * xs0 + sn * xs1 if pin[i, 0] else c * zq0 + sn * zq1
                a2 = -sn * xs0 + c * xs1 if pin[i, 1] else -sn * zq0 + c * zq1
                pz[s, 0], pz[s, 1] = c * a1 - sn * a2, sn * a1 + c * a2
                pinned[s] = True
            radius[s] = 0.5 * math.hypot(sz[i, 0], sz[i, 1])
    zs = z.copy()             # the measurement of the static filter (lr test)
    for s in range(S):
        if pinned[s]:
            zs[s, 0], zs[s, 1] = pz[s, 0], pz[s, 1]
        if crowd[s]:
            # a cluster that holds another track grows no remembered side
            if is_c[s]:
                radius[s] = fmin(radius[s], r_old[s])
                size[s, 0], size[s, 1] = 2.0 * radius[s], 2.0 * radius[s]
            else:
                size[s, 0] = fmin(size[s, 0], s_old[s, 0])
                size[s, 1] = fmin(size[s, 1], s_old[s, 1])
                radius[s] = 0.5 * math.hypot(size[s, 0], size[s, 1])
                if anchor_movers and moving[rows[s]] and rigid[s]:
                    # a mover's side grown while anchored (boxes): not grown, so
                    # neither the state nor the centre moves with it
                    z[s, 0], z[s, 1] = z[s, 0] - shift[s, 0], z[s, 1] - shift[s, 1]
                    zs[s, 0], zs[s, 1] = zs[s, 0] - shift[s, 0], zs[s, 1] - shift[s, 1]
                    shift[s, 0], shift[s, 1] = 0.0, 0.0
        t = rows[s]
        radius_t[t] = radius[s]
        size_t[t, 0], size_t[t, 1] = size[s, 0], size[s, 1]
        theta_t[t] = theta[s]
        if disagree[s] and not changed[s]:
            # a detection of the other shape places the centre differently: trust it
            # less, bounded by the size of a large object
            rad = fmin(radius[s], large_extent)
            v = (partial_k * rad) * (partial_k * rad)
            R[s, 0, 0] += v
            R[s, 0, 1] += 0.0 * v
            R[s, 1, 0] += 0.0 * v
            R[s, 1, 1] += v
    return z, R, shift, changed, zs
