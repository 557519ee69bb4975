"""Prepared obstacle sets: signed distances from many points at many times in one go.

A :class:`PreparedSet` holds every circle and box of a planning cycle at T given times
(built once per cycle by ``ObstacleSet.prepare_cycle``), flattened time-major: column t holds
the obstacles as they are at time t. :meth:`PreparedSet.sdf_at` answers, for points
(P, Q, 2) and a column per query column (Q,), the signed distance from point (p, q) to
the nearest obstacle of its column: (P, Q), negative inside. One array expression over
points x columns x obstacles per shape replaces a Python loop over times or obstacles.

Exactness. Each point-obstacle distance is the same expression, element by element, as
``shared.geometry.circle_sdf`` / ``box_sdf`` (so the same bits), and the minimum over
obstacles does not depend on their order. Before that, obstacles that cannot be the
nearest are left out per query column (:meth:`PreparedSet.pairs`, kept by a planning
cycle for all its swarm's evaluations): all points of a column lie in a disc
(centre c, radius rho, the half diagonal of their bounding box), an obstacle's distance
from any of them is at least |c - o| - rho - r_out (r_out: its circumradius, radius or
half diagonal, plus inflation) and at most |c - o| + rho - r_in (r_in: its inradius,
radius or smaller half extent, plus inflation); an obstacle whose lower bound exceeds the
smallest upper bound of the column (with a relative slack of 1e-8 for rounding) is never
the minimum, so leaving it out changes no result, not even its last bit. Each evaluation
culls the cycle's pairs again for the disc of its own points (:class:`Pairs`, compiled:
services/planner/kernels.py), first with sqrt(x^2 + y^2) in place of hypot, then exactly
where it matters. tests/planner/test_prepared.py checks all of it against the
per-obstacle loop, bit for bit; :meth:`PreparedSet.exact_sdf_at` is the plain numpy
computation (the reference, and the path of non-finite inputs).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

CULL_MIN_POINTS = 4     # culling pays when a column has at least this many points ...
CULL_MIN_OBSTACLES = 2  # ... and this many obstacles
SLACK = 1e-8            # relative slack of the culling bounds (rounding), of the scene's size
PLAIN_MAX = 4096        # point-obstacle pairs up to which one call does them all plainly


def circle_dist(px: np.ndarray, py: np.ndarray, cx: np.ndarray, cy: np.ndarray,
                r: np.ndarray) -> np.ndarray:
    """Signed distance to circles, broadcasting: the expression of shared.geometry.circle_sdf."""
    return np.hypot(px - cx, py - cy) - r


def box_dist(px: np.ndarray, py: np.ndarray, cx: np.ndarray, cy: np.ndarray,
             cos: np.ndarray, sin: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
    """Signed distance to rotated boxes (cos, sin of their rotation; half extents hx, hy),
    broadcasting: the expression of shared.geometry.box_sdf."""
    dx = px - cx
    dy = py - cy
    lx = np.abs(cos * dx + sin * dy) - hx                     # R(-theta) (p - c), |.| - h
    ly = np.abs(-sin * dx + cos * dy) - hy
    outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    inside = np.minimum(np.maximum(lx, ly), 0.0)
    return outside + inside


@dataclass
class PreparedSet:
    """Obstacles at T given times, flattened time-major (column t: rows t*C .. t*C + C - 1
    of the circles, t*B .. of the boxes). Lengths in the scene's unit."""

    T: int
    cc: np.ndarray    # (T*C, 2) circle centres
    cr: np.ndarray    # (T*C,) radii (+ inflation)
    bc: np.ndarray    # (T*B, 2) box centres
    bh: np.ndarray    # (T*B, 2) half extents
    bt: np.ndarray    # (T*B,) rotations, rad
    bi: np.ndarray    # (T*B,) inflation, length unit

    def __post_init__(self) -> None:
        T = max(int(self.T), 1)
        self.nc, self.nb = len(self.cr) // T, len(self.bt) // T
        cos, sin = np.cos(self.bt), np.sin(self.bt)
        # per column (T, n, k): what the distance needs, and the culling radii
        self._c = (self.cc.reshape(T, self.nc, 2), self.cr.reshape(T, self.nc))
        self._b = (self.bc.reshape(T, self.nb, 2), cos.reshape(T, self.nb),
                   sin.reshape(T, self.nb), self.bh.reshape(T, self.nb, 2),
                   self.bi.reshape(T, self.nb))
        r_out = np.hypot(self.bh[:, 0], self.bh[:, 1]) + self.bi        # circumradius
        r_in = np.minimum(self.bh[:, 0], self.bh[:, 1]) + self.bi        # inradius
        self._b_r = (r_out.reshape(T, self.nb), r_in.reshape(T, self.nb))
        arrays = (self.cc, self.cr, self.bc, self.bh, self.bt, self.bi)
        self.finite = all(np.isfinite(a).all() for a in arrays)
        self.r_max = float(max(np.abs(self.cr).max(initial=0.0), np.abs(r_out).max(initial=0.0)))
        self.still = (0, 0)   # obstacles 0 .. still-1 of each shape: the same in every column

    @classmethod
    def from_parts(cls, T: int, nc: int, cc: np.ndarray, cr: np.ndarray, bc: np.ndarray,
                   bh: np.ndarray, bt: np.ndarray, bi: np.ndarray, cos: np.ndarray,
                   sin: np.ndarray, par: np.ndarray, r_out: np.ndarray, r_in: np.ndarray,
                   finite: bool, r_max: float) -> "PreparedSet":
        """A set whose derived arrays are given (setup_kernels.prepared: the cosines and
        sines of the rotations, the rows, finiteness, the largest size), the same as
        ``PreparedSet(T, cc, cr, bc, bh, bt, bi)`` computes them."""
        out = cls.__new__(cls)
        out.T, out.cc, out.cr, out.bc, out.bh, out.bt, out.bi = T, cc, cr, bc, bh, bt, bi
        nb = len(bt) // T
        out.nc, out.nb = nc, nb
        out._c = (cc.reshape(T, nc, 2), cr.reshape(T, nc))
        out._b = (bc.reshape(T, nb, 2), cos.reshape(T, nb), sin.reshape(T, nb),
                  bh.reshape(T, nb, 2), bi.reshape(T, nb))
        out._b_r = (r_out[:, nc:], r_in[:, nc:])
        out.finite, out.r_max, out.still = bool(finite), float(r_max), (0, 0)
        out._rows_cache = (par, r_out, r_in)
        return out

    @classmethod
    def stack(cls, fixed: "PreparedSet", moving: "PreparedSet") -> "PreparedSet":
        """One set with the obstacles of ``fixed`` (prepared at one time: they do not
        move) in every column of ``moving`` (T times), before the moving ones."""
        T = moving.T

        def cat(a: np.ndarray, b: np.ndarray, n_a: int, n_b: int) -> np.ndarray:
            tail = a.shape[1:]                                        # () or (2,)
            a = np.repeat(a.reshape((1, n_a) + tail), T, axis=0)
            return np.concatenate([a, b.reshape((T, n_b) + tail)], axis=1).reshape((-1,) + tail)

        c, b = (fixed.nc, moving.nc), (fixed.nb, moving.nb)
        out = cls(T, cat(fixed.cc, moving.cc, *c), cat(fixed.cr, moving.cr, *c),
                  cat(fixed.bc, moving.bc, *b), cat(fixed.bh, moving.bh, *b),
                  cat(fixed.bt, moving.bt, *b), cat(fixed.bi, moving.bi, *b))
        out.still = (fixed.nc, fixed.nb)                              # the same in every column
        return out

    def __len__(self) -> int:
        return len(self.cr) + len(self.bt)

    # ----------------------------------------------------------------- distances
    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (P, T) from each point (P, 2) to the nearest obstacle at each time."""
        p = np.asarray(points, float).reshape(-1, 2)
        return self.sdf_at(np.broadcast_to(p[:, None, :], (len(p), self.T, 2)))

    def sdf_at(self, points: np.ndarray, cols: np.ndarray | None = None,
               pairs: "Pairs | None" = None) -> np.ndarray:
        """Signed distance (P, Q) from point (p, q) (points (P, Q, 2)) to the nearest
        obstacle of column cols[q] (cols (Q,) ints in [0, T); default: q, Q = T).
        ``pairs``: from :meth:`pairs` for discs that hold the points of each query
        column (a cycle's cache); None: made for these points."""
        pts = np.asarray(points, float)
        return self.sdf_xy(np.ascontiguousarray(pts[:, :, 0].T),
                           np.ascontiguousarray(pts[:, :, 1].T), cols, pairs).T

    def sdf_xy(self, px: np.ndarray, py: np.ndarray, cols: np.ndarray | None = None,
               pairs: "Pairs | None" = None) -> np.ndarray:
        """:meth:`sdf_at` with the points given as coordinates px, py (Q, P) (query
        column first) and the result (Q, P)."""
        Q, P = px.shape
        cols = np.arange(Q) if cols is None else np.asarray(cols, dtype=np.intp)
        if not len(self) or P == 0 or Q == 0:
            return np.full((Q, P), np.inf)
        if not (self.finite and np.isfinite(px).all() and np.isfinite(py).all()):
            return self.exact_sdf_at(np.stack([px.T, py.T], axis=-1), cols).T
        if pairs is None:
            if P < CULL_MIN_POINTS or Q * P * (self.nc + self.nb) <= PLAIN_MAX:   # culling
                return self.exact_sdf_at(np.stack([px.T, py.T], axis=-1), cols).T   # cannot pay
            pairs = self.pairs(*discs_xy(px, py), cols)
        return pairs.sdf_xy(px, py)

    def exact_sdf_at(self, points: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """:meth:`sdf_at` the plain way: every obstacle of the column, shared.geometry's
        expressions as they are (the reference; non-finite inputs)."""
        pts = np.asarray(points, float)
        P, Q = pts.shape[0], pts.shape[1]
        cols = np.arange(Q) if cols is None else np.asarray(cols, dtype=np.intp)
        px = np.ascontiguousarray(pts[:, :, 0].T)[:, None, :]          # (Q, 1, P)
        py = np.ascontiguousarray(pts[:, :, 1].T)[:, None, :]
        out = np.full((Q, P), np.inf)
        if self.nc:
            cc, cr = (a[cols] for a in self._c)                       # (Q, C, ...)
            d = circle_dist(px, py, cc[:, :, 0, None], cc[:, :, 1, None], cr[:, :, None])
            out = d.min(axis=1)
        if self.nb:
            bc, cos, sin, bh, bi = (a[cols] for a in self._b)
            d = box_dist(px, py, bc[:, :, 0, None], bc[:, :, 1, None], cos[:, :, None],
                         sin[:, :, None], bh[:, :, 0, None], bh[:, :, 1, None]) - bi[:, :, None]
            out = np.minimum(out, d.min(axis=1)) if self.nc else d.min(axis=1)
        return out.T

    def pairs(self, ctr: np.ndarray, rho: np.ndarray, cols: np.ndarray,
              cull: bool = True, same: np.ndarray | None = None) -> "Pairs":
        """The (query column, obstacle) pairs to evaluate for points within the discs
        (centre ctr (Q, 2), radius rho (Q,)) of each query column (cols (Q,)): the
        obstacles that may be the nearest to some point of the disc (module doc), or all
        of them (``cull`` False, or culling would not pay). ``same`` (Q,) ints: query
        columns with equal values always get the same points (a point held over several
        times): one left with the same obstacles is computed once."""
        cols = np.asarray(cols, dtype=np.intp)
        Q = len(cols)
        rho = np.broadcast_to(np.asarray(rho, float).reshape(-1), (Q,))
        par, r_out, r_in = self._rows()                               # (7, T, n), (T, n) x 2
        keep = np.ones((Q, self.nc + self.nb), bool)
        if cull and self.nc + self.nb >= CULL_MIN_OBSTACLES:
            ctr = np.asarray(ctr, float).reshape(Q, 2)
            D = np.hypot(ctr[:, 0, None] - par[0][cols], ctr[:, 1, None] - par[1][cols])
            lo, hi = D - rho[:, None] - r_out[cols], D + rho[:, None] - r_in[cols]
            thr = hi.min(axis=1, initial=np.inf)
            size = np.abs(ctr).max(axis=1) + rho + self.r_max + np.abs(thr)   # the scene's size
            thr = thr + SLACK * size
            if np.isfinite(thr).all():
                keep = ~(lo > thr[:, None])
        q, j = np.nonzero(keep)                                       # by column: circles, boxes
        t = cols[q]
        code = None
        if same is not None:                                          # each row's obstacle: one
            box = j >= self.nc                                        # code in every column for
            still = np.where(box, j - self.nc < self.still[1], j < self.still[0])   # a still one
            code = j * (self.T + 1) + np.where(still, 0, t + 1)
        return Pairs.build(Q, q, par[:, t, j], r_out[t, j], r_in[t, j], same, code, rho,
                           self.r_max)

    def _rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every obstacle of every column written as a box row (Pairs): (7, T, n) params,
        circumradius and inradius (T, n); circles first. Made once per set."""
        got = getattr(self, "_rows_cache", None)
        if got is None:
            T, nc, nb = max(int(self.T), 1), self.nc, self.nb
            par = np.empty((7, T, nc + nb))
            cc, cr = self._c
            bc, cos, sin, bh, bi = self._b
            par[0, :, :nc], par[1, :, :nc], par[6, :, :nc] = cc[..., 0], cc[..., 1], cr
            par[2, :, :nc], par[3:6, :, :nc] = 1.0, 0.0               # cos 1, sin 0, no extent
            for k, v in enumerate((bc[..., 0], bc[..., 1], cos, sin, bh[..., 0], bh[..., 1], bi)):
                par[k, :, nc:] = v
            r_out = np.concatenate([cr, self._b_r[0]], axis=1)
            r_in = np.concatenate([cr, self._b_r[1]], axis=1)
            got = self._rows_cache = (par, r_out, r_in)
        return got


def discs(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per query column of points (P, Q, 2): a disc holding its points, (centre (Q, 2),
    radius (Q,)): the bounding box's centre and half diagonal."""
    return discs_xy(points[:, :, 0].T, points[:, :, 1].T)


def discs_xy(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`discs` of coordinates px, py (Q, P)."""
    x0, x1, y0, y1 = px.min(axis=1), px.max(axis=1), py.min(axis=1), py.max(axis=1)
    return np.stack([0.5 * (x0 + x1), 0.5 * (y0 + y1)], axis=1), 0.5 * np.hypot(x1 - x0, y1 - y0)


@dataclass
class Pairs:
    """The (query column, obstacle) pairs to evaluate, every obstacle written as a box
    (cx, cy, cos, sin, hx, hy, bi; a circle: cos 1, sin 0, no extent, bi its radius: the
    same bits as its own expression, |dx|, |dy| -> hypot(dx, dy) + 0 - r), grouped by
    query column. Query columns that always get the same points as an earlier one and
    keep the same obstacles (a point held over times, still obstacles) are copies of it.

    Per call (:meth:`sdf_xy`, compiled: kernels.sdf_rows) each computed column is culled
    again for the disc of its actual points (a swarm contracts: after its first
    iterations most columns keep one obstacle); a column left with several pairs is first
    computed with sqrt(x^2 + y^2) for hypot, and every point is then computed exactly
    against each pair within the rounding tolerance of its nearest."""

    Q: int
    calc: np.ndarray      # (Qc,) query columns computed (others: copies, or no pair: +inf)
    start: np.ndarray     # (Qc,) their first row; rows of a column are consecutive
    rq: np.ndarray        # (R,) the computed column (index into calc) of each row
    par: np.ndarray       # (7, R) the obstacle of each row
    r_out: np.ndarray     # (R,) its circumradius and inradius (+ inflation), length unit
    r_in: np.ndarray
    copies: tuple         # (columns, the computed column they copy)
    empty: np.ndarray     # (Q0,) query columns without a pair (+inf)
    r_max: float          # largest obstacle size of the set (rounding tolerance)
    rho: np.ndarray | None = None   # (Qc,) radius of the discs culled for (None: unknown)

    def __post_init__(self) -> None:
        self._rows: tuple | None = None

    def kernel_rows(self) -> tuple:
        """The rows as the kernels take them (kernels.sdf_rows): per query column its
        first row and row count (0: +inf) and the earlier column it copies (-1: none),
        the rows' params and radii (9, R) and twice the largest obstacle size."""
        if self._rows is None:
            start = np.zeros(self.Q, np.int64)
            count = np.zeros(self.Q, np.int64)
            copy = np.full(self.Q, -1, np.int64)
            start[self.calc] = self.start
            count[self.calc] = np.bincount(self.rq, minlength=len(self.calc))
            copy[self.copies[0]] = self.copies[1]
            rows = np.concatenate([self.par, self.r_out[None], self.r_in[None]]).astype(float)
            self._rows = (start, count, copy, rows, 2.0 * float(self.r_max))
        return self._rows

    @classmethod
    def build(cls, Q: int, q: np.ndarray, par: np.ndarray, r_out: np.ndarray,
              r_in: np.ndarray, same: np.ndarray | None, code: np.ndarray | None,
              rho: np.ndarray | None, r_max: float) -> "Pairs":
        """From the rows (query column q (R,), sorted; the obstacle's params (7, R) and
        radii (R,)); with ``same`` (Q,) and ``code`` (R,) (an obstacle's identity, the
        same in every column for a still one), columns that get the same points and keep
        the same obstacles as an earlier one become its copies."""
        n = np.bincount(q, minlength=Q)
        first = np.concatenate([[0], np.cumsum(n)[:-1]]).tolist()
        nz = np.flatnonzero(n).tolist()
        copy_of: dict = {}
        if same is None or code is None:
            calc = np.array(nz, np.intp)
        else:
            code, n_l, calc_l, seen = code.tolist(), n.tolist(), [], {}
            for c in nz:
                ident = (float(same[c]), tuple(code[first[c]:first[c] + n_l[c]]))
                if ident in seen:
                    copy_of[c] = seen[ident]                          # same points, same obstacles
                else:
                    seen[ident] = c
                    calc_l.append(c)
            calc = np.array(calc_l, np.intp)
        local = np.full(Q, -1, np.intp)
        local[calc] = np.arange(len(calc))
        keep_row = local[q] >= 0
        rq = local[q[keep_row]]
        start = np.searchsorted(rq, np.arange(len(calc)))
        copies = (np.array(list(copy_of), np.intp), np.array(list(copy_of.values()), np.intp))
        return cls(Q, calc, start.astype(np.intp), rq, np.ascontiguousarray(par[:, keep_row]),
                   r_out[keep_row], r_in[keep_row], copies, np.flatnonzero(n == 0), r_max,
                   None if rho is None else np.asarray(rho, float)[calc])

    def sdf_xy(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """(Q, P) distances of finite points px, py (Q, P): the same bits as the plain
        computation (class doc), compiled (kernels.sdf_rows)."""
        X = np.ascontiguousarray(px, dtype=float)
        Y = np.ascontiguousarray(py, dtype=float)
        out = np.empty((self.Q, X.shape[1]))
        from .goa import fast_libm

        return kernels().sdf_rows(X, Y, *self.kernel_rows(), out, fast_libm())


@functools.lru_cache(maxsize=1)
def kernels():
    """services.planner.kernels, imported when first needed (numba is not light)."""
    from . import kernels as k
    return k


@functools.lru_cache(maxsize=1)
def setup_kernels():
    """services.planner.setup_kernels, imported when first needed."""
    from . import setup_kernels as k
    return k
