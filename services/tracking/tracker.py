"""Multi-target tracking of the fitted detections: gated optimal assignment and one
constant-velocity Kalman filter (filterpy) per track. Pure: time comes in as arguments.

State x = (x, y, vx, vy) in the world frame (length unit, length unit/s); measurement
z = (x, y), the centre of a detection. Per scan, with dt the time since the last scan:

    x = F x                  (predict)          F = [[I, dt I], [0, I]]
    P = F P F^T + Q                             Q = sigma_a^2 G G^T, G = [dt^2/2 I, dt I]
    y = z - H x              (update)           H = [I 0]
    S = H P H^T + R
    K = P H^T S^-1
    x = x + K y
    P = (I - K H) P

A missed detection is a predict without update (``update(None)``). Tracks are born
tentative, confirmed after ``confirm_hits`` consecutive hits and deleted after
``delete_misses`` consecutive misses (``tentative_delete_misses`` for tentative ones).

Extent is tracked beside the filter (not in the state): circles keep a smoothed radius,
boxes their two side lengths along their own axes. When a detection shows less of a box
than the track has seen (a face hidden, a wall cut by the field of view), the measured
centre is "completed": along each box axis it is the point nearest the prediction that is
consistent with the detection and the track's size, and R grows with the slack
(partial_k * slack)^2, so that the shift of the visible part's centre is not read as
velocity. Large static boxes (walls) grow their extent as more of them is seen.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Iterable

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from .segmentation import Detections, ScanView

H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
BIG = 1e9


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
    moving_chi2: float             # v = 0 rejected (moving evidence) above this
    static_chi2: float             # v = 0 accepted (static evidence) below this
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
    maneuver_chi2: float = 0.0     # NIS above this opens up the velocity (0: off)
    window_s: float = 0.0          # baseline of the displacement test, s (0: off)
    window_pos_std: float = 0.0    # systematic position error allowed over it, length unit
    maneuver_speed_std: float = 0.0  # by this std, length unit/s
    occluded_max_scans: int = 30   # a hidden confirmed track coasts this long before misses count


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


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Track:
    """One tracked obstacle: a filterpy KalmanFilter plus extent and classification."""

    def __init__(self, tid: int, z: np.ndarray, R: np.ndarray, det_is_circle: bool,
                 radius: float, length: float, width: float, theta: float, stamp: float,
                 p: TrackParams):
        self.id = tid
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([[z[0]], [z[1]], [0.0], [0.0]])  # x = (x, y, vx, vy)
        P = np.zeros((4, 4))
        P[:2, :2] = R
        P[2, 2] = P[3, 3] = p.init_speed_std ** 2
        kf.P = P
        kf.H = H.copy()
        kf.R = R.copy()
        kf.inv = inv_2x2  # S^-1 of the 2x2 innovation covariance in closed form
        self.kf = kf
        self.x_last = np.array(z, dtype=float)  # position after the last update / miss
        self.x_seen = np.array(z, dtype=float)  # position after the last update
        self.t_seen = stamp                      # stamp of the last update, s
        self.born = stamp
        self.age = 0             # scans since birth
        self.hits = 1            # scans with a detection
        self.hit_streak = 1      # consecutive hits
        self.misses = 0          # consecutive misses
        self.occluded_scans = 0  # consecutive scans hidden behind something nearer
        self.maneuvers = 0       # updates where the velocity was opened up
        self.history: deque = deque()  # (stamp, position, position covariance) at updates
        self.d2w = 0.0           # chi-square statistic of no displacement over the window
        self.confirmed = p.confirm_hits <= 1
        self.shape_score = 1.0 if det_is_circle else -1.0
        self.radius = radius
        # box: sizes along the track's own axes (theta, theta + pi/2)
        self.theta = theta
        self.size = np.array([length, width], dtype=float)
        self.moving = False
        self.mv_count = 0
        self.st_count = 0
        self.d2 = 0.0            # chi-square statistic of v = 0
        self.approaching = False
        self.radial_rate = 0.0   # d|p - robot|/dt, length unit/s (negative: closing in)
        # ring classifier state (set by the core)
        self.ring_moving = False
        self.ring_mv = 0
        self.ring_st = 0
        self.ring_approaching = False
        self.ring_verdict = "unknown"
        self.last_detection = -1  # index of the detection of this scan, -1 if missed

    # -- views -------------------------------------------------------------------
    @property
    def is_circle(self) -> bool:
        return self.shape_score > 0

    @property
    def pos(self) -> np.ndarray:
        return self.kf.x[:2, 0]

    @property
    def vel(self) -> np.ndarray:
        return self.kf.x[2:, 0]

    @property
    def pos_cov(self) -> np.ndarray:
        return self.kf.P[:2, :2]

    @property
    def vel_cov(self) -> np.ndarray:
        return self.kf.P[2:, 2:]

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

    # -- classification ----------------------------------------------------------
    def classify(self, p: TrackParams) -> None:
        """Static / moving with hysteresis from the chi-square test of v = 0:
        d2 = v^T P_v^-1 v (2 dof), with the speed above min_moving_speed; and the same
        test on the displacement over the last ``window_s`` (a longer baseline). Moving
        evidence from either, static evidence from both, for moving_scans / static_scans
        consecutive scans."""
        v = self.vel
        Pv = self.vel_cov
        det = Pv[0, 0] * Pv[1, 1] - Pv[0, 1] * Pv[1, 0]
        if det <= 0.0:
            d2 = 0.0
        else:
            # d2 = v^T P_v^-1 v
            d2 = (Pv[1, 1] * v[0] * v[0] - 2.0 * Pv[0, 1] * v[0] * v[1]
                  + Pv[0, 0] * v[1] * v[1]) / det
        self.d2 = float(d2)
        speed = float(math.hypot(v[0], v[1]))
        moving_ev = d2 > p.moving_chi2 and speed > p.min_moving_speed
        static_ev = d2 < p.static_chi2 or speed < 0.5 * p.min_moving_speed
        # the same test over a longer baseline: the estimated displacement over the last
        # window_s, d2_w = D^T (P_now + P_then + s^2 I)^-1 D, speed_w = |D| / tau;
        # it sees slow movers that the filter's velocity (noisy over one scan) cannot
        if p.window_s > 0 and len(self.history) >= 2:
            t0, x0, P0 = self.history[0]
            t1, x1, P1 = self.history[-1]
            tau = t1 - t0
            if tau >= 0.5 * p.window_s:
                D = x1 - x0
                C = P0 + P1 + np.eye(2) * p.window_pos_std ** 2
                d2w = float(D @ inv_2x2(C) @ D)
                sw = math.hypot(D[0], D[1]) / tau
                self.d2w = d2w
                moving_w = d2w > p.moving_chi2 and sw > p.min_moving_speed
                static_w = d2w < p.static_chi2 or sw < 0.5 * p.min_moving_speed
                moving_ev = moving_ev or moving_w
                static_ev = static_ev and static_w
        if not self.moving:
            self.mv_count = self.mv_count + 1 if moving_ev else 0
            if self.mv_count >= p.moving_scans:
                self.moving, self.st_count = True, 0
        else:
            self.st_count = self.st_count + 1 if static_ev else 0
            if self.st_count >= p.static_scans:
                self.moving, self.mv_count = False, 0

    def update_approach(self, robot_pos: np.ndarray, robot_vel: np.ndarray,
                        p: TrackParams) -> None:
        """Sign of the relative radial velocity: rate = (p - p_r) . (v - v_r) / |p - p_r|."""
        d = self.pos - robot_pos
        n = math.hypot(d[0], d[1])
        if n <= 1e-12:
            return
        rate = float(d @ (self.vel - robot_vel)) / n
        self.radial_rate = rate
        if rate < -p.approach_deadband:
            self.approaching = True
        elif rate > p.approach_deadband:
            self.approaching = False


@dataclass
class AssignResult:
    pairs: list[tuple[int, int]]       # (track index, detection index)
    unassigned_tracks: list[int]
    unassigned_dets: list[int]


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
        return AssignResult([], list(range(T)), list(range(D)))
    y = z[None, :, :] - x_pred[:, None, :]                      # y = z - H x     (T, D, 2)
    S = P_pred[:, None] + R[None, :] + C_track[:, None]           # S = H P H^T + R (T, D, 2, 2)
    Si, det = _inv2(S)
    d2 = np.einsum("tdi,tdij,tdj->td", y, Si, y)                  # d2 = y^T S^-1 y
    dist = np.hypot(y[..., 0], y[..., 1])
    ok = (d2 <= gate_chi2) & (dist <= gate_distance + 0.5 * (ext_track[:, None] + ext_det[None, :]))
    # a detection much larger than the track is another object merged into its cluster
    ok &= ext_det[None, :] <= size_ratio * ext_track[:, None] + size_abs
    if reach is not None and x_last is not None:
        # nothing moves faster than max_obstacle_speed: the centre cannot have gone
        # farther from where it was last seen than reach (+ the extents' slack)
        jump = np.hypot(*(z[None, :, :] - x_last[:, None, :]).transpose(2, 0, 1))
        ok &= jump <= reach[:, None] + 0.5 * (ext_track[:, None] + ext_det[None, :])
    cost = np.where(ok, d2 + np.log(det), BIG)
    # shift so that every allowed cost is positive (ln det may be negative)
    if np.any(ok):
        cost = np.where(ok, cost - cost[ok].min() + 1.0, BIG)
    rows, cols = linear_sum_assignment(cost)
    pairs = [(int(r), int(c)) for r, c in zip(rows, cols) if ok[r, c]]
    at = {r for r, _ in pairs}
    ad = {c for _, c in pairs}
    return AssignResult(pairs, [i for i in range(T) if i not in at],
                        [j for j in range(D) if j not in ad])


def centre_known_radius(pts: np.ndarray, radius: float, c0: np.ndarray, origin: np.ndarray,
                        iterations: int = 4) -> np.ndarray:
    """Centre c of a circle of known ``radius`` through the returns ``pts`` (N, 2):
    Gauss-Newton on e_i = |p_i - c| - r from ``c0`` (pushed behind the returns as seen from
    ``origin`` if it is in front of them)."""
    c = np.asarray(c0, float).copy()
    m = pts.mean(axis=0)
    dm = m - origin
    nm = math.hypot(dm[0], dm[1])
    if nm > 0 and float((c - origin) @ dm) / nm < nm:
        c = origin + dm / nm * (nm + radius)  # a circle's centre lies behind its visible arc
    for _ in range(iterations):
        d = pts - c
        dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        e = dist - radius                   # e_i = |p_i - c| - r
        J = -d / dist[:, None]              # de_i/dc = -(p_i - c) / |p_i - c|
        a, b, d = float(J[:, 0] @ J[:, 0]) + 1e-9, float(J[:, 0] @ J[:, 1]), \
            float(J[:, 1] @ J[:, 1]) + 1e-9
        g0, g1 = float(J[:, 0] @ e), float(J[:, 1] @ e)
        det = a * d - b * b
        # (J^T J) delta = -J^T e, 2x2 in closed form
        step = np.array([-(d * g0 - b * g1) / det, -(a * g1 - b * g0) / det])
        c = c + step
        if float(step @ step) < 1e-12:
            break
    return c


def revealed(p: float, s_t: float, z: float, s_d: float, tol: float) -> bool:
    """Along one axis, does the detected interval z +- s_d/2 extend the predicted one
    p +- s_t/2 on one side (by more than ``tol``) while the other end stays (within
    ``tol``)? A shift of the whole interval is a motion, not a growth."""
    grow_hi = (z + 0.5 * s_d) - (p + 0.5 * s_t)
    grow_lo = (p - 0.5 * s_t) - (z - 0.5 * s_d)
    return max(grow_hi, grow_lo) > tol and abs(min(grow_hi, grow_lo)) <= tol


def align_box(theta_t: float, theta_d: float, length_d: float, width_d: float
              ) -> tuple[float, float, float]:
    """Express a detected box in the track's axes: returns (delta, size along theta_t,
    size across), delta the rotation from the track's axis to the detection's, in
    (-pi/4, pi/4]."""
    delta = wrap_pi(theta_d - theta_t)
    # a box axis is defined modulo pi/2 (with the sides swapped)
    k = round(delta / (0.5 * math.pi))
    delta -= k * 0.5 * math.pi
    if k % 2:
        return delta, width_d, length_d
    return delta, length_d, width_d


class MultiTracker:
    """All tracks of one sensor. ``step(dets, stamp, dt, ...)`` runs one scan."""

    def __init__(self, params: TrackParams):
        self.p = params
        self.tracks: list[Track] = []
        self.next_id = 0
        self.stats = {"born": 0, "deleted": 0, "confirmed": 0, "absorbed": 0}
        self._stamp = 0.0

    def reset(self) -> None:
        self.tracks.clear()

    # ------------------------------------------------------------------ predict
    def predict(self, dt: float) -> None:
        if dt <= 0.0:
            return
        F = make_F(dt)
        Q = make_Q(dt, self.p.accel_std)
        for t in self.tracks:
            t.kf.predict(F=F, Q=Q)  # x = F x; P = F P F^T + Q

    # ------------------------------------------------------------------ step
    def step(self, dets: Detections, stamp: float, dt: float, robot_pos: np.ndarray,
             robot_vel: np.ndarray, view: "ScanView | None" = None) -> AssignResult:
        """Predict by ``dt`` s, associate, update, manage tracks, classify. ``view`` (the
        scan's ranges): a missed track hidden behind something nearer is occluded, not
        missed (up to ``occluded_max_scans``)."""
        p = self.p
        self._stamp = stamp
        self.predict(dt)
        tr = self.tracks
        T = len(tr)
        if T:
            x_pred = np.array([t.kf.x[:2, 0] for t in tr])
            P_pred = np.array([t.kf.P[:2, :2] for t in tr])
            is_c = np.array([t.is_circle for t in tr])
            size = np.array([t.size for t in tr])
            th = np.array([t.theta for t in tr])
            ext_t = np.array([t.extent for t in tr])
            C_t = extent_cov(is_c, size, th, p.partial_k)
        else:
            x_pred = np.zeros((0, 2))
            P_pred = np.zeros((0, 2, 2))
            ext_t = np.zeros(0)
            C_t = np.zeros((0, 2, 2))
        ext_d = np.maximum(dets.length, dets.width) if dets.k else np.zeros(0)
        if T:
            x_seen = np.array([t.x_seen for t in tr])
            # how far a track can have gone since it was last seen: v_max * time + noise
            reach = np.array([p.max_obstacle_speed * (stamp - t.t_seen) for t in tr]) \
                + p.gate_distance
        else:
            x_seen, reach = np.zeros((0, 2)), np.zeros(0)
        res = associate(x_pred, P_pred, ext_t, C_t, dets.centre, dets.R, ext_d,
                        p.gate_chi2, p.gate_distance, p.size_ratio_gate, x_seen, reach,
                        p.size_gate_abs)
        for t in tr:
            t.last_detection = -1
            t.age += 1
        for i, j in res.pairs:
            self._update(tr[i], dets, j)
        if res.unassigned_tracks and view is not None:
            ut = res.unassigned_tracks
            occ, _ = view.hidden(x_pred[ut], 0.5 * ext_t[ut], p.gate_distance)
        else:
            occ = np.zeros(len(res.unassigned_tracks), bool)
        for i, hidden in zip(res.unassigned_tracks, occ):
            t = tr[i]
            t.kf.update(None)  # missed: x, P stay the prediction
            t.x_last = t.kf.x[:2, 0].copy()
            t.hit_streak = 0
            if hidden and t.confirmed and t.occluded_scans < p.occluded_max_scans:
                t.occluded_scans += 1  # behind something nearer: coast, not a miss
            else:
                t.misses += 1
        # spare detections: part of a large track (a wall cut in two by an occluder)?
        newborn = []
        for j in res.unassigned_dets:
            if self._absorbed(dets, j):
                self.stats["absorbed"] += 1
                continue
            newborn.append(j)
        for j in newborn:
            self._birth(dets, j, stamp)
        # deletion
        keep = []
        for t in self.tracks:
            limit = p.delete_misses if t.confirmed else p.tentative_delete_misses
            if t.misses >= limit:
                self.stats["deleted"] += 1
            else:
                keep.append(t)
        self.tracks = keep
        for t in self.tracks:
            t.classify(p)
            t.update_approach(robot_pos, robot_vel, p)
        return res

    # ------------------------------------------------------------------ internals
    def _birth(self, dets: Detections, j: int, stamp: float) -> None:
        t = Track(self.next_id, dets.centre[j], dets.R[j], bool(dets.is_circle[j]),
                  float(dets.radius[j]), float(dets.length[j]), float(dets.width[j]),
                  float(dets.theta[j]), stamp, self.p)
        t.last_detection = j
        self.next_id += 1
        self.tracks.append(t)
        self.stats["born"] += 1
        if t.confirmed:
            self.stats["confirmed"] += 1

    def _absorbed(self, dets: Detections, j: int) -> bool:
        """True when every point of detection j lies within absorb_margin of a large track's
        box (its remembered extent): a piece of a wall already tracked."""
        pts = None
        for t in self.tracks:
            # only thin, long boxes (walls) absorb: a big blob would swallow everything
            if (not t.is_large(self.p) or t.last_detection < 0
                    or t.size[1] > 0.3 * t.size[0]):
                continue
            if pts is None:
                pts = dets.points_of(j)
            R = rot(t.theta)
            local = (pts - t.pos) @ R  # rotate into the box frame: R^T (p - c)
            out = np.abs(local) - 0.5 * t.size
            if float(np.max(np.maximum(out, 0.0).max(axis=1))) <= self.p.absorb_margin:
                return True
        return False

    def _update(self, t: Track, dets: Detections, j: int) -> None:
        p = self.p
        t.last_detection = j
        det_circle = bool(dets.is_circle[j])
        # shape vote: + circle, - box, weighted by the returns seen (n / 10 in [0.2, 2]),
        # capped at +-shape_votes: a near, well-seen view outweighs far, noisy ones
        w = min(max(float(dets.n[j]) / 10.0, 0.2), 2.0)
        was_circle = t.is_circle
        t.shape_score = float(np.clip(t.shape_score + (w if det_circle else -w),
                                      -p.shape_votes, p.shape_votes))
        if t.shape_score == 0.0:
            t.shape_score = 1e-3 if det_circle else -1e-3
        zc = dets.centre[j]
        R = dets.R[j].copy()
        xp = t.kf.x[:2, 0].copy()
        # a detection of the other shape places the centre differently: trust it less
        disagree = det_circle != t.is_circle
        if t.is_circle != was_circle:
            # the track changed shape: its remembered extent was of the other shape
            if t.is_circle:
                t.radius = float(dets.radius[j])
            else:
                t.theta = float(dets.theta[j])
                t.size = np.array([dets.length[j], dets.width[j]], dtype=float)
        if t.is_circle:
            occluded = bool(dets.occluded[j])
            pts = dets.points_of(j) if (occluded or not det_circle) and dets.xy.shape[0] else None
            if pts is not None and pts.shape[0] >= 3:
                # partly hidden or badly fitted: the centre at the track's radius from the
                # returns (a robust feature: it does not slide with the visible part)
                z = centre_known_radius(pts, t.radius, zc if det_circle else xp, dets.origin)
                R = np.eye(2) * float(dets.sigma[j]) ** 2
            elif det_circle:
                t.radius += p.radius_alpha * (float(dets.radius[j]) - t.radius)
                z = zc
            else:
                # a circle track seen as a box (few points, noise): centre behind the
                # nearest return, one radius away along the bearing of the visible part
                o = dets.origin
                b = zc - o
                nb = math.hypot(b[0], b[1])
                z = o + b / nb * (float(dets.nearest[j]) + t.radius) if nb > 0 else zc
            t.size[:] = 2.0 * t.radius
        elif float(t.size.max()) < p.rigid_min_extent:
            # a small box not taken as rigid (people, legs): no memory of hidden parts;
            # the extent follows what is seen, the centre is the visible one
            _, ld, wd = align_box(t.theta, float(dets.theta[j]), float(dets.length[j]),
                                  float(dets.width[j]))
            if not det_circle:
                t.theta = wrap_pi(t.theta + p.theta_alpha * align_box(
                    t.theta, float(dets.theta[j]), ld, wd)[0])
            t.size += p.extent_alpha * (np.array([ld, wd]) - t.size)
            if t.size[1] > t.size[0]:
                t.size = t.size[::-1].copy()
                t.theta = wrap_pi(t.theta + 0.5 * math.pi)
            t.radius = 0.5 * float(math.hypot(t.size[0], t.size[1]))
            z = zc
        else:
            z, R = self._update_box(t, dets, j, det_circle, xp)
        if t.is_circle != was_circle:
            # a new shape moves the reference point "centre": re-anchor the position there
            # (velocity kept), it is not a motion
            t.kf.update(None)
            t.kf.x[:2, 0] = np.asarray(z, float)
            t.kf.P[:2, :2] = R
            t.kf.P[:2, 2:] = 0.0
            t.kf.P[2:, :2] = 0.0
            # a static track's velocity came from centres of the other shape: let it be
            # learnt again from zero (a moving track keeps its velocity)
            if not t.moving:
                t.kf.P[2:, 2:] = np.maximum(t.kf.P[2:, 2:], np.eye(2) * p.init_speed_std ** 2)
                t.kf.x[2:, 0] = 0.0
        else:
            if disagree:
                R = R + np.eye(2) * (p.partial_k * t.radius) ** 2
            zz = np.asarray(z, float).reshape(2, 1)
            if p.maneuver_chi2 > 0 and t.hits >= p.confirm_hits:
                # a manoeuvre (a bounce, a turn at the end of a patrol): the innovation is
                # far outside its covariance; open up the velocity so that it follows
                y = zz[:, 0] - t.kf.x[:2, 0]                       # y = z - H x
                S = t.kf.P[:2, :2] + R                             # S = H P H^T + R
                nis = float(y @ inv_2x2(S) @ y)                    # y^T S^-1 y
                if nis > p.maneuver_chi2:
                    t.kf.P[2:, 2:] += np.eye(2) * p.maneuver_speed_std ** 2
                    t.maneuvers += 1
            t.kf.update(zz, R=R)  # x = x + K (z - H x); P = (I - K H) P
        v = t.kf.x[2:, 0]
        sp = math.hypot(v[0], v[1])
        if sp > p.max_obstacle_speed:
            t.kf.x[2:, 0] *= p.max_obstacle_speed / sp  # nothing moves faster than that
        t.x_last = t.kf.x[:2, 0].copy()
        t.x_seen = t.x_last.copy()
        t.t_seen = self._stamp
        if p.window_s > 0:
            t.history.append((self._stamp, t.x_last, t.kf.P[:2, :2].copy()))
            while t.history and self._stamp - t.history[0][0] > p.window_s:
                t.history.popleft()
        t.hits += 1
        t.hit_streak += 1
        t.misses = 0
        t.occluded_scans = 0
        if not t.confirmed and t.hit_streak >= p.confirm_hits:
            t.confirmed = True
            self.stats["confirmed"] += 1

    def _update_box(self, t: Track, dets: Detections, j: int, det_circle: bool,
                    xp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured centre and R of a rigid box track, and its extent update.

        Along each of the box's axes, with s_t the remembered side and s_d the side seen:
        * a wall (long static box, same line): the seen extent grows to the union of the
          box seen so far and the detection; the state moves with the growth; along the
          wall the measurement is "where it was plus the growth": no motion;
        * s_d well below s_t while the other side is seen nearly whole (only the near face
          seen): the rest lies behind it, the centre is completed half the missing depth
          away from the sensor;
        * s_d below s_t otherwise (occluded, cut): the centre nearest the prediction
          within the slack, R grows with the slack (partial_k * slack)^2;
        * one end where predicted and the other beyond it (a hidden part revealed), for a
          track not known to move (for a mover this is more likely another object
          passing): the union of both, the state moved with the growth;
        * s_d at or above s_t otherwise: the visible centre.
        The remembered side grows toward larger views at rate extent_alpha (a merged
        cluster seen once does not poison it) and shrinks slowly (extent_decay).
        """
        p = self.p
        delta = 0.0
        if not det_circle:
            delta, ld, _ = align_box(t.theta, float(dets.theta[j]),
                                     float(dets.length[j]), float(dets.width[j]))
            alpha = p.theta_alpha
            if t.size[0] > p.large_extent:
                # a wall: only views of much of it turn it, slowly
                alpha *= 0.3 * min(1.0, ld / t.size[0]) if abs(delta) < p.large_angle_rad else 0.0
            t.theta = wrap_pi(t.theta + alpha * delta)
        c, sn = math.cos(t.theta), math.sin(t.theta)

        def proj(vx: float, vy: float) -> list[float]:
            # coordinates in the box axes e1 = (c, s), e2 = (-s, c): R^T v
            return [c * vx + sn * vy, -sn * vx + c * vy]

        pts = dets.points_of(j) if dets.xy.shape[0] else None
        if pts is not None and pts.shape[0] >= 2:
            q1 = pts[:, 0] * c + pts[:, 1] * sn     # the returns in the box axes
            q2 = pts[:, 1] * c - pts[:, 0] * sn
            lo1, hi1, lo2, hi2 = float(q1.min()), float(q1.max()), float(q2.min()), float(q2.max())
            zl = [0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)]  # the visible part's centre
            sd = [hi1 - lo1, hi2 - lo2]                  # and its extent
        else:
            zc = dets.centre[j]
            zl = proj(float(zc[0]), float(zc[1]))
            _, ld, wd = align_box(t.theta, float(dets.theta[j]), float(dets.length[j]),
                                  float(dets.width[j]))
            sd = [max(ld, 0.0), max(wd, 0.0)]
        pl = proj(float(xp[0]), float(xp[1]))              # predicted centre, box axes
        al = proj(float(t.x_last[0]), float(t.x_last[1]))  # last estimated centre
        zc = dets.centre[j]
        to = proj(float(zc[0] - dets.origin[0]), float(zc[1] - dets.origin[1]))
        away = [1.0 if to[0] >= 0.0 else -1.0, 1.0 if to[1] >= 0.0 else -1.0]
        st = [float(t.size[0]), float(t.size[1])]
        size = list(st)
        sig = float(dets.sigma[j])
        tol = 3.0 * sig
        # an end hidden (occluder, range, grazing): smaller growth counts as revealed
        grow_tol = (0.5 if bool(dets.occluded[j]) else 1.0) * tol
        zn = list(zl)
        var = [0.0, 0.0]
        shift = [0.0, 0.0]
        # a view of the same wall: on its line, and aligned with it (a small piece of it
        # has no orientation of its own)
        same_wall = ((abs(delta) < p.large_angle_rad or sd[0] < 0.5 * st[0])
                     and abs(zl[1] - al[1]) <= 0.5 * (st[1] + sd[1]) + tol)
        for ax in range(2):
            if (not t.moving) and ax == 0 and st[0] > p.large_extent and same_wall:
                lo = min(al[0] - 0.5 * st[0], zl[0] - 0.5 * sd[0])
                hi = max(al[0] + 0.5 * st[0], zl[0] + 0.5 * sd[0])
                size[0] = hi - lo
                shift[0] = 0.5 * (lo + hi) - al[0]
                zn[0] = al[0] + shift[0]
                continue
            if (not t.moving) and revealed(pl[ax], st[ax], zl[ax], sd[ax], grow_tol):
                # more of it seen than before, one end staying where it was: a hidden part
                # revealed. The box grows to the union of the predicted box and the
                # detection and the state moves with the growth: not a motion
                lo = min(pl[ax] - 0.5 * st[ax], zl[ax] - 0.5 * sd[ax])
                hi = max(pl[ax] + 0.5 * st[ax], zl[ax] + 0.5 * sd[ax])
                size[ax] = hi - lo
                shift[ax] = 0.5 * (lo + hi) - pl[ax]
                zn[ax] = pl[ax] + shift[ax]
                continue
            if sd[ax] > st[ax]:
                # larger, not by revealing: noise, or another object merged into the
                # cluster; follow slowly, the visible centre
                size[ax] = st[ax] + (1.0 if sd[ax] <= st[ax] + tol else p.extent_alpha) \
                    * (sd[ax] - st[ax])
                continue
            slack = st[ax] - sd[ax]
            other = 1 - ax
            if sd[ax] < p.thin_frac * st[ax] and sd[other] >= p.face_frac * st[other]:
                # only the near face seen across this axis: the rest lies behind it
                zn[ax] = zl[ax] + away[ax] * 0.5 * slack
                var[ax] = (p.depth_k * slack) ** 2
            else:
                # seen in part along this axis: nearest the prediction within the slack
                zn[ax] = min(max(pl[ax], zl[ax] - 0.5 * slack), zl[ax] + 0.5 * slack)
                var[ax] = (p.partial_k * slack) ** 2
                size[ax] = st[ax] - p.extent_decay * slack
        if shift[0] or shift[1]:
            # move the state with the grown extent (not a measurement of motion)
            t.kf.x[0, 0] += c * shift[0] - sn * shift[1]
            t.kf.x[1, 0] += sn * shift[0] + c * shift[1]
        # back to the world frame: z = R zn
        z = np.array([c * zn[0] - sn * zn[1], sn * zn[0] + c * zn[1]])
        # R = sigma^2 I + R_occ + R_t diag(var) R_t^T: the box axes carry their inflation
        R = dets.R_occ[j].copy()
        R[0, 0] += sig * sig + var[0] * c * c + var[1] * sn * sn
        R[1, 1] += sig * sig + var[0] * sn * sn + var[1] * c * c
        R[0, 1] += (var[0] - var[1]) * c * sn
        R[1, 0] += (var[0] - var[1]) * c * sn
        # keep size[0] the longer side: swap axes if needed
        if size[1] > size[0]:
            size = [size[1], size[0]]
            t.theta = wrap_pi(t.theta + 0.5 * math.pi)
        t.size = np.array(size)
        t.radius = 0.5 * math.hypot(size[0], size[1])
        return z, R

    def confirmed(self) -> Iterable[Track]:
        return (t for t in self.tracks if t.confirmed)
