"""``dwa``: the dynamic window approach (D. Fox, W. Burgard and S. Thrun, "The dynamic
window approach to collision avoidance", IEEE Robotics & Automation Magazine 1997),
adapted to a holonomic disc commanded by (vx, vy).

Each cycle (numpy, vectorised over the samples and the rollout times):

1. dynamic window: velocities reachable in one control period from the current one,
   |v - v_now| <= ``accel`` dt per axis, within the disc |v| <= max_speed; sampled on a
   ``samples`` x ``samples`` grid, plus standing still, the current velocity and the
   straight velocity to the target (when reachable);
2. rollout: each velocity held for ``horizon_s`` s (``rollout_steps`` steps), the
   obstacles moving at their tracked velocities (x + v t) and the geofence:
   clearance c(t) = signed distance - robot radius, the first time t_c where
   c < safety_margin, and the minimum clearance;
3. admissible (the paper's condition, "can stop before the obstacle", plus a minimum
   time to contact because moving obstacles keep coming when the robot brakes):
   t_c >= max(|v| / (2 accel) + dt, ``min_ttc_s``);
4. objective over the admissible ones (each term in [0, 1]):

       G(v) = w_heading heading(v) + w_progress progress(v)
              + w_clearance min(c_min, clearance_cap) / clearance_cap + w_speed |v| / v_max

   heading = 1 - angle(v, target - p) / pi; progress = (d_now - d_min) / (v_max horizon),
   d_min the smallest distance to the (moving) target along the rollout before t_c (a
   rollout earns no progress past its first contact with the margin);
5. the best one (status ``straight`` when it is the straight velocity, else
   ``optimised``). None admissible: the one that collides last (t_c, then clearance),
   mode ``recovery``; if that is standing still, ``blocked``.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from shared.geometry import bounds_sdf
from shared.messages import ObstacleList

from ..base import PlannerOptions, PlanResult, register, scaled
from ._plan_common import BaselinePlanner, Cycle


class DWAOptions(PlannerOptions):
    """``options.dwa``: parameters of the dynamic window baseline (robot-relative; the
    paper's robot: accel 25 cm/s^2, clearance_cap 5 cm)."""

    accel: float = scaled(5.0, "max_speed_per_s", "acceleration limit per axis (window half "
                          "width = accel x dt)", gt=0.0)
    samples: int = Field(11, ge=2, le=101, description="velocity samples per axis of the window")
    horizon_s: float = Field(2.0, gt=0.0, description="rollout horizon, s")
    rollout_steps: int = Field(10, ge=1, le=200, description="rollout time steps over the horizon")
    w_heading: float = Field(0.2, ge=0.0, description="weight of the heading term")
    w_progress: float = Field(1.0, ge=0.0, description="weight of the goal progress term")
    w_clearance: float = Field(0.3, ge=0.0, description="weight of the clearance term")
    w_speed: float = Field(0.1, ge=0.0, description="weight of the speed term")
    min_ttc_s: float = Field(1.0, ge=0.0, description="admissible only if the rollout keeps "
                             "the margin at least this long (moving obstacles do not stop "
                             "when the robot brakes), s")
    clearance_cap: float = scaled(10.0, "steps", "clearance beyond this counts as this "
                                  "(clearance term normalisation)", gt=0.0)


@register("dwa")
class DWAPlanner(BaselinePlanner):
    """Holonomic dynamic window approach over sampled (vx, vy)."""

    name = "dwa"
    Options = DWAOptions

    def samples(self, cy: Cycle) -> np.ndarray:
        """Velocities (S, 2) of the dynamic window, length unit/s."""
        o = self.opt
        w = o.accel * cy.dt                                            # reachable in one period
        lin = np.linspace(-1.0, 1.0, o.samples)
        gx, gy = np.meshgrid(lin, lin, indexing="ij")
        V = cy.v[None] + w * np.stack([gx.ravel(), gy.ravel()], axis=1)
        extra = [np.zeros(2), cy.v]
        vs = cy.straight_velocity()
        if np.all(np.abs(vs - cy.v) <= w * (1.0 + 1e-12)):
            extra.append(vs)
        V = np.concatenate([V, np.array(extra)])
        s = np.hypot(*V.T)
        over = s > cy.vmax                                            # into the speed disc
        V[over] *= (cy.vmax / s[over])[:, None]
        return V

    def rollout(self, cy: Cycle, V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(clearance (S, T), first time below the margin (S,) (inf: never), distance to
        the target along the rollout (S, T)) of each velocity held over the horizon."""
        o = self.opt
        t = o.horizon_s * np.arange(1, o.rollout_steps + 1) / o.rollout_steps   # (T,)
        t = np.concatenate([[0.5 * cy.dt, cy.dt], t[t > cy.dt]])
        P = cy.p[None, None] + t[None, :, None] * V[:, None, :]       # p + v t, (S, T, 2)
        S, T = P.shape[:2]
        reach = float(np.hypot(*V.T).max(initial=0.0)) * t[-1] + cy.R + cy.margin + o.clearance_cap
        near = cy.obs.near(cy.p, reach + cy.obs.max_speed() * t[-1])
        fixed, moving = near.split_static()
        clr = np.full((S, T), np.inf)
        if len(fixed):                                                # static: one call, any t
            clr = fixed.sdf(P.reshape(-1, 2), np.zeros(1))[:, 0].reshape(S, T) - cy.R
        if len(moving):
            clr = np.minimum(clr, moving.prepare(t).sdf_at(P) - cy.R)   # obstacles at x + v t
        fb = cy.odom.geofence
        if fb is not None:
            wall = bounds_sdf(P.reshape(-1, 2), fb.xmin, fb.xmax, fb.ymin, fb.ymax).reshape(S, T)
            clr = np.minimum(clr, wall - cy.R)
        bad = clr < cy.margin
        t_c = np.where(bad.any(axis=1), t[np.argmax(bad, axis=1)], np.inf)
        goal_t = cy.goal[None] + t[:, None] * cy.goal_v[None]          # moving target
        d = np.hypot(P[..., 0] - goal_t[None, :, 0], P[..., 1] - goal_t[None, :, 1])
        d = np.where(t[None] < t_c[:, None], d, np.inf)                # no progress past contact
        return clr, t_c, d

    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        o = self.opt
        V = self.samples(cy)
        clr, t_c, d = self.rollout(cy, V)
        speed = np.hypot(*V.T)
        admissible = t_c >= np.maximum(speed / (2.0 * o.accel) + cy.dt, o.min_ttc_s)   # can brake; ttc
        to = cy.goal - cy.p
        ang = np.abs(np.arctan2(to[0] * V[:, 1] - to[1] * V[:, 0], V @ to))   # angle(v, target - p)
        heading = np.where(speed > 1e-12 * cy.vmax, 1.0 - ang / math.pi, 0.5)
        progress = (cy.dist - np.minimum(d.min(axis=1), cy.dist)) / max(cy.vmax * o.horizon_s, 1e-9)
        cmin = clr.min(axis=1)
        G = (o.w_heading * heading + o.w_progress * progress
             + o.w_clearance * np.clip(cmin, 0.0, o.clearance_cap) / o.clearance_cap
             + o.w_speed * speed / max(cy.vmax, 1e-9))
        score = np.where(admissible, G, -np.inf)
        ends = cy.p[None] + V * o.horizon_s
        if admissible.any():
            i = int(np.argmax(score))
            return self.command(cy, V[i], points=ends, scores=score, best=float(G[i]))
        # nothing admissible: the velocity that stays clear longest, then the clearest
        tc = np.where(np.isfinite(t_c), t_c, 1e9)
        i = int(np.lexsort((-cmin, -tc))[0])
        if speed[i] <= 1e-12 * cy.vmax:
            return self.blocked(cy, "no admissible velocity in the dynamic window",
                                points=ends, scores=score)
        return self.command(cy, V[i], mode="recovery", points=ends, scores=score)
