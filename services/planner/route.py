"""The route a local planner follows: an online occupancy grid of the static geometry the
robot has seen, and the cost-to-go to the target over it (Dijkstra: compiled in
route_kernels.py, the distances and predecessors of scipy.sparse.csgraph's).

Grid: square cells of ``cell`` (length unit) over the geofence (or over start and target
plus a margin without one), indexed as services/planner/baselines/_grid.py (flat k = i ny + j).
Obstacle cells are those holding a static point, or covered by a static track (rasterised
with the shared numpy code); unknown cells are free (optimistic). From the Euclidean
distance transform D (length unit) of the obstacle cells and of the geofence:

(``route_kernels.edt``: scipy's ``distance_transform_edt``, compiled)

- *lethal* cells: D < radius - cell / 2 (no robot centre fits there, up to the cells);
- traversal cost of a cell: 1 + w (1 - (D - radius) / spread)^2 within ``spread`` of the
  lethal band (the route keeps off the walls where it can);
- edges between 8-neighbours cost step length x mean cell cost; lethal cells have none.

The cost-to-go ``ctg`` is the shortest such path length from each cell to the target
(a virtual source joined to the free cells near the target, at their distance to it).
The value of any point q is ``V(q) = min over the cells c around q of ctg(c) + |q - c|``,
continuous up to the cells and exact near the target: the distance to go along the route.

Replanning: when the target moves to another cell, when a cell of the current route (or
next to it) turns lethal, when the robot's value is infinite, or at most every
``refresh_s`` when the grid changed elsewhere. A target with no finite value from the
robot is *unreachable* (the planner reports ``blocked``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.messages import Bounds

from . import route_kernels as rk
from . import view_kernels as vk
from .baselines._grid import Grid, rasterise

INF = math.inf
NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]   # by index


@dataclass
class RouteConfig:
    """Route settings in the scene's length unit (the planner derives them from the robot)."""

    radius: float             # robot radius
    cell: float               # grid cell size
    spread: float             # width of the costly band beyond the lethal one
    weight: float = 4.0       # extra cost at the lethal band's edge (dimensionless)
    max_cells: int = 25_000   # cells are enlarged to stay under this
    world_margin: float = 0.0 # without a geofence: margin around start and target
    refresh_s: float = 1.0    # replan at most this often when the grid changed off the route
    unknown: float = 0.0      # extra cost (x the cell's) of a cell no scan has seen yet


def grid_over(fence: Bounds | None, a: np.ndarray, b: np.ndarray, cfg: RouteConfig) -> Grid:
    """The grid over the geofence (or the box of a, b plus the margin), cells enlarged
    until at most ``max_cells``."""
    if fence is not None:
        x0, x1, y0, y1 = fence.xmin, fence.xmax, fence.ymin, fence.ymax
    else:
        m = cfg.world_margin
        x0, x1 = min(a[0], b[0]) - m, max(a[0], b[0]) + m
        y0, y1 = min(a[1], b[1]) - m, max(a[1], b[1]) + m
    cell = max(cfg.cell, math.sqrt((x1 - x0) * (y1 - y0) / cfg.max_cells))
    return Grid(float(x0), float(y0), float(cell), max(1, int(math.ceil((x1 - x0) / cell))),
                max(1, int(math.ceil((y1 - y0) / cell))))


class Route:
    """Occupancy grid + cost-to-go to the target. Feed it each cycle with
    :meth:`update`, then ask :meth:`value` (vectorised) and :attr:`path`."""

    def __init__(self, cfg: RouteConfig):
        self.cfg = cfg
        self.grid: Grid | None = None
        self.replans = 0
        self._offsets: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self) -> None:
        self.grid = None
        self.obst: np.ndarray | None = None       # (nx*ny,) bool obstacle cells
        self.lethal: np.ndarray | None = None
        self.ctg: np.ndarray | None = None        # (nx*ny,) cost-to-go, inf = none
        self.pred: np.ndarray | None = None       # next cell towards the target (-9999: none)
        self.path = np.zeros((0, 2))              # route polyline from the robot, (P, 2)
        self.taut = np.zeros((0, 2))              # the taut route of the last plan
        self.path_cells = np.zeros(0, int)
        self.goal: np.ndarray | None = None
        self.goal_cell = -1
        self.last_plan_t = -INF
        self.dirty = False                        # grid changed since the last plan
        self._tracks_key: bytes | None = None     # rasterised static tracks, cached
        self._tracks_occ: np.ndarray | None = None
        self.banned: np.ndarray | None = None     # (nx*ny,) cells the robot found impassable
        self.force = False                        # replan at the next update
        self.seen: np.ndarray | None = None       # (nx*ny,) cells a scan saw free (None: no scan yet)
        self._graph: tuple | None = None          # the last plan's graph (route_kernels.grid_settle)
        self._search: tuple | None = None         # its search: dist, pred, done, heap
        self._heap = 0                            # pairs on the heap (0: every ctg final)
        self._arc: tuple | None = None            # (path, segment lengths, arc lengths)

    # ----------------------------------------------------------------- the map
    def _start(self, fence: Bounds | None, p: np.ndarray, goal: np.ndarray) -> None:
        g = self.grid = grid_over(fence, p, goal, self.cfg)
        self.steps = np.array([g.cell * math.hypot(di, dj) for di, dj in NEIGHBOURS], float)
        self.centres = g.centres()
        self.banned = np.zeros(g.size, bool)
        self.fence_d = (np.minimum.reduce([self.centres[:, 0] - fence.xmin,
                                           fence.xmax - self.centres[:, 0],
                                           self.centres[:, 1] - fence.ymin,
                                           fence.ymax - self.centres[:, 1]])
                        if fence is not None else np.full(g.size, INF))

    def occupancy(self, points: np.ndarray, tracks: tuple | None) -> np.ndarray:
        """Obstacle cells (nx*ny,) of static points (P, 2) and static tracks
        ``(cc, cr, bc, bh, bt)`` (circles: centres, radii; boxes: centres, half extents,
        rotations)."""
        g = self.grid
        occ = np.zeros(g.size, bool)
        pts = np.asarray(points, float).reshape(-1, 2)
        if len(pts):
            i = np.floor((pts[:, 0] - g.x0) / g.cell).astype(int)
            j = np.floor((pts[:, 1] - g.y0) / g.cell).astype(int)
            ok = (i >= 0) & (i < g.nx) & (j >= 0) & (j < g.ny)
            occ[i[ok] * g.ny + j[ok]] = True
        if tracks is not None and sum(len(x) for x in tracks):
            q = 0.5 * g.cell                                       # shapes moved < q: same cells
            key = b"".join(np.round(np.asarray(x, float) / q).astype(np.int64).tobytes()
                           for x in tracks)
            if self._tracks_key != key:
                cc, cr, bc, bh, bt = tracks
                self._tracks_key = key
                self._tracks_occ = rasterise(g, cc, cr, bc, bh, bt, 0.5 * g.cell)
            occ |= self._tracks_occ
        return occ

    def _field(self, obst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lethal (nx*ny,) bool, cell cost (nx*ny,)) from the obstacle cells."""
        g, cfg = self.grid, self.cfg
        if obst.any():
            D = rk.edt(~obst.reshape(g.nx, g.ny)).ravel() * g.cell      # scipy's EDT, compiled
        else:
            D = np.full(g.size, INF)
        D = np.minimum(D, self.fence_d)
        lethal = D < cfg.radius - 0.5 * g.cell
        x = np.clip(1.0 - (D - cfg.radius) / max(cfg.spread, 1e-12), 0.0, 1.0)
        w = 1.0 + cfg.weight * x * x
        if self.seen is not None and cfg.unknown > 0.0:             # unseen: dearer, not barred
            w = w * np.where(self.seen, 1.0, 1.0 + cfg.unknown)
        return lethal, w

    # ----------------------------------------------------------------- planning
    def _plan(self, now: float, p: np.ndarray, obst: np.ndarray, field: tuple | None = None) -> None:
        """Dijkstra from the target over the free cells of ``obst`` (``field``: its
        :meth:`_field`, when known)."""
        g = self.grid
        lethal, w = field if field is not None else self._field(obst)
        s = g.cell_of(p)
        lethal = lethal.copy()
        lethal[self._near(p, self.cfg.radius)[0]] = False          # it may leave where it is
        if self.banned.any():
            lethal = lethal | self.banned
            lethal[s] = False
        n = g.size
        # virtual source n: joined to the free cells near the target at their distance
        rho = 1.5 * g.cell
        while True:
            near, dg = self._near(self.goal, rho)
            free = ~lethal[near]
            src, dsrc = near[free], dg[free]
            if len(src) or not rho < 4.0 * self.cfg.radius + 2.0 * g.cell:
                break
            rho *= 1.5
        # the graph is symmetric: distances from the target = costs to go to it
        self._graph = (g.nx, g.ny, lethal, np.ascontiguousarray(w, float), self.steps,
                       src.astype(np.int64), np.maximum(dsrc, 1e-12))
        self._search = rk.grid_start(n, len(src))                  # settled as needed
        self._heap = 1
        dist, pred = self._search[:2]
        self.ctg, self.pred = dist[:n], pred[:n]                   # views: final within top
        self.lethal = lethal
        self.obst = obst
        self.last_plan_t = now
        self.dirty = self.force = False
        self.replans += 1
        self._trace(s, p)

    def _near(self, q: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """(flat indices ascending, distances) of the cells whose centre lies within r of
        q: ``np.flatnonzero(np.hypot(*(centres - q).T) <= r)``, compiled over the window
        of cells around q (the hypot of every cell of a large grid cost about 0.5 ms)."""
        g = self.grid
        if math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(r):
            return rk.cells_near(self.centres, g.nx, g.ny, float(g.x0), float(g.y0),
                                 float(g.cell), float(q[0]), float(q[1]), float(r))
        d = np.hypot(*(self.centres - np.asarray(q, float)[None]).T)
        k = np.flatnonzero(d <= r)
        return k, d[k]

    def _trace(self, s: int, p: np.ndarray) -> None:
        """The route polyline from p: the cells following the predecessors to the target,
        pulled taut (a vertex is skipped when the segment past it crosses no lethal cell),
        so that equal-cost grid paths give the same route."""
        g = self.grid
        n = g.size
        k = self._best_cell(p)
        cells = []
        while 0 <= k < n and len(cells) <= n:
            cells.append(k)
            k = int(self.pred[k])
        self.path_cells = np.array(cells, int)
        if not cells:
            self.taut = self.path = np.zeros((0, 2))
            return
        P = np.vstack([p[None], g.centres_of(self.path_cells), self.goal[None]])
        keep = rk.taut(np.ascontiguousarray(P, float), self.lethal, float(g.x0), float(g.y0),
                       float(g.cell), g.nx, g.ny)                  # greedy line of sight
        self.taut = self.path = P[keep]

    def _follow(self, p: np.ndarray) -> None:
        """The route from p: p, then the taut polyline from the vertex after p's projection."""
        P = self.taut
        if len(P) < 2:
            return
        a, ab = P[:-1], P[1:] - P[:-1]
        L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        t = np.clip(np.einsum("ij,ij->i", p[None] - a, ab) / L2, 0.0, 1.0)
        i = int(np.argmin(np.hypot(*(a + t[:, None] * ab - p[None]).T)))
        self.path = np.vstack([p[None], P[i + 1:]])

    def _best_cell(self, p: np.ndarray) -> int:
        """The cell around p (within a robot radius) with the least ctg + distance."""
        g = self.grid
        w = int(math.ceil(self.cfg.radius / g.cell - 1e-9)) + 1
        ks, d = self._around(p[None], w)
        self._least(ks, d)                                         # its cells' ctg final
        v = self.ctg[ks[0]] + d[0]
        i = int(np.argmin(v))
        return int(ks[0, i]) if np.isfinite(v[i]) else -1

    def _around(self, Q: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Cells (N, (2w+1)^2) around points Q (N, 2) and the distances to their centres
        (compiled, ``route_kernels.around``, for finite points)."""
        g = self.grid
        Q = np.ascontiguousarray(Q, float).reshape(-1, 2)
        if np.isfinite(Q).all() and (not len(Q) or np.abs(Q).max() < 1e15):
            return rk.around(Q, int(w), float(g.x0), float(g.y0), float(g.cell), g.nx, g.ny)
        return self._around_numpy(Q, w)

    def _around_numpy(self, Q: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_around` in numpy (the kernel's reference)."""
        g = self.grid
        if w not in self._offsets:
            off = np.arange(-w, w + 1)
            oi, oj = np.meshgrid(off, off, indexing="ij")
            self._offsets[w] = (oi.ravel()[None], oj.ravel()[None])
        oi, oj = self._offsets[w]
        i = np.floor((Q[:, 0] - g.x0) / g.cell).astype(int)[:, None]
        j = np.floor((Q[:, 1] - g.y0) / g.cell).astype(int)[:, None]
        I = np.clip(i + oi, 0, g.nx - 1)
        J = np.clip(j + oj, 0, g.ny - 1)
        dx = Q[:, 0, None] - (g.x0 + (I + 0.5) * g.cell)
        dy = Q[:, 1, None] - (g.y0 + (J + 0.5) * g.cell)
        return I * g.ny + J, np.sqrt(dx * dx + dy * dy)

    def update(self, now: float, p: np.ndarray, goal: np.ndarray, fence: Bounds | None,
               points: np.ndarray, tracks: tuple | None) -> bool:
        """Take this cycle's static geometry (all that is remembered); replan if needed.
        Returns True when it replanned."""
        if self.grid is None:
            self._start(fence, p, goal)
        g = self.grid
        obst = self.occupancy(points, tracks)
        gcell = g.cell_of(goal)
        moved = self.goal is None or gcell != self.goal_cell
        if moved:
            self.goal, self.goal_cell = np.asarray(goal, float).copy(), gcell
        if self.ctg is None or moved:
            self._plan(now, p, obst)
            return True
        changed = obst != self.obst
        if changed.any():
            self.dirty = True
        blocked_route, field = False, None
        if changed.any() and len(self.path_cells):
            field = self._field(obst)
            lethal = field[0]
            turned = lethal & ~self.lethal
            if turned.any():
                ks, _ = self._around(g.centres_of(self.path_cells), 1)
                blocked_route = bool(turned[ks.ravel()].any())
        if (blocked_route or self.force or not math.isfinite(self.value(p[None])[0])
                or (self.dirty and now - self.last_plan_t >= self.cfg.refresh_s)):
            self._plan(now, p, obst, field)
            return True
        self._follow(p)
        return False

    def observe(self, view) -> None:
        """Mark the cells a scan saw free (``obstacles.ScanView``: the first return at
        their bearing lies beyond them, or none came inside the field of view)."""
        if self.grid is None or view is None or self.cfg.unknown <= 0.0:
            return
        if self.seen is None:
            self.seen = np.zeros(self.grid.size, bool)
        g = self.grid
        if (vk.cells_seen(self.seen, self.centres, g.nx, g.ny, float(g.x0), float(g.y0),
                          float(g.cell), float(view.s[0]), float(view.s[1]), view.first,
                          view.theta, view.n, view.bin_w, view.half_fov, view.range_max)
                if vk.compiles(view) else self._seen_numpy(view)):      # the same cells
            self.dirty = True

    def _seen_numpy(self, view) -> bool:
        """:meth:`observe` in numpy (the compiled one's reference): True when a cell was marked."""
        d = np.hypot(self.centres[:, 0] - view.s[0], self.centres[:, 1] - view.s[1])
        k = np.flatnonzero(~self.seen & (d <= view.range_max))
        if not len(k):
            return False
        free = view.seen_through(self.centres[k], d[k])
        self.seen[k[free]] = True
        return bool(free.any())

    def replan_with(self, now: float, p: np.ndarray, points: np.ndarray,
                    tracks: tuple | None) -> None:
        """Replan now on the given geometry only (e.g. what is seen now; no ban)."""
        if self.banned is not None:
            self.banned[:] = False
        self._plan(now, p, self.occupancy(points, tracks))

    def ban(self, q: np.ndarray) -> None:
        """The cells within a cell of q are impassable (the robot found the route's way
        there closed by the local clearance, which the grid's half-cell optimism let
        through): lethal from the next plan on, replanned at the next update."""
        if self.grid is None:
            return
        ks, d = self._around(np.asarray(q, float).reshape(1, 2), 1)
        self.banned[ks[0][d[0] <= 1.5 * self.grid.cell]] = True
        self.force = True

    # ----------------------------------------------------------------- queries
    @property
    def top(self) -> float:
        """Every cell with a cost-to-go below this is final (inf: all are)."""
        return float(self._search[3][0]) if self._heap else INF

    def settle(self, bound: float) -> None:
        """Go on with the plan's search until every cell of cost-to-go <= ``bound`` is
        final (the others' ``ctg`` then read more than bound). The plan searches only as
        far as the queries need; the values are those of the whole search."""
        if self._heap and self._search[3][0] <= bound:
            self._heap = int(rk.grid_settle(*self._graph, *self._search, self._heap, float(bound)))

    def _least(self, ks: np.ndarray, d: np.ndarray) -> np.ndarray:
        """min over each row of ctg[ks] + d, final (settled as far as needed)."""
        if self._heap:
            self._heap = int(rk.settle_rows(*self._graph, *self._search, self._heap,
                                            np.ascontiguousarray(ks, np.int64),
                                            np.ascontiguousarray(d, float)))
        return (self.ctg[ks] + d).min(axis=1)

    def value(self, Q: np.ndarray) -> np.ndarray:
        """V(q) (N,): distance to go along the route from points Q (N, 2), length unit;
        +inf where no route. Near the target (within a cell) the straight distance."""
        Q = np.asarray(Q, float).reshape(-1, 2)
        if self.ctg is None:
            return np.hypot(*(Q - (self.goal if self.goal is not None else Q)).T)
        ks, d = self._around(Q, 1)
        v = self._least(ks, d)
        dg = np.hypot(*(Q - self.goal[None]).T)
        return np.where(dg <= self.grid.cell, np.minimum(v, dg), v)

    def reachable(self, p: np.ndarray) -> bool:
        """True when the robot at p has a route to the target."""
        return self.ctg is not None and self._best_cell(p) >= 0

    def lookahead(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Route points (S, 2) at arc lengths s (S,) (length unit) along the route
        polyline from p (its end beyond the last)."""
        s = np.atleast_1d(np.asarray(s, float))
        P = self.path
        if len(P) < 2:
            end = self.goal if self.goal is not None else p
            return np.tile(end, (len(s), 1))
        if self._arc is None or self._arc[0] is not P:               # once per route polyline
            seg = np.hypot(*(P[1:] - P[:-1]).T)
            self._arc = (P, seg, np.concatenate([[0.0], np.cumsum(seg)]))
        _, seg, cum = self._arc
        sc = np.clip(s, 0.0, cum[-1])
        j = np.clip(np.searchsorted(cum, sc, side="right") - 1, 0, len(seg) - 1)
        f = np.clip((sc - cum[j]) / np.maximum(seg[j], 1e-18), 0.0, 1.0)[:, None]
        return P[j] + f * (P[j + 1] - P[j])
