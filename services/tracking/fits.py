"""Shape fits of the clusters of one scan: circles (Kasa, then Gauss-Newton) and oriented
boxes (the L-shape search). Pure, vectorised numpy over all clusters at once.

The per-point work is done in preallocated arrays (``out=``), the per-cluster values are
spread back to their points with ``np.repeat`` (clusters are contiguous runs), and every
per-cluster sum is one ``np.add.reduceat`` over the same stacked terms as before, so the
results are bit for bit those of the first, allocation-heavy, version
(``tests/tracking/reference.py`` keeps it; ``test_fits.py`` compares). ``segmentation.detect``
runs the compiled port of these fits (``detect_kernel.py``, numba), which gives their bits
(``tests/tracking/test_kernels.py``); these numpy versions are the readable statement.

Units: lengths in the scan's length unit, angles in rad.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .segmentation import Clusters


def _csum(v: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per-cluster sums of v (M,) or (M, A) along axis 0."""
    return np.add.reduceat(v, starts, axis=0)


def centred(xy: np.ndarray, cl: Clusters) -> tuple[np.ndarray, np.ndarray]:
    """Each cluster's mean point (K, 2) and the points relative to it (M, 2)."""
    mean = _csum(xy, cl.starts) / cl.counts.astype(float)[:, None]
    return mean, xy - np.repeat(mean, cl.counts, axis=0)


def fit_circles(xy: np.ndarray, cl: Clusters, iterations: int = 3,
                mean_u: tuple[np.ndarray, np.ndarray] | None = None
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
    ``np.add.reduceat`` over a stack of the per-point terms. ``mean_u``: ``centred(xy,
    cl)`` when the caller has it.
    """
    st, cnt = cl.starts, cl.counts
    n = cnt.astype(float)
    M = xy.shape[0]
    mean, u = mean_u if mean_u is not None else centred(xy, cl)
    ux, uy = u[:, 0], u[:, 1]
    terms = np.empty((M, 5))
    np.multiply(ux, ux, out=terms[:, 0])
    np.multiply(uy, uy, out=terms[:, 1])
    np.multiply(ux, uy, out=terms[:, 2])
    w = terms[:, 0] + terms[:, 1]
    np.multiply(ux, w, out=terms[:, 3])
    np.multiply(uy, w, out=terms[:, 4])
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
    ab = np.empty((a.size, 2))
    ab[:, 0], ab[:, 1] = a, b
    c = mean + ab
    J = np.empty((M, 8))
    jx, jy, e, dist = J[:, 3], J[:, 4], J[:, 7], np.empty(M)
    d = np.empty((M, 2))
    for _ in range(iterations):
        np.subtract(xy, np.repeat(c, cnt, axis=0), out=d)
        np.hypot(d[:, 0], d[:, 1], out=dist)
        np.maximum(dist, 1e-12, out=dist)
        np.subtract(dist, np.repeat(rad, cnt), out=e)   # residual e_i = |p_i - c| - r
        # Jacobian rows J_i = [-(p-c)/|p-c|, -1]
        np.divide(d[:, 0], dist, out=jx)
        np.negative(jx, out=jx)
        np.divide(d[:, 1], dist, out=jy)
        np.negative(jy, out=jy)
        np.multiply(jx, jx, out=J[:, 0])
        np.multiply(jx, jy, out=J[:, 1])
        np.multiply(jy, jy, out=J[:, 2])
        np.multiply(jx, e, out=J[:, 5])
        np.multiply(jy, e, out=J[:, 6])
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
        step = np.empty((s0.size, 2))
        step[:, 0], step[:, 1] = s0, s1
        c = c + np.where(good[:, None], step, 0.0)
        rad = np.where(good, np.abs(rad + s2), rad)
    np.subtract(xy, np.repeat(c, cnt, axis=0), out=d)
    np.hypot(d[:, 0], d[:, 1], out=dist)
    np.subtract(dist, np.repeat(rad, cnt), out=dist)
    np.multiply(dist, dist, out=dist)
    rms = np.sqrt(_csum(dist, st) / n)
    return c, rad, rms


def _box_distances(u: np.ndarray, cosv: np.ndarray, sinv: np.ndarray, cl: Clusters
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For box axes e1 = (cos, sin), e2 = (-sin, cos) (``cosv``/``sinv`` (A,): the same
    for all clusters; (M, 1): one per point), the coordinates c1 = u . e1, c2 = u . e2
    of the centred points ``u`` (M, 2), their per-cluster maxima and minima (2, K, A)
    and each point's distance to the nearest edge of its cluster's box (M, A). The two
    axes are the outer dimension, so that every pass runs over contiguous memory."""
    st, cnt = cl.starts, cl.counts
    M, A = u.shape[0], np.shape(cosv)[-1]
    ux, uy = u[:, 0, None], u[:, 1, None]
    cc = np.empty((2, M, A))
    tmp = np.empty((M, A))
    np.multiply(ux, cosv, out=cc[0])
    np.multiply(uy, sinv, out=tmp)
    cc[0] += tmp
    np.multiply(uy, cosv, out=cc[1])
    np.multiply(ux, sinv, out=tmp)
    cc[1] -= tmp
    mx, mn = np.maximum.reduceat(cc, st, axis=1), np.minimum.reduceat(cc, st, axis=1)
    hi = np.repeat(mx, cnt, axis=1)
    np.subtract(hi, cc, out=hi)                      # max - c
    lo = np.repeat(mn, cnt, axis=1)
    np.subtract(cc, lo, out=lo)                      # c - min
    np.minimum(hi, lo, out=hi)
    d = np.minimum(hi[0], hi[1])
    return mx, mn, d


def fit_boxes(xy: np.ndarray, cl: Clusters, n_angles: int = 30, d0: float = 1e-3,
              mean_u: tuple[np.ndarray, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Oriented boxes around each cluster: the search-based L-shape fit of Zhang et al.
    (2017) with the closeness criterion over ``n_angles`` orientations in [0, pi/2),
    refined by a parabola through the best score and its neighbours.

    Returns centres (K, 2), length (K,) along theta, width (K,) across (length >= width),
    theta (K,) in (-pi/2, pi/2], and RMS distance of the points to the nearest box edge.
    ``d0`` (length unit): floor of the closeness distance. ``mean_u``: ``centred(xy,
    cl)`` when the caller has it.
    """
    st, cnt = cl.starts, cl.counts
    mean, u = mean_u if mean_u is not None else centred(xy, cl)   # centred for precision
    ang = np.arange(n_angles) * (0.5 * math.pi / n_angles)
    _, _, d = _box_distances(u, np.cos(ang), np.sin(ang), cl)
    # closeness score = sum_i 1 / max(d_i, d0)
    np.maximum(d, d0, out=d)
    np.divide(1.0, d, out=d)
    score = _csum(d, st)  # (K, A)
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
    mx, mn, d = _box_distances(u, np.repeat(cth, cnt)[:, None], np.repeat(sth, cnt)[:, None], cl)
    d = d[:, 0]
    mn1, mx1, mn2, mx2 = mn[0, :, 0], mx[0, :, 0], mn[1, :, 0], mx[1, :, 0]
    rms = np.sqrt(_csum(d * d, st) / cnt)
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
