"""Track-side stages compiled (numba), one pass over the tracks (and detections) each: the
association's gates and costs, the static / moving classification, the approach test
and the divergence guard.

The same elementwise expressions as the numpy versions (kept in
``tests/tracking/reference_tracks.py``), in the same order, without fast-math; a sum of
two columns in order; ``np.minimum`` / ``np.maximum`` semantics (NaN propagated).
``tests/tracking/test_track_kernels.py`` compares them bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin

BIG = 1e9


@njit(cache=True, error_model="numpy")
def mode_d2(xm, Pm, z, R, C):
    """d2 = y^T S^-1 y of one mode's prediction: y = z - H x_m, S = H P_m H^T + R + C."""
    y0 = z[0] - xm[0]
    y1 = z[1] - xm[1]
    a = Pm[0, 0] + R[0, 0] + C[0, 0]
    b = Pm[0, 1] + R[0, 1] + C[0, 1]
    c = Pm[1, 0] + R[1, 0] + C[1, 0]
    e = Pm[1, 1] + R[1, 1] + C[1, 1]
    det = a * e - b * c
    det = det if det > 1e-300 else 1e-300
    return (e * y0 * y0 - (b + c) * y0 * y1 + a * y1 * y1) / det


@njit(cache=True, error_model="numpy")
def gate_costs(x_pred, P_pred, ext_t, C_t, z, R, ext_d, gate_chi2, gate_distance,
               size_ratio, x_last, reach, size_abs, allowed, use_reach, use_allowed,
               xm, Pm, n_modes, startable, start_det):
    """(ok (T, D), cost (T, D), any ok, start (T, D)) of ``association.associate``: d2 = y^T S^-1 y,
    y = z - H x, S = H P H^T + R + C; the gates; cost = d2 + ln det S shifted so that the
    smallest allowed cost is 1, BIG where not allowed. ``n_modes`` > 0: the Mahalanobis
    gate is passed in the mixture's moments or, for a detection of the track's size both
    ways (ext_t <= size_ratio ext_d + size_abs), a track that is ``startable`` (T,) and a
    detection that can be a start (``start_det`` (D,)), in any of the first ``n_modes``
    modes' own predictions xm (T, M, 4), Pm (T, M, 4, 4); ``start``: the pairs inside a
    mode's gate only (a start or manoeuvre the mixture did not foresee; (0, 0) without
    modes)."""
    T, D = x_pred.shape[0], z.shape[0]
    ok = np.zeros((T, D), np.bool_)
    start = np.zeros((T, D) if n_modes > 0 else (0, 0), np.bool_)
    cost = np.empty((T, D))
    lo = 0.0
    first = True
    for t in range(T):
        for d in range(D):
            y0 = z[d, 0] - x_pred[t, 0]
            y1 = z[d, 1] - x_pred[t, 1]
            a = P_pred[t, 0, 0] + R[d, 0, 0] + C_t[t, 0, 0]
            b = P_pred[t, 0, 1] + R[d, 0, 1] + C_t[t, 0, 1]
            c = P_pred[t, 1, 0] + R[d, 1, 0] + C_t[t, 1, 0]
            e = P_pred[t, 1, 1] + R[d, 1, 1] + C_t[t, 1, 1]
            det = a * e - b * c
            det = det if det > 1e-300 else 1e-300
            i00, i01, i11 = e / det, -b / det, a / det
            d2 = i00 * y0 * y0 + 2.0 * i01 * y0 * y1 + i11 * y1 * y1
            inside = d2 <= gate_chi2
            # a start (inside a mode's gate only) is the same object moving: its size
            # matches the track's both ways
            alike = (n_modes > 0 and startable[t] and start_det[d]
                     and ext_t[t] <= size_ratio * ext_d[d] + size_abs)
            for m in range(n_modes):
                if inside or not alike:
                    break
                inside = mode_d2(xm[t, m], Pm[t, m], z[d], R[d], C_t[t]) <= gate_chi2
                start[t, d] = inside
            slack = 0.5 * (ext_t[t] + ext_d[d])
            g = gate_distance + slack
            k = inside and (y0 * y0 + y1 * y1 <= g * g)
            # a detection much larger than the track is another object merged into it
            k = k and ext_d[d] <= size_ratio * ext_t[t] + size_abs
            if use_reach:
                j0 = z[d, 0] - x_last[t, 0]
                j1 = z[d, 1] - x_last[t, 1]
                h = reach[t] + slack
                k = k and j0 * j0 + j1 * j1 <= h * h
            if use_allowed:
                k = k and allowed[t, d]
            ok[t, d] = k
            cost[t, d] = d2 + math.log(det)
            if k:
                lo = cost[t, d] if first else fmin(lo, cost[t, d])
                first = False
    for t in range(T):
        for d in range(D):
            cost[t, d] = cost[t, d] - lo + 1.0 if ok[t, d] else BIG
    return ok, cost, not first, start


@njit(cache=True, error_model="numpy")
def classify_rows(x, P, llr, hits, fs_age, moving, mv_count, st_count, d2_out, lr_test,
                  lr_moving, lr_static, moving_chi2, static_chi2, min_speed, lr_skip,
                  fs_window, fs_moving, fs_llr, moving_scans, static_scans):
    """``tracks.classify``: static / moving with hysteresis, in place."""
    for t in range(x.shape[0]):
        v0, v1 = x[t, 2], x[t, 3]
        p00, p01, p10, p11 = P[t, 2, 2], P[t, 2, 3], P[t, 3, 2], P[t, 3, 3]
        det = p00 * p11 - p01 * p10
        # d2 = v^T P_v^-1 v
        num = p11 * (v0 * v0) - 2.0 * p01 * v0 * v1 + p00 * (v1 * v1)
        d2 = num / det if det > 0.0 else 0.0
        d2_out[t] = d2
        speed = math.hypot(v0, v1)
        if lr_test:
            mv_ev = (llr[t] > lr_moving) and (speed > min_speed)
            st_ev = (llr[t] < lr_static) or (speed < 0.5 * min_speed)
        else:
            mv_ev = (d2 > moving_chi2) and (speed > min_speed) and (hits[t] > lr_skip)
            st_ev = (d2 < static_chi2) or (speed < 0.5 * min_speed)
        if fs_window > 0:
            mv_ev = mv_ev and fs_age[t] < fs_window
            if fs_moving:
                mv_ev = mv_ev or ((fs_age[t] == 0) and (speed > min_speed)
                                  and (hits[t] >= lr_skip) and (llr[t] >= fs_llr))
        mv = moving[t]
        mvc = mv_count[t] + 1 if mv_ev else 0
        stc = st_count[t] + 1 if st_ev else 0
        to_moving = (not mv) and mvc >= moving_scans
        to_static = mv and stc >= static_scans
        # counters run in the state they can leave; reset on a switch
        mv_count[t] = 0 if (mv or to_moving) else mvc
        st_count[t] = 0 if ((not mv) or to_static) else stc
        moving[t] = (mv or to_moving) and not to_static


@njit(cache=True, error_model="numpy")
def approach_rows(x, rate_out, approaching, rx, ry, rvx, rvy, deadband):
    """``tracks.approach``: rate = (p - p_r) . (v - v_r) / |p - p_r|, in place."""
    for t in range(x.shape[0]):
        d0, d1 = x[t, 0] - rx, x[t, 1] - ry
        n = math.hypot(d0, d1)
        ok = n > 1e-12
        rate = (d0 * (x[t, 2] - rvx) + d1 * (x[t, 3] - rvy)) / (n if ok else 1.0)
        if ok:
            rate_out[t] = rate
            if rate < -deadband:
                approaching[t] = True
            elif rate > deadband:
                approaching[t] = False


@njit(cache=True, error_model="numpy")
def _finite(a):
    for v in a.flat:
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True, error_model="numpy")
def diverged_rows(x, P, xm, Pm, mu, radius, size, theta, max_var):
    """``tracks.diverged``: a non-finite entry, or a position variance above max_var."""
    T = x.shape[0]
    out = np.zeros(T, np.bool_)
    for t in range(T):
        bad = not (_finite(x[t]) and _finite(P[t]) and _finite(xm[t]) and _finite(Pm[t])
                   and _finite(mu[t]) and math.isfinite(radius[t]) and _finite(size[t])
                   and math.isfinite(theta[t]))
        bad = bad or P[t, 0, 0] > max_var or P[t, 1, 1] > max_var
        for m in range(Pm.shape[1]):
            bad = bad or Pm[t, m, 0, 0] > max_var or Pm[t, m, 1, 1] > max_var
        out[t] = bad
    return out


@njit(cache=True, error_model="numpy")
def gate_inputs(score, radius, size, theta, x, t_seen, partial_k, vmax, gate_distance, stamp):
    """The tracks' side of the association: extent ext_t (T,) (circle: diameter, box: the
    longer side), predicted positions (T, 2), the covariance of the unseen extent
    ((k size)^2 along a box's axes, (k radius)^2 for
    circles) and the reach vmax (stamp - t_seen) + gate_distance (T,)."""
    T = score.size
    ext = np.empty(T)
    xp = np.empty((T, 2))
    C = np.empty((T, 2, 2))
    reach = np.empty(T)
    for t in range(T):
        ic = score[t] > 0
        ext[t] = 2.0 * radius[t] if ic else size[t, 0]
        xp[t, 0], xp[t, 1] = x[t, 0], x[t, 1]
        v0 = (partial_k * size[t, 0]) * (partial_k * size[t, 0])
        v1 = (partial_k * size[t, 1]) * (partial_k * size[t, 1])
        if ic:
            v0, v1 = 0.25 * v0, 0.25 * v1
        c, s = math.cos(theta[t]), math.sin(theta[t])
        C[t, 0, 0] = v0 * c * c + v1 * s * s
        C[t, 0, 1] = C[t, 1, 0] = (v0 - v1) * c * s
        C[t, 1, 1] = v0 * s * s + v1 * c * c
        reach[t] = vmax * (stamp - t_seen[t]) + gate_distance
    return ext, xp, C, reach


@njit(cache=True, error_model="numpy")
def second_rows(up, hits, t_seen, R_seen, rows, R, stamp, var_max):
    """(S,) the updated pairs at their track's second detection whose two-point velocity
    variance (tr R + tr R_1) / dt^2 (dt >= 1e-6 s) is below ``var_max``."""
    S = rows.size
    out = np.zeros(S, np.bool_)
    for s in range(S):
        t = rows[s]
        dtv = fmax(stamp - t_seen[t], 1e-6)
        var_v = ((R[s, 0, 0] + R[s, 1, 1]) + (R_seen[t, 0, 0] + R_seen[t, 1, 1])) / (dtv * dtv)
        out[s] = up[s] and hits[t] == 1 and var_v < var_max
    return out


@njit(cache=True, error_model="numpy")
def window_mask(window, confirm_hits):
    """The bits of the last max(window, confirm_hits) scans of a hit history (<= 62)."""
    n = min(max(window, confirm_hits), 62)
    return (np.int64(1) << np.int64(n)) - np.int64(1)


@njit(cache=True, error_model="numpy")
def popcount(v):
    """Set bits of a non-negative int64."""
    c = 0
    while v:
        v &= v - np.int64(1)
        c += 1
    return c


@njit(cache=True, error_model="numpy")
def commit_rows(R_seen, x, x_last, x_seen, t_seen, hits, hit_streak, hit_hist, misses,
                occluded, confirmed, rows, R, stamp, confirm_hits, window):
    """The track life of the updated tracks ``rows``: last measurement R, position seen,
    time seen, hit counters, the hit history (bit 0: this scan) within the last ``window``
    scans, misses and occlusions cleared; confirmation (M of N) once ``confirm_hits`` of
    the last ``window`` scans were hits (``window`` = ``confirm_hits``: consecutive hits).
    Returns how many were newly confirmed."""
    mask = window_mask(window, confirm_hits)
    newly = 0
    for s in range(rows.size):
        t = rows[s]
        for a in range(2):
            for b in range(2):
                R_seen[t, a, b] = R[s, a, b]
        x_last[t, 0], x_last[t, 1] = x[t, 0], x[t, 1]
        x_seen[t, 0], x_seen[t, 1] = x[t, 0], x[t, 1]
        t_seen[t] = stamp
        hits[t] += 1
        hit_streak[t] += 1
        hit_hist[t] = ((hit_hist[t] << np.int64(1)) | np.int64(1)) & mask
        misses[t] = 0
        occluded[t] = 0
        if not confirmed[t] and popcount(hit_hist[t]) >= confirm_hits:
            confirmed[t] = True
            newly += 1
    return newly


@njit(cache=True, error_model="numpy")
def wall_rows(score, size, theta, x, z, R, large_extent, k):
    """(T, D) ``association.on_walls``: False where track t is a wall (a box longer than
    ``large_extent``, at most 0.3 times as thick) and detection d's centre lies farther
    from its axis than half its thickness plus ``k`` std of R across it (n^T R n, n the
    wall's normal); True elsewhere. einsum's order: the products summed from 0 in the
    order of their indices."""
    T, D = score.size, z.shape[0]
    out = np.ones((T, D), np.bool_)
    for t in range(T):
        if not (score[t] <= 0 and size[t, 0] > large_extent and size[t, 1] <= 0.3 * size[t, 0]):
            continue
        n0, n1 = -math.sin(theta[t]), math.cos(theta[t])
        half = 0.5 * size[t, 1]
        for d in range(D):
            off = abs(0.0 + (z[d, 0] - x[t, 0]) * n0 + (z[d, 1] - x[t, 1]) * n1)
            var = (0.0 + n0 * R[d, 0, 0] * n0 + n0 * R[d, 0, 1] * n1 + n1 * R[d, 1, 0] * n0
                   + n1 * R[d, 1, 1] * n1)
            out[t, d] = off <= half + k * math.sqrt(fmax(var, 0.0))
    return out


@njit(cache=True, error_model="numpy")
def in_ids(ids, given):
    """(T,) whether each of ``ids`` is among ``given`` (``np.isin``)."""
    out = np.zeros(ids.size, np.bool_)
    for t in range(ids.size):
        for g in range(given.size):
            if ids[t] == given[g]:
                out[t] = True
                break
    return out


@njit(cache=True, error_model="numpy")
def _covers(xy, s0, n, cz0, cz1, d_radius, c0, c1, reach):
    """Whether a detection (returns xy[s0: s0 + n], or without returns its disc: centre
    (cz0, cz1), radius ``d_radius``) covers the track outline at (c0, c1): a return within
    ``reach`` of the centre (min_i |p_i - c| <= reach, NaN propagated), or the discs
    overlap."""
    if n > 0:
        best = math.hypot(xy[s0, 0] - c0, xy[s0, 1] - c1)
        for i in range(s0 + 1, s0 + n):
            best = fmin(best, math.hypot(xy[i, 0] - c0, xy[i, 1] - c1))
        return best <= reach
    return math.hypot(cz0 - c0, cz1 - c1) <= d_radius + reach


@njit(cache=True, error_model="numpy")
def merges(confirmed, P, radius, gated, rows, js, ext_t, ext_d, x_pred, merge_ratio, xy,
           starts, counts, has_pts, d_centre, d_radius):
    """``association.find_merges``: (mg (S,) the pairs whose detection is a merged cluster,
    members (T,), owner (T,) the detection of each member's cluster or -1)."""
    T, S = confirmed.size, rows.size
    free = np.ones(T, np.bool_)
    for s in range(S):
        free[rows[s]] = False
    cand = np.zeros(T, np.bool_)
    any_cand = False
    for t in range(T):
        cand[t] = free[t] and confirmed[t]
        any_cand = any_cand or cand[t]
    big = np.zeros(S, np.bool_)
    any_big = False
    for s in range(S):
        big[s] = (ext_d[js[s]] > merge_ratio * ext_t[rows[s]]) and confirmed[rows[s]]
        any_big = any_big or big[s]
    other = np.zeros((T, S), np.bool_)
    for t in range(T):
        if cand[t]:
            for s in range(S):
                other[t, s] = gated[t, js[s]]
    if any_big and any_cand:
        # a free track whose outline the detection's returns cover is in the cluster too
        for t in range(T):
            if not cand[t]:
                continue
            sd = math.sqrt(fmax(P[t, 0, 0] + P[t, 1, 1], 0.0))
            reach = radius[t] + 3.0 * sd
            for s in range(S):
                if big[s] and not other[t, s]:
                    j = js[s]
                    n = counts[j] if has_pts else 0
                    other[t, s] = _covers(xy, starts[j] if has_pts else 0, n,
                                          d_centre[j, 0], d_centre[j, 1], d_radius[j],
                                          x_pred[t, 0], x_pred[t, 1], reach)
    # a cluster holds each of its members: a track larger than the detection is not one
    mg = np.zeros(S, np.bool_)
    for t in range(T):
        for s in range(S):
            other[t, s] = other[t, s] and ext_t[t] < ext_d[js[s]]
    for s in range(S):
        if big[s]:
            for t in range(T):
                if other[t, s]:
                    mg[s] = True
                    break
    members = np.zeros(T, np.bool_)
    owner = np.full(T, -1, np.int64)
    for t in range(T):
        for s in range(S):
            if mg[s] and other[t, s]:
                members[t] = True
                owner[t] = js[s]       # the first cluster that claims it
                break
    return mg, members, owner


@njit(cache=True, error_model="numpy")
def ring_rows(last_detection, codes, approaching, ring_verdict, ring_approaching, ring_st,
              ring_mv, ring_moving, static_scans, moving_scans):
    """The ring verdicts to the track rows, in place (``core._apply_rings``): each track
    that was associated this scan with a detection of a known verdict (``codes`` (K,):
    0 unknown, 1 static, 2 approaching, 3 receding) takes it and its approach flag;
    consecutive static / other verdicts are counted, and switch ``ring_moving`` after
    ``static_scans`` / ``moving_scans`` of them. Integers and flags only."""
    for t in range(last_detection.shape[0]):
        j = last_detection[t]
        if j < 0 or codes[j] == 0:
            continue
        v = codes[j]
        ring_verdict[t] = v
        ring_approaching[t] = approaching[j]
        if v == 1:
            ring_st[t] += 1
            ring_mv[t] = 0
            if ring_moving[t] and ring_st[t] >= static_scans:
                ring_moving[t] = False
        else:
            ring_st[t] = 0
            ring_mv[t] += 1
            if not ring_moving[t] and ring_mv[t] >= moving_scans:
                ring_moving[t] = True


@njit(cache=True, error_model="numpy")
def _hidden_one(px, py, radius, margin, ranges, ox, oy, angle0, inc, range_max, full):
    """``segmentation.ScanView.hidden`` of one object at (px, py) of ``radius``: occluded
    (in view, and the nearest of the beams at its bearing and their neighbours returns
    nearer than its near side - margin). A bearing that is not finite is not occluded
    (its distance is not finite either: never in view)."""
    n = ranges.size
    dx, dy = px - ox, py - oy
    dist = math.hypot(dx, dy)
    b = math.atan2(dy, dx)
    if inc > 0:
        fi = np.mod(b - angle0, 2.0 * math.pi) / inc
    else:
        fi = -np.mod(angle0 - b, 2.0 * math.pi) / inc
    if not math.isfinite(fi):
        return False
    i = np.int64(np.rint(fi))
    if full:
        inside = True
        i = i % n
        i0, i2 = (i - 1) % n, (i + 1) % n
    else:
        inside = i >= 0 and i < n
        i = min(max(i, 0), n - 1)
        i0, i2 = max(i - 1, 0), min(i + 1, n - 1)
    near = fmin(fmin(ranges[i0], ranges[i]), ranges[i2])
    in_view = inside and dist - radius < range_max
    return in_view and near < dist - radius - margin


@njit(cache=True, error_model="numpy")
def missed_rows(ut, x_pred, ext_t, merged, x, x_last, hit_streak, hit_hist, confirmed,
                occluded_scans, misses, max_occluded, has_view, ranges, ox, oy, angle0, inc,
                range_max, full, margin, mask):
    """``MultiTracker._missed`` in place: the tracks ``ut`` without a detection keep their
    prediction as the last position, lose their hit streak and shift a miss into their
    hit history (``mask``: its bits, ``window_mask``); a confirmed one hidden
    behind something nearer (``_hidden_one``, its near side 0.5 ext_t from the predicted
    centre, ``margin`` = gate_distance) or merged coasts (up to ``max_occluded`` scans),
    the others count a miss."""
    for q in range(ut.size):
        t = ut[q]
        occ = False
        if has_view:
            occ = _hidden_one(x_pred[t, 0], x_pred[t, 1], 0.5 * ext_t[t], margin, ranges, ox,
                              oy, angle0, inc, range_max, full)
        occ = occ or merged[t]
        x_last[t, 0], x_last[t, 1] = x[t, 0], x[t, 1]
        hit_streak[t] = 0
        hit_hist[t] = (hit_hist[t] << np.int64(1)) & mask
        if occ and confirmed[t] and occluded_scans[t] < max_occluded:
            occluded_scans[t] += 1
        else:
            misses[t] += 1
