"""Track life: the track table's row layout, the ``Track`` view of a row, births,
classification (static / moving, approaching) and the divergence guard. Pure.

Every per-track number lives in one numpy structured array (a row per track); ``Track``
objects are views of a row, and each holds a filterpy ``KalmanFilter`` whose ``x`` (4, 1)
and ``P`` (4, 4) are views of the row's mixed state.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .arrays import LazyModule
from .filters import H, inv_2x2, make_F
from .params import TrackParams
from .segmentation import Detections

if TYPE_CHECKING:   # filterpy (and scipy.stats under it) loads on a track's first .kf
    from filterpy.kalman import KalmanFilter

_tk = LazyModule(f"{__package__}.track_kernel")   # compiled stages (numba), on first use

# ring verdicts as small integers in the track table
RING_CODES = {"unknown": 0, "static": 1, "approaching": 2, "receding": 3}
RING_NAMES = {v: k for k, v in RING_CODES.items()}
FS_NEVER = 1 << 40   # fs_age of a track whose returns never showed free-space evidence


def diverged(tab: np.ndarray, max_pos_std: float) -> np.ndarray:
    """(T,) True for the rows of a track table whose filter diverged: a non-finite entry
    in x, P, x_m, P_m, mu, radius, size or theta, or a position variance (a diagonal entry
    of P[:2, :2] or of any model's P_m[:2, :2]) above ``max_pos_std``^2 (length unit^2)
    (``track_kernel.diverged_rows``)."""
    if tab.size == 0:
        return np.zeros(0, bool)
    return _tk.diverged_rows(tab["x"], tab["P"], tab["xm"], tab["Pm"], tab["mu"],
                             tab["radius"], tab["size"], tab["theta"],
                             float(max_pos_std * max_pos_std))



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
        ("x_born", float, (2,)),  # position of its first detection
        ("age", np.int64), ("hits", np.int64), ("hit_streak", np.int64),
        ("hit_hist", np.int64),  # bit i: a hit i scans ago (bit 0 this scan; M-of-N)
        ("misses", np.int64), ("occluded_scans", np.int64),
        ("confirmed", bool), ("moving", bool), ("mv_count", np.int64), ("st_count", np.int64),
        ("d2", float),           # chi-square statistic of v = 0
        ("approaching", bool), ("radial_rate", float),
        ("ring_moving", bool), ("ring_mv", np.int64), ("ring_st", np.int64),
        ("ring_approaching", bool), ("ring_verdict", np.int8),
        ("last_detection", np.int64),  # index of this scan's detection, -1 if missed
        ("merged", bool),        # this scan: its detection held another track too
        ("llr", float),          # ln p(z | moving) - ln p(z | static), summed, capped
        ("R_seen", float, (2, 2)),  # covariance of the last measurement, length unit^2
        ("fs_age", np.int64),    # scans since its returns last showed free-space evidence
        #                          (-1: unknown, the tracker was given no returns)
    ])


class Track:
    """A view of one row of the track table, with the track's filterpy KalmanFilter
    (``kf.x`` (4, 1) and ``kf.P`` (4, 4) are views of the row's mixed state)."""

    __slots__ = ("_mt", "row", "id", "_kf")

    def __init__(self, mt: "MultiTracker", row: int):
        self._mt = mt
        self.row = row
        self.id = int(mt.tab["id"][row])
        self._kf = None   # made on first use (the tracker itself never needs it)

    @property
    def kf(self) -> KalmanFilter:
        """The track's filterpy KalmanFilter, its x and P views of the row (made on the
        first access: a birth or a relayout of the table costs no filter object)."""
        if self._kf is None:
            from filterpy.kalman import KalmanFilter
            kf = KalmanFilter(dim_x=4, dim_z=2)
            kf.H = H.copy()
            kf.inv = inv_2x2  # S^-1 of the 2x2 innovation covariance in closed form
            self._kf = kf
            self.bind()
        return self._kf

    def bind(self) -> None:
        """Point kf.x and kf.P at the row (after the table was rebuilt)."""
        if self._kf is None:
            return
        tab = self._mt.tab
        self._kf.x = tab["x"][self.row][:, None]
        self._kf.P = tab["P"][self.row]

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
        return (F @ self._get("P") @ F.T)[:2, :2]  # P_h = F P F^T (position block)

    def __repr__(self) -> str:
        x = self.pos
        return (f"Track(id={self.id}, x={x[0]:.3g}, y={x[1]:.3g}, "
                f"{'moving' if self.moving else 'static'}, age={self.age})")


def births(dets: Detections, js: np.ndarray, stamp: float, first_id: int, dtype: np.dtype,
           mu0: np.ndarray, p: TrackParams) -> np.ndarray:
    """New tentative rows for detections ``js`` at ``stamp`` s, ids from ``first_id``:
    x = (z, 0, 0), P = diag(R, init_speed_std^2 I)."""
    n = js.size
    new = np.zeros(n, dtype)
    new["id"] = first_id + np.arange(n)
    z = dets.centre[js]
    R = dets.R[js]
    new["xm"][:, :, :2] = z[:, None, :]                  # x = (z, 0, 0)
    new["Pm"][:, :, :2, :2] = R[:, None]                 # P = diag(R, s_v^2 I)
    new["Pm"][:, :, 2, 2] = new["Pm"][:, :, 3, 3] = p.init_speed_std ** 2
    new["mu"] = mu0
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
    new["x_born"] = z
    new["hits"] = 1
    new["hit_streak"] = 1
    new["hit_hist"] = 1
    new["confirmed"] = p.confirm_hits <= 1
    new["last_detection"] = js
    new["R_seen"] = R
    new["fs_age"] = FS_NEVER
    return new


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
    _tk.classify_rows(tab["x"], tab["P"], tab["llr"], tab["hits"], tab["fs_age"], tab["moving"],
                      tab["mv_count"], tab["st_count"], tab["d2"], p.motion_test == "lr",
                      float(p.lr_moving), float(p.lr_static), float(p.moving_chi2),
                      float(p.static_chi2), float(p.min_moving_speed), int(p.lr_skip),
                      int(p.fs_window), bool(p.fs_moving), float(p.fs_llr),
                      int(p.moving_scans), int(p.static_scans))



def approach(tab: np.ndarray, robot_pos: np.ndarray, robot_vel: np.ndarray,
             deadband: float) -> None:
    """Sign of the relative radial velocity: rate = (p - p_r) . (v - v_r) / |p - p_r|."""
    if tab.size == 0:
        return
    rp, rv = np.asarray(robot_pos, float), np.asarray(robot_vel, float)
    _tk.approach_rows(tab["x"], tab["radial_rate"], tab["approaching"], float(rp[0]),
                      float(rp[1]), float(rv[0]), float(rv[1]), float(deadband))


def continuations(tab: np.ndarray, new: np.ndarray, x_pred: np.ndarray, ext_t: np.ndarray,
                  reach: np.ndarray, p: TrackParams) -> tuple[np.ndarray, np.ndarray]:
    """Newborn rows that continue a lost track: (rows of ``tab``, rows of ``new``), pairs.

    A confirmed track that counted a miss this scan (not hidden, not merged: its detection
    fell outside the Mahalanobis gate, a leg that started or turned sharply) and a track
    born this scan within the Euclidean gate of its prediction (``gate_distance`` plus
    half their extents), within its reach (``max_obstacle_speed`` x the time since it was
    seen, ``reach``) and of its size (the association's size gate, both ways) are one
    object: the newborn takes the old id and is confirmed, the old row goes. Nearest pairs
    first, each row at most once."""
    if tab.size == 0 or new.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    lost = tab["confirmed"] & (tab["last_detection"] < 0) & (tab["misses"] > 0) \
        & ~tab["merged"]
    if not lost.any():
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    z = new["x"][:, :2]
    ext_n = np.where(new["score"] > 0, 2.0 * new["radius"], new["size"][:, 0])
    slack = 0.5 * (ext_t[:, None] + ext_n[None, :])
    d = np.hypot(z[None, :, 0] - x_pred[:, None, 0], z[None, :, 1] - x_pred[:, None, 1])
    j = np.hypot(z[None, :, 0] - tab["x_last"][:, None, 0],
                 z[None, :, 1] - tab["x_last"][:, None, 1])
    # of one size (the association's size gate, both ways: a leg does not continue a wall)
    alike = size_alike(ext_t[:, None], ext_n[None, :], p)
    ok = lost[:, None] & (d <= p.gate_distance + slack) & (j <= reach[:, None] + slack) & alike
    return greedy_pairs(ok, d)


def size_alike(ext_a: np.ndarray, ext_b: np.ndarray, p: TrackParams) -> np.ndarray:
    """The association's size gate both ways (broadcast extents, length unit): a leg does
    not continue a wall, nor a wall a leg."""
    return (ext_b <= p.size_ratio_gate * ext_a + p.size_gate_abs) \
        & (ext_a <= p.size_ratio_gate * ext_b + p.size_gate_abs)


def greedy_pairs(ok: np.ndarray, cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the admitted pairs ``ok`` (R, C), least ``cost`` first, each row
    and column at most once (ties in index order)."""
    rows: list[int] = []
    cols: list[int] = []
    for f in np.argsort(np.where(ok, cost, np.inf), axis=None, kind="stable"):
        r, c = divmod(int(f), ok.shape[1])
        if not ok[r, c]:
            break
        if r not in rows and c not in cols:
            rows.append(r)
            cols.append(c)
    return np.array(rows, np.intp), np.array(cols, np.intp)
