"""``rrt-star``: RRT* (S. Karaman and E. Frazzoli, "Sampling-based algorithms for optimal
motion planning", IJRR 2011) in a local window around the robot, with OMPL's own
implementation (``ompl.geometric.RRTstar``, OMPL 2.0.1 Python bindings) minimising path
length.

Each replan:

1. the window: a square of side ``window`` centred on the robot, clipped to the geofence;
2. a validity raster over it (cells of ``resolution``): a cell is valid when its centre is
   ``safety_margin`` + half a cell diagonal clear (beyond the robot radius) of every
   tracked obstacle, the moving ones at their positions x + v t for ``predict_samples``
   times t in [0, ``predict_s``] s, and of the geofence (numpy, one expression). OMPL's
   state validity checker (a Python function) looks the state up in it;
3. the local goal: the target when it is in the window (and valid); otherwise the valid
   point of the window's border (or of the raster) nearest to the target;
4. OMPL RRT* (in raster-cell coordinates, rounded to 1e-9 cell: the same problem in any
   length unit) from the robot to the local goal with ``iterations`` iterations (an
   iteration-count termination condition, not wall time, so that a seed gives one
   episode), extension ``range``, goal bias ``goal_bias``; OMPL's random generator is
   seeded (``ompl.util.RNG.setSeed``) from ``stream_rng(seed, "planner.rrt-star", seq)``
   before every replan; OMPL's logging is off (``ompl.util.setLogLevel(LOG_NONE)``).

A replan happens when there is no path, every ``replan_every`` cycles, when the rest of
the path is no longer clear (current obstacles, moving ones up to ``check_s`` s ahead), and
when the robot is within ``lookahead`` of the end of a path that ends short of the target.
Between replans the robot follows the path by pure pursuit (``lookahead``) at max_speed.
When the segment to the target is clear (obstacles predicted along it) the robot goes
straight (status ``straight``). No solution, or a start inside the margin: among standing
still and 16 directions at max_speed held for 1 s, the one that stays clearest of the
obstacles' predicted motion if it beats standing still (mode ``recovery``), else
``blocked`` (services/planner/baselines/_plan_common.py ``escape``).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from pydantic import Field

from shared.geometry import bounds_sdf
from shared.messages import ObstacleList
from shared.seeding import stream_rng

from ..base import PlannerOptions, PlanResult, register, scaled
from ._grid import SNAP, cell_count, cell_index
from ._plan_common import (BaselinePlanner, Cycle, escape, follow_polyline,
                           towards)

@functools.cache
def _ompl():
    """OMPL's own Python bindings (nanobind) as (base, geometric, util), or None without
    ompl. Imported at the first replan, not with the module: every run that registers the
    planners would load them otherwise, and nanobind reports OMPL's types as leaked at the
    interpreter's exit."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:                         # pragma: no cover - ompl is a dependency
        return None
    ou.setLogLevel(ou.LOG_NONE)                 # OMPL logs to stdout otherwise
    return ob, og, ou


class RRTStarOptions(PlannerOptions):
    """``options.rrt-star``: parameters of the RRT* baseline (robot-relative; the paper's
    robot, one step = 0.5 cm: window 30, range 3, goal_threshold 0.5, resolution 0.5,
    lookahead 2.5 cm)."""

    window: float = scaled(60.0, "steps", "side of the square planning window centred on "
                           "the robot", gt=0.0)
    iterations: int = Field(300, ge=10, le=100_000, description="RRT* iterations per replan "
                            "(termination by count, reproducible)")
    range: float = scaled(6.0, "steps", "maximum extension of one RRT* step (OMPL setRange)",
                          gt=0.0)
    goal_bias: float = Field(0.05, ge=0.0, le=1.0, description="probability of sampling the goal")
    goal_threshold: float = scaled(1.0, "steps", "a tree state this close to the local goal "
                                   "solves the problem", gt=0.0)
    resolution: float = scaled(1.0, "steps", "cell of the validity raster and "
                               "motion-checking step", gt=0.0)
    predict_s: float = Field(1.0, ge=0.0, description="moving obstacles are swept over "
                             "their predictions up to this far ahead, s")
    predict_samples: int = Field(3, ge=1, le=20, description="prediction times in [0, predict_s]")
    check_s: float = Field(0.5, ge=0.0, description="each cycle the rest of the path must "
                           "be clear of obstacles predicted up to this far ahead, s")
    replan_every: int = Field(10, ge=1, description="replan at least every this many cycles")
    lookahead: float = scaled(5.0, "steps", "pure-pursuit distance along the path", gt=0.0)


def segment_clear(cy: Cycle, a: np.ndarray, b: np.ndarray, speed: float, horizon: float,
                  need: float) -> bool:
    """True when the segment a-b keeps clearance >= need, each obstacle at its position
    predicted for the time the robot (at ``speed``) gets there (capped at ``horizon`` s)."""
    L = float(np.hypot(*(b - a)))
    n = max(2, int(math.ceil(L / max(0.5 * (cy.R + need), 1e-3))) + 1)
    s = np.linspace(0.0, L, n)
    pts = a[None] + (s / max(L, 1e-12))[:, None] * (b - a)[None]
    tau = np.minimum(s / max(speed, 1e-9), horizon)
    bins = np.unique(np.round(tau / max(cy.dt * 5, 1e-3)))             # ~0.5 s time bins
    for tb in bins:                                                   # loop over time bins
        sel = np.round(tau / max(cy.dt * 5, 1e-3)) == tb
        t = float(tau[sel].mean())
        if float(cy.clearance(pts[sel], t).min()) < need:
            return False
    return True


@register("rrt-star")
class RRTStarPlanner(BaselinePlanner):
    """RRT* (OMPL) in a local window, replanned on invalidation or every N cycles."""

    name = "rrt-star"
    Options = RRTStarOptions

    def reset_state(self) -> None:
        self.path: np.ndarray | None = None
        self.path_to_target = False
        self.since = 0
        self.replans = 0
        self.last_iterations = 0

    # ----------------------------------------------------------------- replanning
    def _raster(self, cy: Cycle, lo: np.ndarray, hi: np.ndarray):
        o = self.opt
        res = o.resolution
        nx = max(1, cell_count((hi[0] - lo[0]) / res))
        ny = max(1, cell_count((hi[1] - lo[1]) / res))
        i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        pts = np.stack([lo[0] + (i.ravel() + 0.5) * res, lo[1] + (j.ravel() + 0.5) * res], axis=1)
        ts = np.linspace(0.0, o.predict_s, o.predict_samples) if o.predict_s > 0 else np.zeros(1)
        reach = 0.75 * o.window + cy.R + cy.margin + cy.obs.max_speed() * o.predict_s
        near = cy.obs.near(cy.p, reach)
        clr = near.sdf(pts, ts).min(axis=1) if len(near) else np.full(len(pts), np.inf)
        fb = cy.odom.geofence
        if fb is not None:
            clr = np.minimum(clr, bounds_sdf(pts, fb.xmin, fb.xmax, fb.ymin, fb.ymax))
        need = cy.R + cy.margin + 0.5 * math.sqrt(2.0) * res           # centre clear => cell clear
        return (clr >= need), nx, ny, pts

    def _local_goal(self, cy: Cycle, lo, hi, valid, nx, ny, pts) -> np.ndarray | None:
        res = self.opt.resolution

        def ok(q):
            i = cell_index((q[0] - lo[0]) / res)
            j = cell_index((q[1] - lo[1]) / res)
            return 0 <= i < nx and 0 <= j < ny and bool(valid[i * ny + j])

        if np.all(cy.goal >= lo) and np.all(cy.goal <= hi):
            if ok(cy.goal):
                return cy.goal.copy()
            cand = pts[valid]                                         # nearest valid cell
        else:
            m = 48
            s = (np.arange(m) + 0.5) / m
            e = 0.5 * res
            x0, y0, x1, y1 = lo[0] + e, lo[1] + e, hi[0] - e, hi[1] - e
            border = np.concatenate([
                np.stack([x0 + s * (x1 - x0), np.full(m, y0)], 1),
                np.stack([x0 + s * (x1 - x0), np.full(m, y1)], 1),
                np.stack([np.full(m, x0), y0 + s * (y1 - y0)], 1),
                np.stack([np.full(m, x1), y0 + s * (y1 - y0)], 1)])
            keep = np.array([ok(q) for q in border])                  # 192 look-ups
            cand = border[keep] if keep.any() else pts[valid]
        if not len(cand):
            return None
        return cand[int(np.argmin(np.hypot(*(cand - cy.goal[None]).T)))]

    def _replan(self, cy: Cycle) -> np.ndarray | None:
        """A new local path (K, 2) from the robot, or None."""
        o = self.opt
        half = 0.5 * o.window
        lo, hi = cy.p - half, cy.p + half
        fb = cy.odom.geofence
        if fb is not None:
            lo = np.maximum(lo, [fb.xmin, fb.ymin])
            hi = np.minimum(hi, [fb.xmax, fb.ymax])
        if not np.all(hi - lo > o.resolution):
            return None
        valid, nx, ny, pts = self._raster(cy, lo, hi)
        res = o.resolution
        si = cell_index((cy.p[0] - lo[0]) / res) * ny + cell_index((cy.p[1] - lo[1]) / res)
        if not (0 <= si < len(valid)) or not valid[si]:
            return None                                               # start inside the margin
        goal = self._local_goal(cy, lo, hi, valid, nx, ny, pts)
        if goal is None:
            return None
        self.path_to_target = bool(np.hypot(*(goal - cy.goal)) <= 1e-9 * res)
        vb = bytes(valid.astype(np.uint8))
        # OMPL plans in raster cells (u = (q - lo) / resolution, rounded to 1e-9 cells):
        # the same problem, bit for bit, whatever the length unit of the scene
        def to_cells(q) -> list[float]:
            return [round(float((q[d] - lo[d]) / res), 9) for d in range(2)]

        def is_valid(state) -> bool:                                  # OMPL's validity checker
            i = int(state[0] + SNAP)                                  # (state >= 0: floor)
            j = int(state[1] + SNAP)
            return 0 <= i < nx and 0 <= j < ny and vb[i * ny + j] == 1

        ob, og, ou = _ompl()
        rng = stream_rng(self.params.seed, "planner.rrt-star", self.seq_of(cy.odom))
        ou.RNG.setSeed(int(rng.integers(1, 2**31 - 1)))   # OMPL's seed (> 0), before any OMPL object
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        for d, high in enumerate(to_cells(hi)):
            bounds.setLow(d, 0.0)
            bounds.setHigh(d, high)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(is_valid)
        si_ = ss.getSpaceInformation()
        si_.setStateValidityCheckingResolution(          # half a cell, as a share of the
            min(1.0, 0.5 / max(space.getMaximumExtent(), 1e-9)))   # window's extent
        start, target = space.allocState(), space.allocState()
        start[0], start[1] = to_cells(cy.p)
        target[0], target[1] = to_cells(goal)
        ss.setStartAndGoalStates(start, target, round(o.goal_threshold / res, 9))
        planner = og.RRTstar(si_)
        planner.setRange(round(o.range / res, 9))
        planner.setGoalBias(o.goal_bias)
        ss.setPlanner(planner)
        count = [0]

        def done() -> bool:                                           # iteration budget
            count[0] += 1
            return count[0] > o.iterations

        ss.solve(ob.PlannerTerminationCondition(done))
        self.last_iterations = count[0]
        self.replans += 1
        if not ss.haveSolutionPath():
            return None
        p = ss.getSolutionPath()
        cells = np.array([[p.getState(k)[0], p.getState(k)[1]] for k in range(p.getStateCount())])
        if len(cells) < 2 or float(np.hypot(*(cells[-1] - cells[0]))) < 1e-6:
            return None
        path = lo[None] + cells * res                                 # back to the scene's unit
        if not ss.haveExactSolutionPath():
            self.path_to_target = False
        return path

    def _path_ok(self, cy: Cycle, path: np.ndarray, idx: int) -> bool:
        """The rest of the path (from segment idx) keeps the safety margin, the obstacles
        at their positions predicted over ``check_s``."""
        rest = np.vstack([cy.p, path[idx + 1:]])
        if len(rest) < 2:
            return True
        seg = np.diff(rest, axis=0)
        L = np.hypot(*seg.T)
        step = 0.5 * self.opt.resolution
        pts = np.concatenate([a + np.linspace(0, 1, max(2, int(math.ceil(l / step)) + 1))[:, None] * d
                              for a, d, l in zip(rest[:-1], seg, L)])  # loop over path segments
        ts = np.linspace(0.0, self.opt.check_s, 3) if self.opt.check_s > 0 else np.zeros(1)
        return bool(cy.clearance(pts, ts).min() >= 0.5 * cy.margin)

    # ----------------------------------------------------------------- the cycle
    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        o = self.opt
        if segment_clear(cy, cy.p, cy.goal, cy.vmax, o.predict_s + 2.0, cy.margin):
            self.path = None
            return self.command(cy, cy.straight_velocity(), points=np.array([cy.p, cy.goal]))
        self.since += 1
        need = self.path is None or self.since >= o.replan_every
        idx = 0
        if not need:
            aim, idx = follow_polyline(self.path, cy.p, o.lookahead)
            end_near = float(np.hypot(*(self.path[-1] - cy.p))) <= o.lookahead
            need = (not self._path_ok(cy, self.path, idx)) or (end_near and not self.path_to_target)
        if need:
            if _ompl() is None:                                       # pragma: no cover
                return self.blocked(cy, "ompl is not installed")
            self.path = self._replan(cy)
            self.since = 0
            if self.path is None:
                return self._recover(cy)
        aim, _ = follow_polyline(self.path, cy.p, o.lookahead)
        if self.path_to_target and float(np.hypot(*(self.path[-1] - cy.p))) <= o.lookahead:
            aim = cy.goal
        v = towards(cy.p, aim, cy.vmax, cy.dt)
        return self.command(cy, v, mode="replan" if self.since == 0 else "optimised",
                            points=self.path, best=float(np.hypot(*np.diff(self.path, axis=0).T).sum()))

    def _recover(self, cy: Cycle) -> PlanResult:
        return escape(self, cy, 'no local path')
