"""What a trajectory planner knows of the world, as arrays: tracked movers predicted over a
horizon with an uncertainty that grows with time, static geometry as points (a KD-tree,
``scipy.spatial.cKDTree``), and the geofence; signed distances vectorised over
candidates x samples (x obstacles).

Lengths in the scene's unit, times in s. Every shape is a *rounded box*: half extents h
along its own axes, rotation theta, rounding radius r; a circle is h = 0, a box r = 0, so
one expression serves both (signed distance of the box, minus r).

Prediction of mover m at time t ahead of the odometry (constant velocity, reflected off
the geofence as the world bounces its obstacles)::

    c_m(t) = fold(c_m + v_m t)                     (centre)
    s_m(t) = sqrt(lam_max(P_m) + lam_max(V_m) t^2)   (1-sigma, P / V: pos_cov / vel_cov)
    i_m(t) = min(cap, k s_m(t) + f |v_m| t)         (inflation: k-sigma + manoeuvre allowance)

A static point q_s (the scan's static returns, remembered) is a disc of radius
``k static_sigma``. :func:`ttc` gives the time to contact at constant relative velocity.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import chain

import numpy as np
from scipy.spatial import cKDTree

from shared.messages import Bounds, ObstacleList
from shared.trusted_rows import kept_array

from .obstacle_table import table


def lam_max(cov: np.ndarray) -> np.ndarray:
    """Largest eigenvalue (M,) of 2x2 symmetric matrices given row major (M, 4)."""
    cov = np.asarray(cov, float).reshape(-1, 4)
    a, b, d = cov[:, 0], 0.5 * (cov[:, 1] + cov[:, 2]), cov[:, 3]
    return np.maximum(0.5 * (a + d) + np.sqrt((0.5 * (a - d)) ** 2 + b * b), 0.0)


def fold(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Reflect x into [lo, hi] (a mirror bounce off both walls; lo <= hi elementwise)."""
    span = np.maximum(hi - lo, 1e-12)
    u = np.mod(x - lo, 2.0 * span)
    return lo + np.where(u > span, 2.0 * span - u, u)


def rounded_box_sdf(d: np.ndarray, h: np.ndarray, cos: np.ndarray, sin: np.ndarray,
                    r: np.ndarray) -> np.ndarray:
    """Signed distance of offsets d (..., 2) (point - centre) to rounded boxes of half
    extents h (..., 2), rotation cos/sin (...), rounding r (...); all broadcast."""
    lx = np.abs(cos * d[..., 0] + sin * d[..., 1]) - h[..., 0]       # R(-theta) d
    ly = np.abs(-sin * d[..., 0] + cos * d[..., 1]) - h[..., 1]
    out = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0)) + np.minimum(np.maximum(lx, ly), 0.0)
    return out - r


def fence_sdf(points: np.ndarray, fence: Bounds | None) -> np.ndarray:
    """Distance (...) from points (..., 2) to the nearest geofence wall, positive inside;
    +inf without a geofence."""
    if fence is None:
        return np.full(points.shape[:-1], np.inf)
    x, y = points[..., 0], points[..., 1]
    return np.minimum(np.minimum(x - fence.xmin, fence.xmax - x),
                      np.minimum(y - fence.ymin, fence.ymax - y))


@dataclass
class Movers:
    """Tracked obstacles at the odometry time: centres c (M, 2), velocities v (M, 2),
    half extents h (M, 2), rotations theta (M,), rounding r (M,), position and velocity
    variances var_p, var_v (M,) (largest eigenvalue, length unit^2, (length unit/s)^2)."""

    c: np.ndarray
    v: np.ndarray
    h: np.ndarray
    theta: np.ndarray
    r: np.ndarray
    var_p: np.ndarray
    var_v: np.ndarray
    static: np.ndarray        # (M,) bool: the tracker calls it static

    @classmethod
    def empty(cls) -> "Movers":
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return cls(z2, z2, z2, z1, z1, z1, z1, np.zeros(0, bool))

    @classmethod
    def from_message(cls, msg: ObstacleList | None, t0: float,
                     use_unconfirmed: bool = True, velocity_hits: int = 0,
                     moving_only: bool = False) -> "Movers":
        """The tracks of ``msg`` extrapolated from its stamp to t0 (s): x + v (t0 - stamp).
        A moving track detected in fewer than ``velocity_hits`` scans has a heading that
        is not known yet (a velocity from two centroids of a leg that swings and stands):
        it stays where it is seen, its speed (squared) added to its velocity variance, so
        it may move any way at that speed (hits 0: not said, followed). ``moving_only``:
        without the tracks the tracker calls static (``select(~static)``)."""
        if msg is None:
            return cls.empty()
        from . import obstacles_kernel

        got = obstacles_kernel.movers_from_table(table(msg), float(t0 - msg.stamp),
                                                 bool(use_unconfirmed), int(velocity_hits),
                                                 bool(moving_only))
        return cls(*got) if len(got[4]) else cls.empty()

    def __len__(self) -> int:
        return len(self.r)

    def select(self, keep: np.ndarray) -> "Movers":
        return Movers(self.c[keep], self.v[keep], self.h[keep], self.theta[keep], self.r[keep],
                      self.var_p[keep], self.var_v[keep], self.static[keep])

    @property
    def extent(self) -> np.ndarray:
        """Circumradius (M,) of each shape, length unit."""
        return np.hypot(self.h[:, 0], self.h[:, 1]) + self.r

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.v[:, 0], self.v[:, 1])

    def near(self, p: np.ndarray, reach: float, horizon: float) -> "Movers":
        """Those whose surface can come within ``reach`` of p within ``horizon`` s."""
        gap = np.hypot(*(self.c - p[None]).T) - self.extent - self.speed * horizon
        return self.select(gap <= reach)

    def inflation(self, t: np.ndarray, k_sigma: float, manoeuvre: float,
                  cap: float) -> np.ndarray:
        """i_m(t) (J, M): k-sigma of pos_cov + vel_cov t^2, plus manoeuvre |v| t, capped."""
        t = np.asarray(t, float)[:, None]
        s = np.sqrt(self.var_p[None] + self.var_v[None] * t * t)
        return np.minimum(k_sigma * s + manoeuvre * self.speed[None] * t, cap)

    def centres(self, t: np.ndarray, fence: Bounds | None) -> np.ndarray:
        """Predicted centres (J, M, 2) at times t (J,), reflected off the geofence."""
        C = self.c[None] + np.asarray(t, float)[:, None, None] * self.v[None]
        if fence is None or not len(self):
            return C
        half = np.abs(self.h) + self.r[:, None]                       # axis-aligned reach (approx.)
        lo = np.array([fence.xmin, fence.ymin])[None] + half
        hi = np.maximum(np.array([fence.xmax, fence.ymax])[None] - half, lo)
        moving = (self.speed > 0.0)[None, :, None]
        return np.where(moving, fold(C, lo[None], hi[None]), C)

    def predict(self, t: np.ndarray, inflate: np.ndarray,
                fence: Bounds | None = None) -> "Prediction":
        """The movers at times t (J,), inflated by ``inflate`` (J, M)."""
        C, r = self.centres(t, fence), self.r[None] + inflate
        return Prediction(C=C, r=r, h=self.h, cos=np.cos(self.theta), sin=np.sin(self.theta))

    def sdf(self, Q: np.ndarray, t: np.ndarray, inflate: np.ndarray,
            fence: Bounds | None = None) -> np.ndarray:
        """Signed distance (N, J) from candidate samples Q (N, J, 2) at times t (J,) to the
        nearest mover predicted at t and inflated by ``inflate`` (J, M); +inf if none."""
        return self.predict(t, inflate, fence).sdf(Q)


@dataclass
class Prediction:
    """Movers predicted at J times: centres C (J, M, 2), rounding r (J, M) (radius +
    inflation), half extents h (M, 2), cos / sin of their rotations (M,).

    :meth:`prune` keeps only the (time, mover) pairs that can matter to samples within a
    known distance of a point (a robot's reach at each time): distances are then computed
    for those pairs alone, one rounded-box expression for circles and boxes alike."""

    C: np.ndarray
    r: np.ndarray
    h: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    pairs: tuple | None = None          # (j, m) of the kept pairs, sorted by j; see prune

    def prune(self, p: np.ndarray, reach: np.ndarray, beyond: float) -> "Prediction":
        """Keep the pairs (j, m) whose surface can come within ``beyond`` of a sample
        within ``reach[j]`` of p at time j (distances past ``beyond`` then read +inf)."""
        ext = np.hypot(self.h[:, 0], self.h[:, 1])[None] + self.r            # (J, M)
        gap = np.hypot(self.C[..., 0] - p[0], self.C[..., 1] - p[1]) - ext - np.asarray(reach)[:, None]
        jj, mm = np.nonzero(gap <= beyond)                                  # row major: j sorted
        return Prediction(self.C, self.r, self.h, self.cos, self.sin, pairs=(jj, mm))

    def sdf(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance (N, J) from samples Q (N, J, 2) (sample j at time j) to the
        nearest predicted mover (of the kept pairs after :meth:`prune`); +inf if none."""
        N, J = Q.shape[:2]
        out = np.full((N, J), np.inf)
        jj, mm = self.pairs if self.pairs is not None else np.nonzero(np.ones(self.r.shape, bool))
        if not len(jj):
            return out
        d = Q[:, jj] - self.C[jj, mm][None]                                  # (N, P, 2)
        c, s = self.cos[mm], self.sin[mm]
        lx = np.abs(c * d[..., 0] + s * d[..., 1]) - self.h[mm, 0]
        ly = np.abs(c * d[..., 1] - s * d[..., 0]) - self.h[mm, 1]
        v = (np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
             + np.minimum(np.maximum(lx, ly), 0.0) - self.r[jj, mm])
        starts = np.flatnonzero(np.r_[True, jj[1:] != jj[:-1]])
        out[:, jj[starts]] = np.minimum.reduceat(v, starts, axis=1)
        return out


def ttc(p: np.ndarray, w: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Time to contact (...) of relative positions p (..., 2) moving at relative velocity
    w (..., 2) with contact distance r (...): the least tau >= 0 with |p + w tau| = r;
    0 if already within r, +inf if never."""
    a = np.einsum("...i,...i->...", w, w)
    b = 2.0 * np.einsum("...i,...i->...", p, w)
    c = np.einsum("...i,...i->...", p, p) - r * r
    disc = b * b - 4.0 * a * c
    ok = (disc >= 0.0) & (b < 0.0) & (a > 0.0)
    tau = np.where(ok, (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * np.where(a > 0, a, 1.0)), np.inf)
    return np.where(c <= 0.0, 0.0, tau)


class StaticPoints:
    """Static geometry as remembered points: each static return (and points sampled along
    static segments) is kept once per cell of ``resolution`` (length unit), with its own
    1-sigma; a later return in the cell with a smaller sigma (seen from closer) replaces
    it. At most ``max_points`` (the oldest go first). Distances via a KD-tree of the
    points near the robot, rebuilt once per cycle (:meth:`local`)."""

    def __init__(self, resolution: float, max_points: int = 50_000):
        self.resolution = float(resolution)
        self.max_points = int(max_points)
        self.cells: dict[tuple[int, int], tuple[float, float, float]] = {}   # x, y, sigma
        self.sigma = 0.0            # the largest sigma ever given
        self.tree: cKDTree | None = None
        self.tree_sigma = np.zeros(0)
        self.version = 0            # bumps when a cell gets or loses its point
        self._array: np.ndarray | None = None
        self._stale = True

    def __len__(self) -> int:
        return len(self.cells)

    def clear(self) -> None:
        self.cells.clear()
        self.tree = None
        self.version += 1
        self._stale = True

    def add(self, points: np.ndarray, sigma: float | np.ndarray = 0.0) -> int:
        """Remember points (P, 2) of 1-sigma ``sigma`` (scalar or (P,)); returns how many
        new cells they filled."""
        pts = np.asarray(points, float).reshape(-1, 2)
        sig = np.broadcast_to(np.asarray(sigma, float), (len(pts),))
        ok = np.isfinite(pts).all(axis=1)
        pts, sig = pts[ok], sig[ok]
        if not len(pts):
            return 0
        self.sigma = max(self.sigma, float(sig.max()))
        keys = np.floor(pts / self.resolution).astype(np.int64)
        order = np.lexsort((sig, keys[:, 1], keys[:, 0]))           # per cell, least sigma first
        ks = keys[order]
        first = order[np.r_[True, (ks[1:] != ks[:-1]).any(axis=1)]]
        new = 0
        for k in first.tolist():                                     # loop over cells seen
            key = (int(keys[k, 0]), int(keys[k, 1]))
            old = self.cells.get(key)
            if old is None or sig[k] < old[2]:
                self.cells[key] = (float(pts[k, 0]), float(pts[k, 1]), float(sig[k]))
                self._stale = True
                new += old is None
        while len(self.cells) > self.max_points:
            self.cells.pop(next(iter(self.cells)))
        if new:
            self.version += 1
        return new

    def _table(self) -> np.ndarray:
        if self._stale or self._array is None:
            self._array = np.array(list(self.cells.values()), float).reshape(-1, 3)
            self._stale = False
        return self._array

    def array(self) -> np.ndarray:
        """The remembered points (P, 2)."""
        return self._table()[:, :2]

    def sigmas(self) -> np.ndarray:
        """Their 1-sigmas (P,)."""
        return self._table()[:, 2]

    def forget_seen_free(self, sensor: np.ndarray, reach: float, view: "ScanView",
                         tol: float, near: float) -> int:
        """Forget the remembered points the scan saw through: within ``reach`` of the
        sensor (x, y) and farther than ``near``, whose bearing (and both neighbouring
        bearings) of ``view`` returned nothing closer than the point plus ``tol`` (a
        first return beyond it, or none inside the field of view). A mover once taken
        for static leaves no wall behind. Returns how many were forgotten."""
        if not self.cells or view is None:
            return 0
        pts = self.array()
        d = np.hypot(pts[:, 0] - sensor[0], pts[:, 1] - sensor[1])
        cand = np.flatnonzero((d <= reach) & (d > near))
        if not len(cand):
            return 0
        free = view.seen_through(pts[cand], d[cand] + tol)
        if not free.any():
            return 0
        keys = list(self.cells.keys())
        for k in cand[free].tolist():
            del self.cells[keys[k]]
        self.tree = None
        self.version += 1
        self._stale = True
        return int(free.sum())

    def local(self, p: np.ndarray, reach: float) -> None:
        """Build the KD-tree of the points within ``reach`` of p (None if there are none)."""
        tab = self._table()
        if len(tab):
            tab = tab[np.hypot(tab[:, 0] - p[0], tab[:, 1] - p[1]) <= reach]
        self.tree = cKDTree(tab[:, :2]) if len(tab) else None
        self.tree_sigma = np.append(tab[:, 2], 0.0)                    # [-1]: none in range

    def sdf(self, Q: np.ndarray, k_sigma: float, upper: float) -> np.ndarray:
        """Distance (...) from points Q (..., 2) to the nearest local static point minus
        k_sigma x that point's sigma; ``upper``: beyond this the answer is +inf (faster)."""
        shape = Q.shape[:-1]
        if self.tree is None:
            return np.full(shape, np.inf)
        d, i = self.tree.query(Q.reshape(-1, 2), k=1, distance_upper_bound=upper)
        return (d - k_sigma * self.tree_sigma[i]).reshape(shape)


class SeenMap:
    """Static returns remembered in the world frame where the laser does not look now:
    each obstacle list keeps, of what was remembered, only the points within its range
    and outside its field of view (what the laser can see now, it says; what is out of
    range cannot be near), and adds its own returns; at most ``max_points`` (the newest
    kept). With a field of view all round this is the list's returns alone."""

    def __init__(self, max_points: int = 20_000):
        from .view_kernels import warm_blind

        self.max_points = int(max_points)
        self.points = np.zeros((0, 2))
        warm_blind()                        # its compiled test loaded once per process

    def update(self, msg: ObstacleList, now: np.ndarray) -> np.ndarray:
        """Fold in the list's static returns ``now`` (P, 2); the points known (Q, 2)."""
        kept = self.points[:0]
        sp = msg.sensor_pose
        if len(self.points) and sp is not None and msg.range_max > 0.0 and len(msg.fov) == 2 \
                and msg.fov[1] - msg.fov[0] < 2.0 * math.pi:
            from .view_kernels import blind_near                      # compiled: the same bits
            P = np.ascontiguousarray(self.points, float)
            kept = self.points[blind_near(P, float(sp.x), float(sp.y), float(sp.theta),
                                          float(msg.fov[0]), float(msg.fov[1] - msg.fov[0]),
                                          float(msg.range_max))]
        self.points = np.concatenate([now.reshape(-1, 2), kept])[:self.max_points]
        return self.points


class ExactPoints:
    """Static returns as they are (no cells, no sigma): the newest scan's and those
    remembered where the sensor does not look now (:class:`SeenMap`), the same points the
    command guard checks against; the cell memory (:class:`StaticPoints`) keeps one point
    per cell and so can miss a corner by up to a cell. Same queries as StaticPoints."""

    def __init__(self, points: np.ndarray):
        self.points = np.asarray(points, float).reshape(-1, 2)
        self.tree = None

    def local(self, p: np.ndarray, reach: float) -> None:
        P = self.points
        P = P[np.hypot(P[:, 0] - p[0], P[:, 1] - p[1]) <= reach] if len(P) else P
        self.tree = cKDTree(P) if len(P) else None

    def sdf(self, Q: np.ndarray, upper: float) -> np.ndarray:
        """Distance (...) from Q (..., 2) to the nearest local point; +inf past ``upper``."""
        if self.tree is None:
            return np.full(Q.shape[:-1], np.inf)
        d, _ = self.tree.query(Q.reshape(-1, 2), k=1, distance_upper_bound=upper)
        return d.reshape(Q.shape[:-1])


class ScanView:
    """What one scan saw, per bearing bin from the sensor: the first return's range.

    The planner does not get the scan itself; the obstacle list carries its returns that
    are static (``static_points``) and the tracks (a track hides what is behind it: its
    bins get the range of its near side, ``dist - extent``). Bins are ``bin_w`` rad wide
    (two beam spacings, estimated from the returns); a bin with no return is *empty*, and
    counts as seen through to the range only inside the field of view ``half_fov`` (rad,
    about the sensor heading, estimated from where returns ever came)."""

    def __init__(self, sensor: np.ndarray, theta: float, returns: np.ndarray,
                 discs: np.ndarray, bin_w: float, half_fov: float, range_max: float):
        self.s, self.theta = np.asarray(sensor, float), float(theta)
        self.n = max(int(math.ceil(2.0 * math.pi / max(bin_w, 1e-6))), 8)
        self.bin_w = 2.0 * math.pi / self.n
        self.half_fov, self.range_max = float(half_fov), float(range_max)
        first = np.full(self.n, np.inf)
        E = np.asarray(returns, float).reshape(-1, 2)
        if len(E):
            r = np.hypot(E[:, 0] - self.s[0], E[:, 1] - self.s[1])
            np.minimum.at(first, self._bin(E), r)
        D = np.asarray(discs, float).reshape(-1, 3)                    # x, y, extent
        for x, y, e in D.tolist():                                      # loop over tracks
            dist = math.hypot(x - self.s[0], y - self.s[1])
            if dist <= e:
                first[:] = np.minimum(first, 0.0)                       # the sensor is inside
                continue
            half = math.asin(min(1.0, e / dist)) + self.bin_w
            a = math.atan2(y - self.s[1], x - self.s[0])
            k = np.arange(int(math.floor((a - half) / self.bin_w)),
                          int(math.floor((a + half) / self.bin_w)) + 1) % self.n
            first[k] = np.minimum(first[k], dist - e)
        self.first = first

    def _bin(self, Q: np.ndarray) -> np.ndarray:
        a = np.arctan2(Q[:, 1] - self.s[1], Q[:, 0] - self.s[0])
        return np.floor(a / self.bin_w).astype(int) % self.n

    def seen_through(self, Q: np.ndarray, rng: np.ndarray) -> np.ndarray:
        """(len(Q),) True where the scan saw past points Q at ranges ``rng`` in their bin
        and both neighbours: no first return closer, and (if no return) inside the field
        of view and the range."""
        k = self._bin(Q)
        a = np.arctan2(Q[:, 1] - self.s[1], Q[:, 0] - self.s[0]) - self.theta
        rel = np.abs((a + math.pi) % (2.0 * math.pi) - math.pi)
        in_view = (rel <= self.half_fov - self.bin_w) & (rng <= self.range_max)
        ok = np.ones(len(Q), bool)
        for dk in (-1, 0, 1):
            f = self.first[(k + dk) % self.n]
            ok &= np.where(np.isfinite(f), f > rng, in_view)
        return ok


def beam_spacing(returns: np.ndarray, sensor: np.ndarray) -> float:
    """An estimate of the angle (rad) between neighbouring beams: the lower quartile of
    the positive bearing gaps between the returns; inf with fewer than 8 returns."""
    E = np.asarray(returns, float).reshape(-1, 2)
    if len(E) < 8:
        return math.inf
    a = np.sort(np.arctan2(E[:, 1] - sensor[1], E[:, 0] - sensor[0]))
    g = np.diff(a)
    g = g[g > 1e-9]
    return float(np.quantile(g, 0.25)) if len(g) >= 4 else math.inf


def segment_points(segments: np.ndarray, spacing: float) -> np.ndarray:
    """Points (P, 2) every ``spacing`` along segments (S, 4) [x1, y1, x2, y2], ends included
    (at most 1000 intervals a segment): compiled (``obstacles_kernel.segment_points``), the
    bits of :func:`segment_points_numpy` (which non-finite segments take)."""
    S = np.ascontiguousarray(segments, dtype=float).reshape(-1, 4)
    if not len(S):
        return np.zeros((0, 2))
    if not (np.isfinite(S).all() and math.isfinite(spacing)):
        return segment_points_numpy(S, spacing)
    from . import obstacles_kernel

    return obstacles_kernel.segment_points(S, float(spacing))


def segment_points_numpy(segments: np.ndarray, spacing: float) -> np.ndarray:
    """:func:`segment_points` vectorised in numpy over all segments."""
    S = np.asarray(segments, float).reshape(-1, 4)
    if not len(S):
        return np.zeros((0, 2))
    L = np.hypot(S[:, 2] - S[:, 0], S[:, 3] - S[:, 1])
    n = np.clip(np.ceil(L / max(spacing, 1e-12)), 1, 1000).astype(int)   # intervals
    seg = np.repeat(np.arange(len(S)), n + 1)
    start = np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
    f = ((np.arange(len(seg)) - start) / n[seg])[:, None]               # 0 .. 1 per segment
    return S[seg, :2] + f * (S[seg, 2:] - S[seg, :2])


def static_returns(msg: ObstacleList, spacing: float) -> np.ndarray:
    """The static geometry of an obstacle list as points (P, 2): its static points and
    points along its static segments (made per call: kept for the message, as the tracks'
    table is, the thousands of points of a cluttered scene cost more in memory traffic
    than a second read saves)."""
    pts = _pairs(msg.static_points, 2)
    if msg.static_segments:
        pts = np.concatenate([pts, segment_points(_pairs(msg.static_segments, 4), spacing)])
    return pts


def _pairs(rows: list, k: int) -> np.ndarray:
    """A message's list of k-lists of floats as an (n, k) array (``np.asarray(rows,
    float).reshape(-1, k)``, read flat when every row has k values: 2-3x faster; rows a
    core of this process made from an array, ``shared.trusted_rows``: a copy of it)."""
    kept = kept_array(rows)
    if kept is not None and kept.ndim == 2 and kept.shape[1] == k:
        return kept.copy()
    if rows and set(map(len, rows)) == {k}:
        return np.fromiter(chain.from_iterable(rows), float, k * len(rows)).reshape(-1, k)
    return np.asarray(rows, float).reshape(-1, k)


def robot_reach(vmax: float, horizon: float, radius: float) -> float:
    """How far (length unit) the robot's surface can get within the horizon."""
    return vmax * horizon + radius + math.ulp(1.0)


def point_sigmas(points: np.ndarray, msg: ObstacleList) -> np.ndarray:
    """1-sigma (P,) of each static return: ``static_sigma`` is the largest among the
    scan's returns (range noise grows with range), so a return at range r gets
    static_sigma x r / r_far (r_far: the farthest return); all static_sigma without a
    sensor pose. The near returns, the ones the robot must clear, are then not inflated
    by the far ones' noise."""
    P = np.asarray(points, float).reshape(-1, 2)
    sp = msg.sensor_pose
    if sp is None or not len(P):
        return np.full(len(P), msg.static_sigma)
    r = np.hypot(P[:, 0] - sp.x, P[:, 1] - sp.y)
    return msg.static_sigma * r / max(float(r.max()), 1e-300)


def blind_cone(obstacles: ObstacleList | None) -> tuple[float, float] | None:
    """(axis, half-angle) in rad, world frame, of the sector the list's sensor does not
    see (the list's ``fov`` about its sensor heading); None when it sees all round or the
    list does not say."""
    if obstacles is None or obstacles.sensor_pose is None or len(obstacles.fov) != 2:
        return None
    a0, a1 = obstacles.fov
    half_fov = 0.5 * (a1 - a0)
    if half_fov >= math.pi - 1e-9:
        return None
    return obstacles.sensor_pose.theta + 0.5 * (a0 + a1) + math.pi, math.pi - half_fov


def blind_depth(d: np.ndarray, cone: tuple[float, float]) -> np.ndarray:
    """How far (...) offsets d (..., 2) from the sensor lie inside the blind cone (axis,
    half-angle): the distance to its boundary rays, 0 outside."""
    axis, alpha = cone
    n = np.hypot(d[..., 0], d[..., 1])
    ang = np.abs((np.arctan2(d[..., 1], d[..., 0]) - axis + math.pi) % (2.0 * math.pi) - math.pi)
    return np.where(ang < alpha, n * np.sin(np.minimum(alpha - ang, 0.5 * math.pi)), 0.0)
