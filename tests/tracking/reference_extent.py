"""The numpy versions of the extent measurement's stages that compiled kernels replaced
(``services/tracking/extent_kernel.py``): the kernels must give their bits
(``test_track_kernels.py``)."""
from __future__ import annotations

import numpy as np

from services.tracking.arrays import flatnonzero, stack
from services.tracking.extent import HALF_PI, align_box, gather_points, revealed, wrap_pi
from services.tracking.params import TrackParams
from services.tracking.segmentation import Detections


def centres_known_radius(pts: np.ndarray, lab: np.ndarray, starts: np.ndarray,
                         counts: np.ndarray, radius: np.ndarray, c0: np.ndarray,
                         origin: np.ndarray, iterations: int = 4) -> np.ndarray:
    """Batched ``centre_known_radius``: K clusters of points ``pts`` (N, 2) (contiguous,
    ``starts``/``counts``, ``lab`` (N,) the cluster of each point), radii (K,), start
    centres (K, 2). Returns the centres (K, 2)."""
    c = np.array(c0, float)
    n = counts.astype(float)
    m = np.add.reduceat(pts, starts, axis=0) / n[:, None]
    dm = m - origin
    nm = np.hypot(dm[:, 0], dm[:, 1])
    safe = np.where(nm > 0, nm, 1.0)
    ahead = ((c - origin) * dm).sum(axis=1) / safe
    push = (nm > 0) & (ahead < nm)
    # a circle's centre lies behind its visible arc
    behind = origin + dm / safe[:, None] * (nm + radius)[:, None]
    c = np.where(push[:, None], behind, c)
    r = radius[lab]
    J = np.empty((pts.shape[0], 5))
    for _ in range(iterations):
        d = pts - c[lab]
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        e = dist - r                        # e_i = |p_i - c| - r
        jx, jy = -d[:, 0] / dist, -d[:, 1] / dist   # de_i/dc = -(p_i - c) / |p_i - c|
        J[:, 0], J[:, 1], J[:, 2], J[:, 3], J[:, 4] = jx * jx, jx * jy, jy * jy, jx * e, jy * e
        a, b, dd, g0, g1 = np.add.reduceat(J, starts, axis=0).T   # per-cluster sums
        a, dd = a + 1e-9, dd + 1e-9
        det = a * dd - b * b
        # (J^T J) delta = -J^T e, 2x2 in closed form
        c = c + stack([-(dd * g0 - b * g1) / det, -(a * g1 - b * g0) / det], 1)
    return c


def measure_boxes(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                  xp: np.ndarray, theta: np.ndarray, size: np.ndarray, dc: np.ndarray,
                  p: TrackParams) -> tuple[np.ndarray, ...]:
    """Measured centre and R of rigid box tracks, and their extent update. Returns
    (z (B, 2), R (B, 2, 2), state shift (B, 2), theta (B,), size (B, 2), pinned (B, 2),
    theta of the box axes used (B,)); ``pinned``: box axes measured from the track's own
    state (a wall along itself, a revealed part).

    Along each of the box's axes (both at once: arrays (B, 2)), with s_t the remembered
    side and s_d the side seen:
    * a wall (long static box, same line): the seen extent grows to the union of the
      box seen so far and the detection; the state moves with the growth; along the
      wall the measurement is "where it was plus the growth": no motion;
    * one end where predicted and the other beyond it (a hidden part revealed), for a
      track not known to move (for a mover this is more likely another object
      passing): the union of both, the state moved with the growth;
    * s_d above s_t otherwise: the visible centre; the remembered side follows (slowly
      when much larger: a merged cluster seen once does not poison it);
    * s_d well below s_t while the other side is seen nearly whole (only the near face
      seen): the rest lies behind it, the centre is completed half the missing depth
      away from the sensor;
    * s_d below s_t otherwise (occluded, cut): the centre nearest the prediction
      within the slack, R grows with the slack (partial_k * slack)^2, the remembered
      side shrinks slowly (extent_decay).
    """
    B = rows.size
    thd, ld0, wd0 = dets.theta[js], dets.length[js], dets.width[js]
    delta, ld, _ = align_box(theta, thd, ld0, wd0)
    delta = np.where(dc, 0.0, delta)
    # a wall: only views of much of it turn it, slowly
    alpha = np.where(size[:, 0] > p.large_extent,
                     np.where(np.abs(delta) < p.large_angle_rad,
                              p.theta_alpha * 0.3 * np.minimum(1.0, ld / size[:, 0]), 0.0),
                     p.theta_alpha)
    theta = wrap_pi(theta + alpha * delta)
    c, sn = np.cos(theta), np.sin(theta)
    cc, ss = c[:, None], sn[:, None]
    zc = dets.centre[js]
    # the vectors needed in the box axes e1 = (c, s), e2 = (-s, c): R^T v
    V = stack([zc, xp, tab["x_last"][rows], zc - dets.origin], 1)   # (B, 4, 2)
    Vb = np.empty_like(V)
    Vb[..., 0] = cc * V[..., 0] + ss * V[..., 1]
    Vb[..., 1] = cc * V[..., 1] - ss * V[..., 0]
    zl, pl, al, to = Vb[:, 0], Vb[:, 1], Vb[:, 2], Vb[:, 3]   # visible / predicted / last centre
    npts = dets.clusters.counts[js] if dets.xy.shape[0] else np.zeros(B, np.intp)
    has = npts >= 2
    # without returns: the detection's box in the track's axes
    _, ldn, wdn = align_box(theta, thd, ld0, wd0)
    sd = np.maximum(stack([ldn, wdn], 1), 0.0)
    zl = zl.copy()
    if has.any():
        k = flatnonzero(has)
        pts, lab, st, _ = gather_points(dets, js[k])
        ck, sk = c[k][lab], sn[k][lab]
        q = np.empty_like(pts)
        q[:, 0] = pts[:, 0] * ck + pts[:, 1] * sk     # the returns in the box axes
        q[:, 1] = pts[:, 1] * ck - pts[:, 0] * sk
        lo, hi = np.minimum.reduceat(q, st, axis=0), np.maximum.reduceat(q, st, axis=0)
        zl[k] = 0.5 * (lo + hi)                        # the visible centre
        sd[k] = hi - lo                                # and its extent
    away = np.where(to >= 0.0, 1.0, -1.0)
    s_t = size                                          # remembered sides (B, 2)
    sig = dets.sigma[js]
    tol = (3.0 * sig)[:, None]
    # an end hidden (occluder, range, grazing): smaller growth counts as revealed
    grow_tol = np.where(dets.occluded[js], 0.5, 1.0)[:, None] * tol
    still = ~tab["moving"][rows][:, None]
    hs_t, hs_d = 0.5 * s_t, 0.5 * sd
    # a view of the same wall: on its line, and aligned with it (a small piece of it
    # has no orientation of its own)
    wall = np.zeros((B, 2), bool)
    wall[:, 0] = (still[:, 0] & (s_t[:, 0] > p.large_extent)
                  & ((np.abs(delta) < p.large_angle_rad) | (sd[:, 0] < hs_t[:, 0]))
                  & (np.abs(zl[:, 1] - al[:, 1]) <= hs_t[:, 1] + hs_d[:, 1] + tol[:, 0]))
    # the wall: union with what was seen, "where it was plus the growth"
    lo = np.minimum(al - hs_t, zl - hs_d)
    hi = np.maximum(al + hs_t, zl + hs_d)
    w_size, w_shift = hi - lo, 0.5 * (lo + hi) - al
    # a hidden part revealed: the union of the predicted box and the detection
    rev = ~wall & still & revealed(pl, s_t, zl, sd, grow_tol)
    lo = np.minimum(pl - hs_t, zl - hs_d)
    hi = np.maximum(pl + hs_t, zl + hs_d)
    r_size, r_shift = hi - lo, 0.5 * (lo + hi) - pl
    larger = ~wall & ~rev & (sd > s_t)
    l_size = s_t + np.where(sd <= s_t + tol, 1.0, p.extent_alpha) * (sd - s_t)
    part = ~wall & ~rev & ~larger
    slack = s_t - sd
    face = part & (sd < p.thin_frac * s_t) & (sd[:, ::-1] >= p.face_frac * s_t[:, ::-1])
    inpart = part & ~face
    # seen in part: the centre nearest the prediction within the slack
    z_part = np.minimum(np.maximum(pl, zl - 0.5 * slack), zl + 0.5 * slack)
    var_part = (p.partial_k * slack) ** 2
    new = np.where(wall, w_size, np.where(rev, r_size, np.where(
        larger, l_size, np.where(inpart, s_t - p.extent_decay * slack, s_t))))
    shift = np.where(wall, w_shift, np.where(rev, r_shift, 0.0))
    zn = np.where(wall, al + w_shift, np.where(rev, pl + r_shift, np.where(
        face, zl + away * 0.5 * slack, np.where(inpart, z_part, zl))))
    var = np.where(face, (p.depth_k * slack) ** 2, np.where(inpart, var_part, 0.0))
    # back to the world frame: z = R zn, shift likewise
    W = stack([zn, shift], 1)                  # (B, 2, 2)
    Ww = np.empty_like(W)
    Ww[..., 0] = cc * W[..., 0] - ss * W[..., 1]
    Ww[..., 1] = ss * W[..., 0] + cc * W[..., 1]
    # R = sigma^2 I + R_occ + R_t diag(var) R_t^T: the box axes carry their inflation
    R = dets.R_occ[js].copy()
    s2 = sig * sig
    v0, v1 = var[:, 0], var[:, 1]
    R[:, 0, 0] += s2 + v0 * c * c + v1 * sn * sn
    R[:, 1, 1] += s2 + v0 * sn * sn + v1 * c * c
    cross = (v0 - v1) * c * sn
    R[:, 0, 1] += cross
    R[:, 1, 0] += cross
    # keep size[0] the longer side: swap axes if needed
    swap = new[:, 1] > new[:, 0]
    theta_out = np.where(swap, wrap_pi(theta + HALF_PI), theta)
    new = np.where(swap[:, None], new[:, ::-1], new)
    return Ww[:, 0], R, Ww[:, 1], theta_out, new, wall | rev, theta
