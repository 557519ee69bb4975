"""``dstar-lite``: D* Lite (S. Koenig and M. Likhachev, "D* Lite", AAAI 2002) replanning
on an 8-connected occupancy grid built online from the tracked obstacles.

The grid covers the geofence (the robot's operating area, from the odometry) with cells of
``options.dstar-lite.cell`` (length unit). What it knows of the world is only what the
tracker reports (the obstacles of the scans, nothing of the ground truth):

- unknown cells are free (the optimistic assumption of the paper);
- a static track is remembered by id (it stays on the map when it leaves the sensor's
  range) until the sensor should see it again and does not report it;
- a moving track within ``moving_range`` of the robot occupies the cells of its current
  position and of its predictions up to ``predict_s`` s ahead (x + v t), and leaves them
  when it moves on;
- a cell is occupied when its centre is within the obstacle's extent + robot radius +
  safety_margin + ``cell_pad`` (numpy rasterisation, services/planner/baselines/_grid.py);
  the walls of the geofence likewise.

Edge costs: c(u, v) = 1 or sqrt 2 cells between 8-neighbours (in cells: the same search
in any length unit), inf when u or v is occupied.
D* Lite searches from the goal to the robot (g = cost-to-goal), keys

    k(s) = [min(g(s), rhs(s)) + h(s_start, s) + k_m ; min(g(s), rhs(s))]

with h the octile distance; when cells change, k_m += h(s_last, s_start) and the vertices
of the changed edges are updated, then ComputeShortestPath repairs g incrementally (the
paper's Fig. 3). A target that moves more than ``goal_replan_cells`` cells restarts the
search (D* Lite assumes a fixed goal).

The robot follows the path by pure pursuit: towards the point ``lookahead`` further along
the path (speed capped at max_speed, slower on the last step); straight to the target
when the grid segment to it is free (status ``straight``), else ``optimised``. The robot's
own cell and the goal cell are never marked (so it can leave an inflated zone). With no
path through the predicted cells the search is repaired with the moving obstacles'
current cells only (and stays so for ``predict_off_s``), then, if still none, without the remembered static obstacles that
are not reported now (a track the tracker briefly called static, or a merged blob, must
not wall the target in for good); with still no path it takes, among standing still
and 16 directions at max_speed held for 1 s, the one that stays clearest of the obstacles'
predicted motion if it beats standing still (mode ``recovery``), else ``blocked``
(services/planner/baselines/_plan_common.py ``escape``). A last check halves the step if it would touch an
obstacle predicted one step ahead (services/planner/baselines/_plan_common.py).
"""
from __future__ import annotations

import functools
import heapq
import math

import numpy as np
from pydantic import Field

from shared.messages import ObstacleList

from ..base import PlannerOptions, PlanResult, register, scaled
from ._grid import Grid, cell_count, line_free, rasterise, walls
from ._plan_common import (BaselinePlanner, Cycle, escape, follow_polyline,
                           towards)

INF = math.inf
SQRT2 = math.sqrt(2.0)


class DStarLiteOptions(PlannerOptions):
    """``options.dstar-lite``: parameters of the D* Lite baseline (robot-relative; the
    paper's robot, one step = 0.5 cm: cell 1, cell_pad 0.5, lookahead 2.5, moving_range 15,
    world_margin 20 cm)."""

    cell: float = scaled(2.0, "steps", "grid cell size", gt=0.0)
    cell_pad: float = scaled(1.0, "steps", "extra inflation of obstacles beyond robot radius "
                             "+ safety_margin (covers the cell discretisation)", ge=0.0)
    lookahead: float = scaled(5.0, "steps", "pure-pursuit distance along the path", gt=0.0)
    predict_s: float = Field(1.0, ge=0.0, description="moving obstacles also occupy their "
                             "predicted cells up to this far ahead, s")
    predict_samples: int = Field(3, ge=1, le=20, description="prediction times in [0, predict_s]")
    moving_range: float = scaled(30.0, "steps", "only moving obstacles whose surface is "
                                 "within this distance of the robot occupy cells", ge=0.0)
    forget_range_frac: float = Field(0.8, gt=0.0, le=1.0, description="a remembered static "
                                     "obstacle whose centre is within this fraction of the "
                                     "sensor range and is not reported any more is forgotten")
    predict_off_s: float = Field(2.0, ge=0.0, description="after a cycle without a path "
                                 "through the predicted cells, plan on current cells only "
                                 "for this long (no toggling between the two maps), s")
    goal_replan_cells: int = Field(2, ge=0, description="restart the search when the target's "
                                   "cell moves by more than this many cells (Chebyshev)")
    max_expansions: int = Field(50_000, ge=100, description="cap of vertex expansions per "
                                "cycle (the search resumes next cycle)")
    world_margin: float = scaled(40.0, "steps", "without a geofence: the grid covers start "
                                 "and target plus this margin", ge=0.0)


class DStarLite:
    """D* Lite on a fixed graph of 8-connected cells with occupancy ``blocked`` (Koenig &
    Likhachev 2002, Fig. 3, with a lazy-deletion binary heap as U)."""

    def __init__(self, grid: Grid, blocked: np.ndarray, start: int, goal: int):
        self.grid = grid
        self.ny = grid.ny
        self.cell = 1.0                               # costs in cells, not length units
        n = grid.size
        self.blocked = blocked.astype(bool).tolist()
        self.g = [INF] * n
        self.rhs = [INF] * n
        self.U: list[tuple[float, float, int]] = []
        self.inU: dict[int, tuple[float, float]] = {}
        self.km = 0.0
        self.start = self.last = start
        self.goal = goal
        self.nbrs = self._neighbours(grid)
        self.expansions = 0
        self.rhs[goal] = 0.0
        self._insert(goal, (self.h(start, goal), 0.0))

    @staticmethod
    @functools.lru_cache(maxsize=4)
    def _neighbours(grid: Grid) -> list[list[tuple[int, float]]]:
        """Per cell its 8-neighbours and the step length (numpy once, then lists)."""
        i, j = np.meshgrid(np.arange(grid.nx), np.arange(grid.ny), indexing="ij")
        i, j = i.ravel(), j.ravel()
        out: list[list[tuple[int, float]]] = [[] for _ in range(grid.size)]
        k = i * grid.ny + j
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            ok = (i + di >= 0) & (i + di < grid.nx) & (j + dj >= 0) & (j + dj < grid.ny)
            w = SQRT2 if di and dj else 1.0                          # cells
            for a, b in zip(k[ok].tolist(), ((i[ok] + di) * grid.ny + j[ok] + dj).tolist()):
                out[a].append((b, w))
        return out

    def h(self, a: int, b: int) -> float:
        """Octile distance between cells a and b, cells (consistent heuristic)."""
        ai, aj = divmod(a, self.ny)
        bi, bj = divmod(b, self.ny)
        dx, dy = abs(ai - bi), abs(aj - bj)
        return self.cell * (max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy))

    def key(self, s: int) -> tuple[float, float]:
        m = min(self.g[s], self.rhs[s])
        return (m + self.h(self.start, s) + self.km, m)        # k(s) = [min(g,rhs) + h + km; min(g,rhs)]

    def _insert(self, s: int, k: tuple[float, float]) -> None:
        self.inU[s] = k
        heapq.heappush(self.U, (k[0], k[1], s))

    def _top(self) -> tuple[float, float, int] | None:
        U, inU = self.U, self.inU
        while U:
            k1, k2, s = U[0]
            if inU.get(s) == (k1, k2):
                return U[0]
            heapq.heappop(U)                                   # stale entry
        return None

    def cost(self, u: int, v: int, w: float) -> float:
        return INF if self.blocked[u] or self.blocked[v] else w

    def update_vertex(self, u: int) -> None:
        if u != self.goal:
            if self.blocked[u]:
                self.rhs[u] = INF
            else:
                g, bl = self.g, self.blocked
                best = INF
                for v, w in self.nbrs[u]:                      # rhs(u) = min c(u,s') + g(s')
                    if not bl[v]:
                        c = w + g[v]
                        if c < best:
                            best = c
                self.rhs[u] = best
        self.inU.pop(u, None)
        if self.g[u] != self.rhs[u]:
            self._insert(u, self.key(u))

    def compute_shortest_path(self, max_expansions: int) -> bool:
        """Expand until the start is consistent (True) or the cap is hit (False)."""
        n = 0
        g, rhs = self.g, self.rhs
        while True:
            top = self._top()
            ks = self.key(self.start)
            if top is None or ((top[0], top[1]) >= ks and rhs[self.start] == g[self.start]):
                return True
            if n >= max_expansions:
                return False
            n += 1
            self.expansions += 1
            k_old = (top[0], top[1])
            u = top[2]
            k_new = self.key(u)
            if k_old < k_new:
                self._insert(u, k_new)
            elif g[u] > rhs[u]:
                g[u] = rhs[u]
                del self.inU[u]
                for s, _ in self.nbrs[u]:
                    self.update_vertex(s)
            else:
                g[u] = INF
                self.update_vertex(u)
                for s, _ in self.nbrs[u]:
                    self.update_vertex(s)

    def move_to(self, start: int) -> None:
        self.start = start

    def change_cells(self, cells: list[int], blocked_now: list[bool]) -> None:
        """Cells whose occupancy changed: k_m += h(s_last, s_start), then the vertices of
        every changed edge (the cell and its neighbours) are updated."""
        self.km += self.h(self.last, self.start)
        self.last = self.start
        touched = set()
        for c, b in zip(cells, blocked_now):
            self.blocked[c] = b
            touched.add(c)
            for s, _ in self.nbrs[c]:
                touched.add(s)
        for u in sorted(touched):
            self.update_vertex(u)

    def path(self, max_len: int) -> list[int]:
        """Greedy descent from the start: s <- argmin c(s, s') + g(s') (up to max_len cells)."""
        out = [self.start]
        s = self.start
        seen = {s}
        g = self.g
        for _ in range(max_len):
            if s == self.goal:
                break
            best, nxt = INF, -1
            for v, w in self.nbrs[s]:
                c = self.cost(s, v, w) + g[v]
                if c < best:
                    best, nxt = c, v
            if nxt < 0 or not math.isfinite(best) or nxt in seen:
                break
            out.append(nxt)
            seen.add(nxt)
            s = nxt
        return out


@register("dstar-lite")
class DStarLitePlanner(BaselinePlanner):
    """D* Lite on an online occupancy grid, pure-pursuit path following."""

    name = "dstar-lite"
    Options = DStarLiteOptions

    def reset_state(self) -> None:
        self.grid: Grid | None = None
        self.fixed: np.ndarray | None = None          # walls
        self.occ: np.ndarray | None = None            # occupancy the search uses now
        self.memory: dict[int, tuple] = {}            # static track id -> (kind, c, r, h, th)
        self.search: DStarLite | None = None
        self.goal_ij: tuple[int, int] | None = None
        self.replans = 0
        self.no_predict_until = -math.inf              # sim s: predictions off until then

    # ----------------------------------------------------------------- the map
    def _make_grid(self, cy: Cycle) -> None:
        o = self.opt
        fb = cy.odom.geofence
        if fb is not None:
            box = (fb.xmin, fb.xmax, fb.ymin, fb.ymax)
        else:
            m = o.world_margin
            box = (min(cy.p[0], cy.goal[0]) - m, max(cy.p[0], cy.goal[0]) + m,
                   min(cy.p[1], cy.goal[1]) - m, max(cy.p[1], cy.goal[1]) + m)
        self.grid = Grid.covering(*box, o.cell)
        infl = cy.R + cy.margin + o.cell_pad
        self.fixed = (walls(self.grid, *box, cy.R + min(cy.margin, 0.25 * infl))
                      if fb is not None else np.zeros(self.grid.size, bool))

    def _remember(self, cy: Cycle, msg: ObstacleList) -> None:
        """Update the remembered static obstacles from this list (module doc)."""
        prm = self.params
        seen = set()
        for o in msg.obstacles:
            if not (prm.use_unconfirmed or o.confirmed) or o.motion == "moving":
                continue
            seen.add(o.id)
            if o.shape == "circle":
                self.memory[o.id] = (0, (o.x, o.y), o.radius, (0.0, 0.0), 0.0)
            else:
                self.memory[o.id] = (1, (o.x, o.y), 0.0, (0.5 * o.length, 0.5 * o.width), o.theta)
        sp = msg.sensor_pose
        if sp is not None and msg.range_max > 0:
            reach = self.opt.forget_range_frac * msg.range_max
            for k in [k for k in self.memory if k not in seen]:
                c = self.memory[k][1]
                if math.hypot(c[0] - sp.x, c[1] - sp.y) < reach:  # should be seen: it is gone
                    del self.memory[k]

    def _occupancy(self, cy: Cycle, msg: ObstacleList, predict: bool = True) -> np.ndarray:
        o = self.opt
        self._remember(cy, msg)
        infl = cy.R + cy.margin + o.cell_pad
        cc, cr, bc, bh, bt = [], [], [], [], []
        for kind, c, r, h, th in self.memory.values():
            if kind == 0:
                cc.append(c), cr.append(r)
            else:
                bc.append(c), bh.append(h), bt.append(th)
        # moving tracks near the robot: now and predicted (x + v t), t in [0, predict_s]
        obs = cy.obs
        _, moving = obs.split_static()
        near = moving.near(cy.p, o.moving_range)
        ts = (np.linspace(0.0, o.predict_s, o.predict_samples) if predict and o.predict_s > 0
              else np.zeros(1))
        for t in ts:
            cc.extend((near.cc + t * near.cv).tolist()), cr.extend(near.cr.tolist())
            bc.extend((near.bc + t * near.bv).tolist()), bh.extend(near.bh.tolist())
            bt.extend(near.bt.tolist())
        occ = rasterise(self.grid, np.array(cc).reshape(-1, 2), np.array(cr),
                        np.array(bc).reshape(-1, 2), np.array(bh).reshape(-1, 2), np.array(bt),
                        infl)
        return occ | self.fixed

    # ----------------------------------------------------------------- the cycle
    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        o = self.opt
        if self.grid is None:
            self._make_grid(cy)
        grid = self.grid
        s = grid.cell_of(cy.p)
        goal = grid.cell_of(cy.goal)
        occ = self._occupancy(cy, obstacles, predict=cy.now >= self.no_predict_until)
        occ[s] = False                                               # it may always leave its cell
        occ[goal] = False
        gi, gj = divmod(goal, grid.ny)
        restart = (self.search is None or self.goal_ij is None
                   or max(abs(gi - self.goal_ij[0]), abs(gj - self.goal_ij[1])) > o.goal_replan_cells)
        if restart:
            self.search = DStarLite(grid, occ, s, goal)
            self.goal_ij = (gi, gj)
            self.replans += 1
        else:
            ds = self.search
            ds.move_to(s)
            changed = np.flatnonzero(occ != self.occ)
            if len(changed):
                ds.change_cells(changed.tolist(), occ[changed].tolist())
        self.occ = occ
        ds = self.search
        complete = ds.compute_shortest_path(o.max_expansions)
        for retry in ("current cells", "forget unseen"):
            if math.isfinite(ds.g[s]) or not complete:
                break
            if retry == "current cells":                              # predictions off a while
                self.no_predict_until = cy.now + o.predict_off_s
            # no path: (1) the moving obstacles' current cells only, no predictions; (2)
            # also forget the remembered static obstacles not reported now (unknown is
            # free again). Incremental repairs too; predictions come back next cycle.
            if retry == "forget unseen":
                seen = {t.id for t in obstacles.obstacles}
                self.memory = {k: v for k, v in self.memory.items() if k in seen}
            again = self._occupancy(cy, obstacles, predict=False)
            again[s] = again[goal] = False
            changed = np.flatnonzero(again != occ)
            if len(changed):
                ds.change_cells(changed.tolist(), again[changed].tolist())
                complete = ds.compute_shortest_path(o.max_expansions)
            self.occ = occ = again
        # straight when the grid segment to the target is free
        if line_free(grid, occ, cy.p, cy.goal):
            return self.command(cy, cy.straight_velocity(), points=np.array([cy.p, cy.goal]))
        if not math.isfinite(ds.g[s]) and not math.isfinite(ds.rhs[s]):
            return self._recover(cy)
        n_cells = cell_count(o.lookahead / grid.cell) + 3
        cells = ds.path(n_cells)
        pts = grid.centres_of(np.array(cells))
        pts[0] = cy.p
        if len(pts) < 2:
            return self._recover(cy)
        if ds.goal in cells:
            pts = np.vstack([pts[:-1], cy.goal])
        aim, _ = follow_polyline(pts, cy.p, o.lookahead)
        v = towards(cy.p, aim, cy.vmax, cy.dt)
        return self.command(cy, v, mode="optimised", points=pts,
                            best=float(ds.g[s]) * grid.cell)          # length unit

    def _recover(self, cy: Cycle) -> PlanResult:
        return escape(self, cy, 'no path on the grid')
