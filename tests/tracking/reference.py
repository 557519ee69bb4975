"""The first (allocation-heavy) versions of the cluster fits, kept as the reference that
``test_fits.py`` compares the fast ones (services/tracking/fits.py) with, bit for bit."""
from __future__ import annotations

import math

import numpy as np

from services.tracking.segmentation import Clusters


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
