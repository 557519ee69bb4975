"""Multi-target tracking of the fitted detections: gated optimal assignment and, per track,
a filterpy KalmanFilter holding the state, with the arithmetic batched over all tracks
(numpy). Pure: time comes in as arguments.

State x = (x, y, vx, vy) in the world frame (length unit, length unit/s); measurement
z = (x, y), the centre of a detection. Per scan, with dt the time since the last scan,
each model m of the bank:

    x_m = F_m x_m            (predict)          F = [[I, dt I], [0, I]] (static: [[I, 0], [0, 0]])
    P_m = F_m P_m F_m^T + Q_m                   Q = sigma_a^2 G G^T, G = [dt^2/2 I, dt I]
    y = z - H x_m            (update)           H = [I 0]
    S = H P_m H^T + R
    K = P_m H^T S^-1
    x_m = x_m + K y
    P_m = (I - K H) P_m

``motion_model``: ``cv``, one constant-velocity model (``accel_std``, the first design);
``imm`` (default), an interacting multiple model bank (Blom & Bar-Shalom 1988) of a
constant-velocity model (``accel_std``) and a manoeuvre model (the same with
``maneuver_accel_std``: bounces, patrol reversals, turns), mixed each scan with the Markov
transition probabilities ``p_switch``; the model probabilities follow the likelihood of
each model's innovation, mu_m ∝ c_m N(y_m; 0, S_m), and the published state is the
mixture x = sum mu_m x_m, P = sum mu_m (P_m + (x_m - x)(x_m - x)^T).

Static or moving (``motion_test``): ``lr`` (default for cm), a sequential likelihood-ratio
test of the motion models against a *static filter* (one more filter per track: velocity
0, the position drifting by ``static_pos_std``, not mixed into the others): per update
llr += ln p(z | motion models) - ln p(z | static), capped at +-``lr_max``, with hysteresis;
``chi2``, the test of v = 0 with the velocity covariance (the first design).

A missed detection is a predict without update. Tracks are born tentative, confirmed after
``confirm_hits`` consecutive hits and deleted after ``delete_misses`` consecutive misses
(``tentative_delete_misses`` for tentative ones). A detection much larger than its track
that another confirmed track (left without a detection) also gates, or whose returns cover
such a track's outline (``covers``), is obstacles merged into one cluster
(``merge_ratio``): none is updated with its centre, all coast. A track whose numbers are
not finite or whose position std exceeds ``max_pos_std`` is deleted before it is published
(``diverged``, counted in ``stats["diverged"]``).

Extent is tracked beside the filter (not in the state): circles keep a smoothed radius,
boxes their two side lengths along their own axes. When a detection shows less of a box
than the track has seen (a face hidden, a wall cut by the field of view), the measured
centre is "completed": along each box axis it is the point nearest the prediction that is
consistent with the detection and the track's size, and R grows with the slack
(partial_k * slack)^2, so that the shift of the visible part's centre is not read as
velocity. Large static boxes (walls) grow their extent as more of them is seen. All of it
is computed for every associated pair at once (``measure``): no Python loop per track.

Every per-track number lives in one numpy structured array (``MultiTracker.tab``, a row
per track); ``Track`` objects are views of a row, and each holds a filterpy
``KalmanFilter`` whose ``x`` (4, 1) and ``P`` (4, 4) are views of the row's mixed state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from .segmentation import Detections, ScanView

H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
BIG = 1e9
LOG_2PI = math.log(2.0 * math.pi)
HALF_PI = 0.5 * math.pi
# ring verdicts as small integers in the track table
RING_CODES = {"unknown": 0, "static": 1, "approaching": 2, "receding": 3}
RING_NAMES = {v: k for k, v in RING_CODES.items()}


@dataclass(frozen=True)
class TrackParams:
    """Tracker parameters (length unit = the scan's; s; see docs/tracking.md)."""

    accel_std: float               # process noise: white acceleration std, length unit/s^2
    init_speed_std: float          # initial velocity std of a new track, length unit/s
    gate_chi2: float               # Mahalanobis gate on the innovation (2 dof)
    gate_distance: float           # and Euclidean gate beyond the extents, length unit
    confirm_hits: int              # consecutive hits to confirm
    delete_misses: int             # consecutive misses to delete a confirmed track
    tentative_delete_misses: int   # ... a tentative one
    partial_k: float               # R inflation per unit of unseen extent (std/slack)
    large_extent: float            # boxes longer than this are large (walls), length unit
    extent_decay: float            # per scan, how fast a moving box's remembered size
    radius_alpha: float            # EMA weight of a new circle radius
    shape_votes: int               # |score| cap of the circle/box vote
    moving_chi2: float             # cv: v = 0 rejected (moving evidence) above this
    static_chi2: float             # cv: v = 0 accepted (static evidence) below this
    min_moving_speed: float        # moving evidence also needs this speed, length unit/s
    moving_scans: int              # consecutive moving evidence to switch to moving
    static_scans: int              # consecutive static evidence to switch back
    approach_deadband: float       # |radial rate| below this keeps the last verdict, length unit/s
    absorb_margin: float           # a spare detection within this of a large track is part of it
    thin_frac: float = 0.5         # a box axis seen below this fraction of its size: near face only
    face_frac: float = 0.7         # ... when the other axis is seen over this fraction (a whole face)
    depth_k: float = 0.1           # R std per unit of depth completed behind a near face
    theta_alpha: float = 0.3       # EMA weight of a new box orientation
    extent_alpha: float = 0.2      # EMA weight of a box side that grew without being revealed
    large_angle_rad: float = 0.17  # a view of a wall within this angle of it can extend it
    size_ratio_gate: float = 2.0   # detections larger than this times the track (+ size_gate_abs)
    size_gate_abs: float = 0.0     #   are another object merged in, length unit
    rigid_min_extent: float = 0.0  # boxes smaller than this are not rigid: no extent memory
    max_obstacle_speed: float = math.inf  # no obstacle moves faster, length unit/s
    occluded_max_scans: int = 30   # a hidden confirmed track coasts this long before misses count
    motion_model: str = "imm"      # "imm" (CV / manoeuvre bank) or "cv" (one CV filter)
    maneuver_accel_std: float = 4.0    # imm: the manoeuvre model's acceleration std, length unit/s^2
    p_switch: tuple = (0.05, 0.2)  # imm: per scan, CV -> manoeuvre, manoeuvre -> CV
    mu0: tuple = (0.9, 0.1)        # imm: model probabilities of a new track (CV, manoeuvre)
    static_pos_std: float = 0.05   # lr: static filter's position drift, length unit/sqrt(s)
    motion_test: str = "lr"        # static/moving: "lr" (likelihood ratio of the motion
    #                                models against a static filter), "chi2" (v = 0 test)
    lr_moving: float = 1.0         # lr: moving evidence above this log-likelihood ratio
    lr_static: float = -2.0        # lr: static evidence below it
    lr_max: float = 8.0            # lr: |ratio| capped (how fast it can change its mind)
    lr_skip: int = 2               # lr: detections before the ratio sums (velocity unknown)
    merge_ratio: float = 0.0       # a detection this much larger than its track, also gated
    #                                by a track left free, is a merge: both coast (0: off)
    max_pos_std: float = math.inf  # a track whose position std (sqrt of the largest
    #                                diagonal entry of P[:2, :2] or of a model's P_m) exceeds
    #                                this is deleted as diverged, length unit; so is one with
    #                                a non-finite state, covariance or extent, whatever this is

    @property
    def models(self) -> int:
        return 2 if self.motion_model == "imm" else 1


# ---------------------------------------------------------------------------- matrices
def inv_2x2(S: np.ndarray) -> np.ndarray:
    """Inverse of a 2x2 matrix: [[d, -b], [-c, a]] / (a d - b c)."""
    a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
    det = a * d - b * c
    return np.array([[d, -b], [-c, a]]) / det


def make_F(dt: float) -> np.ndarray:
    """Constant-velocity transition for a step of dt s."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt  # x' = x + vx dt, y' = y + vy dt
    return F


def make_Q(dt: float, accel_std: float) -> np.ndarray:
    """Discrete white-noise acceleration: Q = sigma_a^2 G G^T, G = [dt^2/2, dt] per axis."""
    q = accel_std * accel_std
    a, b, c = 0.25 * dt ** 4, 0.5 * dt ** 3, dt * dt  # G G^T entries: dt^4/4, dt^3/2, dt^2
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = a * q
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = b * q
    Q[2, 2] = Q[3, 3] = c * q
    return Q


def model_matrices(dt: float, p: TrackParams) -> tuple[np.ndarray, np.ndarray]:
    """F (M + 1, 4, 4) and Q (M + 1, 4, 4) of the motion models for a step of dt s; the
    last one is the static filter of the lr test (not mixed into the others)."""
    Fs = np.diag([1.0, 1.0, 0.0, 0.0])
    Qs = np.zeros((4, 4))
    # static: p' = p + w, w ~ N(0, s^2 dt I) (the centre of a partly seen object drifts)
    Qs[0, 0] = Qs[1, 1] = p.static_pos_std ** 2 * dt
    Qs[2, 2] = Qs[3, 3] = 1e-12
    F = make_F(dt)
    if p.models == 1:
        return np.stack([F, Fs]), np.stack([make_Q(dt, p.accel_std), Qs])
    return (np.stack([F, F, Fs]),
            np.stack([make_Q(dt, p.accel_std), make_Q(dt, p.maneuver_accel_std), Qs]))


def transition_matrix(p: TrackParams) -> np.ndarray:
    """Markov model transitions Pi[i, j] = P(model j now | model i before), per scan."""
    if p.models == 1:
        return np.ones((1, 1))
    c_m, m_c = p.p_switch
    return np.array([[1.0 - c_m, c_m], [m_c, 1.0 - m_c]])


def wrap_pi(a):
    """Angle into [-pi, pi), rad (scalars or arrays)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _inv2(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and determinant of stacked 2x2 matrices (..., 2, 2)."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    det = np.where(det > 1e-300, det, 1e-300)
    inv = np.empty_like(S)
    inv[..., 0, 0] = d / det
    inv[..., 0, 1] = -b / det
    inv[..., 1, 0] = -c / det
    inv[..., 1, 1] = a / det
    return inv, det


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


# ---------------------------------------------------------------------------- association
@dataclass
class AssignResult:
    pairs: list[tuple[int, int]]       # (track index, detection index)
    unassigned_tracks: list[int]
    unassigned_dets: list[int]
    gated: np.ndarray | None = None    # (T, D) pairs allowed by the gates


def associate(x_pred: np.ndarray, P_pred: np.ndarray, ext_track: np.ndarray,
              C_track: np.ndarray, z: np.ndarray, R: np.ndarray, ext_det: np.ndarray,
              gate_chi2: float, gate_distance: float, size_ratio: float = math.inf,
              x_last: np.ndarray | None = None, reach: np.ndarray | None = None,
              size_abs: float = 0.0
              ) -> AssignResult:
    """Gated optimal assignment of T predicted tracks to D detections.

    ``x_pred`` (T, 2) and ``P_pred`` (T, 2, 2): predicted positions and their covariance;
    ``C_track`` (T, 2, 2): extra covariance of the tracks' unseen extent; ``z`` (D, 2),
    ``R`` (D, 2, 2): detection centres and covariances; ``ext_track`` (T,), ``ext_det``
    (D,): largest dimension of each, length unit.

    Cost = d2 + ln det S with d2 = y^T S^-1 y, y = z - H x, S = H P H^T + R (+ extent).
    A pair is allowed when d2 <= gate_chi2, |y| <= gate_distance + (ext_t + ext_d) / 2,
    ext_d <= size_ratio * ext_t + size_abs and (given ``x_last`` (T, 2), where each
    track was last seen, and ``reach`` (T,)) |z - x_last| <= reach + (ext_t + ext_d) / 2.
    Solved by scipy.optimize.linear_sum_assignment.
    """
    T, D = x_pred.shape[0], z.shape[0]
    if T == 0 or D == 0:
        return AssignResult([], list(range(T)), list(range(D)), np.zeros((T, D), bool))
    y = z[None, :, :] - x_pred[:, None, :]                      # y = z - H x     (T, D, 2)
    S = P_pred[:, None] + R[None, :] + C_track[:, None]           # S = H P H^T + R (T, D, 2, 2)
    Si, det = _inv2(S)
    y0, y1 = y[..., 0], y[..., 1]
    d2 = Si[..., 0, 0] * y0 * y0 + 2.0 * Si[..., 0, 1] * y0 * y1 + Si[..., 1, 1] * y1 * y1
    slack = 0.5 * (ext_track[:, None] + ext_det[None, :])
    ok = (d2 <= gate_chi2) & (y0 * y0 + y1 * y1 <= (gate_distance + slack) ** 2)
    # a detection much larger than the track is another object merged into its cluster
    ok &= ext_det[None, :] <= size_ratio * ext_track[:, None] + size_abs
    if reach is not None and x_last is not None:
        # nothing moves faster than max_obstacle_speed: the centre cannot have gone
        # farther from where it was last seen than reach (+ the extents' slack)
        j = z[None, :, :] - x_last[:, None, :]
        ok &= j[..., 0] ** 2 + j[..., 1] ** 2 <= (reach[:, None] + slack) ** 2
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


# ---------------------------------------------------------------------------- geometry
def centre_known_radius(pts: np.ndarray, radius: float, c0: np.ndarray, origin: np.ndarray,
                        iterations: int = 4) -> np.ndarray:
    """Centre c of a circle of known ``radius`` through the returns ``pts`` (N, 2):
    Gauss-Newton on e_i = |p_i - c| - r from ``c0`` (pushed behind the returns as seen from
    ``origin`` if it is in front of them). One cluster (see ``centres_known_radius``)."""
    n = pts.shape[0]
    return centres_known_radius(pts, np.zeros(n, np.intp), np.array([0]), np.array([n]),
                                np.array([float(radius)]), np.asarray(c0, float)[None],
                                np.asarray(origin, float), iterations)[0]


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
        c = c + np.stack([-(dd * g0 - b * g1) / det, -(a * g1 - b * g0) / det], axis=1)
    return c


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
    k = np.round(delta / HALF_PI)
    delta = delta - k * HALF_PI
    odd = (k.astype(np.int64) % 2) != 0
    return delta, np.where(odd, width_d, length_d), np.where(odd, length_d, width_d)


def gather_points(dets: Detections, js: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The returns of detections ``js`` (S,), concatenated: points (N, 2), the index
    into ``js`` of each (N,), and each one's start and count (S,). Every js must have
    at least one return."""
    cnt = dets.clusters.counts[js]
    st = dets.clusters.starts[js]
    sub = np.cumsum(cnt) - cnt
    lab = np.repeat(np.arange(js.size), cnt)
    idx = np.arange(int(cnt.sum())) - np.repeat(sub, cnt) + np.repeat(st, cnt)
    return dets.xy[idx], lab, sub, cnt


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


# ---------------------------------------------------------------------------- tracks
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


def track_dtype(models: int) -> np.dtype:
    """One row of the track table (``models``: motion models of the bank)."""
    M = models
    return np.dtype([
        ("id", np.int64),
        # per model of the bank, and last the static filter of the lr test
        ("xm", float, (M + 1, 4)), ("Pm", float, (M + 1, 4, 4)), ("mu", float, (M,)),
        ("x", float, (4,)), ("P", float, (4, 4)),      # the mixture: the published state
        ("score", float),        # circle (+) / box (-) vote
        ("radius", float),       # circle radius, or box circumradius, length unit
        ("size", float, (2,)),   # box sides along (theta, theta + pi/2), length unit
        ("theta", float),        # box orientation, rad
        ("x_last", float, (2,)),  # position after the last update / miss
        ("x_seen", float, (2,)),  # position after the last update
        ("t_seen", float),       # stamp of the last update, s
        ("born", float),         # stamp of the birth, s
        ("age", np.int64), ("hits", np.int64), ("hit_streak", np.int64),
        ("misses", np.int64), ("occluded_scans", np.int64),
        ("confirmed", bool), ("moving", bool), ("mv_count", np.int64), ("st_count", np.int64),
        ("d2", float),           # chi-square statistic of v = 0
        ("approaching", bool), ("radial_rate", float),
        ("ring_moving", bool), ("ring_mv", np.int64), ("ring_st", np.int64),
        ("ring_approaching", bool), ("ring_verdict", np.int8),
        ("last_detection", np.int64),  # index of this scan's detection, -1 if missed
        ("merged", bool),        # this scan: its detection held another track too
        ("llr", float),          # ln p(z | moving) - ln p(z | static), summed, capped
    ])


class Track:
    """A view of one row of the track table, with the track's filterpy KalmanFilter
    (``kf.x`` (4, 1) and ``kf.P`` (4, 4) are views of the row's mixed state)."""

    __slots__ = ("_mt", "row", "id", "kf")

    def __init__(self, mt: "MultiTracker", row: int):
        self._mt = mt
        self.row = row
        self.id = int(mt.tab["id"][row])
        self.kf = KalmanFilter(dim_x=4, dim_z=2)
        self.kf.H = H.copy()
        self.kf.inv = inv_2x2  # S^-1 of the 2x2 innovation covariance in closed form
        self.bind()

    def bind(self) -> None:
        """Point kf.x and kf.P at the row (after the table was rebuilt)."""
        tab = self._mt.tab
        self.kf.x = tab["x"][self.row][:, None]
        self.kf.P = tab["P"][self.row]

    def _get(self, name: str):
        return self._mt.tab[name][self.row]

    # -- views -------------------------------------------------------------------
    @property
    def pos(self) -> np.ndarray:
        return self._get("x")[:2]

    @property
    def vel(self) -> np.ndarray:
        return self._get("x")[2:]

    @property
    def pos_cov(self) -> np.ndarray:
        return self._get("P")[:2, :2]

    @property
    def vel_cov(self) -> np.ndarray:
        return self._get("P")[2:, 2:]

    @property
    def is_circle(self) -> bool:
        return bool(self._get("score") > 0)

    radius = property(lambda self: float(self._get("radius")))
    size = property(lambda self: self._get("size"))
    theta = property(lambda self: float(self._get("theta")))
    age = property(lambda self: int(self._get("age")))
    hits = property(lambda self: int(self._get("hits")))
    misses = property(lambda self: int(self._get("misses")))
    hit_streak = property(lambda self: int(self._get("hit_streak")))
    confirmed = property(lambda self: bool(self._get("confirmed")))
    moving = property(lambda self: bool(self._get("moving")))
    approaching = property(lambda self: bool(self._get("approaching")))
    radial_rate = property(lambda self: float(self._get("radial_rate")))
    d2 = property(lambda self: float(self._get("d2")))
    llr = property(lambda self: float(self._get("llr")))
    occluded_scans = property(lambda self: int(self._get("occluded_scans")))
    last_detection = property(lambda self: int(self._get("last_detection")))
    ring_moving = property(lambda self: bool(self._get("ring_moving")))
    ring_approaching = property(lambda self: bool(self._get("ring_approaching")))
    ring_verdict = property(lambda self: RING_NAMES[int(self._get("ring_verdict"))])
    model_probabilities = property(lambda self: self._get("mu").copy())

    @property
    def extent(self) -> float:
        """Largest dimension, length unit."""
        return 2.0 * self.radius if self.is_circle else float(self.size[0])

    def is_large(self, p: TrackParams) -> bool:
        return (not self.is_circle) and float(self.size.max()) > p.large_extent

    def predict_position(self, horizon_s: float) -> np.ndarray:
        """Position expected after ``horizon_s`` s under constant velocity, length unit."""
        # p(t + h) = p(t) + v h
        return self.pos + self.vel * float(horizon_s)

    def predict_covariance(self, horizon_s: float) -> np.ndarray:
        """Position covariance after ``horizon_s`` s without process noise, length unit^2."""
        F = make_F(float(horizon_s))
        return (F @ self.kf.P @ F.T)[:2, :2]  # P_h = F P F^T (position block)

    def __repr__(self) -> str:
        x = self.pos
        return (f"Track(id={self.id}, x={x[0]:.3g}, y={x[1]:.3g}, "
                f"{'moving' if self.moving else 'static'}, age={self.age})")


class MultiTracker:
    """All tracks of one sensor. ``step(dets, stamp, dt, ...)`` runs one scan."""

    def __init__(self, params: TrackParams):
        self.p = params
        self.M = params.models
        self.dtype = track_dtype(self.M)
        self.Pi = transition_matrix(params)
        self.mu0 = (np.asarray(params.mu0, float) / np.sum(params.mu0)) if self.M > 1 \
            else np.ones(1)
        self.tab = np.zeros(0, self.dtype)
        self.tracks: list[Track] = []
        self.next_id = 0
        self.stats = {"born": 0, "deleted": 0, "confirmed": 0, "absorbed": 0, "merged": 0,
                      "diverged": 0}
        self._stamp = 0.0
        self._dt_cache: tuple[float, np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self.tab = np.zeros(0, self.dtype)
        self.tracks = []

    def _relayout(self, keep: np.ndarray | None = None, new: np.ndarray | None = None) -> None:
        """Drop the rows not in ``keep`` (bool mask), append the rows ``new``; rebind the
        Track views."""
        tracks = self.tracks
        if keep is not None:
            self.tab = self.tab[keep]
            tracks = [t for t, k in zip(tracks, keep) if k]
        if new is not None and new.size:
            self.tab = np.concatenate([self.tab, new])
        n_old = len(tracks)
        for i, t in enumerate(tracks):
            t.row = i
            t.bind()
        tracks.extend(Track(self, i) for i in range(n_old, self.tab.size))
        self.tracks = tracks

    # ------------------------------------------------------------------ filter
    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        c = self._dt_cache
        if c is None or c[0] != dt:
            F, Q = model_matrices(dt, self.p)
            c = self._dt_cache = (dt, F, Q)
        return c[1], c[2]

    def predict(self, dt: float) -> None:
        """Mix (imm) and predict every track's models by ``dt`` s; the mixture after."""
        tab = self.tab
        if dt <= 0.0 or tab.size == 0:
            return
        F, Q = self._matrices(dt)
        M = self.M
        xm, Pm = tab["xm"], tab["Pm"]
        if M > 1:
            mu = tab["mu"]
            c = mu @ self.Pi                                     # c_j = sum_i Pi_ij mu_i
            w = mu[:, :, None] * self.Pi[None] / c[:, None, :]   # w_ij = Pi_ij mu_i / c_j
            wt = w.transpose(0, 2, 1)
            x, P = xm[:, :M], Pm[:, :M]
            x0 = wt @ x                                          # x0_j = sum_i w_ij x_i
            # P0_j = sum_i w_ij (P_i + (x_i - x0_j)(x_i - x0_j)^T)
            #      = sum_i w_ij (P_i + x_i x_i^T) - x0_j x0_j^T
            E = (P + x[..., :, None] * x[..., None, :]).reshape(-1, M, 16)
            P0 = (wt @ E).reshape(-1, M, 4, 4) - x0[..., :, None] * x0[..., None, :]
            xm = np.concatenate([x0, xm[:, M:]], axis=1)
            Pm = np.concatenate([P0, Pm[:, M:]], axis=1)
            tab["mu"] = c
        tab["xm"] = (F @ xm[..., None])[..., 0]                 # x = F x
        tab["Pm"] = F @ Pm @ F.transpose(0, 2, 1) + Q            # P = F P F^T + Q
        self._mix()

    def _mix(self, rows: np.ndarray | None = None) -> None:
        """The published state: x = sum_m mu_m x_m,
        P = sum_m mu_m (P_m + (x_m - x)(x_m - x)^T) = sum_m mu_m (P_m + x_m x_m^T) - x x^T."""
        tab = self.tab
        if rows is None:
            rows = slice(None)
        M = self.M
        xm, Pm = tab["xm"][rows, :M], tab["Pm"][rows, :M]
        if M == 1:
            tab["x"][rows] = xm[:, 0]
            tab["P"][rows] = Pm[:, 0]
            return
        mu = tab["mu"][rows][:, None, :]                      # (T, 1, M)
        x = (mu @ xm)[:, 0]
        E = (Pm + xm[..., :, None] * xm[..., None, :]).reshape(-1, M, 16)
        tab["x"][rows] = x
        tab["P"][rows] = (mu @ E).reshape(-1, 4, 4) - x[:, :, None] * x[:, None, :]

    def _update(self, rows: np.ndarray, z: np.ndarray, R: np.ndarray,
                zs: np.ndarray | None = None) -> None:
        """Kalman update of every model of tracks ``rows`` (S,) with z (S, 2), R (S, 2, 2)
        (the static filter of the lr test with ``zs``); the model probabilities follow the
        innovation likelihoods; the lr test sums ln p(z | moving) - ln p(z | static)."""
        tab = self.tab
        M = self.M
        xm, Pm = tab["xm"][rows], tab["Pm"][rows]            # (S, M + 1, 4), (S, M + 1, 4, 4)
        zz = np.repeat(z[:, None, :], M + 1, axis=1)
        if zs is not None:
            zz[:, M] = zs
        y = zz - xm[..., :2]                                  # y = z - H x
        S = Pm[..., :2, :2] + R[:, None]                      # S = H P H^T + R
        Si, det = _inv2(S)
        PHt = Pm[..., :, :2]                                  # P H^T  (S, M + 1, 4, 2)
        K = PHt @ Si                                          # K = P H^T S^-1
        xm = xm + (K @ y[..., None])[..., 0]                  # x = x + K y
        Pm = Pm - K @ PHt.transpose(0, 1, 3, 2)               # P = (I - K H) P
        Pm = 0.5 * (Pm + Pm.transpose(0, 1, 3, 2))
        # velocity cap: nothing moves faster than max_obstacle_speed
        v = xm[..., 2:]
        sp = np.hypot(v[..., 0], v[..., 1])
        over = sp > self.p.max_obstacle_speed
        if over.any():
            xm[..., 2:] = np.where(over[..., None], v * (self.p.max_obstacle_speed
                                                          / np.maximum(sp, 1e-300))[..., None], v)
        tab["xm"][rows] = xm
        tab["Pm"][rows] = Pm
        y0, y1 = y[..., 0], y[..., 1]
        nis = Si[..., 0, 0] * y0 * y0 + 2.0 * Si[..., 0, 1] * y0 * y1 + Si[..., 1, 1] * y1 * y1
        ll = -0.5 * nis - 0.5 * np.log(det) - LOG_2PI        # ln N(y; 0, S)  (S, M + 1)
        if M > 1:
            c = tab["mu"][rows]                               # predicted model probabilities
            lb = ll[:, :M]
            mu = c * np.exp(lb - lb.max(axis=1, keepdims=True))
            mu /= mu.sum(axis=1, keepdims=True)               # mu_m ∝ c_m N(y; 0, S_m)
            tab["mu"][rows] = np.maximum(mu, 1e-9)
            # ln p(z | moving) = ln sum_m c_m N(y_m; 0, S_m)
            top = lb.max(axis=1)
            ll_mov = top + np.log((c * np.exp(lb - top[:, None])).sum(axis=1))
        else:
            ll_mov = ll[:, 0]
        lim = self.p.lr_max
        # the second detection of a track only initialises its velocity: no evidence yet
        inc = np.where(tab["hits"][rows] >= self.p.lr_skip, ll_mov - ll[:, M], 0.0)
        tab["llr"][rows] = np.clip(tab["llr"][rows] + inc, -lim, lim)
        self._mix(rows)

    def _reanchor(self, rows: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        """A new shape moves the reference point "centre": put the position there with
        covariance R, not correlated with the velocity (it is not a motion). The velocity
        is kept (the first design reset a static track's to 0: measured worse)."""
        tab = self.tab
        xm, Pm = tab["xm"][rows], tab["Pm"][rows]
        xm[..., :2] = z[:, None, :]
        Pm[..., :2, :2] = R[:, None]
        Pm[..., :2, 2:] = 0.0
        Pm[..., 2:, :2] = 0.0
        tab["xm"][rows] = xm
        tab["Pm"][rows] = Pm
        self._mix(rows)

    # ------------------------------------------------------------------ step
    def step(self, dets: Detections, stamp: float, dt: float, robot_pos: np.ndarray,
             robot_vel: np.ndarray, view: "ScanView | None" = None) -> AssignResult:
        """Predict by ``dt`` s, associate, update, manage tracks, classify. ``view`` (the
        scan's ranges): a missed track hidden behind something nearer is occluded, not
        missed (up to ``occluded_max_scans``)."""
        p = self.p
        self._stamp = stamp
        self.predict(dt)
        tab = self.tab
        T = tab.size
        is_c = tab["score"] > 0
        size = tab["size"]
        ext_t = np.where(is_c, 2.0 * tab["radius"], size[:, 0])
        x_pred = tab["x"][:, :2].copy()
        C_t = extent_cov(is_c, size, tab["theta"], p.partial_k)
        ext_d = np.maximum(dets.length, dets.width) if dets.k else np.zeros(0)
        # how far a track can have gone since it was last seen: v_max * time + noise
        reach = p.max_obstacle_speed * (stamp - tab["t_seen"]) + p.gate_distance
        res = associate(x_pred, tab["P"][:, :2, :2], ext_t, C_t, dets.centre, dets.R, ext_d,
                        p.gate_chi2, p.gate_distance, p.size_ratio_gate, tab["x_seen"], reach,
                        p.size_gate_abs)
        tab["last_detection"] = -1
        tab["merged"] = False
        tab["age"] += 1
        merged = np.zeros(0, np.intp)
        if res.pairs:
            pr = np.array(res.pairs, np.intp)
            rows, js = pr[:, 0], pr[:, 1]
            if p.merge_ratio > 0 and T > 1:
                # a detection much larger than its track that another confirmed track, left
                # without a detection, also gates (or covers, below): obstacles merged into
                # one cluster (passing through each other). Its centre is none's: all coast.
                free = np.ones(T, bool)
                free[rows] = False
                cand = free & tab["confirmed"]
                other = res.gated[:, js] & cand[:, None]
                big = (ext_d[js] > p.merge_ratio * ext_t[rows]) & tab["confirmed"][rows]
                if big.any() and cand.any():
                    # a free track whose outline the detection's returns cover is in the
                    # cluster too, even when the merged centre is outside its gate (three
                    # obstacles in one cluster, or one much larger than the other)
                    ci, bi = np.flatnonzero(cand), np.flatnonzero(big)
                    sd = np.sqrt(np.maximum(tab["P"][ci, 0, 0] + tab["P"][ci, 1, 1], 0.0))
                    cov = covers(dets, js[bi], x_pred[ci], tab["radius"][ci] + 3.0 * sd)
                    other[np.ix_(ci, bi)] |= cov.T
                # a cluster holds each of its members: a track larger than the detection
                # is not one of them (a stale giant track would freeze a well-seen one)
                other &= ext_t[:, None] < ext_d[js][None, :]
                mg = big & other.any(axis=0)
                if mg.any():
                    self.stats["merged"] += int(mg.sum())
                    tab["merged"][rows[mg]] = True
                    tab["merged"][np.flatnonzero(other[:, mg].any(axis=1))] = True
                    merged = rows[mg]
                    rows, js = rows[~mg], js[~mg]
            tab["last_detection"][rows] = js
            if rows.size:
                self._measure_and_update(rows, js, dets, x_pred[rows])
        ut = np.array(res.unassigned_tracks, np.intp)
        if merged.size:
            ut = np.concatenate([ut, merged])
        if ut.size:
            if view is not None:
                occ, _ = view.hidden(x_pred[ut], 0.5 * ext_t[ut], p.gate_distance)
            else:
                occ = np.zeros(ut.size, bool)
            occ |= tab["merged"][ut]
            tab["x_last"][ut] = tab["x"][ut, :2]      # missed: x, P stay the prediction
            tab["hit_streak"][ut] = 0
            coast = occ & tab["confirmed"][ut] & (tab["occluded_scans"][ut] < p.occluded_max_scans)
            tab["occluded_scans"][ut[coast]] += 1  # behind something nearer: coast, not a miss
            tab["misses"][ut[~coast]] += 1
        # spare detections: part of a large track (a wall cut in two by an occluder)?
        newborn = np.array(res.unassigned_dets, np.intp)
        if newborn.size and T:
            absorbed = self._absorbed(dets, newborn)
            self.stats["absorbed"] += int(absorbed.sum())
            newborn = newborn[~absorbed]
        # deletion
        limit = np.where(tab["confirmed"], p.delete_misses, p.tentative_delete_misses)
        keep = tab["misses"] < limit
        self.stats["deleted"] += int((~keep).sum())
        if newborn.size:
            # a detection whose centre or R is not finite, or R beyond the bound, starts no
            # track (counted as diverged)
            Rb, zb = dets.R[newborn], dets.centre[newborn]
            with np.errstate(invalid="ignore"):
                ok_b = (np.isfinite(zb).all(axis=1) & np.isfinite(Rb).all(axis=(1, 2))
                        & (np.maximum(Rb[:, 0, 0], Rb[:, 1, 1]) <= p.max_pos_std ** 2))
            self.stats["diverged"] += int((~ok_b).sum())
            newborn = newborn[ok_b]
        births = self._births(dets, newborn, stamp) if newborn.size else None
        # the guard: a diverged track (non-finite, or P beyond max_pos_std^2) is deleted
        # before anything publishes it
        div = keep & diverged(tab, p.max_pos_std)
        if div.any():
            self.stats["diverged"] += int(div.sum())
            keep &= ~div
        if births is not None or not keep.all():
            self._relayout(None if keep.all() else keep, births)
        self.classify()
        self.approach(np.asarray(robot_pos, float), np.asarray(robot_vel, float))
        return res

    # ------------------------------------------------------------------ internals
    def _births(self, dets: Detections, js: np.ndarray, stamp: float) -> np.ndarray:
        p = self.p
        n = js.size
        new = np.zeros(n, self.dtype)
        new["id"] = self.next_id + np.arange(n)
        self.next_id += n
        z = dets.centre[js]
        R = dets.R[js]
        new["xm"][:, :, :2] = z[:, None, :]                  # x = (z, 0, 0)
        new["Pm"][:, :, :2, :2] = R[:, None]                 # P = diag(R, s_v^2 I)
        new["Pm"][:, :, 2, 2] = new["Pm"][:, :, 3, 3] = p.init_speed_std ** 2
        new["mu"] = self.mu0
        new["x"][:, :2] = z
        new["P"][:, :2, :2] = R
        new["P"][:, 2, 2] = new["P"][:, 3, 3] = p.init_speed_std ** 2
        dc = dets.is_circle[js]
        new["score"] = np.where(dc, 1.0, -1.0)
        new["radius"] = dets.radius[js]
        new["size"] = np.stack([dets.length[js], dets.width[js]], axis=1)
        new["theta"] = dets.theta[js]
        new["x_last"] = z
        new["x_seen"] = z
        new["t_seen"] = stamp
        new["born"] = stamp
        new["hits"] = 1
        new["hit_streak"] = 1
        new["confirmed"] = p.confirm_hits <= 1
        new["last_detection"] = js
        self.stats["born"] += n
        self.stats["confirmed"] += int(new["confirmed"].sum())
        return new

    def _absorbed(self, dets: Detections, js: np.ndarray) -> np.ndarray:
        """(J,) True where every point of detection js lies within absorb_margin of a large
        track's box (its remembered extent): a piece of a wall already tracked."""
        tab = self.tab
        size = tab["size"]
        # only thin, long boxes (walls) seen this scan absorb: a big blob would swallow all
        wall = ((tab["score"] <= 0) & (size.max(axis=1) > self.p.large_extent)
                & (tab["last_detection"] >= 0) & (size[:, 1] <= 0.3 * size[:, 0]))
        out = np.zeros(js.size, bool)
        if not wall.any() or dets.xy.shape[0] == 0:
            return out
        has = dets.clusters.counts[js] > 0
        if not has.any():
            return out
        w = np.flatnonzero(wall)
        pts, lab, st, _ = gather_points(dets, js[has])
        c, s = np.cos(tab["theta"][w]), np.sin(tab["theta"][w])
        rel = pts[:, None, :] - tab["x"][w, :2][None]               # (N, W, 2)
        # into each box's frame: R^T (p - c)
        lx = np.abs(rel[..., 0] * c + rel[..., 1] * s) - 0.5 * size[w, 0]
        ly = np.abs(-rel[..., 0] * s + rel[..., 1] * c) - 0.5 * size[w, 1]
        out_d = np.maximum(np.maximum(lx, ly), 0.0)                   # (N, W)
        worst = np.maximum.reduceat(out_d, st, axis=0)               # (J', W)
        out[has] = (worst <= self.p.absorb_margin).any(axis=1)
        return out

    def _measure_and_update(self, rows: np.ndarray, js: np.ndarray, dets: Detections,
                            xp: np.ndarray) -> None:
        """The measured centre and R of each associated pair (``measure``), then the
        filter update (or the re-anchoring of a track that changed shape)."""
        p = self.p
        tab = self.tab
        m = measure(tab, rows, js, dets, xp, p)
        if np.any(m.shift):
            # move the state with the grown extent (not a measurement of motion)
            tab["xm"][rows, :, :2] += m.shift[:, None, :]
        re = m.reanchor
        if re.any():
            self._reanchor(rows[re], m.z[re], m.R[re])
        up = ~re
        if up.any():
            self._update(rows[up], m.z[up], m.R[up], m.zs[up])
        pos = tab["x"][rows, :2]
        tab["x_last"][rows] = pos
        tab["x_seen"][rows] = pos
        tab["t_seen"][rows] = self._stamp
        tab["hits"][rows] += 1
        tab["hit_streak"][rows] += 1
        tab["misses"][rows] = 0
        tab["occluded_scans"][rows] = 0
        newly = ~tab["confirmed"][rows] & (tab["hit_streak"][rows] >= p.confirm_hits)
        if newly.any():
            tab["confirmed"][rows[newly]] = True
            self.stats["confirmed"] += int(newly.sum())

    def classify(self) -> None:
        """Static / moving with hysteresis. ``lr``: the log-likelihood ratio of the motion
        models against the static filter, summed over the track's detections and capped
        (``lr_max``), above ``lr_moving`` (and the speed above min_moving_speed) is moving
        evidence, below ``lr_static`` (or a speed below half of it) static evidence.
        ``chi2``: chi-square test of v = 0, d2 = v^T P_v^-1 v (2 dof), moving evidence
        above moving_chi2 (and the speed), static evidence below static_chi2. Either way
        ``moving_scans`` / ``static_scans`` consecutive scans of evidence switch."""
        p = self.p
        tab = self.tab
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
            moving_ev = (d2 > p.moving_chi2) & (speed > p.min_moving_speed)
            static_ev = (d2 < p.static_chi2) | (speed < 0.5 * p.min_moving_speed)
        mv = tab["moving"]
        mvc = np.where(moving_ev, tab["mv_count"] + 1, 0)
        stc = np.where(static_ev, tab["st_count"] + 1, 0)
        to_moving = ~mv & (mvc >= p.moving_scans)
        to_static = mv & (stc >= p.static_scans)
        # counters run in the state they can leave; reset on a switch
        tab["mv_count"] = np.where(mv | to_moving, 0, mvc)
        tab["st_count"] = np.where(~mv | to_static, 0, stc)
        tab["moving"] = (mv | to_moving) & ~to_static

    def approach(self, robot_pos: np.ndarray, robot_vel: np.ndarray) -> None:
        """Sign of the relative radial velocity: rate = (p - p_r) . (v - v_r) / |p - p_r|."""
        tab = self.tab
        if tab.size == 0:
            return
        x = tab["x"]
        d = x[:, :2] - robot_pos
        n = np.hypot(d[:, 0], d[:, 1])
        ok = n > 1e-12
        rate = ((d * (x[:, 2:] - robot_vel)).sum(axis=1)) / np.where(ok, n, 1.0)
        tab["radial_rate"] = np.where(ok, rate, tab["radial_rate"])
        db = self.p.approach_deadband
        ap = tab["approaching"]
        tab["approaching"] = np.where(ok & (rate < -db), True, np.where(ok & (rate > db), False, ap))

    def confirmed(self) -> Iterable[Track]:
        return (t for t in self.tracks if t.confirmed)


# ---------------------------------------------------------------------------- measurement
@dataclass
class Measurement:
    """Per associated pair: measured centre z (S, 2), its covariance R (S, 2, 2), the
    state shift of a grown extent (S, 2) and whether the track changed shape (S,)."""

    z: np.ndarray
    R: np.ndarray
    shift: np.ndarray
    reanchor: np.ndarray
    zs: np.ndarray            # (S, 2) the static filter's measurement


def measure(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
            xp: np.ndarray, p: TrackParams) -> Measurement:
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
    """
    S = rows.size
    origin = dets.origin
    dc = dets.is_circle[js]
    has_pts = dets.xy.shape[0] > 0
    npts = dets.clusters.counts[js] if has_pts else np.zeros(S, np.intp)
    # shape vote: + circle, - box, weighted by the returns seen (n / 10 in [0.2, 2]),
    # capped at +-shape_votes: a near, well-seen view outweighs far, noisy ones
    w = np.clip(dets.n[js].astype(float) / 10.0, 0.2, 2.0)
    score0 = tab["score"][rows]
    was_c = score0 > 0
    score = np.clip(score0 + np.where(dc, w, -w), -p.shape_votes, p.shape_votes)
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
    size = np.where((changed & ~is_c)[:, None], np.stack([ld0, wd0], axis=1), size)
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
        k = np.flatnonzero(known)
        pts, lab, st, cnt = gather_points(dets, js[k])
        c0 = np.where(dc[k][:, None], zc[k], xp[k])
        z[k] = centres_known_radius(pts, lab, st, cnt, radius[k], c0, origin)
        R[k] = np.eye(2) * (sigma[k] ** 2)[:, None, None]
    fit = is_c & ~known & dc
    radius = np.where(fit, radius + p.radius_alpha * (rd - radius), radius)
    behind = is_c & ~known & ~dc
    if behind.any():
        # a circle track seen as a box (few points, noise): centre behind the nearest
        # return, one radius away along the bearing of the visible part
        k = np.flatnonzero(behind)
        b = zc[k] - origin
        nb = np.hypot(b[:, 0], b[:, 1])
        ok = nb > 0
        zz = origin + b / np.where(ok, nb, 1.0)[:, None] * (dets.nearest[js[k]] + radius[k])[:, None]
        z[k] = np.where(ok[:, None], zz, zc[k])
    size = np.where(is_c[:, None], 2.0 * radius[:, None], size)
    # -- small boxes, not rigid
    small = ~is_c & (size.max(axis=1) < p.rigid_min_extent)
    if small.any():
        k = np.flatnonzero(small)
        delta, ld, wd = align_box(theta[k], thd[k], ld0[k], wd0[k])
        th = np.where(dc[k], theta[k], wrap_pi(theta[k] + p.theta_alpha * delta))
        sz = size[k] + p.extent_alpha * (np.stack([ld, wd], axis=1) - size[k])
        swap = sz[:, 1] > sz[:, 0]
        theta[k] = np.where(swap, wrap_pi(th + HALF_PI), th)
        size[k] = np.where(swap[:, None], sz[:, ::-1], sz)
        radius[k] = 0.5 * np.hypot(size[k, 0], size[k, 1])
    # -- rigid boxes
    rigid = ~is_c & ~small
    if rigid.any():
        k = np.flatnonzero(rigid)
        zb, Rb, sh, th, sz, pin, th_m = measure_boxes(tab, rows[k], js[k], dets, xp[k],
                                                      theta[k], size[k], dc[k], p)
        z[k], R[k], shift[k], theta[k], size[k] = zb, Rb, sh, th, sz
        if pin.any():
            # the static filter's own position on the axes measured from the track's
            # state (a wall along itself, a revealed part): no evidence there either way
            q = np.flatnonzero(pin.any(axis=1))
            c, sn = np.cos(th_m[q]), np.sin(th_m[q])
            xs = tab["xm"][rows[k[q]], -1, :2] + sh[q]
            zq = zb[q]
            # in the box axes: zn = R^T z, then back: z = R zn
            a1 = np.where(pin[q, 0], c * xs[:, 0] + sn * xs[:, 1], c * zq[:, 0] + sn * zq[:, 1])
            a2 = np.where(pin[q, 1], -sn * xs[:, 0] + c * xs[:, 1], -sn * zq[:, 0] + c * zq[:, 1])
            pin_rows, pin_zs = k[q], np.stack([c * a1 - sn * a2, sn * a1 + c * a2], axis=1)
        radius[k] = 0.5 * np.hypot(sz[:, 0], sz[:, 1])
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
        R[infl] += np.eye(2) * ((p.partial_k * rad) ** 2)[:, None, None]
    return Measurement(z, R, shift, changed, zs)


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
    V = np.stack([zc, xp, tab["x_last"][rows], zc - dets.origin], axis=1)   # (B, 4, 2)
    Vb = np.empty_like(V)
    Vb[..., 0] = cc * V[..., 0] + ss * V[..., 1]
    Vb[..., 1] = cc * V[..., 1] - ss * V[..., 0]
    zl, pl, al, to = Vb[:, 0], Vb[:, 1], Vb[:, 2], Vb[:, 3]   # visible / predicted / last centre
    npts = dets.clusters.counts[js] if dets.xy.shape[0] else np.zeros(B, np.intp)
    has = npts >= 2
    # without returns: the detection's box in the track's axes
    _, ldn, wdn = align_box(theta, thd, ld0, wd0)
    sd = np.maximum(np.stack([ldn, wdn], axis=1), 0.0)
    zl = zl.copy()
    if has.any():
        k = np.flatnonzero(has)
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
    W = np.stack([zn, shift], axis=1)                  # (B, 2, 2)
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
