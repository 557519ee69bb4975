"""The clustering of one scan compiled (numba): the gaps between consecutive returns, the
adaptive-breakpoint clusters and the concave-junction splits in passes over the points
(``segmentation.neighbour_gaps``, ``cluster_points``, ``split_concave``).

The same elementwise expressions as the numpy versions (kept in
``tests/tracking/reference_numpy.py``): the gaps' bits, the same clusters
(``test_kernels.py``). Units: the scan's length unit, rad.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin


@njit(cache=True, error_model="numpy")
def threshold(r0, r1, dphi, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k):
    """``segmentation.breakpoint_threshold`` of one pair of readings."""
    return threshold_of(r0, r1, dphi, math.sin(dphi), math.sin(lambda_rad - dphi), gap_abs,
                        lambda_rad, noise_frac, noise_abs, noise_k)


@njit(cache=True, error_model="numpy")
def threshold_of(r0, r1, dphi, sin_d, sin_l, gap_abs, lambda_rad, noise_frac, noise_abs,
                 noise_k):
    """``threshold`` with its two sines given: ``sin_d`` = sin(dphi), ``sin_l`` =
    sin(lambda_rad - dphi)."""
    rmin = fmin(r0, r1)
    d = rmin * sin_d / sin_l
    if not dphi < lambda_rad:
        d = -math.inf
    sigma = math.sqrt(2.0) * (noise_frac * fmax(r0, r1) + noise_abs)
    return d + gap_abs + noise_k * sigma


@njit(cache=True, error_model="numpy")
def gaps_arrays(xy, r, beam, increment, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k):
    """``segmentation.neighbour_gaps``: (step, dbeam, thr, rmin, sigma), each (N - 1,).
    The threshold's two sines depend on the beams apart alone: taken again only where
    that changes (most neighbours are one beam apart; the same argument, the same sine)."""
    n = max(r.size - 1, 0)
    step, thr, rmin, sig = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    dbeam = np.empty(n, beam.dtype)
    last, dphi, sin_d, sin_l = -1, 0.0, 0.0, 0.0
    for i in range(n):
        step[i] = math.hypot(xy[i + 1, 0] - xy[i, 0], xy[i + 1, 1] - xy[i, 1])
        dbeam[i] = beam[i + 1] - beam[i]
        if i == 0 or dbeam[i] != last:
            last = dbeam[i]
            dphi = last * increment
            sin_d, sin_l = math.sin(dphi), math.sin(lambda_rad - dphi)
        r0, r1 = r[i], r[i + 1]
        thr[i] = threshold_of(r0, r1, dphi, sin_d, sin_l, gap_abs, lambda_rad, noise_frac,
                              noise_abs, noise_k)
        rmin[i] = fmin(r0, r1)
        sig[i] = math.sqrt(2.0) * (noise_frac * fmax(r0, r1) + noise_abs)
    return step, dbeam, thr, rmin, sig


@njit(cache=True, error_model="numpy")
def _runs(order, starts, min_points):
    """Clusters (order, starts, counts, label) from the runs of ``order`` beginning at
    ``starts``, those with fewer than ``min_points`` rows dropped."""
    m, K = order.size, starts.size
    keep_rows = np.empty(m, order.dtype)
    counts = np.empty(K, np.intp)
    M, k = 0, 0
    for j in range(K):
        end = starts[j + 1] if j + 1 < K else m
        c = end - starts[j]
        if c >= min_points:
            for i in range(starts[j], end):
                keep_rows[M] = order[i]
                M += 1
            counts[k] = c
            k += 1
    new_starts = np.empty(k, np.intp)
    label = np.empty(M, np.int64)
    s = 0
    for j in range(k):
        new_starts[j] = s
        for i in range(s, s + counts[j]):
            label[i] = j
        s += counts[j]
    return keep_rows[:M].copy(), new_starts, counts[:k].copy(), label


@njit(cache=True, error_model="numpy")
def cluster_arrays(xy, r, beam, n_beams, increment, full_circle, step, dbeam, thr, gap_abs,
                   lambda_rad, noise_frac, noise_abs, noise_k, min_points, max_beam_gap):
    """``segmentation.cluster_points`` from the gaps (``step``, ``dbeam``, ``thr``):
    (order, starts, counts, label)."""
    m = r.size
    starts = np.empty(max(m, 1), np.intp)
    starts[0] = 0
    K = 1
    for i in range(m - 1):
        if step[i] > thr[i] or dbeam[i] > max_beam_gap:
            starts[K] = i + 1
            K += 1
    order = np.arange(m)
    if full_circle and K > 1:
        # wrap: do the last return and the first one belong together?
        db_w = (beam[0] + n_beams) - beam[m - 1]
        thr_w = threshold(r[m - 1], r[0], db_w * increment, gap_abs, lambda_rad, noise_frac,
                          noise_abs, noise_k)
        d_w = math.hypot(xy[0, 0] - xy[m - 1, 0], xy[0, 1] - xy[m - 1, 1])
        if d_w <= thr_w and db_w <= max_beam_gap:
            last = starts[K - 1]
            for i in range(m):
                order[i] = (last + i) % m
            # the last run goes first: the others start (m - last) later
            for j in range(1, K - 1):
                starts[j] += m - last
            K -= 1
    return _runs(order, starts[:K].copy(), min_points)


@njit(cache=True, error_model="numpy")
def concave_cuts(r_all, order, label, K, noise_frac, noise_abs, k):
    """The positions (into ``order``) after the concave junctions of
    ``segmentation.split_concave`` (a new cluster starts at each): (C,) int64."""
    m = order.size
    r = np.empty(m)
    for i in range(m):
        r[i] = r_all[order[i]]
    rmax = r[0]
    for i in range(1, m):
        rmax = fmax(rmax, r[i])
    big = 4.0 * (rmax + 1.0)
    rs = r.copy()
    inner = np.zeros(m, np.bool_)
    for i in range(1, m - 1):
        inner[i] = label[i] == label[i - 1] and label[i] == label[i + 1]
        if inner[i]:
            rs[i] = (r[i - 1] + r[i] + r[i + 1]) / 3.0
    # running minima from each cluster's start and from its end (offset by cluster)
    left, right = np.empty(m), np.empty(m)
    acc = 0.0
    for i in range(m):
        off = label[i] * big
        v = rs[i] - off
        acc = v if i == 0 else fmin(acc, v)
        left[i] = acc + off
    for i in range(m - 1, -1, -1):
        off = (K - 1 - label[i]) * big
        v = rs[i] - off
        acc = v if i == m - 1 else fmin(acc, v)
        right[i] = acc + off
    cuts = np.empty(m, np.int64)
    C = 0
    for i in range(m):
        is_max = inner[i]
        if i > 0:
            is_max = is_max and rs[i] >= rs[i - 1]
        if i < m - 1:
            is_max = is_max and rs[i] >= rs[i + 1]
        prominence = rs[i] - fmax(left[i], right[i])
        sigma = noise_frac * rs[i] + noise_abs
        if is_max and prominence > k * sigma + 1e-12:
            cuts[C] = i + 1
            C += 1
    return cuts[:C].copy()


@njit(cache=True, error_model="numpy")
def static_arrays(xy, r, beam, n_beams, increment, full_circle, order, label, moving_clusters,
                  step, dbeam, thr, rmin, sig, gap_abs, lambda_rad, noise_frac, noise_abs,
                  noise_k, join_spacings):
    """``static.static_geometry`` of a scan with N >= 1 returns: (points (P, 2), sigma,
    segments (S, 4)) from the clusters (``order``, ``label``), the moving clusters (K,)
    and the gaps (``step``, ``dbeam``, ``thr``, ``rmin``, ``sig``, (N - 1,))."""
    n = r.size
    static = np.ones(n, np.bool_)
    if moving_clusters.size:
        for i in range(order.size):
            if moving_clusters[label[i]]:
                static[order[i]] = False
    pairs = n - 1 + (1 if full_circle and n > 1 else 0)
    seg = np.empty((pairs, 4))
    S = 0
    for p in range(pairs):
        if p < n - 1:
            a, b = p, p + 1
            db, st, th, rm, sg = dbeam[p], step[p], thr[p], rmin[p], sig[p]
        else:
            # the seam of a 360-degree scan: the last return and the first
            a, b = n - 1, 0
            db = (beam[0] - beam[n - 1]) % n_beams
            st = math.hypot(xy[0, 0] - xy[n - 1, 0], xy[0, 1] - xy[n - 1, 1])
            r0, r1 = r[n - 1], r[0]
            th = threshold(r0, r1, db * increment, gap_abs, lambda_rad, noise_frac, noise_abs,
                           noise_k)
            rm = fmin(r0, r1)
            sg = math.sqrt(2.0) * (noise_frac * fmax(r0, r1) + noise_abs)
        # no longer than join_spacings beam spacings at its range (plus a noise sigma)
        near = st <= join_spacings * rm * increment + sg
        if db == 1 and static[a] and static[b] and st <= th and near:
            seg[S, 0], seg[S, 1], seg[S, 2], seg[S, 3] = xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1]
            S += 1
    P = 0
    for i in range(n):
        if static[i]:
            P += 1
    pts = np.empty((P, 2))
    sigma = 0.0
    j = 0
    for i in range(n):
        if static[i]:
            pts[j, 0], pts[j, 1] = xy[i, 0], xy[i, 1]
            s = noise_frac * r[i] + noise_abs
            sigma = s if j == 0 else fmax(sigma, s)
            j += 1
    return pts, sigma, seg[:S].copy()


@njit(cache=True, error_model="numpy")
def corner_cuts(xy, order, starts, counts, min_span, min_dev):
    """One round of ``segmentation.split_corners``: the positions (within ``order``) after
    the farthest return from its chord of each long cluster that bends (end points more
    than ``min_span`` apart, at least 6 returns, the farthest return more than
    ``min_dev`` off the chord, at least 3 returns on each side). (C,) int64, ascending."""
    K = starts.size
    cuts = np.empty(K, np.int64)
    C = 0
    for j in range(K):
        s, c = starts[j], counts[j]
        if c < 6:
            continue
        a0, a1 = xy[order[s], 0], xy[order[s], 1]
        e = order[s + c - 1]
        ab0, ab1 = xy[e, 0] - a0, xy[e, 1] - a1
        span = math.hypot(ab0, ab1)
        if not span > min_span:
            continue
        den = fmax(span, 1e-12)
        # the largest deviation |ab x (p - a)| / |ab| (NaN propagated) and where it is first
        mx = 0.0
        for i in range(s, s + c):
            q = order[i]
            dev = abs(ab0 * (xy[q, 1] - a1) - ab1 * (xy[q, 0] - a0)) / den
            mx = dev if i == s else fmax(mx, dev)
        if not mx > min_dev:
            continue
        for i in range(s, s + c):
            q = order[i]
            dev = abs(ab0 * (xy[q, 1] - a1) - ab1 * (xy[q, 0] - a0)) / den
            if dev == mx:
                cut = i + 1            # a new cluster starts after the corner return
                if cut - s >= 3 and s + c - cut >= 3:
                    cuts[C] = cut
                    C += 1
                break
    return cuts[:C].copy()


@njit(cache=True, error_model="numpy")
def corner_clusters(xy, order, starts, counts, min_span, min_dev, rounds):
    """``segmentation.split_corners``: ``rounds`` rounds of ``corner_cuts``. Returns
    (starts, counts, label, changed); unchanged: the given starts and counts."""
    m = order.size
    label = np.zeros(0, np.int64)
    changed = False
    for _ in range(rounds):
        if starts.size == 0:
            break
        cuts = corner_cuts(xy, order, starts, counts, min_span, min_dev)
        if cuts.size == 0:
            break
        K = starts.size + cuts.size
        new = np.empty(K, np.intp)
        a, b, k = 0, 0, 0
        while k < K:                       # the merge of two ascending lists
            if b >= cuts.size or (a < starts.size and starts[a] < cuts[b]):
                new[k] = starts[a]
                a += 1
            else:
                new[k] = cuts[b]
                b += 1
            k += 1
        starts = new
        counts = np.empty(K, np.intp)
        label = np.empty(m, np.int64)
        for j in range(K):
            end = starts[j + 1] if j + 1 < K else m
            counts[j] = end - starts[j]
            for i in range(starts[j], end):
                label[i] = j
        changed = True
    return starts, counts, label, changed


@njit(cache=True, error_model="numpy")
def beam_angles(n, angle_min, angle_increment, theta):
    """World-frame angle of every beam, a_i = angle_min + i * angle_increment + theta, and
    its cos and sin (n,) each (``points_of_beams``: one laser's beams, while its heading
    stays, are the same every scan)."""
    a, c, s = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        a[i] = angle_min + i * angle_increment + theta
        c[i] = math.cos(a[i])
        s[i] = math.sin(a[i])
    return a, c, s


@njit(cache=True, error_model="numpy")
def points_of_beams(ranges, range_min, range_max, a_all, cos_all, sin_all, ox, oy):
    """The valid returns (finite, > 0, >= range_min, < range_max) in beam order from the beams' angles, cos and sin (``beam_angles``), and the
    scan's view: every beam's reading, +inf where it is no return (``ScanView``).
    Returns (xy (N, 2), r (N,), a (N,), beam (N,) int64, view (n,))."""
    n = ranges.size
    N = 0
    for i in range(n):
        v = ranges[i]
        if math.isfinite(v) and v > 0.0 and v >= range_min and v < range_max:
            N += 1
    xy, r, a, beam = np.empty((N, 2)), np.empty(N), np.empty(N), np.empty(N, np.int64)
    view = np.empty(n)
    j = 0
    for i in range(n):
        v = ranges[i]
        if math.isfinite(v) and v > 0.0 and v >= range_min and v < range_max:
            beam[j], r[j], a[j] = i, v, a_all[i]
            xy[j, 0] = ox + v * cos_all[i]
            xy[j, 1] = oy + v * sin_all[i]
            view[i] = v
            j += 1
        else:
            view[i] = math.inf
    return xy, r, a, beam, view
