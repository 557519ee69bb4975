"""The paper's four-ring sensor model (section "Robot sensing"), derived from a scan.

Four circles R1 < R2 < R3 < R4 around the sensor (R4 = the scan's maximum range, R1 =
the minimum safe distance, R2 and R3 set or evenly spaced between) and four quadrants in
the world frame around the sensor: Q1 [0, 90), Q2 [90, 180], Q3 [-180, -90),
Q4 [-90, 0) degrees (indices 0..3).

Intersection points: where the outline of each detected obstacle meets each circle.
``outline`` (default): the fitted shape (circle, or the four edges of the box) intersected
with each circle analytically. ``profile``: where the range profile of the obstacle's
returns crosses each circle (consecutive returns on either side), interpolated in angle;
this sees only the visible side and never crosses R4 (returns lie inside R4).

The 0/1 sensor matrix (4 rings x 4 quadrants): 1 where an obstacle is in ring k of
quadrant q, i.e. a return lies in the annulus R_{k-1} <= r < R_k (R_0 = 0), or one of
its intersection points lies on circle k in that quadrant; 0 for free path. ``counts``
holds the intersection points per ring and quadrant.

The rule over two sampling periods (t - T and t), per obstacle:
* points unchanged -> static. To keep the rule meaningful on a moving robot, the outline
  seen at t - T is intersected again with the rings at the current sensor position
  (ego-motion compensation): a static obstacle then gives the same points.
* count of intersection points rising (with the rings where each was seen) ->
  approaching; falling -> receding; equal -> the change of the nearest distance decides.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .arrays import LazyModule, clip, stack
from .segmentation import Detections

HALF_PI = 0.5 * math.pi
_NEXT = np.array([1, 2, 3, 0])   # a box's corners: the next one counter-clockwise

_rk = LazyModule(f"{__package__}.rings_kernel")   # compiled kernels (numba), on first use


def ring_radii(range_max: float, r1: float | None = None, r2: float | None = None,
               r3: float | None = None, r1_frac: float = 0.2) -> np.ndarray:
    """R1 < R2 < R3 < R4 (length unit). R4 = range_max; R1 = r1 or r1_frac * range_max;
    R2, R3 given or evenly spaced between R1 and R4. Raises ValueError if not increasing."""
    R4 = float(range_max)
    R1 = float(r1) if r1 is not None else r1_frac * R4
    R2 = float(r2) if r2 is not None else R1 + (R4 - R1) / 3.0
    R3 = float(r3) if r3 is not None else R1 + 2.0 * (R4 - R1) / 3.0
    radii = np.array([R1, R2, R3, R4])
    if not (0.0 < R1 < R2 < R3 < R4):
        raise ValueError(f"ring radii must satisfy 0 < R1 < R2 < R3 < R4, got {radii.tolist()}")
    return radii


def quadrant(angle: np.ndarray) -> np.ndarray:
    """Quadrant index of world-frame bearings (rad): 0 [0, 90), 1 [90, 180], 2 [-180, -90),
    3 [-90, 0) degrees."""
    a = np.asarray(angle, dtype=float)
    if a.size and not (a.max() <= math.pi and a.min() >= -math.pi):   # NaN: as before
        a = np.where(a > math.pi, a - 2 * math.pi, a)
        a = np.where(a < -math.pi, a + 2 * math.pi, a)
    # [0, 90): 0, [90, 180]: 1, [-180, -90): 2, [-90, 0): 3
    q = np.where(a >= 0.0, (a >= HALF_PI).astype(np.intp), 3 - (a < -HALF_PI))
    q[a == -math.pi] = 1  # -180 and 180 are the same bearing: Q2 holds 180
    return q.astype(np.intp)


# ---------------------------------------------------------------------------- outlines
@dataclass(frozen=True)
class Outlines:
    """Fitted obstacle outlines, struct of arrays (K obstacles): circles or boxes."""

    centre: np.ndarray     # (K, 2)
    is_circle: np.ndarray  # (K,)
    radius: np.ndarray     # (K,)
    length: np.ndarray     # (K,) box side along theta
    width: np.ndarray      # (K,)
    theta: np.ndarray      # (K,)

    @property
    def k(self) -> int:
        return int(self.centre.shape[0])

    @staticmethod
    def of(dets: Detections) -> "Outlines":
        return Outlines(dets.centre.copy(), dets.is_circle.copy(), dets.radius.copy(),
                        dets.length.copy(), dets.width.copy(), dets.theta.copy())

    @staticmethod
    def concat(a: "Outlines", b: "Outlines") -> "Outlines":
        """The outlines of ``a`` then those of ``b``."""
        return Outlines(*(np.concatenate([getattr(a, f), getattr(b, f)]) for f in
                          ("centre", "is_circle", "radius", "length", "width", "theta")))


@dataclass(frozen=True)
class Crossings:
    """Intersection points: obstacle index, ring index (0..3), point (x, y), bearing."""

    obstacle: np.ndarray  # (P,)
    ring: np.ndarray      # (P,)
    xy: np.ndarray        # (P, 2)
    bearing: np.ndarray   # (P,) world frame, rad, seen from the sensor

    @property
    def quadrant(self) -> np.ndarray:
        return quadrant(self.bearing)

    def subset(self, keep: np.ndarray, shift: int = 0) -> "Crossings":
        """The points where ``keep``, obstacle indices lowered by ``shift``."""
        return Crossings(self.obstacle[keep] - shift, self.ring[keep], self.xy[keep],
                         self.bearing[keep])


def _crossings(obst: np.ndarray, ring: np.ndarray, xy: np.ndarray, origin: np.ndarray
               ) -> Crossings:
    b = np.arctan2(xy[:, 1] - origin[1], xy[:, 0] - origin[0]) if xy.size else np.zeros(0)
    return Crossings(obst.astype(np.intp), ring.astype(np.intp), xy.reshape(-1, 2), b)


def circle_crossings(centre: np.ndarray, radius: np.ndarray, origin: np.ndarray,
                     radii: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersections of K circles (centre, radius) with the rings around ``origin``.

    With d = |c - o| and phi the bearing of c: ring R meets the circle where
    |d - rho| <= R <= d + rho, at bearings phi +- alpha, cos alpha = (d^2 + R^2 - rho^2) / (2 d R).
    Returns (obstacle index, ring index, points (P, 2)); a tangent ring gives one point.
    """
    K = centre.shape[0]
    if K == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 2))
    dv = centre - origin
    d = np.hypot(dv[:, 0], dv[:, 1])[:, None]          # (K, 1)
    phi = np.arctan2(dv[:, 1], dv[:, 0])[:, None]
    rho = radius[:, None]
    R = radii[None, :]                                  # (1, 4)
    # law of cosines (d = 0: no crossing; the division is then by 1, and not used)
    cos_a = (d * d + R * R - rho * rho) / np.where(d > 0, 2.0 * d * R, 1.0)
    hit = (np.abs(cos_a) <= 1.0) & (d > 0)
    alpha = np.arccos(clip(cos_a, -1.0, 1.0))
    two = hit & (alpha > 1e-12)
    ki, ri = hit.nonzero()
    ki2, ri2 = two.nonzero()
    ang = np.concatenate([phi[ki, 0] + alpha[ki, ri], phi[ki2, 0] - alpha[ki2, ri2]])
    obst = np.concatenate([ki, ki2])
    ring = np.concatenate([ri, ri2])
    rr = radii[ring]
    pts = origin[None, :] + rr[:, None] * stack([np.cos(ang), np.sin(ang)], 1)
    return obst, ring, pts


def box_corners(centre: np.ndarray, length: np.ndarray, width: np.ndarray,
                theta: np.ndarray) -> np.ndarray:
    """(K, 4, 2) corners of oriented boxes, counter-clockwise."""
    c, s = np.cos(theta), np.sin(theta)
    hl, hw = 0.5 * length, 0.5 * width
    sx = np.array([1.0, -1.0, -1.0, 1.0])
    sy = np.array([1.0, 1.0, -1.0, -1.0])
    lx = hl[:, None] * sx[None, :]
    ly = hw[:, None] * sy[None, :]
    x = centre[:, 0:1] + c[:, None] * lx - s[:, None] * ly
    y = centre[:, 1:2] + s[:, None] * lx + c[:, None] * ly
    return stack([x, y], 2)


def box_crossings(centre: np.ndarray, length: np.ndarray, width: np.ndarray,
                  theta: np.ndarray, origin: np.ndarray, radii: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersections of K boxes' edges with the rings: on edge a -> b, points a + t (b - a)
    with |a + t (b - a) - o| = R, t in [0, 1) (a corner counts once)."""
    K = centre.shape[0]
    if K == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 2))
    A = box_corners(centre, length, width, theta)      # (K, 4, 2)
    g = A[:, _NEXT] - A                                # edge a -> b: g = b - a
    f = A - origin                                     # (K, 4, 2)
    fx, fy, gx, gy = f[..., 0], f[..., 1], g[..., 0], g[..., 1]
    qa = (gx * gx + gy * gy)[..., None]                # a = g.g
    qb = 2.0 * (fx * gx + fy * gy)[..., None]          # b = 2 f.g
    qc = (fx * fx + fy * fy)[..., None] - radii * radii  # c = f.f - R^2
    disc = qb * qb - 4.0 * qa * qc                     # (K, 4, 4 rings)
    sq = np.sqrt(np.maximum(disc, 0.0))
    den = np.where(qa > 0, 2.0 * qa, 1.0)
    # both roots at once: (2, K, 4 edges, 4 rings)
    t = stack([(-qb - sq) / den, (-qb + sq) / den])
    okd = (disc >= 0.0) & (qa > 0)
    m = okd & (t >= 0.0) & (t < 1.0)
    m[1] &= disc > 0.0
    w, k, e, r = m.nonzero()
    return k, r, A[k, e] + t[w, k, e, r][:, None] * g[k, e]


def outline_crossings(ol: Outlines, origin: np.ndarray, radii: np.ndarray) -> Crossings:
    """Intersection points of every outline with the rings around ``origin``: those of the
    circles (``circle_crossings``), then those of the boxes (``box_crossings``). Compiled
    (``rings_kernel.crossings_arrays``, numba, imported on the first call)."""
    obst, ring, xy, bearing = _rk.crossings_arrays(ol.centre, ol.is_circle, ol.radius, ol.length,
                                                   ol.width, ol.theta, origin, radii)
    return Crossings(obst, ring, xy, bearing)


def profile_crossings(dets: Detections, origin: np.ndarray, radii: np.ndarray) -> Crossings:
    """Where the range profile of each obstacle's returns crosses each ring: consecutive
    returns of one obstacle with ranges on either side of R, at the interpolated bearing."""
    xy = dets.xy
    if xy.shape[0] < 2:
        return _crossings(np.zeros(0), np.zeros(0), np.zeros((0, 2)), origin)
    lab = dets.clusters.label
    d = xy - origin
    rng = np.hypot(d[:, 0], d[:, 1])
    bea = np.arctan2(d[:, 1], d[:, 0])
    same = lab[1:] == lab[:-1]
    r0, r1 = rng[:-1, None], rng[1:, None]
    R = radii[None, :]
    cross = same[:, None] & ((r0 - R) * (r1 - R) < 0.0)
    i, k = np.nonzero(cross)
    t = (radii[k] - rng[i]) / (rng[i + 1] - rng[i])       # r = r0 + t (r1 - r0)
    db = np.angle(np.exp(1j * (bea[i + 1] - bea[i])))     # shortest bearing step
    b = bea[i] + t * db
    pts = origin[None, :] + radii[k][:, None] * np.stack([np.cos(b), np.sin(b)], axis=1)
    return _crossings(lab[i], k, pts, origin)


# ---------------------------------------------------------------------------- matrix
def sensor_matrix(dets: Detections, cr: Crossings, origin: np.ndarray, radii: np.ndarray,
                  polar: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(matrix, counts), each (4 rings, 4 quadrants): matrix 1 where a return lies in ring
    k's annulus [R_{k-1}, R_k) of quadrant q or an intersection point lies on circle k in
    quadrant q; counts: intersection points per ring and quadrant. ``polar``: the
    returns' distances and bearings from ``origin`` when the caller has them
    (``freespace_kernel.polar`` of ``dets.xy``). Compiled
    (``rings_kernel.sensor_matrix_arrays``)."""
    dist, bear = polar if polar is not None else (_NONE, _NONE)
    return _rk.sensor_matrix_arrays(dets.xy, cr.ring, cr.bearing, origin, radii, dist, bear)


_NONE = np.zeros(0)   # sensor_matrix: no distances and bearings given


def ring_features(cr: Crossings, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per obstacle: counts (K, 4) of intersection points on each ring and their mean
    point (K, 4, 2) (NaN where none). Compiled (``rings_kernel.features_arrays``)."""
    return _rk.features_arrays(cr.obstacle, cr.ring, cr.xy, int(k))


def nearest_distance(ol: Outlines, origin: np.ndarray) -> np.ndarray:
    """(K,) distance from ``origin`` to each outline (0 inside), length unit. Compiled
    (``rings_kernel.nearest_arrays``)."""
    return _rk.nearest_arrays(ol.centre, ol.is_circle, ol.radius, ol.length, ol.width, ol.theta,
                              origin)


# ---------------------------------------------------------------------------- the rule
STATIC, APPROACHING, RECEDING, UNKNOWN = "static", "approaching", "receding", "unknown"
_VERDICTS = (UNKNOWN, STATIC, APPROACHING, RECEDING)   # codes of rings_kernel.rule_arrays


def ring_rule(n_prev_ego: np.ndarray, m_prev_ego: np.ndarray, n_cur: np.ndarray,
              m_cur: np.ndarray, total_prev: np.ndarray, near_prev: np.ndarray,
              near_cur: np.ndarray, tolerance: float) -> tuple[list[str], np.ndarray]:
    """The paper's rule for J obstacles seen at t - T and at t.

    ``n_prev_ego`` / ``m_prev_ego`` (J, 4) / (J, 4, 2): counts and mean points of the
    outline seen at t - T intersected with the rings at t; ``n_cur`` / ``m_cur`` the same
    for the outline seen at t; ``total_prev`` (J,): intersection points at t - T with the
    rings of t - T; ``near_prev`` / ``near_cur``: nearest distance to the sensor then and
    now. Returns the verdicts and ``approaching`` (J,) booleans.

    Static: same count on every ring and every ring's mean point within ``tolerance``.
    Approaching / receding: total count now above / below total_prev; when equal, nearest
    distance now below / above then (by more than the tolerance, else receding=False).
    """
    J = n_cur.shape[0]
    if J == 0:
        return [], np.zeros(0, bool)
    same_n = (n_prev_ego == n_cur).all(axis=1)
    shift = np.hypot(*(m_prev_ego - m_cur).transpose(2, 0, 1))  # (J, 4)
    shift = np.where(n_cur > 0, shift, 0.0)
    unchanged = same_n & (shift <= tolerance).all(axis=1)
    total_cur = n_cur.sum(axis=1)
    rising = total_cur > total_prev
    falling = total_cur < total_prev
    closer = near_cur < near_prev - tolerance
    approaching = rising | (~falling & closer)
    verdicts = [STATIC if u else (APPROACHING if a else RECEDING)
                for u, a in zip(unchanged.tolist(), approaching.tolist())]
    return verdicts, approaching


@dataclass
class RingFrame:
    """What the ring sensor keeps of one scan: its detections and outlines, the sensor
    origin, each obstacle's intersection count with that scan's rings, and its nearest
    distance; the rings and the per-ring features (counts, mean points) of that scan, which
    are those of the earlier outlines seen from a sensor that has not moved."""

    dets: Detections
    outlines: Outlines
    origin: np.ndarray
    total: np.ndarray      # (K,)
    near: np.ndarray       # (K,)
    radii: np.ndarray | None = None   # (4,)
    n: np.ndarray | None = None       # (K, 4)
    mean: np.ndarray | None = None    # (K, 4, 2)

    def seen_from(self, origin: np.ndarray, radii: np.ndarray) -> bool:
        """Were these features taken with the same rings around the same origin?"""
        return (self.n is not None and origin.tobytes() == self.origin.tobytes()
                and radii.tobytes() == self.radii.tobytes())


@dataclass
class RingResult:
    radii: np.ndarray
    matrix: np.ndarray
    counts: np.ndarray
    crossings: Crossings
    verdicts: list[str]        # per detection of this scan
    approaching: np.ndarray    # (K,) per detection
    codes: np.ndarray | None = None   # (K,) int64 the verdicts as tracks.RING_CODES


class RingSensor:
    """Keeps the last ``period_scans`` scans and applies the rule between the current
    scan and the one ``period_scans`` before (the two sampling periods). Detections are
    matched to the earlier scan's obstacles by nearest centre within ``match_gate``
    (length unit)."""

    def __init__(self, period_scans: int = 5, tolerance: float = 0.5, match_gate: float = 5.0,
                 method: str = "outline", r1: float | None = None, r2: float | None = None,
                 r3: float | None = None, r1_frac: float = 0.2):
        if method not in ("outline", "profile"):
            raise ValueError("ring method must be outline or profile")
        self.period = max(1, int(period_scans))
        self.tolerance = float(tolerance)
        self.match_gate = float(match_gate)
        self.method = method
        self.r = (r1, r2, r3, r1_frac)
        self.history: deque[RingFrame] = deque(maxlen=self.period)

    def reset(self) -> None:
        self.history.clear()

    def radii(self, range_max: float) -> np.ndarray:
        r1, r2, r3, frac = self.r
        return ring_radii(range_max, r1, r2, r3, frac)

    def crossings(self, dets: Detections, ol: Outlines, origin: np.ndarray,
                  radii: np.ndarray) -> Crossings:
        """Intersection points of ``dets`` with the rings around ``origin``."""
        if self.method == "profile":
            return profile_crossings(dets, origin, radii)
        return outline_crossings(ol, origin, radii)

    def step(self, dets: Detections, range_max: float,
             polar: tuple[np.ndarray, np.ndarray] | None = None) -> RingResult:
        """The ring sensor of this scan's detections (``polar``: the distances and
        bearings of ``dets.xy`` from ``dets.origin`` when the caller has them)."""
        origin = dets.origin
        radii = self.radii(range_max)
        ol = Outlines.of(dets)
        ready = len(self.history) >= self.period and ol.k and self.history[0].outlines.k
        # a sensor that has not moved sees the earlier outlines as it saw them then
        still = bool(ready) and self.history[0].seen_from(origin, radii)
        pcr = None
        if ready and self.method == "outline" and not still:
            # the earlier outlines meet the rings where the sensor is now: one call for both
            prev_ol = self.history[0].outlines
            both = outline_crossings(Outlines.concat(ol, prev_ol), origin, radii)
            cur = both.obstacle < ol.k
            cr = both.subset(cur)
            pcr = both.subset(~cur, shift=ol.k)
        else:
            cr = self.crossings(dets, ol, origin, radii)
        matrix, counts = sensor_matrix(dets, cr, origin, radii, polar)
        n_cur, m_cur = ring_features(cr, ol.k)
        near_cur = nearest_distance(ol, origin)
        verdicts = [UNKNOWN] * ol.k
        approaching = np.zeros(ol.k, bool)
        code = np.zeros(ol.k, np.int64)
        if ready:
            prev = self.history[0]  # the scan period_scans before this one
            jprev = _rk.match_arrays(ol.centre, prev.outlines.centre, self.match_gate)
            if (jprev >= 0).any():
                # the earlier obstacles, seen from where the sensor is now
                if still:
                    n_pe, m_pe = prev.n, prev.mean
                else:
                    if pcr is None:
                        pcr = self.crossings(prev.dets, prev.outlines, origin, radii)
                    n_pe, m_pe = ring_features(pcr, prev.outlines.k)
                code, approaching = _rk.rule_arrays(jprev, n_pe, m_pe, n_cur, m_cur, prev.total,
                                                    prev.near, near_cur, self.tolerance)
                verdicts = [_VERDICTS[c] for c in code.tolist()]
        self.history.append(RingFrame(dets, ol, origin.copy(), n_cur.sum(axis=1), near_cur,
                                      radii, n_cur, m_cur))
        return RingResult(radii, matrix, counts, cr, verdicts, approaching, code)
