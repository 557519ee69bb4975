"""The numpy versions of the tracker's detection stages that compiled kernels replaced
(``services/tracking/*_kernel.py``): the kernels must give
their bits (``test_kernels.py``)."""
from __future__ import annotations

import math

import numpy as np

from services.tracking.arrays import flatnonzero, stack
from services.tracking.fits import centred, fit_boxes, fit_circles
from services.tracking.rings import (Crossings, Outlines, _crossings, box_crossings,
                                     circle_crossings, quadrant)
from services.tracking.segmentation import (Clusters, Detections, FitParams, Gaps, ScanPoints,
                                            ScanView, breakpoint_threshold, occluded_ends)


def _csum(v: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.add.reduceat(v, starts, axis=0)


def detect(pts: ScanPoints, cl: Clusters, fp: FitParams) -> Detections:
    """Fit every cluster with a circle and a box and keep the better one.

    A circle is kept when it is plausible (radius within [min_radius, max_radius], centre
    behind the points as seen from the sensor, small residual) and fits at least about as
    well as the box. Clusters too small to fit a circle (two or three returns) become
    circles of half their span, centred behind the points along the mean bearing.
    """
    if cl.k == 0:
        return Detections.empty(pts.origin)
    xy = pts.xy[cl.order]
    r = pts.r[cl.order]
    st, cnt = cl.starts, cl.counts
    n = cnt.astype(float)
    mean_r = _csum(r, st) / n
    near = np.minimum.reduceat(r, st)
    mean_u = centred(xy, cl)
    mean = mean_u[0]

    cc, cr, crms = fit_circles(xy, cl, fp.circle_iterations, mean_u)
    bc, bl, bw, bt, brms = fit_boxes(xy, cl, fp.box_angles, max(1e-9, 0.01 * fp.fit_tol_abs),
                                     mean_u)

    # the circle's centre must lie behind the points: farther than their mean from the sensor
    dc = np.hypot(*(cc - pts.origin).T)
    dm = np.hypot(*(mean - pts.origin).T)
    tol = fp.fit_tol_abs + fp.fit_tol_frac * mean_r
    plausible = ((cr >= fp.min_radius) & (cr <= fp.max_radius) & (dc > dm) & (crms <= tol)
                 & (cnt >= 4))
    # a circle must fit clearly better than a box: by circle_margin range-noise sigmas
    # (where noise hides the shape, e.g. a box corner far away, it stays a box)
    sigma_r = fp.noise_frac * mean_r + fp.noise_abs
    is_circle = plausible & (crms + fp.circle_margin * sigma_r <= fp.circle_rms_ratio * brms)

    # small clusters: a circle of half the span, behind the points on the mean bearing
    span = np.hypot(*(xy[st + cnt - 1] - xy[st]).T)
    small = (cnt < 4) & (bl < 2.0 * fp.max_radius)
    rs = np.maximum(0.5 * span, fp.min_extent)
    bearing = np.arctan2(mean[:, 1] - pts.origin[1], mean[:, 0] - pts.origin[0])
    cs_small = pts.origin + (near + rs)[:, None] * stack([np.cos(bearing), np.sin(bearing)], 1)
    is_circle = is_circle | small
    cc = np.where(small[:, None], cs_small, cc)
    cr = np.where(small, rs, cr)

    centre = np.where(is_circle[:, None], cc, bc)
    bw = np.maximum(bw, fp.min_extent)
    bl = np.maximum(bl, fp.min_extent)
    radius = np.where(is_circle, np.maximum(cr, fp.min_extent), 0.5 * np.hypot(bl, bw))
    length = np.where(is_circle, 2.0 * radius, bl)
    width = np.where(is_circle, 2.0 * radius, bw)
    theta = np.where(is_circle, 0.0, bt)
    rms = np.where(is_circle, crms, brms)

    # R = sigma^2 I (sigma = abs + frac * range + rms_k * fit rms), plus
    # (large_k * length)^2 along large boxes
    sig = fp.meas_std_abs + fp.meas_std_frac * mean_r + fp.rms_k * rms
    R = np.zeros((cl.k, 2, 2))
    R[:, 0, 0] = R[:, 1, 1] = sig * sig
    # an end hidden by an occluder (or the field of view): the centre is uncertain across
    # the line of sight by a fraction of the visible span
    occ0, occ1 = occluded_ends(pts, cl, margin=3.0 * fp.fit_tol_abs,
                               range_slack=3.0 * (fp.noise_frac * pts.range_max + fp.noise_abs),
                               grazing_rad=fp.grazing_rad)
    occluded = occ0 | occ1
    # the direction in which the surface runs on at each end: u, the unit vector from a
    # few returns in (steadier than the last two) to the end; single returns: across the
    # bearing
    back = np.minimum(cnt - 1, 4)
    last, first = st + cnt - 1, st
    ends = stack([first, last], 1)
    inner = stack([first + back, last - back], 1)
    u = xy[ends] - xy[inner]                                   # (K, 2 ends, 2)
    nu = np.hypot(u[..., 0], u[..., 1])
    ub = stack([-np.sin(bearing), np.cos(bearing)], 1)[:, None, :]
    end_dir = np.where((nu > 0)[..., None], u / np.maximum(nu, 1e-300)[..., None], ub)
    # the surface may run on past a hidden end: R_occ = (occluded_k span)^2 u u^T there
    w = np.where(stack([occ0, occ1], 1), (fp.occluded_k * span[:, None]) ** 2, 0.0)
    R_occ = np.einsum("ke,kei,kej->kij", w, end_dir, end_dir)
    R += R_occ
    large = (~is_circle) & (length > fp.large_extent)
    if large.any():
        var = np.where(large, (fp.large_k * length) ** 2, 0.0)
        c, s = np.cos(theta), np.sin(theta)
        R[:, 0, 0] += var * c * c
        R[:, 0, 1] += var * c * s
        R[:, 1, 0] += var * c * s
        R[:, 1, 1] += var * s * s
    return Detections(centre=centre, is_circle=is_circle, radius=radius, length=length,
                      width=width, theta=theta, rms=rms, n=cnt, range=mean_r, nearest=near,
                      R=R, clusters=cl, xy=xy, origin=pts.origin, sigma=sig,
                      occluded=occluded, R_occ=R_occ)


# ---------------------------------------------------------------- free space
TWO_PI = 2.0 * math.pi


def in_free_space(view: ScanView, xy: np.ndarray, k: float, noise_frac: float,
                  noise_abs: float, no_return_free: bool = True) -> np.ndarray:
    """(N,) True where the points ``xy`` (N, 2) lie in the free space ``view`` saw: inside
    its field of view, nearer than its ``range_max`` by ``k`` noise sigmas, and every beam
    bracketing the point's bearing (the two nearest and one more on each side) returned
    farther than the point by ``k`` sigmas of the difference of two readings
    (sigma = noise_frac * range + noise_abs per reading). A beam without a return is free
    up to range_max (``no_return_free``; without it unknown: measured, treating it so
    loses most movers in open space, 90.5 -> 82.7 % on dynamic45)."""
    n = view.ranges.size
    if xy.shape[0] == 0 or n == 0 or view.inc == 0:
        return np.zeros(xy.shape[0], bool)
    d = xy - view.origin
    dist = np.hypot(d[:, 0], d[:, 1])
    b = np.arctan2(d[:, 1], d[:, 0])
    if view.inc > 0:
        fi = np.mod(b - view.angle0, TWO_PI) / view.inc
    else:
        fi = -np.mod(view.angle0 - b, TWO_PI) / view.inc
    i0 = np.floor(fi).astype(np.int64)
    idx = i0[:, None] + np.arange(-1, 3)[None, :]          # (N, 4)
    if view.full_circle:
        inside = np.ones(xy.shape[0], bool)
        idx = np.mod(idx, n)
    else:
        inside = (idx[:, 0] >= 0) & (idx[:, -1] < n)
        idx = np.clip(idx, 0, n - 1)
    r = view.ranges[idx]
    r = np.where(np.isfinite(r), r, view.range_max if no_return_free else 0.0).min(axis=1)
    sig = noise_frac * dist + noise_abs
    margin = k * math.sqrt(2.0) * sig
    return inside & (dist + margin < r) & (dist + k * sig < view.range_max)


def attribute(points, tol, tab, centres, gate, min_points):
    """``freespace.attribute`` with the (V, T) outline distances of ``outline_distance``."""
    from services.tracking.freespace import outline_distance
    T = centres.shape[0]
    if points.shape[0] == 0 or T == 0:
        return np.zeros(T, bool)
    d = outline_distance(points, tab, centres)
    best = np.argmin(np.abs(d), axis=1)
    db = d[np.arange(points.shape[0]), best]
    ok = (db <= gate) & (db >= -tol)
    return np.bincount(best[ok], minlength=T) >= min_points


# ---------------------------------------------------------------- ring sensor
def outline_crossings(ol: Outlines, origin: np.ndarray, radii: np.ndarray) -> Crossings:
    """Intersection points of every outline with the rings around ``origin``."""
    ci = flatnonzero(ol.is_circle)
    bi = flatnonzero(~ol.is_circle)
    k1, r1, p1 = circle_crossings(ol.centre[ci], ol.radius[ci], origin, radii)
    k2, r2, p2 = box_crossings(ol.centre[bi], ol.length[bi], ol.width[bi], ol.theta[bi],
                               origin, radii)
    return _crossings(np.concatenate([ci[k1], bi[k2]]), np.concatenate([r1, r2]),
                      np.concatenate([p1, p2]), origin)


def sensor_matrix(dets: Detections, cr: Crossings, origin: np.ndarray, radii: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(matrix, counts), each (4 rings, 4 quadrants): matrix 1 where a return lies in ring
    k's annulus [R_{k-1}, R_k) of quadrant q or an intersection point lies on circle k in
    quadrant q; counts: intersection points per ring and quadrant."""
    counts = np.bincount(cr.ring * 4 + cr.quadrant, minlength=16).reshape(4, 4) if cr.ring.size \
        else np.zeros((4, 4), dtype=np.int64)
    occ = counts > 0
    if dets.xy.shape[0]:
        d = dets.xy - origin
        rng = np.hypot(d[:, 0], d[:, 1])
        ring = np.searchsorted(radii, rng, side="right")  # 0: r < R1, ..., 3: R3 <= r < R4
        q = quadrant(np.arctan2(d[:, 1], d[:, 0]))
        inside = ring < 4
        occ[ring[inside], q[inside]] = True
    return occ.astype(np.int64), counts


def ring_features(cr: Crossings, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per obstacle: counts (K, 4) of intersection points on each ring and their mean
    point (K, 4, 2) (NaN where none)."""
    n = np.zeros((k, 4))
    s = np.zeros((k, 4, 2))
    if cr.ring.size:
        cell = cr.obstacle * 4 + cr.ring             # per (obstacle, ring): count and sums
        n = np.bincount(cell, minlength=4 * k).reshape(k, 4).astype(float)
        s = stack([np.bincount(cell, cr.xy[:, 0], 4 * k), np.bincount(cell, cr.xy[:, 1], 4 * k)],
                  1).reshape(k, 4, 2)
    if n.all():
        return n, s / n[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return n, s / n[..., None]   # NaN where none: 0 / 0


def nearest_distance(ol: Outlines, origin: np.ndarray) -> np.ndarray:
    """(K,) distance from ``origin`` to each outline (0 inside), length unit."""
    d = np.hypot(*(ol.centre - origin).T)
    out = np.maximum(d - ol.radius, 0.0)
    bi = flatnonzero(~ol.is_circle)
    if bi.size:
        c, s = np.cos(ol.theta[bi]), np.sin(ol.theta[bi])
        v = origin[None, :] - ol.centre[bi]
        lx = np.abs(c * v[:, 0] + s * v[:, 1]) - 0.5 * ol.length[bi]
        ly = np.abs(-s * v[:, 0] + c * v[:, 1]) - 0.5 * ol.width[bi]
        out[bi] = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    return out


# ---------------------------------------------------------------- clustering
def neighbour_gaps(pts: ScanPoints, gap_abs: float, lambda_rad: float, noise_frac: float,
                   noise_abs: float, noise_k: float = 3.0) -> Gaps:
    """The ``Gaps`` of the consecutive returns of ``pts`` (the seam of a 360-degree scan
    is not among them)."""
    xy, r, beam = pts.xy, pts.r, pts.beam
    d = xy[1:] - xy[:-1]
    step = np.hypot(d[:, 0], d[:, 1])
    dbeam = beam[1:] - beam[:-1]
    r0, r1 = r[:-1], r[1:]
    thr = breakpoint_threshold(r0, r1, dbeam * pts.increment, gap_abs, lambda_rad, noise_frac,
                               noise_abs, noise_k)
    sigma = math.sqrt(2.0) * (noise_frac * np.maximum(r0, r1) + noise_abs)
    return Gaps(step, dbeam, thr, np.minimum(r0, r1), sigma)


def cluster_points(pts: ScanPoints, gap_abs: float, lambda_rad: float, noise_frac: float,
                   noise_abs: float, noise_k: float = 3.0, min_points: int = 2,
                   max_beam_gap: int = 4, gaps: Gaps | None = None) -> Clusters:
    """Split the returns into clusters where consecutive returns are farther apart than
    the adaptive breakpoint threshold (a range jump or a lateral gap both split).

    Missing beams between two returns widen the angle between them and so the threshold:
    a dropout in the middle of a surface does not split it; but returns more than
    ``max_beam_gap`` beams apart never connect. For a 360-degree scan the last
    and the first runs are joined when they are close. Clusters with fewer than
    ``min_points`` returns are dropped. ``gaps``: ``neighbour_gaps`` of ``pts`` with
    the same settings, when the caller has them.
    """
    m = pts.r.size
    empty = np.zeros(0, dtype=np.intp)
    if m == 0:
        return Clusters(empty, empty, empty, empty)
    xy, r, beam = pts.xy, pts.r, pts.beam
    if m > 1:
        if gaps is None:
            gaps = neighbour_gaps(pts, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k)
        brk = (gaps.step > gaps.thr) | (gaps.dbeam > max_beam_gap)
    else:
        brk = np.zeros(0, dtype=bool)
    starts = np.concatenate(([0], brk.nonzero()[0] + 1))
    order = np.arange(m)
    if pts.full_circle and starts.size > 1:
        # wrap: do the last return and the first one belong together?
        dphi_w = ((beam[0] + pts.n_beams) - beam[-1]) * pts.increment
        thr_w = breakpoint_threshold(r[-1:], r[:1], np.array([dphi_w]), gap_abs, lambda_rad,
                                     noise_frac, noise_abs, noise_k)[0]
        if float(np.hypot(*(xy[0] - xy[-1]))) <= thr_w and \
                (beam[0] + pts.n_beams) - beam[-1] <= max_beam_gap:
            last = starts[-1]
            order = np.concatenate((np.arange(last, m), np.arange(0, last)))
            starts = np.concatenate(([0], starts[1:-1] + (m - last)))
    ends = np.concatenate((starts[1:], [m]))
    counts = ends - starts
    keep = counts >= min_points
    if not keep.all():
        sel = np.repeat(keep, counts)
        order = order[sel]
        counts = counts[keep]
        starts = np.concatenate(([0], np.cumsum(counts)[:-1])) if counts.size else empty
    label = np.repeat(np.arange(counts.size), counts)
    return Clusters(order=order, starts=starts.astype(np.intp), counts=counts.astype(np.intp),
                    label=label)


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
    m = r.size
    # inner returns: the same cluster before and after (clusters are contiguous runs)
    inner = np.zeros(m, bool)
    inner[1:-1] = (lab[1:-1] == lab[:-2]) & (lab[1:-1] == lab[2:])
    ii = inner.nonzero()[0]
    rs[ii] = (r[ii - 1] + r[ii] + r[ii + 1]) / 3.0
    # running minima from each cluster's start and from its end
    off = lab * big
    left = np.minimum.accumulate(rs - off) + off
    rev = (L - 1 - lab)[::-1]
    right = (np.minimum.accumulate(rs[::-1] - rev * big) + rev * big)[::-1]
    # local maxima (ends compare with themselves)
    is_max = inner.copy()
    is_max[1:] &= rs[1:] >= rs[:-1]
    is_max[:-1] &= rs[:-1] >= rs[1:]
    prominence = rs - np.maximum(left, right)
    sigma = noise_frac * rs + noise_abs
    cut_at = (is_max & (prominence > k * sigma + 1e-12)).nonzero()[0]
    if cut_at.size == 0:
        return cl
    # the junction return goes with the nearer side: a new cluster starts after it
    from services.tracking.segmentation import _recluster
    return _recluster(cl, cut_at + 1, min_points)


# ---------------------------------------------------------------- static geometry
def static_geometry(pts, cl, moving_clusters, gap_abs, lambda_rad, noise_frac, noise_abs,
                    noise_k, join_spacings=2.0, gaps=None):
    """``static.static_geometry`` in numpy."""
    from services.tracking.static import StaticGeometry, point_labels, seam_gap
    n = pts.r.size
    if n == 0:
        return StaticGeometry(np.zeros((0, 2)), 0.0, np.zeros((0, 4)))
    lab = point_labels(n, cl)
    moving = np.zeros(n, bool)
    if moving_clusters.size and moving_clusters.any():
        inc = lab >= 0
        moving[inc] = moving_clusters[lab[inc]]
    static = ~moving
    xy, r = pts.xy, pts.r
    # neighbours: row i and i + 1 (beam order), and the seam of a 360-degree scan
    if gaps is None:
        gaps = neighbour_gaps(pts, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k)
    a = np.arange(n - 1)
    db, step, thr, rmin, sig = gaps.dbeam, gaps.step, gaps.thr, gaps.rmin, gaps.sigma
    if pts.full_circle and n > 1:
        seam = seam_gap(pts, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k)
        a = np.append(a, n - 1)
        db, step, thr, rmin, sig = (np.append(v, w) for v, w in
                                    zip((db, step, thr, rmin, sig), seam))
    b = a + 1
    if pts.full_circle and n > 1:
        b[-1] = 0
    # a segment must stay within a beam spacing of the surface: no longer than
    # ``join_spacings`` beam spacings at its range (a steeper step may be a gap between
    # two objects, one behind the other: the returns stay points)
    near = step <= join_spacings * rmin * pts.increment + sig
    join = (db == 1) & static[a] & static[b] & (step <= thr) & near
    segments = np.concatenate([xy[a[join]], xy[b[join]]], axis=1)
    sp = xy[static]
    sigma = float(np.max(noise_frac * r[static] + noise_abs)) if sp.size else 0.0
    return StaticGeometry(sp, sigma, segments)




def ring_verdicts(ol, prev, n_cur, m_cur, near_cur, origin, radii, match_gate, tolerance, n_pe,
                  m_pe):
    """The matching and rule of ``RingSensor.step`` in numpy: verdicts, approaching."""
    from services.tracking.rings import UNKNOWN, ring_rule
    verdicts, approaching = [UNKNOWN] * ol.k, np.zeros(ol.k, bool)
    dist = np.hypot(*(ol.centre[:, None, :] - prev.outlines.centre[None, :, :])
                    .transpose(2, 0, 1))
    jprev = np.argmin(dist, axis=1)
    ok = dist[np.arange(ol.k), jprev] <= match_gate
    if ok.any():
        cur_i = flatnonzero(ok)
        pi = jprev[ok]
        v, a = ring_rule(n_pe[pi], m_pe[pi], n_cur[cur_i], m_cur[cur_i], prev.total[pi],
                         prev.near[pi], near_cur[cur_i], tolerance)
        for idx, vv in zip(cur_i.tolist(), v):
            verdicts[idx] = vv
        approaching[cur_i] = a
    return verdicts, approaching


def remember_returns(dets, view, tab, k, noise_frac, noise_abs):
    """The returns ``FreeSpace.remember`` keeps, in numpy: (xy (N, 2), ids (N,))."""
    from services.tracking.freespace import outline_distance
    det_of_track, track_ids = tab["last_detection"], tab["id"]
    sel = np.flatnonzero(det_of_track >= 0)
    xy, ids = np.zeros((0, 2)), np.zeros(0, np.int64)
    if sel.size and dets.xy.shape[0]:
        js = det_of_track[sel]
        cnt = dets.clusters.counts[js]
        st = dets.clusters.starts[js]
        idx = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) \
            + np.repeat(st, cnt)
        xy, row = dets.xy[idx], np.repeat(sel, cnt)
        d = outline_distance(xy, tab, tab["x"][:, :2])
        best = np.argmin(np.abs(d), axis=1)
        tol = k * (noise_frac * np.hypot(*(xy - view.origin).T) + noise_abs)
        own = (best == row) & (d[np.arange(xy.shape[0]), best] >= -tol)
        xy, ids = xy[own], track_ids[row[own]]
    return xy, ids


def scan_points(scan):
    """World-frame points of the valid returns of ``scan`` (sensor pose from the scan)."""
    ranges = np.asarray(scan.ranges, dtype=float)
    n = ranges.size
    from services.tracking.segmentation import TWO_PI, valid_mask
    keep = valid_mask(ranges, scan.range_min, scan.range_max)
    beam = keep.nonzero()[0]
    r = ranges[beam]
    # a_i = angle_min + i * angle_increment + theta (sensor frame -> world frame)
    a = scan.angle_min + beam * scan.angle_increment + scan.pose.theta
    origin = np.array([scan.pose.x, scan.pose.y], dtype=float)
    # p_i = o + r_i (cos a_i, sin a_i)
    xy = np.empty((beam.size, 2))
    xy[:, 0] = origin[0] + r * np.cos(a)
    xy[:, 1] = origin[1] + r * np.sin(a)
    inc = abs(scan.angle_increment)
    full = n * inc >= TWO_PI - 1.5 * inc
    return ScanPoints(xy=xy, r=r, a=a, beam=beam, origin=origin, increment=inc,
                      full_circle=bool(full), n_beams=n, range_max=float(scan.range_max))
