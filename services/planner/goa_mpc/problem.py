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
      + w_s sum_k g_k |u_k - u_k-1|^2 / K            smoothness (knots / limits; k=0: now)
      + w_T |v_J| / v_max phi(c_J)                   terminal: not fast in a tight spot

(g_k: the goal fade at knot k's sample, ``smooth_goal_fade``: stopping at the target is
the task, not a jerk.) An infeasible candidate scores PENALTY (1 + sum_j w(t_j) deficit_j / R) + J, a wall
deficit weighted ``static_violation_weight`` over one to a mover, w(t) = exp(-(t - dt) /
tau) with tau = ``violation_time_radii`` R / max_speed: among candidates that all
break the constraint, the one whose violation comes latest and is shallowest soonest
wins (the predictions of the near future are the ones to trust). A candidate whose
first period the command guard would slow or stop (``guard``: its own scene and rule)
scores REFUSED more: the robot chooses among what it will drive. With
``recovery_lane`` (off by default) an infeasible candidate still closing on a mover in its
lane at the horizon's end also counts the depth of that meeting (:meth:`lane_deficit`) at
the last sample's weight. Lengths in
the scene's unit, times in s. The cost is compiled (kernels.py); its numpy expressions,
kept bit for bit, are tests/planner/goa_mpc_reference.py.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shared.messages import Bounds
from shared.units import RobotScale

from ..guard import SCALES as GUARD_SCALES, GuardOptions
from ..obstacles import ExactPoints, Movers, Prediction, StaticPoints, fence_sdf
from ..route import Route
from ..trajectory import accel_clamp, interp_matrix
from .options import GoaMpcOptions

REFUSED = 1e9          # added to the score of a candidate the command guard would refuse
PENALTY = 1e3          # offset of an infeasible candidate's score (feasible ones are O(1))
SHRINK = 1.0 - 1e-9    # keeps commands strictly under the limits (the world never re-caps)


def phi(c: np.ndarray, soft: float) -> np.ndarray:
    """Soft clearance cost: (1 - c / soft)^2 for c < soft, else 0."""
    return np.clip(1.0 - c / soft, 0.0, 1.0) ** 2


def violation_weights(J: int, dt: float, tau: float) -> np.ndarray:
    """(1, J) weights of an infeasible candidate's deficit at the samples t_j = j dt,
    j = 1..J: exp(-(t_j - dt) / tau), the first sample weighing 1 (as the per-sample
    discount gamma^j did), floored so that any deficit still counts."""
    t = dt * np.arange(J)
    return np.maximum(np.exp(-t / tau), 1e-12)[None]


def rear_speed(cone: tuple | None, least_half_angle: float, memory: Any) -> float:
    """The speed of the fastest mover the memory (memory.MoverMemory) coasts in the
    sensor's blind sector, length/s, for the rear term; 0 without a blind sector whose
    half-angle reaches ``least_half_angle`` (rad; the planner's: asin(R / (max_speed T)),
    a sector narrower than the robot at the horizon's reach hides no one who could reach
    it within the horizon: a 360 deg scan whose field stops one beam short of the circle
    leaves a gap of one beam)."""
    if cone is None or memory is None or not cone[1] >= least_half_angle:
        return 0.0
    return float(memory.blind_speed)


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
    tk: np.ndarray = field(init=False, repr=False)   # (K,) knot times, s

    def __post_init__(self):
        self.tk = np.linspace(0.0, (self.J - 1) * self.dt, self.K)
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
    guard: Any = None        # the command guard's scene (guard.Scene) or None: ranks what it refuses last
    guard_opt: GuardOptions = field(default_factory=GuardOptions)  # its margin, its points per period
    rear_speed: float = 0.0  # fastest mover lost in the blind sector (memory.py), length/s: 0 none
    seen_cone: tuple | None = None   # the blind sector the laser has now (look.py may plan another)

    def __post_init__(self):
        o, R, lim = self.opt, self.R, self.lim
        self.soft, self.margin, self.smargin = o.soft_radii * R, o.margin_radii * R, o.static_margin_radii * R
        self.L = max(lim.speed * self.T, 1e-12)
        self.V0 = float(self.route.value(lim.p[None])[0])
        self.route.settle(self.V0 + 2 * self.L)   # values above the cost's cap need not be final
        self.gfade = R * max(o.goal_fade_radii, 1e-9)
        self.kn = np.round(np.linspace(0, lim.J - 1, lim.K)).astype(int)
        self.gam = violation_weights(lim.J, lim.dt, o.violation_time_radii * R / max(lim.speed, 1e-12))
        self.blind_tol = (o.blind_tolerance_radii or 0.0) * R
        self.far = R + max(self.soft, self.smargin) + o.static_k_sigma * self.points.sigma  # farther: no cost
        self.CT, self.r_ttc = self.pred.C[-1], R + self.margin + self.movers.extent
        if self.exact is not None:       # the guard's rule: the margin, or no closer than now
            self.exact_floor = self.guard_opt.margin_radii * R
            self.exact_now = float(self.exact.sdf(lim.p[None], self.far)[0]) - R
        self.guard_now: float | None = None
        self._tables()

    def wall_clearance(self, Q: np.ndarray) -> np.ndarray:
        """Clearance (N, J) of samples Q (N, J, 2) to static points and the geofence."""
        return np.minimum(self.points.sdf(Q, self.opt.static_k_sigma, self.far),
                          fence_sdf(Q, self.fence)) - self.R

    def exact_first(self, Q: np.ndarray) -> np.ndarray:
        """Least distance (N,) to the returns as they are (the command guard's points) over
        the first control period of rollouts Q (N, J, 2), at the guard's samples: the
        fractions 1/S .. 1 of the way to the first sample (S = the guard's ``samples_per_step``;
        the way within a period is straight). The guard checks the whole period, so a
        corner beside the way is nearest between the samples."""
        S = self.guard_opt.samples_per_step
        f = np.arange(1, S + 1) / S
        P = self.lim.p[None, None] + f[None, :, None] * (Q[:, :1] - self.lim.p[None, None])
        return self.exact.sdf(P, self.far).min(axis=1)

    def fade(self, Q: np.ndarray) -> np.ndarray:
        """g (N, J): 0 at the target, 1 from goal_fade_radii R on."""
        return np.clip(np.hypot(Q[..., 0] - self.goal[0], Q[..., 1] - self.goal[1]) / self.gfade, 0, 1)

    def _tables(self) -> None:
        """The arrays the compiled cost reads (goa_mpc/kernels.py), once per cycle."""
        o, lim, pred = self.opt, self.lim, self.pred
        J = lim.J
        jj, mm = pred.pairs if pred.pairs is not None else np.nonzero(np.ones(pred.r.shape, bool))
        self.pj = np.searchsorted(jj, np.arange(J + 1)).astype(np.int64)
        self.ph = np.ascontiguousarray(pred.h[mm], float).reshape(-1, 2)
        self.pr = np.ascontiguousarray(pred.r[jj, mm], float).reshape(-1)
        reach = (np.hypot(self.ph[:, 0], self.ph[:, 1]) + self.pr + self.R
                 + max(self.soft, self.margin)) * (1.0 + 1e-9) + 1e-300   # no cost beyond
        self.pc = np.ascontiguousarray(np.stack([pred.C[jj, mm, 0], pred.C[jj, mm, 1], pred.cos[mm],
                                                 pred.sin[mm], reach * reach], -1), float).reshape(-1, 5)
        f = self.fence
        self.fence_arr = np.array([f.xmin, f.xmax, f.ymin, f.ymax] if f is not None else [0.0] * 4, float)
        self.cone_arr = np.array(self.cone if self.cone is not None else (0.0, 0.0), float)
        floor = min(self.exact_floor, self.exact_now) if self.exact is not None else 0.0
        self.sc = np.array([self.R, self.soft, self.margin, self.smargin, self.gfade, self.goal[0],
                            self.goal[1], o.static_violation_weight, floor, self.blind_tol, self.L,
                            self.V0 + 2 * self.L, self.T, max(lim.vmax, 1e-12), lim.p[0], lim.p[1],
                            1.0 if o.smooth_goal_fade else 0.0], float)
        self.w = np.array([o.w_progress, o.w_ttc, o.w_clear, o.w_smooth, o.w_terminal], float)
        self.gam_row = np.ascontiguousarray(self.gam[0], float)
        rt = self.route
        if rt.ctg is not None:
            g = rt.grid
            self.route_kind, self.ctg = 0, np.ascontiguousarray(rt.ctg, float)
            self.grid_arr = np.array([g.x0, g.y0, g.cell, g.nx, g.ny], float)
        else:
            self.route_kind, self.ctg, self.grid_arr = (1 if rt.goal is not None else 2), np.zeros(1), np.zeros(5)
        self.rgoal = np.array(rt.goal if rt.goal is not None else (0.0, 0.0), float)
        self.CT_arr = np.ascontiguousarray(self.CT, float).reshape(-1, 2)
        self.mv = np.ascontiguousarray(self.movers.v, float).reshape(-1, 2)
        self.r_ttc_arr = np.ascontiguousarray(self.r_ttc, float).reshape(-1)
        vs = max(lim.vmax, 1e-12)
        self.scale = np.array([vs, lim.wmax if lim.uni else vs], float)
        self.first = np.array([float(np.hypot(*lim.v0)), lim.omega] if lim.uni else lim.v0, float)
        self.v0_arr = np.ascontiguousarray(lim.v0, float)
        self.p_arr = np.ascontiguousarray(lim.p, float)
        self.Mi = np.ascontiguousarray(lim.Mi, float)
        self.no_exact = np.zeros(0)

    def cost(self, U: np.ndarray, full: bool = False):
        """Scores (N,) of encoded knots U (N, 2K); ``full``: (scores, Q, Vw, violation).
        Compiled (goa_mpc/kernels.py); the numpy expressions it keeps, bit for bit, are
        tests/planner/goa_mpc_reference.py."""
        from . import kernels as kr
        lim = self.lim
        U = np.ascontiguousarray(U, float).reshape(-1, 2 * lim.K)
        X, Q, Vw = kr.rollout(U, lim.K, lim.J, lim.uni, float(lim.vmax), float(lim.wmax),
                              float(lim.vmin), self.Mi, float(lim.dt), float(lim.theta),
                              self.v0_arr, lim.max_accel > 0.0, float(lim.max_accel * lim.dt),
                              self.p_arr)
        dpts = np.ascontiguousarray(self.points.sdf(Q, self.opt.static_k_sigma, self.far), float)
        dex = (np.ascontiguousarray(self.exact_first(Q), float)
               if self.exact is not None else self.no_exact)
        f, viol = kr.score(X, Q, Vw, dpts, dex, self.sc, self.w, self.gam_row, self.fence_arr,
                           self.fence is not None, self.pj, self.pc, self.ph, self.pr,
                           self.cone_arr, self.cone is not None, self.kn, self.route_kind,
                           self.ctg, self.grid_arr, self.rgoal, self.CT_arr, self.mv,
                           self.r_ttc_arr, self.first, self.scale)
        if self.rear_speed > 0.0 and self.cone is not None and self.opt.w_rear > 0.0:
            f = f + self.opt.w_rear * self.rear_shortfall(Q, Vw)
        if self.opt.recovery_lane and len(self.mv) and (viol > 0.0).any():
            late = np.where(viol > 0.0, self.gam_row[-1] * self.lane_deficit(Q, Vw), 0.0)
            f, viol = f + PENALTY * late, viol + late             # infeasible ones only
        if self.guard is not None:          # what the guard would refuse ranks last
            f = f + REFUSED * self.refused(Q)
        return (f, Q, Vw, viol) if full else f

    def lane_deficit(self, Q: np.ndarray, Vw: np.ndarray) -> np.ndarray:
        """(N,) the largest over the movers of (r_m - d_m)+ / R for rollouts Q, Vw (N, J, 2):
        d_m the closest approach of the relative motion at the horizon's end (the robot's
        last sample and velocity against mover m's predicted centre and velocity),
        counted only while they close (p . w < 0); r_m the time to contact's distance
        (R + margin + the mover's extent). A robot still in a walker's lane, moving away
        more slowly than the walker comes (or standing), is met after the horizon: the
        depth of that meeting; one that has left the lane, or outruns the walker, 0."""
        p = Q[:, -1, None, :] - self.CT_arr[None]                       # (N, M, 2)
        w = Vw[:, -1, None, :] - self.mv[None]
        a = w[..., 0] * w[..., 0] + w[..., 1] * w[..., 1]
        b = p[..., 0] * w[..., 0] + p[..., 1] * w[..., 1]
        closing = (b < 0.0) & (a > 0.0)
        d2 = p[..., 0] * p[..., 0] + p[..., 1] * p[..., 1] - np.where(closing, b * b / np.where(a > 0.0, a, 1.0), 0.0)
        d = np.sqrt(np.maximum(d2, 0.0))                                # closest approach
        depth = np.where(closing, np.maximum(self.r_ttc_arr[None] - d, 0.0), 0.0)
        return depth.max(axis=1) / self.R

    def rear_shortfall(self, Q: np.ndarray, Vw: np.ndarray) -> np.ndarray:
        """(N,) mean over the horizon of g ((u - v_fwd)+ / max_speed)^2: how far the speed
        away from the blind sector (along the sensor's axis) v_fwd falls below u, the
        speed of the fastest mover lost in it (at most max_speed); g the goal fade (near
        the target the robot slows to stop). A person who walked into what the laser does
        not see may come back from it at that speed; slowing below it without need lets
        such a one catch the robot up unseen."""
        a = self.cone[0] + np.pi                                       # away from the blind sector
        v_fwd = Vw[..., 0] * np.cos(a) + Vw[..., 1] * np.sin(a)
        vmax = max(self.lim.vmax, 1e-12)
        u = min(self.rear_speed, self.lim.vmax)
        return (self.fade(Q) * (np.maximum(u - v_fwd, 0.0) / vmax) ** 2).mean(axis=1)

    def refused(self, Q: np.ndarray) -> np.ndarray:
        """(N,) True where the command guard (services/planner/guard.py, its scene
        ``self.guard``) would slow or stop the first period of rollouts Q (N, J, 2), by its
        own rule: the motion at each of its speed factors (``guard.SCALES``, 1 first), a
        factor admitted when its least clearance at the guard's points of the period stays
        at its margin or at the clearance now (the way within a period is straight); the
        guard sends the first admitted factor, or, none admitted (a mover comes whatever
        the robot does, standing still too), the factor with the largest least clearance.
        Refused: the factor sent is not 1. Standing still is not safe from a mover heading
        at the robot, and the guard does not make it so: when standing is not admitted
        either, a motion that keeps more clearance than its slower versions goes through."""
        S = self.guard_opt.samples_per_step
        f = np.arange(1, S + 1) / S
        p = self.lim.p
        if self.guard_now is None:
            self.guard_now = float(self.guard.clearance(p[None, None], np.zeros(1), self.R)[0])
        d = Q[:, 0] - p[None]                                          # (N, 2) the first period
        sc = np.asarray(GUARD_SCALES, float) if self.opt.guard_scales else np.ones(1)
        P = p + sc[None, :, None, None] * f[None, None, :, None] * d[:, None, None, :]
        N, F = len(Q), len(sc)
        clear = self.guard.clearance(P.reshape(N * F, S, 2), self.lim.dt * f, self.R).reshape(N, F)
        ok = clear >= min(self.guard_opt.margin_radii * self.R, self.guard_now)
        sent = np.where(ok.any(axis=1), np.argmax(ok, axis=1), np.argmax(clear, axis=1))
        if not self.opt.guard_scales:                                  # the rule before: factor 1 alone
            sent = np.where(ok[:, 0], 0, 1)
        moving = np.hypot(d[:, 0], d[:, 1]) > 0.0
        return moving & (sent != 0)
