"""The first versions of the functions of the tracker's hot path that were rewritten for
speed (the cluster fits, now services/tracking/fits.py; the static geometry, the concave
split, the ring sensor's quadrants, circle crossings and features), kept as the reference
that ``test_fits.py`` and ``test_fast_paths.py`` compare the fast ones with, bit for bit."""
from __future__ import annotations

import math

import numpy as np

from services.tracking.rings import HALF_PI, Crossings
from services.tracking.segmentation import (Clusters, ScanPoints, _recluster,
                                            breakpoint_threshold)
from services.tracking.static import StaticGeometry, point_labels


def _csum(v: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per-cluster sums of v (M,) or (M, A) along axis 0."""
    return np.add.reduceat(v, starts, axis=0)


def fit_circles(xy: np.ndarray, cl: Clusters, iterations: int = 3
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares circles through each cluster: algebraic (Kasa) start, then
    ``iterations`` Gauss-Newton steps on the geometric residual |p - c| - r.

    Returns centres (K, 2), radii (K,) and RMS geometric residuals (K,), all finite and
    bounded by the cluster's size. A degenerate cluster (two points, or collinear ones:
    the Kasa system is singular) gets the fallback circle centred on the points' mean with
    the RMS distance from it as radius, r^2 = mean(|p - mean|^2), and no Gauss-Newton step;
    its centre is not behind the points, so the caller never takes it for a circle. (The
    first fallback was a radius of 1e9: its residual, ~1e9, became the detection's
    measurement std and a new track's P ~ 1e18.) The per-cluster sums of each step are one
    ``np.add.reduceat`` over a stack of the per-point terms.
    """
    st, n, lab = cl.starts, cl.counts.astype(float), cl.label
    mean = _csum(xy, st) / n[:, None]
    u = xy - mean[lab]
    uu, vv = u[:, 0] * u[:, 0], u[:, 1] * u[:, 1]
    w = uu + vv
    terms = np.empty((xy.shape[0], 5))
    terms[:, 0], terms[:, 1], terms[:, 2] = uu, vv, u[:, 0] * u[:, 1]
    terms[:, 3], terms[:, 4] = u[:, 0] * w, u[:, 1] * w
    suu, svv, suv, bu, bv = _csum(terms, st).T
    # Kasa in centred coordinates: [Suu Suv; Suv Svv] [a; b] = 0.5 [Su(u2+v2); Sv(u2+v2)]
    det = suu * svv - suv * suv
    eps = 1e-12 * (suu + svv) ** 2 + 1e-300
    ok = np.abs(det) > eps
    det_s = np.where(ok, det, 1.0)
    a = 0.5 * (svv * bu - suv * bv) / det_s
    b = 0.5 * (suu * bv - suv * bu) / det_s
    # r^2 = a^2 + b^2 + mean(u^2 + v^2); degenerate: a = b = 0, r^2 = mean(u^2 + v^2)
    a, b = np.where(ok, a, 0.0), np.where(ok, b, 0.0)
    rad = np.sqrt(a * a + b * b + (suu + svv) / n)
    c = mean + np.stack([a, b], axis=1)
    J = np.empty((xy.shape[0], 8))
    for _ in range(iterations):
        d = xy - c[lab]
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        e = dist - rad[lab]  # residual e_i = |p_i - c| - r
        # Jacobian rows J_i = [-(p-c)/|p-c|, -1]
        jx, jy = -d[:, 0] / dist, -d[:, 1] / dist
        J[:, 0], J[:, 1], J[:, 2] = jx * jx, jx * jy, jy * jy
        J[:, 3], J[:, 4] = jx, jy
        J[:, 5], J[:, 6], J[:, 7] = jx * e, jy * e, e
        sxx, sxy, syy, sx, sy, gx, gy, ge = _csum(J, st).T
        # Gauss-Newton: (J^T J) delta = -J^T e, J^T J = [[sxx, sxy, -sx], [sxy, syy, -sy],
        # [-sx, -sy, n]] (+ a small ridge), solved by Cramer's rule
        ridge = 1e-9 * (sxx + syy + n + 1.0)
        a00, a11, a22 = sxx + ridge, syy + ridge, n + ridge
        a01, a02, a12 = sxy, -sx, -sy
        r0, r1, r2 = -gx, -gy, ge
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        dt = a00 * c00 + a01 * c01 + a02 * c02
        good = ok & (np.abs(dt) > 1e-300)
        dt = np.where(good, dt, 1.0)
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        s0 = (c00 * r0 + c01 * r1 + c02 * r2) / dt
        s1 = (c01 * r0 + c11 * r1 + c12 * r2) / dt
        s2 = (c02 * r0 + c12 * r1 + c22 * r2) / dt
        good &= np.isfinite(s0) & np.isfinite(s1) & np.isfinite(s2)
        c = c + np.where(good[:, None], np.stack([s0, s1], axis=1), 0.0)
        rad = np.where(good, np.abs(rad + s2), rad)
    d = xy - c[lab]
    e = np.hypot(d[:, 0], d[:, 1]) - rad[lab]
    rms = np.sqrt(_csum(e * e, st) / n)
    return c, rad, rms


def fit_boxes(xy: np.ndarray, cl: Clusters, n_angles: int = 30, d0: float = 1e-3
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Oriented boxes around each cluster: the search-based L-shape fit of Zhang et al.
    (2017) with the closeness criterion over ``n_angles`` orientations in [0, pi/2),
    refined by a parabola through the best score and its neighbours.

    Returns centres (K, 2), length (K,) along theta, width (K,) across (length >= width),
    theta (K,) in (-pi/2, pi/2], and RMS distance of the points to the nearest box edge.
    ``d0`` (length unit): floor of the closeness distance.
    """
    st, lab = cl.starts, cl.label
    mean = _csum(xy, st) / cl.counts[:, None]
    u = xy - mean[lab]  # centred for precision
    ang = np.arange(n_angles) * (0.5 * math.pi / n_angles)
    cs, sn = np.cos(ang), np.sin(ang)

    def score_at(cosv: np.ndarray, sinv: np.ndarray, per_point: bool):
        # c1 = p . e1, c2 = p . e2 with e1 = (cos, sin), e2 = (-sin, cos); both in one
        # array (M, 2, A) so that each reduction is one call
        ux, uy = u[:, 0, None], u[:, 1, None]
        if per_point:
            cosv, sinv = cosv[:, None], sinv[:, None]
        cc = np.empty((u.shape[0], 2, np.shape(cosv)[-1]))
        cc[:, 0] = ux * cosv + uy * sinv
        cc[:, 1] = uy * cosv - ux * sinv
        mx, mn = np.maximum.reduceat(cc, st, axis=0), np.minimum.reduceat(cc, st, axis=0)
        dd = np.minimum(mx[lab] - cc, cc - mn[lab])
        d = np.minimum(dd[:, 0], dd[:, 1])
        if per_point:
            d = d[:, 0]
            mx, mn = mx[..., 0], mn[..., 0]
        # closeness score = sum_i 1 / max(d_i, d0)
        return _csum(1.0 / np.maximum(d, d0), st), (mn[:, 0], mx[:, 0], mn[:, 1], mx[:, 1]), d

    score, _, _ = score_at(cs, sn, per_point=False)  # (K, A)
    best = np.argmax(score, axis=1)
    k = np.arange(cl.k)
    s0 = score[k, (best - 1) % n_angles]
    s1 = score[k, best]
    s2 = score[k, (best + 1) % n_angles]
    den = s0 - 2.0 * s1 + s2
    # parabola vertex offset: (s0 - s2) / (2 (s0 - 2 s1 + s2)), in units of the step
    off = np.where(den < 0, 0.5 * (s0 - s2) / np.where(den < 0, den, -1.0), 0.0)
    th = ang[best] + np.clip(off, -0.5, 0.5) * (0.5 * math.pi / n_angles)
    cth, sth = np.cos(th), np.sin(th)
    _, (mn1, mx1, mn2, mx2), d = score_at(cth[lab], sth[lab], per_point=True)
    rms = np.sqrt(_csum(d * d, st) / cl.counts)
    m1, m2 = 0.5 * (mn1 + mx1), 0.5 * (mn2 + mx2)
    # centre = mean + m1 e1 + m2 e2
    centre = mean + np.stack([m1 * cth - m2 * sth, m1 * sth + m2 * cth], axis=1)
    e1, e2 = mx1 - mn1, mx2 - mn2
    swap = e2 > e1
    length = np.where(swap, e2, e1)
    width = np.where(swap, e1, e2)
    theta = np.where(swap, th + 0.5 * math.pi, th)
    theta = wrap_half_pi(theta)
    return centre, length, width, theta, rms


def wrap_half_pi(theta: np.ndarray) -> np.ndarray:
    """Axis angle modulo pi, into (-pi/2, pi/2]."""
    t = np.mod(np.asarray(theta, float) + 0.5 * math.pi, math.pi) - 0.5 * math.pi
    return np.where(t <= -0.5 * math.pi, t + math.pi, t)


def static_geometry(pts: ScanPoints, cl: Clusters, moving_clusters: np.ndarray,
                    gap_abs: float, lambda_rad: float, noise_frac: float, noise_abs: float,
                    noise_k: float, join_spacings: float = 2.0) -> StaticGeometry:
    """The static returns of the scan ``pts`` (clusters ``cl``; ``moving_clusters`` (K,)
    True for the clusters of moving tracks), their sigma and the seen segments between
    neighbouring ones (the breakpoint settings as in ``cluster_points``)."""
    n = pts.r.size
    if n == 0:
        return StaticGeometry(np.zeros((0, 2)), 0.0, np.zeros((0, 4)))
    lab = point_labels(n, cl)
    moving = np.zeros(n, bool)
    if moving_clusters.size and moving_clusters.any():
        inc = lab >= 0
        moving[inc] = moving_clusters[lab[inc]]
    static = ~moving
    xy, r, beam = pts.xy, pts.r, pts.beam
    # neighbours: row i and i + 1 (beam order), and the seam of a 360-degree scan
    a = np.arange(n - 1)
    b = a + 1
    if pts.full_circle and n > 1:
        a, b = np.append(a, n - 1), np.append(b, 0)
    db = (beam[b] - beam[a]) % pts.n_beams if pts.full_circle else beam[b] - beam[a]
    step = np.hypot(*(xy[b] - xy[a]).T)
    thr = breakpoint_threshold(r[a], r[b], db * pts.increment, gap_abs, lambda_rad,
                               noise_frac, noise_abs, noise_k)
    # a segment must stay within a beam spacing of the surface: no longer than
    # ``join_spacings`` beam spacings at its range (a steeper step may be a gap between
    # two objects, one behind the other: the returns stay points)
    sig = math.sqrt(2.0) * (noise_frac * np.maximum(r[a], r[b]) + noise_abs)
    near = step <= join_spacings * np.minimum(r[a], r[b]) * pts.increment + sig
    join = (db == 1) & static[a] & static[b] & (step <= thr) & near
    segments = np.concatenate([xy[a[join]], xy[b[join]]], axis=1)
    sp = xy[static]
    sigma = float(np.max(noise_frac * r[static] + noise_abs)) if sp.size else 0.0
    return StaticGeometry(sp, sigma, segments)


def split_concave(pts: ScanPoints, cl: Clusters, noise_frac: float, noise_abs: float,
                  k: float = 4.0, min_points: int = 2) -> Clusters:
    """Split clusters at concave junctions: an interior local maximum of the range that
    stands out by more than ``k`` range-noise sigmas above the nearest returns on both
    sides. Convex shapes (a circle, a box face or corner, a flat wall) have none; two
    objects side by side (touching, or passing through each other) meet in one."""
    if cl.k == 0 or cl.order.size < 5:
        return cl
    r = pts.r[cl.order]
    lab = cl.label
    L = cl.k
    big = 4.0 * (float(r.max()) + 1.0)
    # smooth over three returns (within a cluster) against single-beam noise
    rs = r.copy()
    same_prev = np.r_[False, lab[1:] == lab[:-1]]
    same_next = np.r_[lab[:-1] == lab[1:], False]
    inner = same_prev & same_next
    rs[inner] = (r[np.flatnonzero(inner) - 1] + r[inner] + r[np.flatnonzero(inner) + 1]) / 3.0
    # running minima from each cluster's start and from its end
    left = np.minimum.accumulate(rs - lab * big) + lab * big
    rev = (L - 1 - lab)[::-1]
    right = (np.minimum.accumulate(rs[::-1] - rev * big) + rev * big)[::-1]
    is_max = inner & (rs >= np.r_[rs[0], rs[:-1]]) & (rs >= np.r_[rs[1:], rs[-1]])
    prominence = rs - np.maximum(left, right)
    sigma = noise_frac * rs + noise_abs
    cut_at = np.flatnonzero(is_max & (prominence > k * sigma + 1e-12))
    if cut_at.size == 0:
        return cl
    # the junction return goes with the nearer side: a new cluster starts after it
    return _recluster(cl, cut_at + 1, min_points)


def quadrant(angle: np.ndarray) -> np.ndarray:
    """Quadrant index of world-frame bearings (rad): 0 [0, 90), 1 [90, 180], 2 [-180, -90),
    3 [-90, 0) degrees."""
    a = np.asarray(angle, dtype=float)
    a = np.where(a > math.pi, a - 2 * math.pi, a)
    a = np.where(a < -math.pi, a + 2 * math.pi, a)
    q = np.where(a >= 0.0, np.where(a < HALF_PI, 0, 1), np.where(a < -HALF_PI, 2, 3))
    q = np.where(a == -math.pi, 1, q)  # -180 and 180 are the same bearing: Q2 holds 180
    return q.astype(np.intp)


# ---------------------------------------------------------------------------- outlines


def circle_crossings(centre: np.ndarray, radius: np.ndarray, origin: np.ndarray,
                     radii: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersections of K circles (centre, radius) with the rings around ``origin``.

    With d = |c - o| and phi the bearing of c: ring R meets the circle where
    |d - rho| <= R <= d + rho, at bearings phi +- alpha, cos alpha = (d^2 + R^2 - rho^2) / (2 d R).
    Returns (obstacle index, ring index, points (P, 2)); a tangent ring gives one point.
    """
    K = centre.shape[0]
    if K == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 2))
    dv = centre - origin
    d = np.hypot(dv[:, 0], dv[:, 1])[:, None]          # (K, 1)
    phi = np.arctan2(dv[:, 1], dv[:, 0])[:, None]
    rho = radius[:, None]
    R = radii[None, :]                                  # (1, 4)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_a = (d * d + R * R - rho * rho) / (2.0 * d * R)  # law of cosines
    hit = (np.abs(cos_a) <= 1.0) & (d > 0)
    alpha = np.arccos(np.clip(cos_a, -1.0, 1.0))
    two = hit & (alpha > 1e-12)
    ki, ri = np.nonzero(hit)
    ki2, ri2 = np.nonzero(two)
    ang = np.concatenate([phi[ki, 0] + alpha[ki, ri], phi[ki2, 0] - alpha[ki2, ri2]])
    obst = np.concatenate([ki, ki2])
    ring = np.concatenate([ri, ri2])
    rr = radii[ring]
    pts = origin[None, :] + rr[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return obst, ring, pts


def ring_features(cr: Crossings, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per obstacle: counts (K, 4) of intersection points on each ring and their mean
    point (K, 4, 2) (NaN where none)."""
    n = np.zeros((k, 4))
    s = np.zeros((k, 4, 2))
    if cr.ring.size:
        cell = cr.obstacle * 4 + cr.ring             # per (obstacle, ring): count and sums
        n = np.bincount(cell, minlength=4 * k).reshape(k, 4).astype(float)
        s = np.stack([np.bincount(cell, cr.xy[:, 0], 4 * k), np.bincount(cell, cr.xy[:, 1], 4 * k)],
                     axis=1).reshape(k, 4, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s / n[..., None]
    return n, mean
