"""The Python glue of a tracking step as it was before it was compiled, kept as the
reference of the kernels that replaced it (``tests/tracking/test_glue_kernels.py``)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from services.tracking.freespace import FreeSpace, in_free_space
from services.tracking.segmentation import Detections, ScanView


def evidence(fs: FreeSpace, dets: Detections, view: ScanView
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``FreeSpace.evidence`` before ``freespace_kernel.free_or`` / ``left_ids`` /
    ``free_points``: a free-space test per lag and direction, numpy between them."""
    xy = dets.xy
    fwd = np.zeros(xy.shape[0], bool)
    ids = []
    for old in fs._earlier():
        if xy.shape[0]:
            fwd |= in_free_space(old.view, xy, fs.k, fs.noise_frac, fs.noise_abs)
        if old.ids.size:
            v = in_free_space(view, old.xy, fs.k, fs.noise_frac, fs.noise_abs)
            hit = np.bincount(old.inv[v], minlength=old.ids.size)
            ids.append(old.ids[hit >= old.need])
    sig = fs.noise_frac * np.hypot(*(xy[fwd] - view.origin).T) + fs.noise_abs
    left = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
    return xy[fwd], fs.k * sig, left


def split_corners(pts, cl, min_span: float, min_dev: float, rounds: int = 2):
    """``segmentation.split_corners`` before ``cluster_kernel.corner_clusters`` (numpy)."""
    from services.tracking.segmentation import Clusters
    for _ in range(rounds):
        if cl.k == 0:
            return cl
        xy = pts.xy[cl.order]
        a = xy[cl.starts]
        b = xy[cl.starts + cl.counts - 1]
        ab = b - a
        span = np.hypot(ab[:, 0], ab[:, 1])
        cand = (span > min_span) & (cl.counts >= 6)
        if not cand.any():
            return cl
        lab = cl.label
        # distance of each return to its cluster's chord: |ab x (p - a)| / |ab|
        rel = xy - a[lab]
        dev = np.abs(ab[lab, 0] * rel[:, 1] - ab[lab, 1] * rel[:, 0]) / np.maximum(span[lab], 1e-12)
        dev = np.where(cand[lab], dev, -1.0)
        mx = np.maximum.reduceat(dev, cl.starts)
        split = cand & (mx > min_dev)
        if not split.any():
            return cl
        # the index (within order) of each split cluster's farthest return
        is_max = (dev == mx[lab]) & split[lab]
        idx = is_max.nonzero()[0]
        first = np.unique(lab[idx], return_index=True)[1]
        cut = idx[first] + 1  # a new cluster starts after the corner return
        ends = cl.starts + cl.counts
        ok = (cut - cl.starts[lab[idx[first]]] >= 3) & (ends[lab[idx[first]]] - cut >= 3)
        cut = cut[ok]
        if cut.size == 0:
            return cl
        starts = np.sort(np.concatenate([cl.starts, cut]))
        counts = np.concatenate([starts[1:], [cl.order.size]]) - starts
        cl = Clusters(order=cl.order, starts=starts.astype(np.intp), counts=counts.astype(np.intp),
                      label=np.repeat(np.arange(counts.size), counts))
    return cl


def missed(mt, ut: np.ndarray, x_pred: np.ndarray, ext_t: np.ndarray, view) -> None:
    """``MultiTracker._missed`` before ``track_kernel.missed_rows`` (numpy, with
    ``ScanView.hidden``)."""
    p, tab = mt.p, mt.tab
    if view is not None:
        occ, _ = view.hidden(x_pred[ut], 0.5 * ext_t[ut], p.gate_distance)
    else:
        occ = np.zeros(ut.size, bool)
    occ |= tab["merged"][ut]
    tab["x_last"][ut] = tab["x"][ut, :2]
    tab["hit_streak"][ut] = 0
    n = min(max(p.confirm_window, p.confirm_hits), 62)
    tab["hit_hist"][ut] = (tab["hit_hist"][ut] << 1) & ((1 << n) - 1)
    coast = occ & tab["confirmed"][ut] & (tab["occluded_scans"][ut] < p.occluded_max_scans)
    tab["occluded_scans"][ut[coast]] += 1
    tab["misses"][ut[~coast]] += 1


@njit(cache=True, error_model="numpy")
def points_arrays(ranges, range_min, range_max, angle_min, angle_increment, theta, ox, oy):
    """``segmentation.scan_points``'s arrays as they were made before the beams' angles were kept: the valid returns (finite, > 0, >= range_min,
    < range_max) in beam order: (xy (N, 2), r (N,), a (N,), beam (N,) int64)."""
    n = ranges.size
    N = 0
    for i in range(n):
        v = ranges[i]
        if math.isfinite(v) and v > 0.0 and v >= range_min and v < range_max:
            N += 1
    xy, r, a, beam = np.empty((N, 2)), np.empty(N), np.empty(N), np.empty(N, np.int64)
    j = 0
    for i in range(n):
        v = ranges[i]
        if math.isfinite(v) and v > 0.0 and v >= range_min and v < range_max:
            # a_i = angle_min + i * angle_increment + theta; p_i = o + r_i (cos a_i, sin a_i)
            ai = angle_min + i * angle_increment + theta
            beam[j], r[j], a[j] = i, v, ai
            xy[j, 0] = ox + v * math.cos(ai)
            xy[j, 1] = oy + v * math.sin(ai)
            j += 1
    return xy, r, a, beam


def side_lines(r: np.ndarray, s: np.ndarray, e: np.ndarray, side: int, inc: float):
    """For dropout runs [s, e) of ranges ``r``: whether their ``side`` returns on each side
    are all finite (C,), and the smaller eigenvalue of those points' covariance (C,), the
    mean squared distance to their line (sensor frame, beam angles i * inc)."""
    off = np.arange(side)
    i = np.concatenate([s[:, None] - side + off, e[:, None] + off], axis=1)   # (C, 2 side)
    ri = r[i]
    fin = np.isfinite(ri).all(axis=1)
    ri = np.where(np.isfinite(ri), ri, 0.0)
    phi = i * inc
    x, y = ri * np.cos(phi), ri * np.sin(phi)
    x, y = x - x.mean(axis=1, keepdims=True), y - y.mean(axis=1, keepdims=True)
    sxx, syy, sxy = (x * x).mean(axis=1), (y * y).mean(axis=1), (x * y).mean(axis=1)
    return fin, 0.5 * (sxx + syy) - np.sqrt(0.25 * (sxx - syy) ** 2 + sxy ** 2)


def fill_dropouts(view: ScanView, beams: int, k: float, noise_frac: float, noise_abs: float,
                  side: int = 3) -> ScanView:
    """``freespace.fill_dropouts`` before ``freespace_kernel.dropout_ranges`` (numpy)."""
    r = view.ranges
    n = r.size
    if beams <= 0 or n < 2 * side + 1:
        return view
    bad = ~np.isfinite(r)
    if not bad.any() or bad.all():
        return view
    d = np.diff(np.concatenate([[0], bad.view(np.int8), [0]]))
    s, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1)   # runs [s, e)
    ok = (s >= side) & (e + side <= n) & (e - s <= beams)
    s, e = s[ok], e[ok]
    if not s.size:
        return view
    fin, lam = side_lines(r, s, e, side, view.inc)
    a, b = r[s - 1], r[e]
    top = np.maximum(a, b)
    sig = noise_frac * top + noise_abs
    join = fin & (np.sqrt(np.maximum(lam, 0.0)) <= sig) \
        & (np.abs(a - b) <= k * math.sqrt(2.0) * sig)
    if not join.any():
        return view
    s, length, top = s[join], (e - s)[join], top[join]
    at = np.repeat(s - np.cumsum(length) + length, length) + np.arange(int(length.sum()))
    out = r.copy()
    out[at] = np.repeat(top, length)
    return ScanView(view.origin, view.angle0, view.inc, out, view.range_max, view.full_circle)
