"""The GOA planner (the paper's controller), pure: time and inputs are arguments.

One control cycle (:meth:`GOAPlanner.plan`), in order:

1. no target -> ``idle``; within the target's tolerance -> ``arrived`` (zero command);
   no obstacle list, or one older than ``stale_after_s`` sim s w.r.t. the odometry ->
   ``stale`` (zero command, event ``stale_inputs``, rate-limited).
2. The paper's reachability check: the straight segment to the target must stay clear of
   every tracked obstacle inflated by the robot radius + ``safety_margin``, each obstacle
   at its position predicted (x + v t) for the time the robot, at full speed, would be
   there (up to ``straight_horizon_s``), and the next position must pass the same
   look-ahead test as GOA candidates. Then go straight at min(max_speed, distance/dt)
   (``straight``: never overshoots the target).
3. Otherwise GOA (services.planner.goa) over the next position c within the reachable
   disc |c - p| <= max_speed * dt, minimising eq. (12):

       G(c) = lambda1 / clearance(c) + lambda2 * |c - target|                       (12)

   clearance(c) = signed distance (shared.geometry circle_sdf / box_sdf) from c to the
   nearest obstacle at its position one step ahead (x + v dt), minus the robot radius.
   A candidate is *safe* when, over ``lookahead_steps`` steps (the robot holding c, the
   obstacles moving at their tracked velocities, the mid-step point included), it stays
   ``safety_margin`` clear of every obstacle. When no candidate is safe, the fallback tiers
   rank the others (inside the margin; then colliding later in the look-ahead, later and
   shallower first) and such a move is made only if it is better than standing still
   (``recovery``); otherwise ``blocked``: zero command, event ``blocked``. A candidate that
   collides during the step (at dt/2 or dt) or leaves the geofence is never chosen (+inf).
4. Local minima (a wall or a U across the way): if in ``stall_window_s`` the distance to
   the target has fallen by less than ``stall_progress`` * max_speed * window, the planner
   follows the boundary (Bug-style, "hand on the wall"): each cycle it casts 72 rays of
   ``escape_probe`` steps, sweeping from its heading turned towards the obstacle away from
   it, and takes the first ray clear by radius + margin; eq. (12) then pulls to a sub-goal
   ``escape_lookahead`` steps along it (weight ``escape_weight`` on lambda2). The side is
   the one whose tangent points nearer the target. It leaves when closer to the target
   than where it was trapped and the ray to the target is clear; after
   ``escape_timeout_s`` it tries the other side, then gives up and starts over.
   Feasibility (3) is unchanged while escaping. Moving obstacles stay out of it: the
   side, rays and leave test follow only obstacles slower than 0.1 max_speed
   (``escape_static_only``; no trap without one within the rays), the stall window
   restarts while a moving obstacle within ``stall_moving_guard`` closes in, and a full
   turn of the heading (``escape_loop_turns``) ends it (a closed obstacle not in the way).

Moving obstacles (defaults on; docs/planner.md): predictions t s ahead are inflated by
``manoeuvre_frac`` x speed x t (turns, bounces); no straight move while a moving obstacle
within ``straight_guard`` closes in; the look-ahead of a candidate is the better of holding
it and keeping its velocity (``contingency``); eq. (12)'s clearance is the minimum over
``objective_lookahead`` steps; unsafe fallbacks are ranked by clearance (``recovery_flee``);
predictions are reflected off the geofence (``predict_bounce``).

The command is (c - p) / dt, capped at max_speed (``optimised``). Each cycle draws its
random numbers from ``stream_rng(seed, "planner.goa", seq)`` ("planner.<name>" for a
subclass). The optimiser is :meth:`GOAPlanner.optimise` (GOA); the PSO and GA baselines
(services.planner.baselines.swarm) override only that method.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import numpy as np
from pydantic import Field

from shared.geometry import bounds_sdf
from shared.linspace import linspace
from shared.messages import (Bounds, Event, ObstacleList, Odometry, PlanDebug, Target,
                             TrackedObstacle, VelocityCommand)
from shared.seeding import stream_rng
from shared.trusted import trusted
from shared.once import run_once

from . import goa
from .obstacle_set import ObstacleSet
from .obstacle_table import once
from .obstacles import SeenMap, point_sigmas, static_returns
from .prepared import CULL_MIN_POINTS, SLACK, PreparedSet, kernels as _kernels
from .cycle_swarm import CycleObjective, minimise
from .base import (PLANNERS, EventGate, Planner, PlannerOptions, PlannerParams, PlanResult,
                   make_planner, params_from, register, scaled)

__all__ = ["GOAPlanner", "GOAOptions", "PLANNERS", "make_planner", "ObstacleSet", "params_from"]

PENALTY = 1e6        # objective offset of "recovery" candidates (inside the margin)
STEP_SHRINK = 1.0 - 1e-9   # keeps |c - p| / dt strictly under max_speed (no re-capping)
MOVING_FRAC = 0.1    # the straight guard counts obstacles faster than this x max_speed as moving
SAME_SEED = 1e-6     # warm-start seeds closer than this (in steps) are one seed (snap_seeds)
_STATUSES = frozenset(get_args(VelocityCommand.model_fields["status"].annotation))


def goal_margin(goal: np.ndarray, tolerance: float, R: float, margin: float,
                still: ObstacleSet, fence: Any = None) -> float:
    """The safety margin to keep near the goal, where the tolerance wins over it:
    ``margin`` when some point of the goal disc (radius ``tolerance`` about ``goal``:
    the centre and 16 points on each of the rings at 1/2 and 19/20 of the radius) keeps
    it from every still obstacle and the geofence; else half the best clearance (beyond
    the robot radius R) such a point has, at least 0."""
    a = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    pts = np.concatenate([goal[None], goal[None] + 0.5 * tolerance * ring,
                          goal[None] + 0.95 * tolerance * ring])
    d = still.sdf(pts, np.zeros(1))[:, 0] if len(still) else np.full(len(pts), np.inf)
    if fence is not None:
        d = np.minimum(d, bounds_sdf(pts, fence.xmin, fence.xmax, fence.ymin, fence.ymax))
    best = float(np.max(d - R))
    return margin if best >= margin else max(0.0, 0.5 * best)


@run_once
def warm_kernels() -> None:
    """Load the planner's compiled kernels (services/planner/kernels.py; compile them if
    the cache is empty) with the argument types a cycle uses, by planning one cycle of a
    small synthetic scene: once per process, when the first GOA planner is made, so that
    no real cycle pays for it (docs/benchmarks.md has the times)."""
    fence = Bounds(xmin=0.0, xmax=100.0, ymin=0.0, ymax=100.0)
    od = Odometry(stamp=0.0, seq=0, x=50.0, y=50.0, radius=1.0, max_speed=5.0, dt=0.1,
                  geofence=fence)
    ol = ObstacleList(stamp=0.0, seq=0, obstacles=[
        TrackedObstacle(id=0, x=53.0, y=50.0, radius=1.5),
        TrackedObstacle(id=1, x=50.0, y=54.0, vx=-2.0, shape="box", length=2.0, width=1.0,
                        radius=1.2, motion="moving")])
    GOAPlanner(PlannerParams(swarm_size=8, iterations=1)).plan(
        0.0, od, Target(stamp=0.0, x=60.0, y=50.0, tolerance=1.0), ol)
    pts = np.random.default_rng(0).uniform(40.0, 60.0, (1000, 2))
    ObstacleSet.from_message(ol, 0.0).sdf(pts, np.arange(3) * 0.1)   # Pairs.sdf_xy


# --------------------------------------------------------------------------- search space
def snap_seeds(D: np.ndarray, tol: float = SAME_SEED) -> np.ndarray:
    """Warm-start seeds D (M, 2), in steps: a seed within ``tol`` of an earlier one becomes
    an exact copy of it. GOA's social force between two agents apart by rounding only
    (the previous choice was the straight step, computed in cm or in m) points along a
    unit vector of rounding noise; exact copies feel none, in any unit."""
    D = np.array(D, float)
    for i in range(1, len(D)):
        d = np.hypot(*(D[:i] - D[i][None]).T)
        j = int(np.argmin(d))
        if d[j] <= tol:
            D[i] = D[j]
    return D


def square_to_disc(U: np.ndarray) -> np.ndarray:
    """Radial stretch of the square [-1, 1]^2 onto the unit disc: u |u|_inf / |u|_2."""
    n2 = np.hypot(U[:, 0], U[:, 1])
    ninf = np.max(np.abs(U), axis=1)
    scale = np.divide(ninf, n2, out=np.zeros_like(n2), where=n2 > 0.0)
    return U * scale[:, None]


def disc_to_square(V: np.ndarray) -> np.ndarray:
    """Inverse of :func:`square_to_disc` (points of the unit disc)."""
    n2 = np.hypot(V[:, 0], V[:, 1])
    ninf = np.max(np.abs(V), axis=1)
    scale = np.divide(n2, ninf, out=np.zeros_like(n2), where=ninf > 0.0)
    return np.clip(V * scale[:, None], -1.0, 1.0)


# --------------------------------------------------------------------------- the planner
@dataclass
class _Escape:
    side: int            # +1: keep the obstacle on the right (turn left), -1: the other way
    d_hit: float         # distance to the target when the trap was detected, length unit
    t_start: float       # sim s
    heading: np.ndarray  # current direction of travel along the boundary (unit)
    flipped: bool = False
    turned: float = 0.0  # signed sum of the heading's turns while following, rad


@dataclass
class _Cycle:
    """Everything one cycle needs, in world units."""

    p: np.ndarray         # robot position (2,)
    goal: np.ndarray      # point eq. (12) pulls to (target one step ahead, or a sub-goal)
    step: float           # reachable step, length unit
    dt: float
    R: float              # robot radius
    obs: ObstacleSet      # obstacles that matter this cycle (near the robot)
    all_obs: ObstacleSet  # every tracked obstacle
    fence: Any            # Bounds or None
    t_hold: np.ndarray    # (K,) look-ahead times, s
    clr_stay: float       # predicted clearance when standing still
    margin: float = 0.0   # safety margin of this cycle (safety_margin, or less at the goal)
    prep: PreparedSet | None = None   # near obstacles: column 0 at dt/2, k at k dt (the fixed
    moving: bool = False              # ones in every column); one column when none moves
    reach: float = 0.0                # candidates within this of p: the cached culling holds
    layout: dict = field(default_factory=dict)  # cont -> the culled pairs of prep (a swarm's)
    fence_here: float = 0.0           # robot's own clearance to the geofence now
    goal_weight: float = 1.0          # multiplies lambda2 (escape_weight while escaping)
    arrive: np.ndarray | None = None  # goal-first: (x, y, tolerance) of the goal disc
    lambda1: float | None = None      # eq. (12)'s lambda1 this cycle (None: the setting)
    f_stay: float = math.inf          # objective of standing still (recovery must beat it;
    goal0: np.ndarray | None = None   # GOAPlanner._f_stay), towards goal0: the cycle's goal
    wall_obs: ObstacleSet | None = None   # what boundary following follows (GOAPlanner._walls)
    vmax: float = 0.0                     # the robot's max speed, length unit/s


class GOAOptions(PlannerOptions):
    """``options.goa``: what the planner takes for static structure (docs/planner.md)."""

    static_geometry: Literal["tracks", "returns"] = Field(
        "tracks", description="static structure as the list's static tracks (fitted circles "
        "and boxes: the paper's method) or as its static returns (points, and points along its "
        "segments, as still circles of radius their 1-sigma, in place of the static tracks; "
        "the tracks are kept when the list has no returns)")
    returns_spacing: float = scaled(0.1, "radii", "spacing of the points taken along the "
                                    "list's static segments (static_geometry: returns)", gt=0.0)


def returns_table(msg: ObstacleList, spacing: float) -> np.ndarray:
    """The list's static returns (P, 3): x, y and their 1-sigma (length unit; points and
    points along segments at ``spacing``), made once per message (obstacle_table.once)."""
    def make(m: ObstacleList) -> np.ndarray:
        pts = static_returns(m, spacing)
        return np.column_stack([pts, point_sigmas(pts, m)]).reshape(-1, 3)
    return once(msg, ("returns", float(spacing)), make)


@register("goa")
class GOAPlanner(Planner):
    """The paper's planner: reachability check, then GOA over the next position (eq. 12)."""

    name = "goa"
    Options = GOAOptions

    def reset(self) -> None:
        self._prev_step: np.ndarray | None = None
        self._progress: collections.deque[tuple[float, float]] = collections.deque()
        self._escape: _Escape | None = None
        self._events = EventGate(self.params.event_period_s)
        self._cycle_no = 0
        self._seen: tuple[SeenMap, tuple | None, np.ndarray | None] = (None, None, None)
        warm_kernels()

    # ----------------------------------------------------------------- objective
    def candidates(self, U: np.ndarray, cy: _Cycle) -> np.ndarray:
        """GOA coordinates U (N, 2) in [-1, 1]^2 -> next positions (N, 2), length unit."""
        if self.params.search_region == "disc":                       # p + step square_to_disc(U)
            return _kernels().square_to_disc(np.ascontiguousarray(U, dtype=float), cy.p, cy.step)
        return cy.p[None] + cy.step * U

    def assess(self, C: np.ndarray, cy: _Cycle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted clearances (signed distance minus the robot radius) of next positions
        C (N, 2): during the step (the mid-step point at dt/2 and C at dt) (N,), over the
        look-ahead (C held until K dt) (N,), and the number of look-ahead steps C stays
        collision-free (N,) (K: all). With ``contingency: hold_or_continue`` the look-ahead
        is the better (longer collision-free, then clearer) of holding C and keeping the
        velocity (C - p) / dt. The minimum clearance over the first ``objective_lookahead``
        steps is kept in ``self._clr_obj`` for eq. (12)."""
        contingent = self.params.contingency == "hold_or_continue" and len(cy.t_hold) > 1
        mid, hold, cont = self._clearances_kn(C, cy, contingent)     # (N,), (K', N), (K, N)
        K = len(cy.t_hold)
        hit = hold < 0.0
        if hold.shape[0] == 1:                                        # fixed: all or nothing
            survive = np.where(hit[0], 0, K)
        else:
            survive = np.where(hit.any(axis=0), hit.argmax(axis=0), K)
        if contingent:
            hit = cont < 0.0
            s_c = np.where(hit.any(axis=0), hit.argmax(axis=0), K)
            better = (s_c > survive) | ((s_c == survive) & (cont.min(axis=0) > hold.min(axis=0)))
            hold = np.where(better[None], cont, hold)
            survive = np.where(better, s_c, survive)
        m = min(self.params.objective_lookahead, hold.shape[0])
        self._clr_obj = np.minimum(mid, hold[:m].min(axis=0))
        return np.minimum(mid, hold[0]), np.minimum(mid, hold.min(axis=0)), survive

    def _clearances_kn(self, C: np.ndarray, cy: _Cycle, cont: bool) -> tuple[np.ndarray, ...]:
        """Clearances (signed distance minus the robot radius) of next positions C (N, 2),
        the plain numpy way (the reference of :meth:`objective`'s kernel; non-finite
        inputs), time-major:
        mid-step (N,) (the point at dt/2), held (K', N) (C at dt .. K dt; K' = 1 when
        nothing moves), and with ``cont`` keeping the velocity (K, N) (at k dt at
        p + k (C - p), the geofence too), else None."""
        n, K = len(C), len(cy.t_hold)
        Kh = K if cy.moving else 1
        cols, k, Q = self._columns(cy, cont)
        # query points (Q, 2, N): the mid-step point, C held Kh times, then p + k (C - p)
        CT, p2 = C.T, cy.p[:, None]
        XY = np.empty((Q, 2, n))
        np.multiply(0.5, np.add(p2, CT), out=XY[0])                   # 0.5 (p + C)
        XY[1:1 + Kh] = CT
        step = CT - p2                                                # C - p
        if cont:
            np.add(np.multiply(k, step), p2, out=XY[1 + Kh:])        # p + k (C - p)
        X, Y = XY[:, 0], XY[:, 1]                                     # (Q, N) each
        d = cy.prep.exact_sdf_at(np.stack([X.T, Y.T], axis=-1), cols).T   # (Q, N), plainly
        if cont and cy.fence is not None:                             # bounds_sdf of p + k (C - p)
            lo, hi = self._fence_arrays(cy)                           # (2, 1) each
            q, dq = XY[1 + Kh:], d[1 + Kh:]                           # (K, 2, N), (K, N)
            np.minimum(dq, np.minimum(q - lo, hi - q).min(axis=1), out=dq)
        d -= cy.R                                                     # (min(a, b) - R: the same
        return d[0], d[1:1 + Kh], (d[1 + Kh:] if cont else None)     # as min(a - R, b - R))

    def _fence_arrays(self, cy: _Cycle) -> tuple[np.ndarray, np.ndarray]:
        """(xmin, ymin) and (xmax, ymax) of the geofence as (2, 1) columns; once per cycle."""
        got = cy.layout.get("fence")
        if got is None:
            fb = cy.fence
            got = cy.layout["fence"] = (np.array([[fb.xmin], [fb.ymin]], float),
                                        np.array([[fb.xmax], [fb.ymax]], float))
        return got

    def _columns(self, cy: _Cycle, cont: bool) -> tuple[np.ndarray, np.ndarray, int]:
        """The query columns of :meth:`_clearances_kn` (their columns of ``cy.prep``), the
        multiples k (K, 1, 1) of the step continued, and their number; once per cycle."""
        K = len(cy.t_hold)
        key = ("columns", K, cy.moving, cont)
        steady = self._steady_arrays()
        got = steady.get(key)
        if got is None:
            Kh = K if cy.moving else 1
            cols = [np.zeros(1, np.intp), np.arange(1, Kh + 1) if cy.moving else np.zeros(1, np.intp)]
            if cont:
                cols.append(np.arange(1, K + 1) if cy.moving else np.zeros(K, np.intp))
            c = np.concatenate(cols)
            got = steady[key] = (c, np.arange(1, K + 1, dtype=float)[:, None, None], len(c))
        return got

    def _steady_arrays(self) -> dict:
        """Arrays that depend only on the look-ahead's shape (K, whether something moves,
        the contingency), not on the cycle: made once per planner, read-only by use
        (never written: the kernels and numpy read them)."""
        got = self.__dict__.get("_steady")
        if got is None:
            got = self._steady = {}
        return got

    def objective(self, C: np.ndarray, cy: _Cycle) -> np.ndarray:
        """Eq. (12) over next positions C (N, 2), in tiers: :meth:`objective_reference`,
        compiled (services/planner/kernels.py ``evaluate``: the query points, their
        distances to the cycle's culled obstacle rows, the geofence, the assessment of
        :meth:`assess` and the tiers; the same bits). Sets ``self._assessed`` (clearance
        during the step, over the look-ahead, steps survived) and ``self._clr_obj``.
        Non-finite inputs take the reference."""
        C = np.ascontiguousarray(C, dtype=float)
        rows = self._kernel_rows(C, cy)
        if rows is None:
            return self.objective_reference(C, cy)
        K = len(cy.t_hold)
        f, clr_step, clr_all, survive, self._clr_obj = _kernels().evaluate(
            C, cy.p, np.asarray(cy.goal, float), K if cy.moving else 1, K, *rows)
        self._assessed = (clr_step, clr_all, survive)
        return f

    def _kernel_rows(self, C: np.ndarray, cy: _Cycle) -> tuple | None:
        """The obstacle rows of the query columns for :meth:`objective`'s kernel: the
        cycle's culled pairs when C (a swarm) lies in the step disc, else every near
        obstacle of each column; None for non-finite inputs. Made once per cycle."""
        reach = _kernels().max_step(C, cy.p)                          # NaN, inf: not finite
        if not (cy.prep.finite and math.isfinite(reach)):
            return None
        return self._cycle_rows(cy, len(C) >= CULL_MIN_POINTS and reach <= cy.reach)

    def _cycle_rows(self, cy: _Cycle, culled: bool) -> tuple:
        """:meth:`_kernel_rows` of the cycle's culled pairs (``culled``) or of every near
        obstacle; made once per cycle (services/planner/cycle_swarm.py takes them too)."""
        K = len(cy.t_hold)
        cont = self.params.contingency == "hold_or_continue" and K > 1
        key = ("rows", cont, culled)
        got = cy.layout.get(key)
        if got is None:
            skey = ("rows", K, cy.moving, cont)
            steady = self._steady_arrays()
            fixed = steady.get(skey)
            if fixed is None:                                         # once per planner
                cols, _, Q = self._columns(cy, cont)
                Kh = K if cy.moving else 1
                kk = np.concatenate([[0.5], np.ones(Kh)] + ([np.arange(1, K + 1.0)] if cont else []))
                same = np.concatenate([[0], np.ones(Kh)] + ([np.arange(2, K + 2)] if cont else []))
                fixed = steady[skey] = (cols.astype(np.int64), Q, kk, same.astype(float))
            cols64, Q, kk, same_f = fixed
            prep = cy.prep
            par, r_out, r_in = prep._rows()
            rows = _kernels().cycle_rows(par, r_out, r_in, cols64,
                                         np.tile(cy.p, (Q, 1)), kk * cy.reach,
                                         same_f, prep.still[0], prep.still[1],
                                         prep.nc, culled, prep.r_max, SLACK)
            got = cy.layout[key] = rows
        ckey = ("consts", cont, cy.goal_weight, cy.lambda1, cy.margin, cy.fence_here,
                cy.arrive is None)
        consts = cy.layout.get(ckey)
        if consts is None:
            consts = cy.layout[ckey] = self._kernel_consts(cy, cont)
        return (cont, *got, *consts)

    def _kernel_consts(self, cy: _Cycle, cont: bool) -> tuple:
        """The cycle's settings as :func:`kernels.evaluate` takes them (after the rows)."""
        prm = self.params
        fb = cy.fence
        fence = (np.array([fb.xmin, fb.xmax, fb.ymin, fb.ymax], float) if fb is not None
                 else np.zeros(4))
        lam1 = prm.lambda1 if cy.lambda1 is None else cy.lambda1
        arrive = cy.arrive if cy.arrive is not None else np.zeros(3)
        return (fence, cont and fb is not None,
                fb is not None and cy.fence_here < 2.0 * cy.step, float(cy.fence_here),
                float(cy.R), float(cy.margin), 1e-9 * cy.step, float(lam1),
                prm.lambda2 * cy.goal_weight, float(prm.lambda1), float(prm.lambda2),
                np.asarray(arrive, float), cy.arrive is not None, bool(prm.recovery_flee),
                int(prm.objective_lookahead), prm.search_region != "disc", float(cy.step),
                goa.fast_libm())

    def objective_reference(self, C: np.ndarray, cy: _Cycle) -> np.ndarray:
        """Eq. (12) over next positions C (N, 2), in tiers (lower is better):

        - safe: clear by the margin during the step and the look-ahead: G of eq. (12);
        - inside the margin, collision-free over the look-ahead: PENALTY (1 + intrusion
          / margin) + G;
        - collision-free during the step, colliding later in the look-ahead if held:
          PENALTY (3 + 2 steps lost + overlap / radius + intrusion / margin) + G (later and
          shallower collisions better);
        - colliding during the step, outside the geofence, beyond the step: +inf.
        """
        prm = self.params
        clr_step, clr_all, survive = self._assessed = self.assess(C, cy)
        clr_obj = np.where(self._clr_obj > 0.0, self._clr_obj, clr_step)   # min over the
        K = len(cy.t_hold)                                            # objective look-ahead if clear
        lam1 = prm.lambda1 if cy.lambda1 is None else cy.lambda1
        d_goal = np.hypot(*(C - cy.goal[None]).T)
        g = (lam1 / np.maximum(clr_obj, 1e-9 * cy.step)               # (12) lambda1 / min D_GO
             + prm.lambda2 * cy.goal_weight * d_goal)                 # + lambda2 D_GT
        if cy.arrive is not None:                                     # goal-first: inside the
            inside = np.hypot(*(C - cy.arrive[None, :2]).T) <= 0.95 * cy.arrive[2]   # goal disc
            g = np.where(inside, prm.lambda2 * d_goal, g)             # arriving wins
        sm = cy.margin                                                # safety margin this cycle
        margin = max(sm, 1e-9 * cy.step)
        if clr_all.min() >= sm:                                       # all safe (the usual case)
            f = g
        else:
            intrusion = np.clip((sm - clr_step) / margin, 0.0, 1.0)
            if prm.recovery_flee:                                     # unsafe: clearance, not goal
                g_bad = prm.lambda1 / np.maximum(clr_step, 1e-9 * cy.step) - prm.lambda2 * clr_all
            else:
                g_bad = g
            f = np.where(clr_all >= sm, g,
                         PENALTY * (1.0 + np.clip((sm - clr_all) / margin, 0.0, 1.0)) + g_bad)
            depth = np.clip(-clr_all / max(cy.R, 1e-9), 0.0, 1.0)      # worst overlap, in radii
            f = np.where(survive < K, PENALTY * (3.0 + 2.0 * (K - survive) + depth + intrusion) + g_bad, f)
        bad = clr_step < 0.0                                          # collision during the step
        if cy.fence is not None and cy.fence_here < 2.0 * cy.step:   # the fence is within reach
            fb = cy.fence
            inside = bounds_sdf(C, fb.xmin, fb.xmax, fb.ymin, fb.ymax) - cy.R
            bad |= inside < min(0.0, cy.fence_here)                   # out of the geofence
        if prm.search_region != "disc":                               # (the disc map cannot exceed it)
            bad |= np.hypot(*(C - cy.p[None]).T) > cy.step * (1.0 + 1e-9)   # beyond the step
        return np.where(bad, np.inf, f)

    # ----------------------------------------------------------------- checks
    def straight_clear(self, p: np.ndarray, target: np.ndarray, speed: float,
                       cy: _Cycle) -> bool:
        """The paper's reachability check on the segment p -> target (module doc, 2)."""
        dist = float(np.hypot(*(target - p)))
        if dist <= 0.0:
            return True
        need = cy.R + cy.margin
        h = max(min(cy.step, 0.5 * need), 1e-6 * cy.step)             # sample spacing
        m = max(1, int(math.ceil(dist / h)))
        s = linspace(dist / m, dist, m)                               # arc length of samples
        pts = p[None] + (s / dist)[:, None] * (target - p)[None]
        tau = s / max(speed, 1e-9)                                    # when the robot is there
        H = self.params.straight_horizon_s
        obs = cy.all_obs                                              # those that may come near
        order, nco, vmax = obs.along_indices(p, target, need + obs.max_speed() * H)   # the way
        if not len(order):
            return True
        if vmax == 0.0:                                               # all static: one column
            nb, edges = 0, np.zeros(1)
            prep = obs.prepare_only(order, nco, np.zeros(1), np.zeros(1))
        else:
            width = max(cy.dt * 5.0, 0.25)                            # time bins, s
            nb = max(1, int(math.ceil(min(tau.max(), H) / width)))
            edges = np.minimum(np.arange(nb + 1) * width, H)
            t_mid = np.append(0.5 * (edges[:-1] + edges[1:]), H)
            half = np.append(0.5 * (edges[1:] - edges[:-1]), 0.0)
            prep = obs.prepare_only(order, nco, t_mid, half)          # swept within each bin
        if prep.finite and np.isfinite(pts).all():                    # compiled: stops at the first
            par = prep._rows()[0]
            T, n = par.shape[1], par.shape[2]
            return not _kernels().straight_below(pts, tau, edges, float(H), nb,
                                                 par.reshape(7, T * n), n, 2.0 * prep.r_max,
                                                 float(need), goa.fast_libm())
        return self._straight_reference(pts, tau, H, nb, edges, prep, need)

    @staticmethod
    def _straight_reference(pts: np.ndarray, tau: np.ndarray, H: float, nb: int,
                            edges: np.ndarray, prep: PreparedSet, need: float) -> bool:
        """:meth:`straight_clear`'s distances the numpy way (the reference of
        kernels.straight_below; non-finite inputs): samples pts (m, 2) at times tau (m,),
        time bin k (edges[k] .. edges[k + 1], bin 0 from 0, bin nb beyond H) in column k
        of prep (nb 0: all static, one column)."""
        m = len(tau)
        if nb == 0:
            qx, qy, cols, starts = pts[None, :, 0], pts[None, :, 1], np.zeros(1, np.intp), None
        else:
            member = np.empty((nb + 1, m), bool)                      # bin k holds sample i
            member[:nb] = (tau[None] >= edges[:-1, None]) & (tau[None] <= edges[1:, None])
            member[0] = tau <= edges[1]                               # a sample on an edge: in both
            member[nb] = tau > H                                      # beyond the horizon
            b, i = np.nonzero(member)                                 # one query per (bin, sample)
            if not len(b):
                return True
            qx, qy, cols = pts[i, 0, None], pts[i, 1, None], b
            starts = np.flatnonzero(np.diff(b, prepend=-1))           # the bins' first queries
        d = prep.exact_sdf_at(np.stack([qx.T, qy.T], axis=-1), cols).T
        if starts is None:                                            # static: the overall minimum
            return bool(d.min() >= need)
        return not bool((np.minimum.reduceat(d[:, 0], starts) < need).any())   # per bin

    def _guarded(self, cy: _Cycle, v_robot: np.ndarray, max_speed: float) -> bool:
        """True when a moving obstacle (speed above MOVING_FRAC x max_speed) is within
        ``straight_guard`` of the robot (surface to surface) and closing in on it:
        (x_o - p) . (v_o - v_robot) < 0. Straight is then not trusted (its prediction
        cannot foresee a reversal)."""
        guard = self.params.straight_guard
        if guard <= 0.0:
            return False
        return cy.all_obs.closing(cy.p, guard + cy.R, v_robot, MOVING_FRAC * max_speed)

    def _pressed(self, cy: _Cycle, odom: Odometry) -> bool:
        """True when a moving obstacle (speed above MOVING_FRAC x max_speed) is within
        ``stall_moving_guard`` of the robot (surface to surface) and closing in on it,
        (x_o - p) . (v_o - v_robot) < 0 with v_robot the last commanded step / dt: the
        robot is then avoiding it, and a lack of progress is not a trap."""
        guard = self.params.stall_moving_guard
        if guard <= 0.0:
            return False
        v_robot = np.zeros(2) if self._prev_step is None else self._prev_step / cy.dt
        return cy.all_obs.closing(cy.p, guard + cy.R, v_robot, MOVING_FRAC * odom.max_speed)

    def _has_walls(self, cy: _Cycle) -> bool:
        """A trap needs something to follow: an obstacle within the escape rays' reach
        (with ``escape_static_only``: a still one; else any obstacle near the robot)."""
        if not self.params.escape_static_only:
            return bool(len(cy.obs))
        reach = self.params.escape_probe * cy.step + cy.R + cy.margin
        return bool(len(self._walls(cy).near(cy.p, reach)))

    # ----------------------------------------------------------------- helpers
    def _event(self, now: float, odom: Odometry, kind: str, detail: str,
               data: dict | None = None, status: str = "") -> list[Event]:
        return self._events.event(now, odom.seq, kind, detail, data, status)

    def _result(self, now: float, odom: Odometry, status: str, v: np.ndarray,
                mode: str | None = None, events: list[Event] | None = None,
                swarm: np.ndarray | None = None, fitness: np.ndarray | None = None,
                chosen: np.ndarray | None = None, best: float | None = None) -> PlanResult:
        self._events.status = status
        stamp, vx, vy = max(now, 0.0), float(v[0]), float(v[1])
        cmd = dict(stamp=stamp, seq=odom.seq, vx=vx, vy=vy, planner=self.name, status=status)
        dbg = dict(stamp=stamp, seq=odom.seq, planner=self.name, mode=mode or status,
                   swarm=[] if swarm is None else swarm.tolist(),
                   fitness=[] if fitness is None else np.asarray(fitness, float).tolist(),
                   chosen=[] if chosen is None else [float(x) for x in chosen],
                   best_fitness=None if best is None else float(best))
        ok = (type(stamp) is float and math.isfinite(stamp) and math.isfinite(vx)
              and math.isfinite(vy) and type(odom.seq) is int and odom.seq >= -1
              and status in _STATUSES and (swarm is None or np.ndim(swarm) == 2)
              and (fitness is None or np.ndim(fitness) == 1) and (chosen is None or np.ndim(chosen) == 1))
        if ok:                                   # this cycle's own values: built trusted
            return PlanResult(cmd=trusted(VelocityCommand, cmd), debug=trusted(PlanDebug, dbg),
                              events=events or [])
        return PlanResult(cmd=VelocityCommand(**cmd), debug=PlanDebug(**dbg), events=events or [])

    def _stop(self, now: float, odom: Odometry, status: str,
              events: list[Event] | None = None, **kw: Any) -> PlanResult:
        self._prev_step = None
        return self._result(now, odom, status, np.zeros(2), events=events, **kw)

    def _make_cycle(self, odom: Odometry, goal: np.ndarray, obstacles: ObstacleList,
                    target: np.ndarray | None = None, tolerance: float = 0.0) -> _Cycle:
        prm = self.params
        p = np.array([odom.x, odom.y], float)
        step = odom.max_speed * odom.dt * STEP_SHRINK
        all_obs = ObstacleSet.from_message(obstacles, odom.stamp, sigma=prm.cov_sigma,
                                           cap=prm.max_cov_inflation,
                                           use_unconfirmed=prm.use_unconfirmed,
                                           manoeuvre=prm.manoeuvre_frac,
                                           fence=odom.geofence if prm.predict_bounce else None,
                                           returns=self._returns(obstacles))
        K = prm.lookahead_steps
        tkey = ("times", K, odom.dt)
        steady = self._steady_arrays()
        times = steady.get(tkey)
        if times is None:                                             # once per planner
            t_hold = odom.dt * np.arange(1, K + 1, dtype=float)
            times = steady[tkey] = (t_hold, np.concatenate([[0.5 * odom.dt], t_hold]))
        t_hold, t_cols = times
        # obstacles that could matter: reach the step disc over the look-ahead (feasibility),
        # or be near enough for 1/clearance to weigh (3 sqrt(lambda1 / lambda2))
        comfort = (3.0 * math.sqrt(prm.lambda1 / prm.lambda2) if prm.lambda2 > 0 else math.inf)
        reach = (odom.radius + step + all_obs.max_speed() * t_hold[-1] + prm.safety_margin
                 + (prm.max_cov_inflation if all_obs.inflates else 0.0) + max(comfort, step))
        if prm.contingency == "hold_or_continue":                     # it may travel K steps
            reach += step * K
        margin = prm.safety_margin
        if (prm.goal_first and target is not None
                and np.hypot(*(target - p)) <= tolerance + odom.radius + margin + step * K):
            still = all_obs.slower_than(MOVING_FRAC * odom.max_speed)
            margin = goal_margin(target, tolerance, odom.radius, margin, still, odom.geofence)
        cy = _Cycle(p=p, goal=goal, step=step, dt=odom.dt, R=odom.radius,
                    obs=all_obs.near(p, reach), all_obs=all_obs, fence=odom.geofence,
                    t_hold=t_hold, clr_stay=math.inf, margin=margin, goal0=goal)
        if margin < prm.safety_margin:                                # the goal disc is tight:
            cy.arrive = np.array([target[0], target[1], tolerance])   # a safe step into it wins,
            cy.lambda1 = prm.lambda1 * (margin / prm.safety_margin) ** 2   # comfort shrinks too
        cy.prep, cy.moving = cy.obs.prepare_cycle(t_cols)
        cy.reach = step * (1.0 if prm.search_region == "disc" else math.sqrt(2.0)) * (1.0 + 1e-6)
        if cy.fence is not None:
            fb = cy.fence
            x, y = float(p[0]), float(p[1])
            gaps = (x - fb.xmin, fb.xmax - x, y - fb.ymin, fb.ymax - y)   # bounds_sdf of p,
            here = min(gaps) if all(map(math.isfinite, gaps)) else float(   # without numpy
                bounds_sdf(p, fb.xmin, fb.xmax, fb.ymin, fb.ymax)[0])
            cy.fence_here = here - cy.R
        cy.vmax = odom.max_speed
        return cy

    def _returns(self, obstacles: ObstacleList) -> np.ndarray | None:
        """The static returns that replace the static tracks (``static_geometry: returns``
        and the list has some), else None (the tracks as they are)."""
        if getattr(self.opt, "static_geometry", "tracks") != "returns" or not (
                obstacles.static_points or obstacles.static_segments):
            return None
        now = returns_table(obstacles, self.opt.returns_spacing)
        seen, key, known = self._seen
        if seen is None:
            seen = SeenMap()
        new = (obstacles.run, obstacles.seq, obstacles.stamp)
        if new != key:                                # remembered where the laser does not look
            pts = seen.update(obstacles, now[:, :2])
            old = np.full(len(pts) - len(now), obstacles.static_sigma)
            known = np.column_stack([pts, np.concatenate([now[:, 2], old])])
            self._seen = (seen, new, known)
        return known

    def _walls(self, cy: _Cycle) -> ObstacleSet:
        """What boundary following follows: the obstacles slower than MOVING_FRAC x max
        speed (``escape_static_only``), else all; made when first needed in a cycle."""
        if cy.wall_obs is None:
            cy.wall_obs = (cy.all_obs.slower_than(MOVING_FRAC * cy.vmax)
                           if self.params.escape_static_only else cy.all_obs)
        return cy.wall_obs

    def _f_stay(self, cy: _Cycle) -> float:
        """Eq. (12) of standing still, towards the cycle's own goal (not an escape's
        sub-goal): what a recovery move must beat. Computed when first needed."""
        still = replace(cy, goal=cy.goal0, goal_weight=1.0)
        cy.f_stay = float(self.objective(cy.p[None], still)[0])
        cy.clr_stay = float(self._assessed[1][0])                     # that objective's assess
        return cy.f_stay

    # ----------------------------------------------------------------- local minima
    def _update_progress(self, now: float, dist: float, odom: Odometry) -> bool:
        """Record the distance to the target; True when trapped (too little progress)."""
        prm = self.params
        self._progress.append((now, dist))
        while self._progress and now - self._progress[0][0] > prm.stall_window_s + 1e-9:
            self._progress.popleft()
        t0, d0 = self._progress[0]
        if now - t0 < prm.stall_window_s - 0.5 * odom.dt:
            return False
        return d0 - dist < prm.stall_progress * odom.max_speed * prm.stall_window_s

    def _rays(self, cy: _Cycle, start: float, side: int) -> tuple[np.ndarray, np.ndarray]:
        """72 unit directions from angle ``start`` (rad) turning towards ``side`` (+1
        counter-clockwise) and whether each ray of ``escape_probe`` steps is clear of every
        obstacle (one step ahead) by the robot radius + margin: ((72, 2), (72,) bool)."""
        prm = self.params
        M, S = 72, 8
        ang = start + side * np.linspace(0.0, 2.0 * math.pi, M, endpoint=False)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        s = prm.escape_probe * cy.step * np.arange(1, S + 1) / S          # samples along a ray
        pts = cy.p[None, None] + s[None, :, None] * dirs[:, None, :]      # (M, S, 2)
        walls = self._walls(cy)                                       # escape_static_only
        reach = s[-1] + cy.R + cy.margin + walls.max_speed() * cy.dt
        obs = walls.near(cy.p, reach)                                     # only those rays can meet
        if not len(obs):
            return dirs, np.ones(M, bool)
        d = obs.sdf(pts.reshape(-1, 2), cy.t_hold[:1])[:, 0].reshape(M, S) - cy.R
        return dirs, (d >= cy.margin).all(axis=1)

    def _target_clear(self, cy: _Cycle, target: np.ndarray) -> bool:
        to = math.atan2(target[1] - cy.p[1], target[0] - cy.p[0])
        return bool(self._rays(cy, to, 1)[1][0])

    def _follow(self, cy: _Cycle, heading: np.ndarray, side: int) -> np.ndarray:
        """Wall following with the obstacle on the right (side +1) or left (-1): sweep
        from the heading turned towards the obstacle, away from it, to the first clear
        direction (the "hand on the wall" rule)."""
        start = math.atan2(heading[1], heading[0]) - side * 0.5 * math.pi
        dirs, clear = self._rays(cy, start, side)
        idx = np.flatnonzero(clear)
        return dirs[idx[0]] if len(idx) else -heading

    def _start_escape(self, cy: _Cycle, target: np.ndarray, dist: float, now: float) -> _Escape:
        """Pick the side: the tangent of the nearest obstacle closer to the target's
        direction (tie: the one with a clear ray; then left)."""
        h = 0.05 * cy.step
        pts = cy.p[None] + np.array([[h, 0], [-h, 0], [0, h], [0, -h]], float)
        walls = self._walls(cy)
        d = walls.sdf(pts, cy.t_hold[:1])[:, 0]
        normal = np.array([d[0] - d[1], d[2] - d[3]])                 # outward (grad of clearance)
        nn = float(np.hypot(*normal))
        to_t = (target - cy.p) / max(dist, 1e-12)
        normal = normal / nn if nn > 0 and np.isfinite(nn) else -to_t
        into = -normal
        best = None
        for side in (1, -1):
            heading = side * np.array([-into[1], into[0]])             # obstacle on the right (+1)
            ok = bool(self._rays(cy, math.atan2(heading[1], heading[0]), 1)[1][0])
            score = float(heading @ to_t) + (0.2 if ok else 0.0)
            if best is None or score > best[0] + 1e-9:
                best = (score, side, heading)
        _, side, heading = best
        return _Escape(side=side, d_hit=dist, t_start=now, heading=heading)

    def _subgoal(self, cy: _Cycle) -> np.ndarray:
        """Sub-goal of boundary following: ``escape_lookahead`` steps along the direction
        the wall-following rule gives; that direction becomes the new heading."""
        e = self._escape
        assert e is not None
        new = self._follow(cy, e.heading, e.side)
        e.turned += math.atan2(e.heading[0] * new[1] - e.heading[1] * new[0],   # signed turn,
                               float(e.heading @ new))                         # rad
        e.heading = new
        return cy.p + self.params.escape_lookahead * cy.step * e.heading

    # ----------------------------------------------------------------- the optimiser
    def optimise(self, f: goa.Objective, lb: np.ndarray, ub: np.ndarray,
                 init: np.ndarray | None, rng: np.random.Generator) -> goa.GOAResult:
        """Minimise the population objective ``f`` ((N, 2) -> (N,), +inf infeasible) over
        the box [lb, ub] of search coordinates; ``init`` (M, 2): warm-start agents (or
        None); ``rng``: this cycle's stream. Returns best_x, best_f, positions, fitness.
        GOA here; the swarm baselines (services.planner.baselines.swarm) override only
        this method, so they search the same candidates with the same objective."""
        prm = self.params
        if isinstance(f, CycleObjective):                             # the whole swarm compiled
            return minimise(f, lb, ub, prm.swarm_size, prm.iterations, rng, prm.goa_variant,
                            init, prm.c_max, prm.c_min)
        return goa.goa_minimise(f, lb, ub, n_agents=prm.swarm_size,
                                iterations=prm.iterations, rng=rng, variant=prm.goa_variant,
                                init=init, c_max=prm.c_max, c_min=prm.c_min)

    # ----------------------------------------------------------------- the cycle
    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        self.rescale(odom)                                            # lengths for this robot
        prm = self.params
        self._cycle_no += 1
        if target is None:
            return self._stop(now, odom, "idle")
        p = np.array([odom.x, odom.y], float)
        lag_t = odom.stamp - target.stamp
        tgt_now = np.array([target.x + target.vx * lag_t, target.y + target.vy * lag_t])
        dist = float(np.hypot(*(tgt_now - p)))
        if dist <= target.tolerance:
            self._escape = None
            self._progress.clear()
            return self._stop(now, odom, "arrived", chosen=p, mode="arrived")
        if obstacles is None or odom.stamp - obstacles.stamp > prm.stale_after_s:
            age = math.inf if obstacles is None else odom.stamp - obstacles.stamp
            ev = self._event(now, odom, "stale_inputs",
                             "no obstacle list yet" if obstacles is None else
                             f"obstacle list {age:.3f} s older than odometry",
                             {"age_s": age if math.isfinite(age) else -1.0,
                              "stale_after_s": prm.stale_after_s}, status="stale")
            self._progress.clear()
            return self._stop(now, odom, "stale", events=ev)

        # target one step ahead (moving targets), what eq. (12) pulls to
        tgt_next = tgt_now + odom.dt * np.array([target.vx, target.vy])
        cy = self._make_cycle(odom, tgt_next, obstacles, tgt_now, target.tolerance)
        events: list[Event] = []

        # 2. reachability check: straight to the target
        speed = min(odom.max_speed, dist / odom.dt) * STEP_SHRINK
        u = (tgt_now - p) / dist
        nxt = p + u * speed * odom.dt
        if (not self._guarded(cy, u * speed, odom.max_speed)
                and self.straight_clear(p, tgt_now, odom.max_speed, cy)):
            f_next = float(self.objective(nxt[None], cy)[0])
            if f_next < PENALTY:                                      # next position safe too
                self._escape = None
                self._progress.clear()
                self._prev_step = nxt - p
                return self._result(now, odom, "straight", u * speed, chosen=nxt, best=f_next)

        # 4. local minima: detect, follow the boundary
        if self._pressed(cy, odom):                                   # avoiding a moving obstacle:
            self._progress.clear()                                    # not a trap, restart the window
        trapped = self._update_progress(now, dist, odom)
        e = self._escape
        if e is not None:
            if dist < e.d_hit - 2.0 * cy.step and self._target_clear(cy, tgt_now):
                self._escape = None                                   # past the trap, way clear
                self._progress.clear()
            elif (prm.escape_loop_turns > 0.0
                  and abs(e.turned) >= 2.0 * math.pi * prm.escape_loop_turns):
                self._escape = None                                   # went round a closed obstacle
                self._progress.clear()                                # that is not in the way
                events += self._event(now, odom, "info", "escape: full loop, leaving",
                                      {"turned_rad": e.turned}, status="escape_loop")
            elif now - e.t_start > prm.escape_timeout_s:
                if not e.flipped:                                     # try the other side
                    e.side, e.flipped, e.t_start = -e.side, True, now
                    e.heading = -e.heading
                    events += self._event(now, odom, "info", "escape: other side",
                                          {"side": e.side}, status="escape_flip")
                else:                                                 # give up, start over
                    self._escape = None
                    self._progress.clear()
        elif trapped and prm.escape_enabled and self._has_walls(cy):
            self._escape = self._start_escape(cy, tgt_now, dist, now)
            events += self._event(now, odom, "info", "trapped: following the boundary",
                                  {"side": self._escape.side, "distance": dist}, status="escape")
        if self._escape is not None:
            cy.goal = self._subgoal(cy)
            cy.goal_weight = prm.escape_weight

        # 3. GOA over the next position
        rng = stream_rng(prm.seed, f"planner.{self.name}",             # "planner.goa" for GOA
                         odom.seq if odom.seq >= 0 else self._cycle_no)
        init = None
        if prm.warm_start:
            seeds = [np.zeros(2)]                                     # standing still
            to_goal = cy.goal - p
            ng = float(np.hypot(*to_goal))
            if ng > 0:
                seeds.append(to_goal / ng * min(cy.step, ng))        # straight to the goal
            if self._prev_step is not None:                           # previous choice, re-scored
                seeds.append(self._prev_step)
            D = np.array(seeds) / cy.step
            n = np.maximum(np.hypot(D[:, 0], D[:, 1]), 1.0)
            D = snap_seeds(D / n[:, None])
            init = disc_to_square(D) if prm.search_region == "disc" else D
        res = self.optimise(CycleObjective(self, cy), -np.ones(2), np.ones(2), init, rng)
        chosen = self.candidates(res.best_x[None], cy)[0]
        swarm = self.candidates(res.positions, cy) if prm.debug_swarm else None
        fit = res.fitness if prm.debug_swarm else None
        mode = "escape" if self._escape is not None else "optimised"
        if not np.isfinite(res.best_f):
            return self._blocked(now, odom, events, swarm, fit, "no collision-free candidate")
        if res.best_f >= PENALTY:                                     # recovery tiers
            f_best = float(self.objective(chosen[None], cy)[0])
            if not f_best < self._f_stay(cy) - 1e-9 or not np.hypot(*(chosen - p)) > 1e-9 * cy.step:
                return self._blocked(now, odom, events, swarm, fit,
                                     "no candidate keeps the safety margin")
            mode = "recovery"
        v = (chosen - p) / odom.dt
        speed_v = float(np.hypot(*v))
        if speed_v > odom.max_speed:                                  # cap (never expected)
            v *= odom.max_speed / speed_v
        self._prev_step = chosen - p
        return self._result(now, odom, "optimised", v, mode=mode, events=events, swarm=swarm,
                            fitness=fit, chosen=chosen, best=res.best_f)

    def _blocked(self, now: float, odom: Odometry, events: list[Event], swarm, fit,
                 why: str) -> PlanResult:
        events = events + self._event(now, odom, "blocked", why, {"x": odom.x, "y": odom.y},
                                      status="blocked")
        self._progress.clear()
        return self._stop(now, odom, "blocked", events=events, swarm=swarm, fitness=fit,
                          chosen=np.array([odom.x, odom.y]))
