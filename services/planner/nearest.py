"""The nearest static point, compiled (numba): the answers of ``scipy.spatial.cKDTree.query``
(k = 1, a distance upper bound) from a bucket grid of the points, for goa-mpc's static
memory and the exact returns (services/planner/obstacles.py ``StaticPoints``,
``ExactPoints``), whose trees were rebuilt every cycle and queried for every sample of
every candidate.

Same bits (tests/planner/test_nearest.py): a squared distance is dx dx + dy dy (the tree's
``sqeuclidean_distance_double`` in two dimensions), a point counts when it is strictly
nearer than the bound (squared: ub ub), the distance is the square root of the least
squared one, and a query without a point within the bound reads +inf (the tree's index n,
whose sigma is 0). Of two points exactly equally near the lower index is taken (the tree
takes the one it visits first: the same distance, and the same sigma unless two returns
lie exactly equally far with different noise). A query that is not finite reads +inf.

The grid: square buckets over the points' box, about PER_BUCKET points each (counting sort,
points in index order within a bucket); a query reads the buckets ring by ring from its
own, each only if its box (widened by a millionth of a bucket, so never farther than it
is) can hold a point nearer than the best so far, and stops at the first ring that cannot.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.once import run_once

from .obstacles import ExactPoints, StaticPoints

PER_BUCKET = 8.0      # points a bucket on average (the fastest of 1-16 on episodes' queries)


@njit(cache=True)
def build(P, per_bucket):
    """Bucket grid of points P (n >= 1, 2) with square cells holding ``per_bucket`` points
    on average over their box (at most 1000 a side): (x0, y0, cell, nx, ny, start
    (nx ny + 1,), order (n,)): bucket b holds the points order[start[b]:start[b+1]], in
    index order."""
    n = P.shape[0]
    x0, y0, x1, y1 = P[0, 0], P[0, 1], P[0, 0], P[0, 1]
    for k in range(1, n):
        x0, x1 = min(x0, P[k, 0]), max(x1, P[k, 0])
        y0, y1 = min(y0, P[k, 1]), max(y1, P[k, 1])
    w, h = x1 - x0, y1 - y0
    cell = math.sqrt(max(w * h, max(w, h) ** 2 / 64.0) * per_bucket / n)
    if not cell > 0.0:
        cell = 1.0
    cell = max(cell, w / 1000.0, h / 1000.0)
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    b = np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for k in range(n):
        i = min(int((P[k, 0] - x0) / cell), nx - 1)
        j = min(int((P[k, 1] - y0) / cell), ny - 1)
        b[k] = i * ny + j
        start[b[k] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for k in range(n):
        order[fill[b[k]]] = k
        fill[b[k]] += 1
    return x0, y0, cell, nx, ny, start, order


@njit(cache=True)
def _scan(P, start, order, c, qx, qy, best, bi):
    """The points of bucket c against the best (squared distance, index) so far."""
    for s in range(start[c], start[c + 1]):
        k = order[s]
        dx = P[k, 0] - qx
        dy = P[k, 1] - qy
        d2 = dx * dx + dy * dy
        if d2 < best or (d2 == best and bi >= 0 and k < bi):
            best, bi = d2, k
    return best, bi


@njit(cache=True)
def _gap(lo, q, cell, slack):
    """Distance from q to the bucket [lo, lo + cell] (widened by slack), 0 inside."""
    if q < lo - slack:
        return lo - slack - q
    if q > lo + cell + slack:
        return q - lo - cell - slack
    return 0.0


@njit(cache=True)
def query(P, x0, y0, cell, nx, ny, start, order, Q, ub):
    """(d (m,), i (m,)) of queries Q (m, 2): the distance to the nearest point of P nearer
    than ``ub`` and its index, +inf and n when none (cKDTree.query(Q, k=1,
    distance_upper_bound=ub)). Buckets ring by ring around the query's own, until a ring
    cannot hold a point nearer than the best so far."""
    m, n = Q.shape[0], P.shape[0]
    d = np.full(m, np.inf)
    idx = np.full(m, n, np.int64)
    ub2 = ub * ub
    slack = 1e-6 * cell
    for r in range(m):
        qx, qy = Q[r, 0], Q[r, 1]
        if not (math.isfinite(qx) and math.isfinite(qy)):
            continue
        fi = math.floor((qx - x0) / cell)
        fj = math.floor((qy - y0) / cell)
        # rings (Chebyshev distance in buckets from the query's own) that meet the grid
        near = max(fi - (nx - 1), -fi, fj - (ny - 1), -fj, 0.0)
        far = max(abs(fi), abs(fi - (nx - 1)), abs(fj), abs(fj - (ny - 1)))
        if far > 1 << 30 or (near - 1.0) * cell - slack > ub:
            continue
        qi, qj = int(fi), int(fj)
        best, bi = ub2, -1
        for ring in range(int(near), int(far) + 1):
            if ring >= 2:
                g = (ring - 1) * cell - slack            # a bucket of this ring is no nearer
                if g > 0.0 and g * g > best:
                    break
            for i in range(max(qi - ring, 0), min(qi + ring, nx - 1) + 1):
                gx = _gap(x0 + i * cell, qx, cell, slack)
                if i == qi - ring or i == qi + ring:      # a whole row of the ring
                    j0, j1, step = max(qj - ring, 0), min(qj + ring, ny - 1), 1
                else:                                     # its two ends
                    j0, j1, step = qj - ring, qj + ring, max(2 * ring, 1)
                for j in range(j0, j1 + 1, step):
                    if 0 <= j < ny:
                        gy = _gap(y0 + j * cell, qy, cell, slack)
                        if not gx * gx + gy * gy > best:
                            best, bi = _scan(P, start, order, i * ny + j, qx, qy, best, bi)
        if bi >= 0:
            d[r], idx[r] = math.sqrt(best), bi
    return d, idx


@njit(cache=True)
def sdf_sigma(P, sig, x0, y0, cell, nx, ny, start, order, Q, ub, k_sigma):
    """d - k_sigma sig[i] of :func:`query` (sig[n] read as 0)."""
    d, idx = query(P, x0, y0, cell, nx, ny, start, order, Q, ub)
    n = P.shape[0]
    out = np.empty(d.shape[0])
    for r in range(d.shape[0]):
        s = sig[idx[r]] if idx[r] < n else 0.0
        out[r] = d[r] - k_sigma * s
    return out


@njit(cache=True)
def within(P, px, py, reach):
    """(n,) bool: np.hypot(P[:, 0] - px, P[:, 1] - py) <= reach (C's hypot, as numpy's)."""
    out = np.empty(P.shape[0], np.bool_)
    for k in range(P.shape[0]):
        out[k] = math.hypot(P[k, 0] - px, P[k, 1] - py) <= reach
    return out


def _near(P: np.ndarray, p: np.ndarray, reach: float) -> np.ndarray:
    """The rows of P (n, k >= 2) within ``reach`` of p (compiled when all is finite)."""
    if not len(P):
        return P
    xy = np.ascontiguousarray(P[:, :2], float)
    if np.isfinite(p).all() and math.isfinite(reach):
        return P[within(xy, float(p[0]), float(p[1]), float(reach))]
    return P[np.hypot(P[:, 0] - p[0], P[:, 1] - p[1]) <= reach]


class PointGrid:
    """The points (n, 2) (and their sigmas) as a bucket grid, built for a query bound."""

    def __init__(self, P: np.ndarray, sigma: np.ndarray | None = None):
        self.P = np.ascontiguousarray(P, float).reshape(-1, 2)
        self.sig = np.ascontiguousarray(sigma if sigma is not None else np.zeros(len(self.P)), float)
        self.grid = build(self.P, PER_BUCKET) if len(self.P) else None

    def sdf(self, Q: np.ndarray, upper: float, k_sigma: float = 0.0) -> np.ndarray:
        """Distance (...) from Q (..., 2) to the nearest point minus k_sigma x its sigma
        (+inf past ``upper``)."""
        shape = Q.shape[:-1]
        if self.grid is None:
            return np.full(shape, np.inf)
        q = np.ascontiguousarray(Q, float).reshape(-1, 2)
        return sdf_sigma(self.P, self.sig, *self.grid, q, float(upper),
                         float(k_sigma)).reshape(shape)


class GridStaticPoints(StaticPoints):
    """``StaticPoints`` whose local points are queried on a :class:`PointGrid` (the KD-tree's
    answers, compiled)."""

    def local(self, p: np.ndarray, reach: float) -> None:
        tab = _near(self._table(), p, reach)
        self.tree = PointGrid(tab[:, :2], tab[:, 2]) if len(tab) else None
        self.tree_sigma = np.append(tab[:, 2], 0.0)

    def sdf(self, Q: np.ndarray, k_sigma: float, upper: float) -> np.ndarray:
        if self.tree is None:
            return np.full(Q.shape[:-1], np.inf)
        return self.tree.sdf(Q, upper, k_sigma)


class GridExactPoints(ExactPoints):
    """``ExactPoints`` queried on a :class:`PointGrid`."""

    def local(self, p: np.ndarray, reach: float) -> None:
        P = _near(self.points, p, reach)
        self.tree = PointGrid(P) if len(P) else None

    def sdf(self, Q: np.ndarray, upper: float) -> np.ndarray:
        if self.tree is None:
            return np.full(Q.shape[:-1], np.inf)
        return self.tree.sdf(Q, upper)


@run_once
def warm() -> None:
    """Load the kernels (compiled if the cache is empty) with the types a cycle uses: once
    per process, so that no cycle pays for it."""
    g = PointGrid(np.array([[0.0, 0.0], [1.0, 1.0]]), np.zeros(2))
    g.sdf(np.zeros((2, 3, 2)), 1.0, 2.0)
    g.sdf(np.zeros((2, 1, 2)), 1.0)
    _near(np.zeros((2, 3)), np.zeros(2), 1.0)
