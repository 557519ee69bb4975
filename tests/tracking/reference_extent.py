"""The numpy versions of the extent measurement's stages that compiled kernels replaced
(``services/tracking/extent_kernel.py``): the kernels must give their bits
(``test_track_kernels.py``)."""
from __future__ import annotations

import numpy as np

from services.tracking.arrays import clip, flatnonzero, sigma2_eye, stack
from services.tracking.extent_kernel import FACE_POINTS, measure_pairs
from services.tracking.extent import HALF_PI, Measurement, gather_points, wrap_pi
from services.tracking.ownership import clip_to_own, crowded
from services.tracking.params import TrackParams
from services.tracking.segmentation import Detections


def revealed(p, s_t, z, s_d, tol):
    """Along one axis, does the detected interval z +- s_d/2 extend the predicted one
    p +- s_t/2 on one side (by more than ``tol``) while the other end stays (within
    ``tol``)? A shift of the whole interval is a motion, not a growth. Arrays or scalars."""
    grow_hi = (z + 0.5 * s_d) - (p + 0.5 * s_t)
    grow_lo = (p - 0.5 * s_t) - (z - 0.5 * s_d)
    return (np.maximum(grow_hi, grow_lo) > tol) & (np.abs(np.minimum(grow_hi, grow_lo)) <= tol)


def align_box(theta_t, theta_d, length_d, width_d):
    """Express a detected box in the track's axes: returns (delta, size along theta_t,
    size across), delta the rotation from the track's axis to the detection's, in
    (-pi/4, pi/4]. Arrays or scalars."""
    delta = wrap_pi(np.asarray(theta_d, float) - theta_t)
    # a box axis is defined modulo pi/2 (with the sides swapped)
    k = np.rint(delta / HALF_PI)   # = np.round
    delta = delta - k * HALF_PI
    odd = (k.astype(np.int64) % 2) != 0
    return delta, np.where(odd, width_d, length_d), np.where(odd, length_d, width_d)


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
    os = zl - to                                               # the sensor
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
    # per axis, the returns on the near end's plane (within tol of it): how many, and how
    # far across they spread (a face seen, not the cut end of a side)
    nf = np.zeros((B, 2), np.int64)
    spread = np.zeros((B, 2))
    if has.any():
        near = np.where(to[k] >= 0.0, lo, hi)                  # (K, 2)
        on = np.abs(q - near[lab]) <= tol[k][lab]               # (N, 2)
        nf[k] = np.add.reduceat(on.astype(np.int64), st, axis=0)
        across = q[:, ::-1]
        f_lo = np.minimum.reduceat(np.where(on, across, np.inf), st, axis=0)
        f_hi = np.maximum.reduceat(np.where(on, across, -np.inf), st, axis=0)
        spread[k] = np.where(nf[k] >= 2, f_hi - f_lo, 0.0)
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
    # a mover longer than remembered, one end where predicted, the other beyond by more
    # than the noise: anchored at the end that stays, the state moves with the growth
    grow_hi = (zl + hs_d) - (pl + hs_t)
    grow_lo = (pl - hs_t) - (zl - hs_d)
    grow_dir = np.where(grow_hi > grow_lo, 1.0, -1.0)
    mrev = (p.anchor_movers & ~wall & ~still & revealed(pl, s_t, zl, sd, grow_tol)
            & (sd > s_t + tol))
    larger = ~wall & ~rev & (sd > s_t)
    l_size = s_t + np.where(sd <= s_t + tol, 1.0, p.extent_alpha) * (sd - s_t)
    part = ~wall & ~rev & ~larger
    slack = s_t - sd
    # the near face across the axis seen whole: only a face (thin along the axis), or, for
    # a mover, with the sensor beyond that face's plane and returns spread across it
    beyond = (~still & (away * (zl - away * hs_d - os) > tol) & (nf >= FACE_POINTS)
              & (s_t[:, ::-1] > 2.0 * tol) & (spread >= p.face_frac * s_t[:, ::-1]))
    thin = sd < p.thin_frac * s_t
    face = part & (sd[:, ::-1] >= p.face_frac * s_t[:, ::-1]) & (thin | beyond)
    anch = face & ~thin
    inpart = part & ~face
    # seen in part: the centre nearest the prediction within the slack
    z_part = np.minimum(np.maximum(pl, zl - 0.5 * slack), zl + 0.5 * slack)
    var_part = (p.partial_k * slack) ** 2
    new = np.where(wall, w_size, np.where(rev, r_size, np.where(
        larger, l_size, np.where(inpart, s_t - p.extent_decay * slack, s_t))))
    shift = np.where(wall, w_shift, np.where(rev, r_shift, np.where(
        mrev, grow_dir * 0.5 * (l_size - s_t), 0.0)))
    zn = np.where(wall, al + w_shift, np.where(rev, pl + r_shift, np.where(
        mrev, zl - grow_dir * 0.5 * (sd - l_size), np.where(
            face, zl + away * 0.5 * slack, np.where(inpart, z_part, zl)))))
    var = np.where(face, (p.depth_k * slack) ** 2, np.where(inpart, var_part, 0.0))
    # back to the world frame: z = R zn, shift likewise
    W = stack([zn, shift], 1)                  # (B, 2, 2)
    Ww = np.empty_like(W)
    Ww[..., 0] = cc * W[..., 0] - ss * W[..., 1]
    Ww[..., 1] = ss * W[..., 0] + cc * W[..., 1]
    # R = sigma^2 I + R_occ + R_t diag(var) R_t^T: the box axes carry their inflation
    # along an axis placed by a mover's near face beyond which the sensor is, no hidden-end
    # inflation: R_occ in the box axes without that row and column
    Ro = dets.R_occ[js]
    r00, r01, r11 = Ro[:, 0, 0], Ro[:, 0, 1], Ro[:, 1, 1]
    o00 = c * c * r00 + 2.0 * c * sn * r01 + sn * sn * r11
    o11 = sn * sn * r00 - 2.0 * c * sn * r01 + c * c * r11
    o01 = c * sn * (r11 - r00) + (c * c - sn * sn) * r01
    o00 = np.where(anch[:, 0], 0.0, o00)
    o11 = np.where(anch[:, 1], 0.0, o11)
    o01 = np.where(anch.any(axis=1), 0.0, o01)
    anyf = anch.any(axis=1)
    R = Ro.copy()
    R[:, 0, 0] = np.where(anyf, c * c * o00 - 2.0 * c * sn * o01 + sn * sn * o11, r00)
    R[:, 1, 1] = np.where(anyf, sn * sn * o00 + 2.0 * c * sn * o01 + c * c * o11, r11)
    q01 = np.where(anyf, c * sn * (o00 - o11) + (c * c - sn * sn) * o01, r01)
    R[:, 0, 1] = q01
    R[:, 1, 0] = q01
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


def measure(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
            xp: np.ndarray, p: TrackParams, view=None) -> Measurement:
    """Measured centre and R of each (track row, detection) pair, and the extent update
    (written into ``tab``): the shape vote, then per shape:

    * circle tracks: a partly hidden or badly fitted circle is measured by fitting a
      circle of the track's radius to its returns (its centre does not slide with the
      visible arc), R = sigma^2 I; a well-seen circle updates the radius (EMA) and gives
      its centre; a circle seen as a box with too few returns: one radius behind the
      nearest return on the bearing of the detection;
    * small boxes (below ``rigid_min_extent``, people): no memory of hidden parts, the
      extent follows what is seen (EMA), the centre is the visible one;
    * rigid boxes: ``measure_boxes``.
    A detection of the other shape places the centre differently: R += (partial_k r)^2 I.
    With ``own_extent`` (``ownership.py``): a remembered extent that holds another
    cluster's returns, or lies in the free space of ``view`` (the scan), is first cut back
    to the track's own (the track re-anchored), and a cluster that holds another track's
    outline grows no remembered side.
    """
    S = rows.size
    origin = dets.origin
    cut = crowd = None
    if p.own_extent:
        # the noise of the returns (the prediction is placed on them: ownership.py)
        margin = p.own_k * dets.sigma[js]
        cut = clip_to_own(tab, rows, js, dets, xp, margin, p.large_extent, view,
                          p.rigid_min_extent, p.own_min_cut, p.thin_frac)
        crowd = crowded(tab, rows, js, dets, tab["x"][:, :2], margin)
        # (what is not rigid, people, has no memory of hidden parts to keep)
        crowd &= np.where(tab["score"][rows] > 0, 2.0 * tab["radius"][rows],
                          tab["size"][rows, 0]) >= p.rigid_min_extent
        if crowd.any():
            r_old = np.where(tab["score"][rows] > 0, tab["radius"][rows],
                             0.5 * tab["size"][rows, 0])
            s_old = np.where((tab["score"][rows] > 0)[:, None], 2.0 * tab["radius"][rows, None],
                             tab["size"][rows])
    dc = dets.is_circle[js]
    has_pts = dets.xy.shape[0] > 0
    npts = dets.clusters.counts[js] if has_pts else np.zeros(S, np.intp)
    # shape vote: + circle, - box, weighted by the returns seen (n / 10 in [0.2, 2]),
    # capped at +-shape_votes: a near, well-seen view outweighs far, noisy ones
    w = clip(dets.n[js].astype(float) / 10.0, 0.2, 2.0)
    score0 = tab["score"][rows]
    was_c = score0 > 0
    score = clip(score0 + np.where(dc, w, -w), -p.shape_votes, p.shape_votes)
    score = np.where(score == 0.0, np.where(dc, 1e-3, -1e-3), score)
    is_c = score > 0
    tab["score"][rows] = score
    changed = is_c != was_c
    disagree = dc != is_c
    radius = tab["radius"][rows].copy()
    size = tab["size"][rows].copy()
    theta = tab["theta"][rows].copy()
    rd, ld0, wd0, thd = dets.radius[js], dets.length[js], dets.width[js], dets.theta[js]
    # the track changed shape: its remembered extent was of the other shape
    radius = np.where(changed & is_c, rd, radius)
    theta = np.where(changed & ~is_c, thd, theta)
    size = np.where((changed & ~is_c)[:, None], stack([ld0, wd0], 1), size)
    zc = dets.centre[js]
    z = zc.copy()
    R = dets.R[js].copy()
    sigma = dets.sigma[js]
    shift = np.zeros((S, 2))
    pin_rows, pin_zs = None, None  # the static filter's measurement where it differs
    # -- circles
    known = is_c & (dets.occluded[js] | ~dc) & (npts >= 3)
    if known.any():
        # partly hidden or badly fitted: the centre at the track's radius from the returns
        k = flatnonzero(known)
        pts, lab, st, cnt = gather_points(dets, js[k])
        c0 = np.where(dc[k][:, None], zc[k], xp[k])
        z[k] = centres_known_radius(pts, lab, st, cnt, radius[k], c0, origin)
        R[k] = sigma2_eye(sigma[k] ** 2)
    fit = is_c & ~known & dc
    radius = np.where(fit, radius + p.radius_alpha * (rd - radius), radius)
    behind = is_c & ~known & ~dc
    if behind.any():
        # a circle track seen as a box (few points, noise): centre behind the nearest
        # return, one radius away along the bearing of the visible part
        k = flatnonzero(behind)
        b = zc[k] - origin
        nb = np.hypot(b[:, 0], b[:, 1])
        ok = nb > 0
        zz = origin + b / np.where(ok, nb, 1.0)[:, None] * (dets.nearest[js[k]] + radius[k])[:, None]
        z[k] = np.where(ok[:, None], zz, zc[k])
    size = np.where(is_c[:, None], 2.0 * radius[:, None], size)
    # -- small boxes, not rigid
    small = ~is_c & (size.max(axis=1) < p.rigid_min_extent)
    if small.any():
        k = flatnonzero(small)
        delta, ld, wd = align_box(theta[k], thd[k], ld0[k], wd0[k])
        th = np.where(dc[k], theta[k], wrap_pi(theta[k] + p.theta_alpha * delta))
        sz = size[k] + p.extent_alpha * (stack([ld, wd], 1) - size[k])
        swap = sz[:, 1] > sz[:, 0]
        theta[k] = np.where(swap, wrap_pi(th + HALF_PI), th)
        size[k] = np.where(swap[:, None], sz[:, ::-1], sz)
        radius[k] = 0.5 * np.hypot(size[k, 0], size[k, 1])
    # -- rigid boxes
    rigid = ~is_c & ~small
    if rigid.any():
        k = flatnonzero(rigid)
        zb, Rb, sh, th, sz, pin, th_m = measure_boxes(tab, rows[k], js[k], dets, xp[k],
                                                      theta[k], size[k], dc[k], p)
        z[k], R[k], shift[k], theta[k], size[k] = zb, Rb, sh, th, sz
        if pin.any():
            # the static filter's own position on the axes measured from the track's
            # state (a wall along itself, a revealed part): no evidence there either way
            q = flatnonzero(pin.any(axis=1))
            c, sn = np.cos(th_m[q]), np.sin(th_m[q])
            xs = tab["xm"][rows[k[q]], -1, :2] + sh[q]
            zq = zb[q]
            # in the box axes: zn = R^T z, then back: z = R zn
            a1 = np.where(pin[q, 0], c * xs[:, 0] + sn * xs[:, 1], c * zq[:, 0] + sn * zq[:, 1])
            a2 = np.where(pin[q, 1], -sn * xs[:, 0] + c * xs[:, 1], -sn * zq[:, 0] + c * zq[:, 1])
            pin_rows, pin_zs = k[q], stack([c * a1 - sn * a2, sn * a1 + c * a2], 1)
        radius[k] = 0.5 * np.hypot(sz[:, 0], sz[:, 1])
    if crowd is not None and crowd.any():
        # a cluster that holds another track grows no remembered side (the longer side
        # first in both)
        c = crowd
        radius = np.where(c & is_c, np.minimum(radius, r_old), radius)
        bc = c & ~is_c
        if bc.any():
            size[bc] = np.minimum(size[bc], s_old[bc])
            radius[bc] = 0.5 * np.hypot(size[bc, 0], size[bc, 1])
            # a mover's side grown while anchored: not grown, neither the state nor the
            # centre moves with it
            bm = bc & rigid & tab["moving"][rows] & bool(p.anchor_movers)
            z[bm] -= shift[bm]
            shift[bm] = 0.0
        size = np.where((c & is_c)[:, None], 2.0 * radius[:, None], size)
    zs = z.copy()             # the measurement of the static filter (lr test)
    if pin_rows is not None:
        zs[pin_rows] = pin_zs
    tab["radius"][rows] = radius
    tab["size"][rows] = size
    tab["theta"][rows] = theta
    # a detection of the other shape places the centre differently: trust it less
    infl = disagree & ~changed
    if infl.any():
        # bounded by the size of a large object (an extent beyond it is a wall's, whose
        # centre the box measurement handles)
        rad = np.minimum(radius[infl], p.large_extent)
        R[infl] += sigma2_eye((p.partial_k * rad) ** 2)
    return Measurement(z, R, shift, changed if cut is None else changed | cut, zs)


def measure_steps(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                  xp: np.ndarray, p: TrackParams, view=None) -> Measurement:
    """``measure`` as its steps' calls: ``ownership.clip_to_own``, ``ownership.crowded``,
    the crowding of rigid tracks and ``extent_kernel.measure_pairs`` (what
    ``ownership_kernel.measure_all`` does in one call; the tests compare the two)."""
    S = rows.size
    origin = dets.origin
    cut = crowd = None
    if p.own_extent:
        # the noise of the returns (the prediction is placed on them: ownership.py)
        margin = p.own_k * dets.sigma[js]
        cut = clip_to_own(tab, rows, js, dets, xp, margin, p.large_extent, view,
                          p.rigid_min_extent, p.own_min_cut, p.thin_frac)
        crowd = crowded(tab, rows, js, dets, tab["x"][:, :2], margin)
        # (what is not rigid, people, has no memory of hidden parts to keep)
        crowd &= np.where(tab["score"][rows] > 0, 2.0 * tab["radius"][rows],
                          tab["size"][rows, 0]) >= p.rigid_min_extent
        if crowd.any():
            r_old = np.where(tab["score"][rows] > 0, tab["radius"][rows],
                             0.5 * tab["size"][rows, 0])
            s_old = np.where((tab["score"][rows] > 0)[:, None], 2.0 * tab["radius"][rows, None],
                             tab["size"][rows])
    has_pts = dets.xy.shape[0] > 0
    if crowd is None or not crowd.any():
        crowd, r_old, s_old = np.zeros(S, bool), np.zeros(S), np.zeros((S, 2))
    k = dets.k
    z, R, shift, changed, zs = measure_pairs(
        tab["score"], tab["radius"], tab["size"], tab["theta"], tab["xm"], tab["x_last"],
        tab["moving"], np.ascontiguousarray(rows, np.intp), np.ascontiguousarray(js, np.intp),
        np.asarray(xp, float), dets.is_circle, dets.n, dets.radius, dets.length, dets.width,
        dets.theta, dets.centre, dets.R, dets.sigma, dets.occluded, dets.nearest, dets.R_occ,
        dets.xy if has_pts else np.zeros((1, 2)),
        dets.clusters.starts if has_pts else np.zeros(k, np.intp),
        dets.clusters.counts if has_pts else np.zeros(k, np.intp), has_pts,
        np.asarray(origin, float), crowd, r_old, s_old, float(p.shape_votes),
        float(p.radius_alpha), float(p.theta_alpha), float(p.extent_alpha),
        float(p.rigid_min_extent), float(p.large_extent), float(p.large_angle_rad),
        float(p.thin_frac), float(p.face_frac), float(p.partial_k), float(p.depth_k),
        float(p.extent_decay), bool(p.anchor_movers))
    return Measurement(z, R, shift, changed if cut is None else changed | cut, zs)
