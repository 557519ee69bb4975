"""One cycle's local problem of goa-mpc: the knots GOA searches (encoded in [-1, 1]^2K),
their rollout over the horizon, and the one cost with its hard constraint.

Hard constraint at every sample j of a rollout q_j (t_j = j dt)::

    d_mov(q_j, t_j) - R >= m g(q_j)        min(d_static, d_fence)(q_j) - R >= m_s g(q_j)

(g: the fade near the target) and, with a sensor that does not look all round, no sample
deeper than ``blind_tolerance_radii`` R in the blind sector. One cost (dimensionless;
L = max_speed T)::

    J = w_p (V(q_J) + mean_k V(q_k)) / 2L            progress along the route (route.py V)
      + w_ttc max_m exp(-tau_m / T)                  time to contact after the horizon
      + w_c mean_j g (phi(c_mov,j) + phi(c_wall,j))   free space to movers AND walls
      + w_s sum_k |u_k - u_k-1|^2 / K                smoothness (knots / limits; k=0: now)
      + w_T |v_J| / v_max phi(c_J)                   terminal: not fast in a tight spot

An infeasible candidate scores PENALTY (1 + sum_j gamma^j deficit_j / R) + J, a wall
deficit weighted ``static_violation_weight`` over one to a mover. Pure numpy; lengths in
the scene's unit, times in s.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shared.messages import Bounds
from shared.units import RobotScale

from ..obstacles import ExactPoints, Movers, Prediction, StaticPoints, blind_depth, fence_sdf, ttc
from ..route import Route
from ..trajectory import accel_clamp, interp_matrix
from .options import GoaMpcOptions

PENALTY = 1e3          # offset of an infeasible candidate's score (feasible ones are O(1))
SHRINK = 1.0 - 1e-9    # keeps commands strictly under the limits (the world never re-caps)


def phi(c: np.ndarray, soft: float) -> np.ndarray:
    """Soft clearance cost: (1 - c / soft)^2 for c < soft, else 0."""
    return np.clip(1.0 - c / soft, 0.0, 1.0) ** 2


@dataclass
class Limits:
    """The knots' box and the rollout's start: K knots over J samples of dt s, holonomic
    (vx, vy) in the disc of vmax or unicycle (v, omega) in [vmin, vmax] x [-wmax, wmax]."""

    K: int
    J: int
    dt: float
    uni: bool
    speed: float            # max_speed
    vmax: float
    wmax: float
    vmin: float
    p: np.ndarray           # position now
    v0: np.ndarray          # world velocity now
    theta: float
    omega: float
    max_accel: float
    Mi: np.ndarray = field(init=False, repr=False)   # (J, K) knots -> per-step controls

    def __post_init__(self):
        self.Mi = interp_matrix(self.dt * np.arange(self.J), self.tk)

    @classmethod
    def of(cls, odom: Any, sc: RobotScale, K: int, J: int, omega_per_radius: float,
           reverse_frac: float) -> "Limits":
        uni = odom.drive == "unicycle"
        vmax = sc.max_speed * SHRINK
        wmax = (odom.max_omega or omega_per_radius * sc.max_speed / sc.radius) * SHRINK
        vmin = -reverse_frac * vmax if uni else 0.0
        return cls(K=K, J=J, dt=sc.dt, uni=uni, speed=sc.max_speed, vmax=vmax, wmax=wmax, vmin=vmin,
                   p=np.array([odom.x, odom.y], float), v0=np.array([odom.vx, odom.vy], float),
                   theta=odom.theta, omega=odom.omega, max_accel=odom.max_accel)

    @property
    def tk(self) -> np.ndarray:
        """Knot times (K,), s."""
        return np.linspace(0.0, (self.J - 1) * self.dt, self.K)

    def decode(self, U: np.ndarray) -> np.ndarray:
        """(N, 2K) in [-1, 1] -> (N, K, 2) physical knots."""
        u = U.reshape(len(U), self.K, 2)
        vmax, wmax, vmin = self.vmax, self.wmax, self.vmin
        if self.uni:
            return np.stack([vmin + (u[..., 0] + 1) * 0.5 * (vmax - vmin), u[..., 1] * wmax], -1)
        n2 = np.hypot(u[..., 0], u[..., 1])
        ninf = np.abs(u).max(axis=-1)
        return u * (vmax * ninf / np.where(n2 > 0, n2, 1.0))[..., None]   # square -> disc

    def encode(self, X: np.ndarray) -> np.ndarray:
        """(M, K, 2) physical knots -> (M, 2K) in [-1, 1]."""
        vmax, wmax, vmin = self.vmax, self.wmax, self.vmin
        if self.uni:
            u = np.stack([2 * (X[..., 0] - vmin) / max(vmax - vmin, 1e-12) - 1,
                          X[..., 1] / wmax], -1)
        else:
            w = X / vmax
            n2, ninf = np.hypot(w[..., 0], w[..., 1]), np.abs(w).max(axis=-1)
            u = w * (n2 / np.where(ninf > 0, ninf, 1.0))[..., None]
        return np.clip(u, -1, 1).reshape(len(X), 2 * self.K)

    def rollout(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knots (N, K, 2) -> positions Q and world velocities (N, J, 2)."""
        dt = self.dt
        S = np.einsum("jk,nkc->njc", self.Mi, X)                   # per-step controls
        if self.uni:
            th = self.theta + np.cumsum(S[..., 1], axis=1) * dt - 0.5 * S[..., 1] * dt
            Vw = S[..., :1] * np.stack([np.cos(th), np.sin(th)], -1)
        else:
            Vw = S
        if self.max_accel > 0.0:                                   # |dv| <= a dt per step
            Vw = accel_clamp(Vw, self.v0, self.max_accel * dt)
        return self.p[None, None] + np.cumsum(Vw, axis=1) * dt, Vw


@dataclass
class Problem:
    """The cost of knots (:meth:`cost`) against what is known this cycle."""

    opt: GoaMpcOptions
    lim: Limits
    R: float
    T: float
    goal: np.ndarray
    fence: Bounds | None
    movers: Movers           # near the robot (ttc)
    pred: Prediction         # their prediction over the horizon, pruned
    points: StaticPoints
    route: Route
    cone: tuple | None       # the sensor's blind sector, or None
    exact: ExactPoints | None = None   # the returns as they are, near the robot

    def __post_init__(self):
        o, R, lim = self.opt, self.R, self.lim
        self.soft, self.margin, self.smargin = o.soft_radii * R, o.margin_radii * R, o.static_margin_radii * R
        self.L = max(lim.speed * self.T, 1e-12)
        self.V0 = float(self.route.value(lim.p[None])[0])
        self.gfade = R * max(o.goal_fade_radii, 1e-9)
        self.kn = np.round(np.linspace(0, lim.J - 1, lim.K)).astype(int)
        self.gam = o.violation_discount ** np.arange(lim.J)[None]
        self.blind_tol = (o.blind_tolerance_radii or 0.0) * R
        self.far = R + max(self.soft, self.smargin) + o.static_k_sigma * self.points.sigma  # farther: no cost
        self.CT, self.r_ttc = self.pred.C[-1], R + self.margin + self.movers.extent
        if self.exact is not None:       # the guard's rule: the margin, or no closer than now
            self.exact_floor = o.guard_margin_radii * R
            self.exact_now = float(self.exact.sdf(lim.p[None], self.far)[0]) - R

    def wall_clearance(self, Q: np.ndarray) -> np.ndarray:
        """Clearance (N, J) of samples Q (N, J, 2) to static points and the geofence."""
        return np.minimum(self.points.sdf(Q, self.opt.static_k_sigma, self.far),
                          fence_sdf(Q, self.fence)) - self.R

    def fade(self, Q: np.ndarray) -> np.ndarray:
        """g (N, J): 0 at the target, 1 from goal_fade_radii R on."""
        return np.clip(np.hypot(Q[..., 0] - self.goal[0], Q[..., 1] - self.goal[1]) / self.gfade, 0, 1)

    def cost(self, U: np.ndarray, full: bool = False):
        """Scores (N,) of encoded knots U (N, 2K); ``full``: (scores, Q, Vw, violation)."""
        o, lim, R = self.opt, self.lim, self.R
        X = lim.decode(U)
        Q, Vw = lim.rollout(X)
        dm = self.pred.sdf(Q) - R                                  # (N, J)
        dw = self.wall_clearance(Q)
        clr = np.minimum(dm, dw)
        g = self.fade(Q)
        deficit = (np.maximum(self.margin * g - dm, 0.0)           # hard constraint: movers
                   + o.static_violation_weight * np.maximum(self.smargin * g - dw, 0.0))  # walls
        if self.exact is not None:                                 # what the guard would refuse
            floor = min(self.exact_floor, self.exact_now)          # (it checks the next period)
            deficit[:, 0] += o.static_violation_weight * np.maximum(
                floor - (self.exact.sdf(Q[:, :1], self.far)[:, 0] - R), 0.0)
        if self.cone is not None:                                  # not where it cannot see
            deficit = deficit + np.maximum(blind_depth(Q - lim.p, self.cone) - self.blind_tol, 0.0)
        viol = (deficit * self.gam).sum(axis=1) / R
        K, L, soft = lim.K, self.L, self.soft
        Vq = np.minimum(self.route.value(Q[:, self.kn].reshape(-1, 2)).reshape(len(U), K), self.V0 + 2 * L)
        prog = 0.5 * (Vq[:, -1] + Vq.mean(axis=1)) / L
        clear = (g * (phi(dm, soft) + phi(dw, soft))).mean(axis=1)
        if len(self.movers):
            tau = ttc(Q[:, -1, None] - self.CT[None], Vw[:, -1, None] - self.movers.v[None], self.r_ttc[None])
            risk = np.exp(-tau / self.T).max(axis=1)
        else:
            risk = np.zeros(len(U))
        vmax = lim.vmax
        scale = np.array([max(vmax, 1e-12), lim.wmax if lim.uni else max(vmax, 1e-12)])
        first = (np.array([float(np.hypot(*lim.v0)), lim.omega]) if lim.uni else lim.v0)
        dX = np.diff(np.concatenate([np.broadcast_to(first, (len(U), 1, 2)), X], 1), axis=1) / scale
        smooth = (dX ** 2).sum(axis=(1, 2)) / K
        speed_end = np.hypot(*Vw[:, -1].T) / max(vmax, 1e-12)
        term = speed_end * phi(clr[:, -1], soft)
        Jc = (o.w_progress * prog + o.w_ttc * risk + o.w_clear * clear
              + o.w_smooth * smooth + o.w_terminal * term)
        f = np.where(viol > 0.0, PENALTY * (1.0 + viol) + Jc, Jc)
        return (f, Q, Vw, viol) if full else f
