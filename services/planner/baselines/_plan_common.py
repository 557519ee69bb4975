"""The one front of the baselines (pso and ga excepted: they are GOA's planner with
another optimiser): the checks every planner makes before planning (idle, arrived,
stale), the result and event helpers, the tracked obstacles as arrays, a one-step
collision guard, and the post-processing of a reactive rule's velocity (apf, neuro-fuzzy).

A baseline subclasses :class:`BaselinePlanner`, sets ``name`` and ``Options`` (a
:class:`services.planner.base.PlannerOptions`, robot-relative lengths declared with
``scaled``, units in the descriptions) and implements :meth:`BaselinePlanner.step`; its
settings arrive in ``self.opt`` and ``self.params`` in the odometry's length unit
(services.planner.base ``Planner.rescale``). Common parameters (``safety_margin``,
``stale_after_s``, ``seed``, ``use_unconfirmed``, ``event_period_s``, ``goal_first``) come
from the planner settings (services.planner.base.PlannerParams); its own from
``settings.options[name]``. Pure: no clock, no I/O.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from shared.geometry import bounds_sdf
from shared.messages import Event, ObstacleList, Odometry, PlanDebug, Target, VelocityCommand

from ..base import EventGate, Planner, PlanResult
from ..core import MOVING_FRAC, ObstacleSet, goal_margin

SPEED_SHRINK = 1.0 - 1e-9     # keeps |v| strictly under max_speed (the world never re-caps)


@dataclass
class Cycle:
    """One cycle's inputs in arrays (length unit, s)."""

    now: float
    odom: Odometry
    p: np.ndarray            # robot position (2,)
    v: np.ndarray            # robot velocity (2,), length unit/s
    goal: np.ndarray         # target position now (2,)
    goal_v: np.ndarray       # target velocity (2,)
    dist: float              # |goal - p|
    obs: ObstacleSet         # tracked obstacles at odom time (x + v lag)
    R: float                 # robot radius
    margin: float            # safety margin
    vmax: float              # odom.max_speed * SPEED_SHRINK
    dt: float

    def straight_velocity(self) -> np.ndarray:
        """Straight to the target at min(max_speed, distance / dt) (never overshoots)."""
        if self.dist <= 0.0:
            return np.zeros(2)
        return (self.goal - self.p) / self.dist * min(self.vmax, self.dist / self.dt)

    def narrowed(self, reach: float) -> "Cycle":
        """The same cycle with only the obstacles whose surface is within ``reach`` now."""
        return dataclasses.replace(self, obs=self.obs.near(self.p, reach))

    def clearance(self, pts: np.ndarray, t: float | np.ndarray = 0.0) -> np.ndarray:
        """Clearance (P,) (signed distance minus the robot radius) of points to every
        obstacle predicted t s ahead (x + v t) and to the geofence; +inf when nothing."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        d = self.obs.sdf(pts, np.atleast_1d(np.asarray(t, float))).min(axis=1)
        fb = self.odom.geofence
        if fb is not None:
            d = np.minimum(d, bounds_sdf(pts, fb.xmin, fb.xmax, fb.ymin, fb.ymax))
        return d - self.R


class BaselinePlanner(Planner):
    """Common front of the baselines: checks, then :meth:`step` on a :class:`Cycle`.
    Vocabulary as GOA: ``idle`` (no target), ``arrived`` (within the tolerance), ``stale``
    (no obstacle list or one older than ``stale_after_s``: zero command, event
    ``stale_inputs``), ``straight``, ``optimised``, ``blocked`` (zero, event ``blocked``)."""

    name = ""

    def reset(self) -> None:
        self._events = EventGate(self.params.event_period_s)
        self._cycle_no = 0
        self.reset_state()

    def reset_state(self) -> None:
        """Forget the planner's own state (override)."""

    def on_stop(self) -> None:
        """Called whenever the robot is stopped (idle, arrived, stale, blocked; override)."""

    def seq_of(self, odom: Odometry) -> int:
        """The index of this cycle's random stream: the odometry's step, else a counter."""
        return odom.seq if odom.seq >= 0 else self._cycle_no

    # ----------------------------------------------------------------- the cycle
    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        self.rescale(odom)                                            # lengths for this robot
        prm = self.params
        self._cycle_no += 1
        if target is None:
            return self.stop(now, odom, "idle")
        p = np.array([odom.x, odom.y], float)
        lag = odom.stamp - target.stamp
        goal = np.array([target.x + target.vx * lag, target.y + target.vy * lag])
        dist = float(np.hypot(*(goal - p)))
        if dist <= target.tolerance:
            return self.stop(now, odom, "arrived", chosen=p)
        if obstacles is None or odom.stamp - obstacles.stamp > prm.stale_after_s:
            age = math.inf if obstacles is None else odom.stamp - obstacles.stamp
            ev = self.event(now, odom, "stale_inputs",
                            "no obstacle list yet" if obstacles is None else
                            f"obstacle list {age:.3f} s older than odometry",
                            {"age_s": age if math.isfinite(age) else -1.0,
                             "stale_after_s": prm.stale_after_s}, status="stale")
            return self.stop(now, odom, "stale", events=ev)
        try:
            obs = ObstacleSet.from_message(obstacles, odom.stamp,
                                           use_unconfirmed=prm.use_unconfirmed)
            margin = prm.safety_margin
            if prm.goal_first and dist <= (target.tolerance + odom.radius + margin
                                           + prm.lookahead_steps * odom.max_speed * odom.dt):
                still = obs.slower_than(MOVING_FRAC * odom.max_speed)
                margin = goal_margin(goal, target.tolerance, odom.radius, margin, still,
                                     odom.geofence)
            cy = Cycle(now=now, odom=odom, p=p, v=np.array([odom.vx, odom.vy], float),
                       goal=goal, goal_v=np.array([target.vx, target.vy], float), dist=dist,
                       obs=obs, R=odom.radius, margin=margin,
                       vmax=odom.max_speed * SPEED_SHRINK, dt=odom.dt)
            return self.step(cy, obstacles)
        except Exception as exc:                                      # never raise on odd input
            ev = self.event(now, odom, "error", f"{self.name}: {type(exc).__name__}: {exc}",
                            status="error")
            return self.stop(now, odom, "blocked", events=ev)

    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:  # pragma: no cover
        raise NotImplementedError

    # ----------------------------------------------------------------- helpers
    def guard(self, cy: Cycle, v: np.ndarray) -> np.ndarray | None:
        """The velocity v capped at max_speed, or a slower one along v (1/2, 1/4) when v
        would end the step (or its middle) in contact with an obstacle predicted one step
        ahead or outside the geofence while a slower one does not; None: none is clear.
        Standing still is not checked (it cannot be improved by moving less)."""
        v = np.asarray(v, float)
        s = float(np.hypot(*v))
        if not np.isfinite(s):
            return None
        if s > cy.vmax:
            v = v * (cy.vmax / s)
        if s == 0.0:
            return v
        f = np.array([1.0, 0.5, 0.25])
        reach = (float(np.hypot(*v)) * cy.dt + cy.R + cy.obs.max_speed() * cy.dt
                 + 2.0 * cy.odom.max_speed * cy.dt)
        near = cy.narrowed(reach)
        here = float(near.clearance(cy.p[None], 0.0)[0])
        c1 = near.clearance(cy.p[None] + f[:, None] * v[None] * cy.dt, cy.dt)           # end of step
        cm = near.clearance(cy.p[None] + 0.5 * f[:, None] * v[None] * cy.dt, 0.5 * cy.dt)   # middle
        ok = (np.minimum(c1, cm) > 0.0) | ((here <= 0.0) & (c1 > here))
        return f[int(np.argmax(ok))] * v if ok.any() else None

    def status_of(self, cy: Cycle, v: np.ndarray) -> str:
        """``straight`` when v is the straight velocity to the target, else ``optimised``."""
        vs = cy.straight_velocity()
        return "straight" if float(np.hypot(*(v - vs))) <= 1e-6 * max(cy.vmax, 1e-9) else "optimised"

    def event(self, now: float, odom: Odometry, kind: str, detail: str,
              data: dict | None = None, status: str = "") -> list[Event]:
        """An event, at most one per ``event_period_s`` of the same kind and status."""
        return self._events.event(now, odom.seq, kind, detail, data, status)

    def result(self, now: float, odom: Odometry, status: str, v: np.ndarray,
               mode: str | None = None, events: list[Event] | None = None,
               points: np.ndarray | None = None, scores: np.ndarray | None = None,
               chosen: np.ndarray | None = None, best: float | None = None,
               shrink: bool = True) -> PlanResult:
        """PlanResult with the command v (length unit/s), never above max_speed (strictly
        under it with ``shrink``)."""
        self._events.status = status
        v = np.asarray(v, float)
        s = float(np.hypot(*v))
        if not np.isfinite(s):
            v, s = np.zeros(2), 0.0
        cap = odom.max_speed * (SPEED_SHRINK if shrink else 1.0)
        if s > cap:
            v = v * (cap / s)
        cmd = VelocityCommand(stamp=max(now, 0.0), seq=odom.seq, vx=float(v[0]), vy=float(v[1]),
                              planner=self.name, status=status)

        def finite(a):                                                # NaN -> inf (JSON-safe)
            a = np.asarray(a, float).reshape(-1)
            return np.where(np.isnan(a), np.inf, a).tolist()

        pts = []
        if points is not None:
            P = np.asarray(points, float).reshape(-1, 2)
            pts = P[np.isfinite(P).all(axis=1)].tolist()
        dbg = PlanDebug(stamp=max(now, 0.0), seq=odom.seq, planner=self.name, mode=mode or status,
                        swarm=pts, fitness=[] if scores is None else finite(scores),
                        chosen=[] if chosen is None else [float(x) for x in chosen],
                        best_fitness=None if best is None or not np.isfinite(best) else float(best))
        return PlanResult(cmd=cmd, debug=dbg, events=events or [])

    def stop(self, now: float, odom: Odometry, status: str,
             events: list[Event] | None = None, **kw: Any) -> PlanResult:
        self.on_stop()
        return self.result(now, odom, status, np.zeros(2), events=events, **kw)

    def blocked(self, cy: Cycle, why: str, events: list[Event] | None = None,
                **kw: Any) -> PlanResult:
        ev = (events or []) + self.event(cy.now, cy.odom, "blocked", why,
                                         {"x": cy.odom.x, "y": cy.odom.y}, status="blocked")
        return self.stop(cy.now, cy.odom, "blocked", events=ev, chosen=cy.p, **kw)

    def command(self, cy: Cycle, v: np.ndarray, mode: str | None = None,
                events: list[Event] | None = None, **kw: Any) -> PlanResult:
        """Guard v (one step), then the command: ``straight``/``optimised``, or ``blocked``."""
        g = self.guard(cy, v)
        if g is None:
            return self.blocked(cy, "every speed along the chosen direction collides", events, **kw)
        if float(np.hypot(*g)) == 0.0:
            return self.blocked(cy, "no admissible motion", events, **kw)
        status = self.status_of(cy, g)
        return self.result(cy.now, cy.odom, status, g, mode=mode or status, events=events,
                           chosen=cy.p + g * cy.dt, **kw)


    def react(self, cy: Cycle, v: np.ndarray, status: str, mode: str) -> PlanResult:
        """The command of a reactive rule's velocity v (status ``straight``/``optimised``
        or ``blocked``, debug ``mode``): capped at min(max_speed, distance / dt) (never
        overshoots the target); a zero or non-finite velocity is ``blocked``."""
        odom = cy.odom
        v = np.asarray(v, float)
        cap = min(odom.max_speed, cy.dist / odom.dt)
        sp = float(np.hypot(*v))
        if sp > cap:
            v = v * (cap / sp)
        if not np.all(np.isfinite(v)):
            v = np.zeros(2)
        if float(np.hypot(*v)) <= 0.0 or status == "blocked":
            ev = self.event(cy.now, odom, "blocked", f"{self.name}: no clear step",
                            {"x": odom.x, "y": odom.y}, status="blocked")
            return self.stop(cy.now, odom, "blocked", mode="blocked", events=ev, chosen=cy.p)
        return self.result(cy.now, odom, status, v, mode=mode, chosen=cy.p + v * odom.dt,
                           shrink=False)


def escape(planner: BaselinePlanner, cy: Cycle, why: str, horizon_s: float = 1.0,
           directions: int = 16) -> PlanResult:
    """Recovery when the planner has no plan: among standing still and ``directions``
    velocities at max_speed held for ``horizon_s`` s, the one whose smallest clearance over
    that time (obstacles moving at their tracked velocities; capped at 10 full-speed steps) is
    largest, nearer the target on ties (1 % of the clearance); moving only when that beats
    standing still and keeps clear (mode ``recovery``), else ``blocked``."""
    a = np.linspace(0.0, 2.0 * math.pi, directions, endpoint=False)
    V = np.concatenate([np.zeros((1, 2)), cy.vmax * np.stack([np.cos(a), np.sin(a)], axis=1)])
    K = max(1, int(round(horizon_s / cy.dt)))
    t = cy.dt * np.arange(1, K + 1)
    cap = 10.0 * cy.odom.max_speed * cy.dt                            # 5 cm for the paper's robot
    near = cy.narrowed(cy.vmax * t[-1] + cy.R + cy.margin + cy.obs.max_speed() * t[-1] + cap)
    P = cy.p[None, None] + t[None, :, None] * V[:, None, :]           # (S, K, 2) p + v t
    clr = np.stack([near.clearance(P[:, k], t[k]) for k in range(K)], axis=1)   # loop over times
    c_min = np.minimum(clr.min(axis=1), cap)
    d_end = np.hypot(*(P[:, -1] - cy.goal[None]).T)
    unit = 2.0 * cy.odom.max_speed * cy.dt                            # 1 cm for the paper's robot
    score = c_min - 0.01 * unit * d_end / max(cy.vmax * t[-1], 1e-300)   # length unit
    i = int(np.argmax(score))
    if i == 0 or not score[i] > score[0] or c_min[i] <= 0.0:
        return planner.blocked(cy, why, points=P[:, -1], scores=score)
    return planner.command(cy, V[i], mode="recovery", points=P[:, -1], scores=score)


def follow_polyline(path: np.ndarray, p: np.ndarray, lookahead: float) -> tuple[np.ndarray, int]:
    """Pure-pursuit point of a polyline path (N, 2): the point ``lookahead`` further along
    the path than the path point closest to p; and the index of the closest segment."""
    path = np.asarray(path, float).reshape(-1, 2)
    if len(path) == 1:
        return path[0].copy(), 0
    a, b = path[:-1], path[1:]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p[None] - a, ab) / np.maximum(L2, 1e-18), 0.0, 1.0)
    q = a + t[:, None] * ab                                           # closest point per segment
    i = int(np.argmin(np.hypot(*(q - p[None]).T)))
    seg = np.sqrt(L2)
    s0 = float(np.concatenate([[0.0], np.cumsum(seg)])[i] + t[i] * seg[i])   # arc length there
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = s0 + lookahead
    if s >= cum[-1]:
        return path[-1].copy(), i
    j = int(np.searchsorted(cum, s, side="right") - 1)
    f = (s - cum[j]) / max(seg[j], 1e-18)
    return a[j] + f * ab[j], i


def towards(p: np.ndarray, q: np.ndarray, vmax: float, dt: float) -> np.ndarray:
    """Velocity from p to q at vmax, slower when q is nearer than one step."""
    d = q - p
    n = float(np.hypot(*d))
    if n <= 1e-12:
        return np.zeros(2)
    return d / n * min(vmax, n / dt)
