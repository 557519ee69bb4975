"""The numpy versions of the track-side stages that compiled kernels replaced
(``services/tracking/track_kernel.py``): the kernels must give their bits
(``test_track_kernels.py``)."""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from services.tracking.arrays import stack
from services.tracking.association import BIG, AssignResult
from services.tracking.extent import gather_points
from services.tracking.segmentation import Detections
from services.tracking.core import validated_obstacle_messages
from shared.trusted import trusted
from services.tracking.filters import inv2
from services.tracking.params import TrackParams
from shared.messages import TrackedObstacle


def associate(x_pred: np.ndarray, P_pred: np.ndarray, ext_track: np.ndarray,
              C_track: np.ndarray, z: np.ndarray, R: np.ndarray, ext_det: np.ndarray,
              gate_chi2: float, gate_distance: float, size_ratio: float = math.inf,
              x_last: np.ndarray | None = None, reach: np.ndarray | None = None,
              size_abs: float = 0.0, allowed: np.ndarray | None = None,
              modes: tuple[np.ndarray, np.ndarray, int] | None = None) -> AssignResult:
    """Gated optimal assignment of T predicted tracks to D detections.

    ``x_pred`` (T, 2) and ``P_pred`` (T, 2, 2): predicted positions and their covariance;
    ``C_track`` (T, 2, 2): extra covariance of the tracks' unseen extent; ``z`` (D, 2),
    ``R`` (D, 2, 2): detection centres and covariances; ``ext_track`` (T,), ``ext_det``
    (D,): largest dimension of each, length unit.

    Cost = d2 + ln det S with d2 = y^T S^-1 y, y = z - H x, S = H P H^T + R (+ extent).
    A pair is allowed when d2 <= gate_chi2, |y| <= gate_distance + (ext_t + ext_d) / 2,
    ext_d <= size_ratio * ext_t + size_abs and (given ``x_last`` (T, 2), where each
    track was last seen, and ``reach`` (T,)) |z - x_last| <= reach + (ext_t + ext_d) / 2,
    and ``allowed`` (T, D) where given (``on_walls``). Solved by
    scipy.optimize.linear_sum_assignment.
    """
    T, D = x_pred.shape[0], z.shape[0]
    if T == 0 or D == 0:
        return AssignResult([], list(range(T)), list(range(D)), np.zeros((T, D), bool))
    y = z[None, :, :] - x_pred[:, None, :]                      # y = z - H x     (T, D, 2)
    S = P_pred[:, None] + R[None, :] + C_track[:, None]           # S = H P H^T + R (T, D, 2, 2)
    Si, det = inv2(S)
    y0, y1 = y[..., 0], y[..., 1]
    d2 = Si[..., 0, 0] * y0 * y0 + 2.0 * Si[..., 0, 1] * y0 * y1 + Si[..., 1, 1] * y1 * y1
    slack = 0.5 * (ext_track[:, None] + ext_det[None, :])
    inside = d2 <= gate_chi2
    if modes is not None:
        # ... or in the gate of any of the first M modes' own predictions
        xm, Pm, M, start, start_det = modes
        for m in range(M):
            ym = z[None, :, :] - xm[:, None, m, :2]
            Sm = Pm[:, None, m, :2, :2] + R[None, :] + C_track[:, None]
            Smi, _ = inv2(Sm)
            inside |= np.einsum("tdi,tdij,tdj->td", ym, Smi, ym) <= gate_chi2
        alike = (ext_track[:, None] <= size_ratio * ext_det[None, :] + size_abs) & start[:, None] & start_det[None, :]
        inside &= (d2 <= gate_chi2) | alike
    ok = inside & (y0 * y0 + y1 * y1 <= (gate_distance + slack) ** 2)
    # a detection much larger than the track is another object merged into its cluster
    ok &= ext_det[None, :] <= size_ratio * ext_track[:, None] + size_abs
    if reach is not None and x_last is not None:
        # nothing moves faster than max_obstacle_speed: the centre cannot have gone
        # farther from where it was last seen than reach (+ the extents' slack)
        j = z[None, :, :] - x_last[:, None, :]
        ok &= j[..., 0] ** 2 + j[..., 1] ** 2 <= (reach[:, None] + slack) ** 2
    if allowed is not None:
        ok &= allowed
    if not ok.any():
        return AssignResult([], list(range(T)), list(range(D)), ok)
    cost = d2 + np.log(det)
    # shift so that every allowed cost is positive (ln det may be negative)
    cost = np.where(ok, cost - cost[ok].min() + 1.0, BIG)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols]
    rows, cols = rows[keep], cols[keep]
    at = np.ones(T, bool)
    at[rows] = False
    ad = np.ones(D, bool)
    ad[cols] = False
    return AssignResult(list(zip(rows.tolist(), cols.tolist())), np.flatnonzero(at).tolist(),
                        np.flatnonzero(ad).tolist(), ok)


def diverged(tab: np.ndarray, max_pos_std: float) -> np.ndarray:
    """(T,) True for the rows of a track table whose filter diverged: a non-finite entry
    in x, P, x_m, P_m, mu, radius, size or theta, or a position variance (a diagonal entry
    of P[:2, :2] or of any model's P_m[:2, :2]) above ``max_pos_std``^2 (length unit^2)."""
    T = tab.size
    if T == 0:
        return np.zeros(0, bool)
    finite = np.ones(T, bool)
    for name in ("x", "P", "xm", "Pm", "mu", "radius", "size", "theta"):
        finite &= np.isfinite(tab[name].reshape(T, -1)).all(axis=1)
    var = np.concatenate([tab["P"][:, None, :2, :2], tab["Pm"][:, :, :2, :2]], axis=1)
    var = np.diagonal(var, axis1=2, axis2=3).reshape(T, -1)     # (T, 2 (M + 2))
    with np.errstate(invalid="ignore"):
        big = (var > max_pos_std * max_pos_std).any(axis=1)
    return ~finite | big


def classify(tab: np.ndarray, p: TrackParams) -> None:
    """Static / moving with hysteresis. ``lr``: the log-likelihood ratio of the motion
    models against the static filter, summed over the track's detections and capped
    (``lr_max``), above ``lr_moving`` (and the speed above min_moving_speed) is moving
    evidence, below ``lr_static`` (or a speed below half of it) static evidence.
    ``chi2``: chi-square test of v = 0, d2 = v^T P_v^-1 v (2 dof), moving evidence
    above moving_chi2 (and the speed), static evidence below static_chi2. Either way
    ``moving_scans`` / ``static_scans`` consecutive scans of evidence switch."""
    if tab.size == 0:
        return
    v = tab["x"][:, 2:]
    Pv = tab["P"][:, 2:, 2:]
    det = Pv[:, 0, 0] * Pv[:, 1, 1] - Pv[:, 0, 1] * Pv[:, 1, 0]
    # d2 = v^T P_v^-1 v
    num = Pv[:, 1, 1] * v[:, 0] ** 2 - 2.0 * Pv[:, 0, 1] * v[:, 0] * v[:, 1] \
        + Pv[:, 0, 0] * v[:, 1] ** 2
    d2 = np.where(det > 0.0, num / np.where(det > 0.0, det, 1.0), 0.0)
    tab["d2"] = d2
    speed = np.hypot(v[:, 0], v[:, 1])
    if p.motion_test == "lr":
        llr = tab["llr"]
        moving_ev = (llr > p.lr_moving) & (speed > p.min_moving_speed)
        static_ev = (llr < p.lr_static) | (speed < 0.5 * p.min_moving_speed)
    else:
        # the velocity of the first two detections is their difference: evidence from
        # the third one on (as the lr test)
        moving_ev = (d2 > p.moving_chi2) & (speed > p.min_moving_speed) \
            & (tab["hits"] > p.lr_skip)
        static_ev = (d2 < p.static_chi2) | (speed < 0.5 * p.min_moving_speed)
    if p.fs_window > 0:
        # a static surface is never hit where an earlier beam went through: moving needs
        # that evidence lately (freespace.py)
        moving_ev &= tab["fs_age"] < p.fs_window
        if p.fs_moving:
            # and this scan's evidence is moving evidence where the likelihood ratio
            # leans to motion (above fs_llr, short of lr_moving)
            moving_ev |= (tab["fs_age"] == 0) & (speed > p.min_moving_speed) \
                & (tab["hits"] >= p.lr_skip) & (tab["llr"] >= p.fs_llr)
    mv = tab["moving"]
    mvc = np.where(moving_ev, tab["mv_count"] + 1, 0)
    stc = np.where(static_ev, tab["st_count"] + 1, 0)
    to_moving = ~mv & (mvc >= p.moving_scans)
    to_static = mv & (stc >= p.static_scans)
    # counters run in the state they can leave; reset on a switch
    tab["mv_count"] = np.where(mv | to_moving, 0, mvc)
    tab["st_count"] = np.where(~mv | to_static, 0, stc)
    tab["moving"] = (mv | to_moving) & ~to_static


def approach(tab: np.ndarray, robot_pos: np.ndarray, robot_vel: np.ndarray,
             deadband: float) -> None:
    """Sign of the relative radial velocity: rate = (p - p_r) . (v - v_r) / |p - p_r|."""
    if tab.size == 0:
        return
    x = tab["x"]
    d = x[:, :2] - robot_pos
    n = np.hypot(d[:, 0], d[:, 1])
    ok = n > 1e-12
    rate = ((d * (x[:, 2:] - robot_vel)).sum(axis=1)) / np.where(ok, n, 1.0)
    tab["radial_rate"] = np.where(ok, rate, tab["radial_rate"])
    db = deadband
    ap = tab["approaching"]
    tab["approaching"] = np.where(ok & (rate < -db), True, np.where(ok & (rate > db), False, ap))


def extent_cov(is_circle: np.ndarray, size: np.ndarray, theta: np.ndarray,
               k: float) -> np.ndarray:
    """(T, 2, 2) covariance of the unseen part of each track: (k size)^2 along a box's
    axes, (k radius)^2 for circles. Widens the association gate: the centre of a partly
    seen object is uncertain by a fraction of its extent."""
    var = (k * size) ** 2  # (T, 2); circles: (k radius)^2 = (k size / 2)^2
    var = np.where(is_circle[:, None], 0.25 * var, var)
    c, s = np.cos(theta), np.sin(theta)
    C = np.empty((size.shape[0], 2, 2))
    C[:, 0, 0] = var[:, 0] * c * c + var[:, 1] * s * s
    C[:, 0, 1] = C[:, 1, 0] = (var[:, 0] - var[:, 1]) * c * s
    C[:, 1, 1] = var[:, 0] * s * s + var[:, 1] * c * c
    return C


def obstacle_messages(rows: np.ndarray, rings: bool = False) -> list[TrackedObstacle]:
    """TrackedObstacle messages of track-table rows (motion from the ring rule when
    ``rings``). Built trusted (``trusted``) when every number is finite and every
    extent, id, age and hit count non-negative, as the schema asks; else validated
    (``validated_obstacle_messages``: the schema's error is raised, as before)."""
    if rows.size == 0:
        return []
    moving = rows["ring_moving"] if rings else rows["moving"]
    circle = rows["score"] > 0
    x, P, size = rows["x"], rows["P"], rows["size"]
    # one row of numbers per track: x y vx vy pos_cov(4) vel_cov(4) radius length width theta
    num = np.empty((rows.size, 16))
    num[:, 0:2] = x[:, :2]
    # a static track has no velocity (its filter's small residual is not published)
    num[:, 2:4] = np.where(moving[:, None], x[:, 2:4], 0.0)
    num[:, 4:8] = P[:, :2, :2].reshape(-1, 4)
    num[:, 8:12] = P[:, 2:, 2:].reshape(-1, 4)
    num[:, 12] = rows["radius"]
    num[:, 13] = np.where(circle, 0.0, size[:, 0])
    num[:, 14] = np.where(circle, 0.0, size[:, 1])
    num[:, 15] = np.where(circle, 0.0, rows["theta"])
    ints = stack([rows["id"], rows["age"], rows["hits"]], 1)
    ok = bool(np.isfinite(num).all() and (num[:, 12:15] >= 0.0).all() and (ints >= 0).all())
    if not ok:
        return validated_obstacle_messages(rows, rings)
    appr = (rows["ring_approaching"] if rings else rows["approaching"]).tolist()
    conf = rows["confirmed"].tolist()
    mot = ["moving" if m else "static" for m in moving.tolist()]
    shp = ["circle" if c else "box" for c in circle.tolist()]
    return [trusted(TrackedObstacle, {
        "id": tid, "x": v[0], "y": v[1], "vx": v[2], "vy": v[3], "pos_cov": v[4:8],
        "vel_cov": v[8:12], "shape": sh, "radius": v[12], "length": v[13], "width": v[14],
        "theta": v[15], "motion": mo, "approaching": ap, "age": age, "hits": hits,
        "confirmed": co})
        for v, (tid, age, hits), sh, mo, ap, co in zip(num.tolist(), ints.tolist(), shp, mot,
                                                        appr, conf)]


def covers(dets: Detections, js: np.ndarray, centres: np.ndarray, reach: np.ndarray
           ) -> np.ndarray:
    """(J, C) whether detection js[j] covers the track at ``centres`` (C, 2): one of its
    returns lies within ``reach`` (C,) of the centre (length unit), i.e. within the track's
    outline (its circumradius plus a margin); a detection without returns: its own
    circumscribed disc overlaps that, |z - c| <= radius_d + reach."""
    out = np.zeros((js.size, centres.shape[0]), bool)
    if js.size == 0 or centres.shape[0] == 0:
        return out
    has = (dets.clusters.counts[js] > 0) if dets.xy.shape[0] else np.zeros(js.size, bool)
    if has.any():
        pts, _, st, _ = gather_points(dets, js[has])
        d = np.hypot(pts[:, None, 0] - centres[None, :, 0], pts[:, None, 1] - centres[None, :, 1])
        out[has] = np.minimum.reduceat(d, st, axis=0) <= reach[None, :]   # min_i |p_i - c|
    if (~has).any():
        z = dets.centre[js[~has]]
        d = np.hypot(z[:, None, 0] - centres[None, :, 0], z[:, None, 1] - centres[None, :, 1])
        out[~has] = d <= dets.radius[js[~has]][:, None] + reach[None, :]
    return out


def find_merges(tab: np.ndarray, gated: np.ndarray, rows: np.ndarray, js: np.ndarray,
                dets: Detections, ext_t: np.ndarray, ext_d: np.ndarray, x_pred: np.ndarray,
                merge_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Obstacles merged into one cluster (passing through each other): a detection much
    larger than its track (``merge_ratio``) that another confirmed track, left without a
    detection, also gates or whose outline its returns cover. Returns (mg (S,) the pairs
    whose detection is such a merge, members (T,) every track in one of them, owner (T,)
    the detection of each member's cluster, -1 for the others)."""
    T = tab.size
    free = np.ones(T, bool)
    free[rows] = False
    cand = free & tab["confirmed"]
    other = gated[:, js] & cand[:, None]
    big = (ext_d[js] > merge_ratio * ext_t[rows]) & tab["confirmed"][rows]
    if big.any() and cand.any():
        # a free track whose outline the detection's returns cover is in the cluster too,
        # even when the merged centre is outside its gate (three obstacles in one cluster,
        # or one much larger than the other)
        ci, bi = np.flatnonzero(cand), np.flatnonzero(big)
        sd = np.sqrt(np.maximum(tab["P"][ci, 0, 0] + tab["P"][ci, 1, 1], 0.0))
        cov = covers(dets, js[bi], x_pred[ci], tab["radius"][ci] + 3.0 * sd)
        other[np.ix_(ci, bi)] |= cov.T
    # a cluster holds each of its members: a track larger than the detection is not one
    # of them (a stale giant track would freeze a well-seen one)
    other &= ext_t[:, None] < ext_d[js][None, :]
    mg = big & other.any(axis=0)
    held = other[:, mg]
    # the cluster each member is in (the first, when several claim it), -1: none
    owner = np.where(held.any(axis=1), js[mg][np.argmax(held, axis=1)] if held.size else -1, -1)
    return mg, held.any(axis=1), owner


def apply_rings(tab: np.ndarray, verdicts: list[str], approaching: np.ndarray,
                static_scans: int, moving_scans: int) -> None:
    """The numpy ``TrackingCore._apply_rings`` (before ``track_kernel.ring_rows``)."""
    from services.tracking.tracks import RING_CODES
    j = tab["last_detection"]
    if tab.size == 0 or not len(verdicts):
        return
    codes = np.array([RING_CODES[v] for v in verdicts], np.int8)
    seen = j >= 0
    v = np.where(seen, codes[np.where(seen, j, 0)], 0)
    known = v != RING_CODES["unknown"]
    if not known.any():
        return
    tab["ring_verdict"] = np.where(known, v, tab["ring_verdict"])
    appr = np.asarray(approaching, bool)[np.where(seen, j, 0)]
    tab["ring_approaching"] = np.where(known, appr, tab["ring_approaching"])
    static = known & (v == RING_CODES["static"])
    other = known & ~static
    st = np.where(static, tab["ring_st"] + 1, np.where(other, 0, tab["ring_st"]))
    mv = np.where(other, tab["ring_mv"] + 1, np.where(static, 0, tab["ring_mv"]))
    moving = tab["ring_moving"]
    moving = np.where(static & moving & (st >= static_scans), False, moving)
    moving = np.where(other & ~moving & (mv >= moving_scans), True, moving)
    tab["ring_st"], tab["ring_mv"], tab["ring_moving"] = st, mv, moving


def on_walls(tab: np.ndarray, z: np.ndarray, R: np.ndarray, large_extent: float,
             k: float = 3.0) -> np.ndarray:
    """``association.on_walls`` before ``track_kernel.wall_rows`` (numpy)."""
    T, D = tab.size, z.shape[0]
    out = np.ones((T, D), bool)
    size = tab["size"]
    wall = ((tab["score"] <= 0) & (size[:, 0] > large_extent)
            & (size[:, 1] <= 0.3 * size[:, 0]))
    if not wall.any() or D == 0:
        return out
    w = np.flatnonzero(wall)
    n = np.stack([-np.sin(tab["theta"][w]), np.cos(tab["theta"][w])], axis=1)  # (W, 2) normal
    off = np.abs(np.einsum("wdk,wk->wd", z[None, :, :] - tab["x"][w, None, :2], n))
    var = np.einsum("wk,dkl,wl->wd", n, R, n)                 # n^T R n
    out[w] = off <= 0.5 * size[w, 1][:, None] + k * np.sqrt(np.maximum(var, 0.0))
    return out
