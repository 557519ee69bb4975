"""Artificial potential field baseline (Khatib 1986), pure.

The robot descends the sum of an attractive potential to the target and a repulsive one
around every tracked obstacle (and the geofence walls); the command is the negative
gradient read as a velocity, capped at ``odom.max_speed``:

    U_att = 1/2 k_att d^2                       d <= d_star   (quadratic near)
    U_att = d_star k_att d - 1/2 k_att d_star^2  d >  d_star   (conic far)
    F_att = -k_att (p - g)  or  -k_att d_star (p - g) / d
    U_rep = 1/2 eta (1/rho - 1/rho0)^2          rho <= rho0, else 0
    F_rep = eta (1/rho - 1/rho0) (1/rho^2) grad rho
    v     = F_att + sum_i F_rep,i (+ F_tan while escaping), |v| <= max_speed

d = |p - g| (g: the target one period ahead), rho = clearance of the robot disc to one
obstacle (shared.geometry signed distance minus the robot radius), each obstacle taken at
the nearer of its positions now and ``predict_s`` s ahead (x + v t, tracked velocity);
grad rho by central differences (one geometry call for 5 points x all obstacles).

Local minima: APF has them (a symmetric obstacle on the straight line balances the pull;
concave obstacles trap it). The escape here is simple and documented: if in
``stall_window_s`` the distance to the target fell by less than ``stall_progress`` x
max_speed x window, a tangential force of ``k_tan`` x max_speed along the nearest
obstacle's surface is added for ``escape_s`` s, on the side whose tangent points nearer
the target (random from the planner's stream when both sides are about equal). It does not
solve every trap (no memory of visited places).

Step check (``guard``): like any real reactive controller, the command is checked against
a collision within the step (mid-step and next position, obstacles predicted at dt/2 and
dt): if it would come closer than ``guard_margin``, the nearest turn in 15 deg steps (full,
then half speed) that does not is taken; if none, ``blocked`` (zero command).

Statuses: ``straight`` (no obstacle or wall within ``rho0``: pure attraction, straight at
the target), ``optimised`` (the field shaped the command), ``blocked``, ``stale``,
``arrived``, ``idle`` as GOA. Random draws: ``stream_rng(seed, "planner.apf", seq)``.
"""
from __future__ import annotations

import collections
import math
from typing import Any

import numpy as np
from pydantic import Field

from shared.geometry import bounds_sdf
from shared.messages import ObstacleList, Odometry
from shared.seeding import stream_rng

from ..base import PlannerOptions, PlanResult, register, scaled
from ..core import ObstacleSet
from ._common import guard_step, sdf_gradient
from ._plan_common import BaselinePlanner, Cycle

__all__ = ["APFOptions", "APFPlanner", "apf_force"]


class APFOptions(PlannerOptions):
    """``options.apf``: potential field parameters (robot-relative; the paper's robot,
    one step = 0.5 cm: d_star 5 cm, eta 8 cm^4/s, rho0 4 cm, rho_min 0.05 cm, guard_margin
    0.2 cm)."""

    k_att: float = Field(2.0, gt=0.0, description="attractive gain: commanded speed per unit "
                         "distance to the target inside d_star, 1/s")
    d_star: float = scaled(10.0, "steps", "distance to the target where the attractive "
                           "potential turns from quadratic to conic", gt=0.0)
    eta: float = scaled(12.8, "steps4_per_s", "repulsive gain of Khatib's F_rep (speed = eta "
                        "(1/rho - 1/rho0) / rho^2, length unit^4/s)", ge=0.0)
    rho0: float = scaled(8.0, "steps", "influence distance: obstacles (and walls) repel only "
                         "within this clearance", gt=0.0)
    rho_min: float = scaled(0.1, "steps", "floor of the clearance in F_rep (no division by "
                            "zero)", gt=0.0)
    predict_s: float = Field(0.5, ge=0.0, description="each obstacle is taken at the nearer of "
                             "its positions now and this far ahead (x + v t), s")
    walls: bool = Field(True, description="the geofence walls repel as obstacles")
    stall_window_s: float = Field(3.0, gt=0.0, description="progress window for detecting a "
                                  "local minimum, sim s")
    stall_progress: float = Field(0.1, ge=0.0, le=1.0, description="trapped if the distance to "
                                  "the target fell by less than this fraction of max_speed x "
                                  "window")
    escape_s: float = Field(3.0, gt=0.0, description="duration of the tangential escape, sim s")
    k_tan: float = Field(1.0, ge=0.0, description="tangential escape force, fraction of max_speed")
    guard: bool = Field(True, description="check each step for a collision and turn away "
                        "(module doc)")
    guard_margin: float = scaled(0.4, "steps", "clearance the step check keeps", ge=0.0)
    guard_horizon_s: float = Field(1.0, ge=0.0, description="the step check also refuses a "
                                   "velocity that, kept, comes within guard_margin of a moving "
                                   "obstacle this far ahead, s")


def apf_force(p: np.ndarray, goal: np.ndarray, obs: ObstacleSet, R: float, o: APFOptions,
              fence: Any = None, h: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                           np.ndarray]:
    """(attractive force (2,), repulsive force (2,), clearances (M,), unit outward normals
    (M, 2)) at p (module doc equations; walls appended last when ``o.walls`` and a fence).
    ``o`` in the data's length unit (APFOptions.at); ``h``: finite-difference step of the
    normals, length unit."""
    e = p - goal
    d = float(np.hypot(*e))
    if d <= o.d_star:
        f_att = -o.k_att * e                                          # F = -k_att (p - g)
    else:
        f_att = -o.k_att * o.d_star * e / d                           # F = -k_att d* (p - g) / d
    near = obs.near(p, o.rho0 + R + obs.max_speed() * o.predict_s)
    times = np.array([0.0, o.predict_s]) if near.max_speed() > 0 else np.zeros(1)
    dist, grad = sdf_gradient(p, near, times, h)
    if fence is not None and o.walls:
        pts = p[None] + np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]], float)
        w = bounds_sdf(pts, fence.xmin, fence.xmax, fence.ymin, fence.ymax)
        gw = np.array([w[1] - w[2], w[3] - w[4]]) / (2 * h)
        nw = float(np.hypot(*gw))
        dist = np.append(dist, w[0])
        grad = np.vstack([grad, gw / nw if nw > 0 else np.zeros(2)])
    rho = np.maximum(dist - R, o.rho_min)                             # clearance of the disc
    act = rho <= o.rho0
    mag = np.where(act, o.eta * (1.0 / rho - 1.0 / o.rho0) / rho ** 2, 0.0)   # eta (1/rho - 1/rho0) / rho^2
    f_rep = (mag[:, None] * grad).sum(axis=0) if len(mag) else np.zeros(2)
    return f_att, f_rep, rho, grad


@register("apf")
class APFPlanner(BaselinePlanner):
    """Khatib's artificial potential field with a tangential escape (module doc)."""

    name = "apf"
    Options = APFOptions

    def reset_state(self) -> None:
        self._progress: collections.deque[tuple[float, float]] = collections.deque()
        self._escape_until = -math.inf
        self._side = 0

    def on_stop(self) -> None:
        self._progress.clear()
        self._escape_until = -math.inf

    def _trapped(self, now: float, dist: float, odom: Odometry) -> bool:
        o = self.opt
        self._progress.append((now, dist))
        while self._progress and now - self._progress[0][0] > o.stall_window_s + 1e-9:
            self._progress.popleft()
        t0, d0 = self._progress[0]
        if now - t0 < o.stall_window_s - 0.5 * odom.dt:
            return False
        return d0 - dist < o.stall_progress * odom.max_speed * o.stall_window_s

    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        return self.react(cy, *self.steer(cy))

    def steer(self, cy: Cycle) -> tuple[np.ndarray, str, str]:
        """(velocity (2,), status ``straight``/``optimised``/``blocked``, debug mode)."""
        o, odom, now, p, dist, obs = self.opt, cy.odom, cy.now, cy.p, cy.dist, cy.obs
        goal = cy.goal + odom.dt * cy.goal_v                          # target one period ahead
        R = odom.radius
        h = 0.002 * odom.max_speed * odom.dt                          # 1e-3 cm, paper robot
        f_att, f_rep, rho, grad = apf_force(p, goal, obs, R, o, odom.geofence, h)
        shaped = bool(len(rho) and (rho <= o.rho0).any())
        mode = "field" if shaped else "attract"
        v = f_att + f_rep
        if now >= self._escape_until and self._trapped(now, dist, odom) and len(rho):
            i = int(np.argmin(rho))                                   # nearest obstacle (or wall)
            n = grad[i]
            tang = np.array([-n[1], n[0]])                            # +90 deg from the normal
            to_g = (goal - p) / max(dist, 1e-12)
            s = float(tang @ to_g)
            if abs(s) < 0.1:                                          # about symmetric: random side
                rng = stream_rng(self.params.seed, f"planner.{self.name}",
                                 odom.seq if odom.seq >= 0 else self._cycle_no)
                self._side = 1 if rng.random() < 0.5 else -1
            else:
                self._side = 1 if s > 0 else -1
            self._escape_until = now + o.escape_s
            self._progress.clear()
        if now < self._escape_until and len(rho):
            i = int(np.argmin(rho))
            n = grad[i]
            tang = self._side * np.array([-n[1], n[0]])
            v = v + o.k_tan * odom.max_speed * tang                   # F_tan along the surface
            mode, shaped = "escape", True
        sp = float(np.hypot(*v))
        if sp > odom.max_speed:
            v = v * (odom.max_speed / sp)
        if o.guard:
            v, changed = guard_step(p, v, obs, R, odom.dt, o.guard_margin, odom.geofence,
                                    horizon_s=o.guard_horizon_s, max_speed=odom.max_speed)
            if changed:
                mode, shaped = "guard", True
                if not np.any(v):
                    return v, "blocked", "blocked"
        return v, ("optimised" if shaped else "straight"), mode
