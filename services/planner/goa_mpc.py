"""``goa-mpc``: GOA over a short-horizon trajectory, one cost and one constraint set.

Every cycle GOA (services/planner/goa.py, eqs. 7, 8) optimises K control knots over a
horizon of J control periods (T = J dt): world-frame velocities (vx, vy) for a holonomic
base, (v, omega) for a unicycle (``odom.drive``). Velocities between knots are linear in
time; the rollout applies the speed / turn-rate limits (the knots' box) and the
acceleration limit (``odom.max_accel``), so those hold by construction.

Hard constraint, at every sample j (t_j = j dt) of a candidate's rollout q_j:

    min( d_mov(q_j, t_j), d_static(q_j), d_fence(q_j) ) - R >= m(q_j)

d_mov: signed distance to each track predicted at t_j, inflated by k-sigma of
pos_cov + vel_cov t^2 (+ a manoeuvre allowance), services/planner/obstacles.py; d_static:
to the remembered static points (KD-tree), or the static tracks when no point has come;
d_fence: to the geofence walls. m = margin, fading to 0 within ``goal_fade_radii`` radii
of the target (near the goal the tolerance wins over the margin). With a sensor that does
not look all round (the list's ``fov``), a sample's depth inside the blind sector behind
the sensor, beyond ``blind_tolerance_radii``, is a deficit too: the robot does not back
into what it cannot see.

One cost (dimensionless; L = max_speed T, the horizon's reach):

    J = w_p (V(q_J) + mean_k V(q_k)) / 2L            progress along the route (route.py V)
      + w_ttc max_m exp(-tau_m / T)                  time to contact after the horizon
      + w_c mean_j g (phi(c_mov,j) + phi(c_wall,j))   free space to movers AND walls
      + w_s sum_k |u_k - u_k-1|^2 / K                smoothness (knots / limits; k=0: now)
      + w_T |v_J| / v_max phi(c_J)                   terminal: not fast in a tight spot

phi(c) = clip(1 - c / soft, 0, 1)^2, c = clearance minus R, g the same goal fade. A
candidate breaking the constraint scores PENALTY (1 + sum_j gamma^j deficit_j / R) + J,
a deficit to walls (static geometry, geofence) weighted ``static_violation_weight`` over
one to predicted movers: when none is feasible the least (and latest) violation wins, so
the robot moves away rather than freeze, and keeps off walls while it does. The swarm starts from: the previous solution shifted by dt, a brake, the
route at full and half speed, straight to the target, a ring of evasive motions, steps
aside then stopped (a place to wait beside the way), the rest uniform. A stall no mover
explains bans the route's cells where its own way breaks the static clearance. The command is the rollout's first step. Every setting is relative to the robot
(radius R, max speed, dt): the same defaults serve cm and m scenes.
"""
from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from pydantic import Field

from shared.messages import Event, ObstacleList, Odometry, PlanDebug, Target, VelocityCommand
from shared.seeding import stream_rng
from shared.units import RobotScale

from .base import EventGate, Planner, PlannerOptions, PlanResult, register
from .base import options_of as _options_of
from .goa import GOASwarm
from .memory import MoverMemory
from .obstacles import (Movers, ScanView, blind_cone, blind_depth, StaticPoints, beam_spacing, fence_sdf,
                        point_sigmas, static_returns, ttc)
from .route import Route, RouteConfig
from .trajectory import (accel_clamp, evasive_knots, horizon_samples, interp_matrix,
                         to_unicycle)

NAME = "goa-mpc"
PENALTY = 1e3          # offset of an infeasible candidate's score (feasible ones are O(1))
SHRINK = 1.0 - 1e-9    # keeps commands strictly under the limits (the world never re-caps)


class GoaMpcOptions(PlannerOptions):
    """``options.goa-mpc``: lengths in robot radii R (``*_radii``), times in control
    periods dt (``*_steps``), speeds as fractions of max_speed (``*_frac``): every length
    setting is relative to the robot by construction, multiplied out in the cycle."""

    horizon_radii: float = Field(8.0, gt=0.0, description="horizon T = this x R / max_speed "
                                 "(the time to cover this many radii at full speed: 2.4 s "
                                 "for the paper's robot and for a 0.3 m one at 1 m/s), s")
    horizon_steps: int | None = Field(None, ge=2, le=200, description="horizon J in control "
                                      "periods; None: T / dt from horizon_radii, at least 4 "
                                      "and at most horizon_max_steps")
    horizon_max_steps: int = Field(25, ge=4, le=200, description="most samples J of a derived "
                                   "horizon (bounds the cycle's work; a slow robot's horizon "
                                   "is then shorter than horizon_radii)")
    knots: int = Field(5, ge=2, le=12, description="control knots K over the horizon")
    swarm_size: int = Field(24, ge=4, le=1000, description="grasshoppers N")
    iterations: int = Field(4, ge=0, le=200, description="GOA updates per cycle")
    goa_variant: str = Field("paper", pattern="^(paper|reference)$", description="GOA variant")
    margin_radii: float = Field(1 / 3, ge=0.0, description="safety margin beyond R to "
                                "movers (their predictions err), radii")
    static_margin_radii: float = Field(0.1, ge=0.0, description="safety margin beyond R to "
                                       "static points and the geofence (seen where they are, "
                                       "their noise counted by static_k_sigma), radii")
    k_sigma: float = Field(2.0, ge=0.0, description="movers inflated by this many sigma")
    manoeuvre_frac: float = Field(0.1, ge=0.0, description="movers inflated by this "
                                  "fraction of speed x t (turns, bounces)")
    inflation_cap_radii: float = Field(1.0, ge=0.0, description="cap of a mover's inflation, radii")
    static_k_sigma: float = Field(2.0, ge=0.0, description="static points inflated by this "
                                  "many static_sigma")
    soft_radii: float = Field(3.0, gt=0.0, description="clearance soft term range, radii")
    goal_fade_radii: float = Field(2.0, ge=0.0, description="margin and clearance cost fade "
                                   "to 0 within this distance of the target, radii")
    w_progress: float = Field(1.0, ge=0.0, description="weight of the distance to go")
    w_ttc: float = Field(0.5, ge=0.0, description="weight of the time-to-contact term")
    w_clear: float = Field(0.5, ge=0.0, description="weight of the clearance soft term")
    w_smooth: float = Field(0.2, ge=0.0, description="weight of knot changes")
    w_terminal: float = Field(0.2, ge=0.0, description="weight of the terminal term")
    violation_discount: float = Field(0.9, gt=0.0, le=1.0, description="gamma per sample of "
                                      "the constraint violation of infeasible candidates")
    static_violation_weight: float = Field(10.0, ge=1.0, description="an infeasible "
                                           "candidate's clearance deficit to static geometry "
                                           "and the geofence counts this many times one to a "
                                           "predicted mover (walls are certain, predictions "
                                           "are not): cornered, it keeps off the wall")
    evasive_directions: int = Field(8, ge=0, le=64, description="constant-velocity "
                                    "candidates in a fan around the route's direction (denser "
                                    "ahead), plus straight back, among the initial swarm")
    reverse_frac: float = Field(0.3, ge=0.0, le=1.0, description="unicycle: reverse speed, "
                                "fraction of max_speed")
    omega_per_radius: float = Field(1.0, gt=0.0, description="unicycle without max_omega: "
                                    "turn rate limit = this x max_speed / R, rad/s")
    route_cell_radii: float = Field(0.5, gt=0.0, description="route grid cell, radii")
    route_spread_radii: float = Field(2.0, ge=0.0, description="costly band beside walls, radii")
    route_weight: float = Field(4.0, ge=0.0, description="extra route cost next to walls")
    route_refresh_steps: int = Field(10, ge=1, description="replan at most this often (dt) "
                                     "when the map changed off the route")
    route_max_cells: int = Field(25_000, ge=100, description="route grid size cap, cells")
    world_margin_radii: float = Field(40.0, ge=0.0, description="grid margin without geofence, radii")
    point_resolution_radii: float = Field(0.25, gt=0.0, description="static points kept one "
                                          "per cell of this size, radii")
    static_speed_frac: float = Field(0.1, ge=0.0, description="static tracks enter the route "
                                     "map only when slower than this fraction of max_speed")
    forget_range_frac: float = Field(0.8, gt=0.0, le=1.0, description="a remembered static "
                                     "track within this fraction of the sensor range that is "
                                     "not reported any more is forgotten")
    coast_steps: float = Field(10.0, ge=0.0, description="a moving track that vanishes is "
                               "still avoided (predicted, growing uncertainty) this long, dt")
    blind_tolerance_radii: float | None = Field(1 / 3, ge=0.0, description="a sample "
                                                "deeper than this (radii) in the sector the "
                                                "sensor does not see (the list's fov) counts as "
                                                "a clearance deficit: the robot does not back "
                                                "into what it cannot see; None: off")
    blind_coast_steps: float = Field(100.0, ge=0.0, description="a moving track lost "
                                     "where the sensor does not look (its prediction in the "
                                     "blind sector) is coasted while it stays there, at most "
                                     "this long, dt")
    stale_after_steps: float = Field(5.0, gt=0.0, description="obstacles older than this "
                                     "(control periods) stop the robot")
    use_unconfirmed: bool = Field(True, description="also avoid tentative tracks")
    velocity_hits: int = Field(3, ge=0, description="a moving track's velocity is followed "
                               "once it was detected in this many scans; before, it stays "
                               "where seen with its speed as velocity uncertainty (any "
                               "heading); 0: always followed")
    debug_swarm: bool = Field(True, description="send the candidates' end points in plan_debug")


def options_of(settings: Any) -> GoaMpcOptions:
    """``settings.options['goa-mpc']`` validated (base.options_of: OptionsError naming
    options.goa-mpc.<field>)."""
    return _options_of(settings or {}, NAME, GoaMpcOptions)


def _setting(settings: Any, name: str, default: Any) -> Any:
    if isinstance(settings, dict):
        return settings.get(name, default)
    return getattr(settings, name, default)


def phi(c: np.ndarray, soft: float) -> np.ndarray:
    """Soft clearance cost: (1 - c / soft)^2 for c < soft, else 0."""
    return np.clip(1.0 - c / soft, 0.0, 1.0) ** 2


@register(NAME)
class GoaMpcPlanner(Planner):
    """GOA over K knots of a J-step trajectory; see the module doc."""

    name = NAME

    def __init__(self, settings: Any = None):
        self.opt = options_of(settings or {})
        self.seed = int(_setting(settings, "seed", 0))
        self.event_period_s = float(_setting(settings, "event_period_s", 2.0))
        self.reset()

    def reset(self) -> None:
        self.gate = EventGate(self.event_period_s)
        self.prev: np.ndarray | None = None           # previous knots (K, 2), physical
        self.route: Route | None = None
        self.points: StaticPoints | None = None
        self.tracks: dict[int, tuple] = {}            # remembered static tracks by id
        self.memory: MoverMemory | None = None        # coasted tracks
        self.view_stamp = math.nan                    # stamp of the last scan's evidence
        self.view_cache: tuple = (np.zeros((0, 2)), None)   # its static returns and view
        self.view_cycle = -1                          # the cycle that built it
        self.spacing = math.inf                       # beam spacing estimate, rad
        self.half_fov = 0.0                           # field of view estimate (half), rad
        self.cycle = 0
        self.progress: deque = deque()                # (stamp, distance to go V0)

    # ----------------------------------------------------------------- front
    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        self.cycle += 1
        if target is None:
            return self._stop(now, odom, "idle")
        lag = odom.stamp - target.stamp
        goal = np.array([target.x + target.vx * lag, target.y + target.vy * lag])
        p = np.array([odom.x, odom.y], float)
        if float(np.hypot(*(goal - p))) <= target.tolerance:
            self.prev = None
            return self._stop(now, odom, "arrived")
        stale = self.opt.stale_after_steps * odom.dt
        if obstacles is None or odom.stamp - obstacles.stamp > stale:
            ev = self._event(now, odom, "stale_inputs", "no obstacle list yet" if obstacles is None
                             else f"obstacle list {odom.stamp - obstacles.stamp:.3f} s older "
                                  "than odometry", "stale")
            return self._stop(now, odom, "stale", ev)
        try:
            return self._cycle(now, odom, target, obstacles, p, goal)
        except Exception as exc:                                   # never raise on odd input
            ev = self._event(now, odom, "error", f"{NAME}: {type(exc).__name__}: {exc}", "error")
            return self._stop(now, odom, "blocked", ev)

    # ----------------------------------------------------------------- world model
    def _static(self, obstacles: ObstacleList, movers: Movers, sc: RobotScale,
                p: np.ndarray) -> tuple[np.ndarray, tuple | None, np.ndarray, tuple | None]:
        """(remembered points, remembered static tracks, points now, static tracks now);
        static tracks only while no static point ever came."""
        o = self.opt
        if self.points is None:
            self.points = StaticPoints(o.point_resolution_radii * sc.radius)
        now_pts, view, fresh = self._view(obstacles, sc)
        if fresh and view is not None and len(self.points):          # a new scan's evidence
            res = o.point_resolution_radii * sc.radius
            self.points.forget_seen_free(np.array([view.s[0], view.s[1]]),
                                         o.forget_range_frac * obstacles.range_max, view,
                                         tol=2.0 * res + 3.0 * obstacles.static_sigma,
                                         near=sc.radius)
        self.points.add(now_pts, point_sigmas(now_pts, obstacles))
        if len(self.points):
            return self.points.array(), None, now_pts, None
        slow = o.static_speed_frac * sc.max_speed
        now_tr = {t.id: t for t in obstacles.obstacles if t.motion == "static"
                  and math.hypot(t.vx, t.vy) <= slow and (o.use_unconfirmed or t.confirmed)}
        seen = {t.id for t in obstacles.obstacles}
        sp = obstacles.sensor_pose
        rng = o.forget_range_frac * obstacles.range_max if sp is not None else -1.0
        # forget a track reported as moving now, or not reported where it should be seen
        self.tracks = {k: v for k, v in self.tracks.items() if k in now_tr or (
            k not in seen and (rng <= 0.0 or math.hypot(v.x - sp.x, v.y - sp.y) > rng))}
        self.tracks.update(now_tr)
        return np.zeros((0, 2)), _shapes(self.tracks.values()), np.zeros((0, 2)), _shapes(now_tr.values())

    def _view(self, obstacles: ObstacleList, sc: RobotScale
              ) -> tuple[np.ndarray, "ScanView | None", bool]:
        """(static returns now, what this scan saw through (obstacles.ScanView) or None,
        whether the list is a new scan in this cycle). The beam spacing and the field of view are learnt
        from the returns (the list does not carry them), so the view only acts where the
        scan has shown free space. Built once per scan."""
        if obstacles.stamp == self.view_stamp:       # new in this cycle: still fresh
            return self.view_cache[0], self.view_cache[1], self.view_cycle == self.cycle
        self.view_stamp, self.view_cycle = obstacles.stamp, self.cycle
        now_pts = static_returns(obstacles, self.opt.point_resolution_radii * sc.radius)
        view = None
        sp = obstacles.sensor_pose
        if sp is not None and obstacles.range_max > 0.0:
            s = np.array([sp.x, sp.y])
            ext = [(t.x, t.y, math.hypot(0.5 * t.length, 0.5 * t.width) if t.shape == "box"
                    else t.radius) for t in obstacles.obstacles]
            seen = now_pts.reshape(-1, 2)             # returns only (tracks outlive the view)
            if len(seen):
                a = np.arctan2(seen[:, 1] - s[1], seen[:, 0] - s[0]) - sp.theta
                self.half_fov = max(self.half_fov, float(np.abs((a + math.pi) % (2 * math.pi) - math.pi).max()))
            self.spacing = min(self.spacing, beam_spacing(now_pts, s))
            if math.isfinite(self.spacing):
                view = ScanView(s, sp.theta, now_pts, np.array(ext, float).reshape(-1, 3),
                                2.0 * self.spacing, self.half_fov, obstacles.range_max)
        self.view_cache = (now_pts, view)
        return now_pts, view, True

    def _remembered(self, obstacles: ObstacleList, sc: RobotScale) -> ObstacleList:
        """The list with the coasted tracks (memory.py)."""
        o = self.opt
        if self.memory is None:
            self.memory = MoverMemory(coast=o.coast_steps * sc.dt, blind_keep=o.blind_coast_steps * sc.dt)
        _, view, fresh = self._view(obstacles, sc)
        return self.memory.update(obstacles, view if fresh else None, near=sc.radius)

    # ----------------------------------------------------------------- the cycle
    def _cycle(self, now, odom, target, obstacles, p, goal) -> PlanResult:
        o, sc = self.opt, RobotScale.of(odom)
        R, dt, K = sc.radius, sc.dt, o.knots
        J = o.horizon_steps or horizon_samples(o.horizon_radii * R / max(sc.max_speed, 1e-12), dt,
                                               o.horizon_max_steps)
        T = J * dt
        fence = odom.geofence
        movers = Movers.from_message(self._remembered(obstacles, sc), odom.stamp, o.use_unconfirmed,
                                     o.velocity_hits)
        pts, tracks, pts_now, tracks_now = self._static(obstacles, movers, sc, p)
        if len(self.points):
            slow = o.static_speed_frac * sc.max_speed              # statics are the points
            movers = movers.select(~(movers.static & (movers.speed <= slow)))
        # ---- route
        if self.route is None:
            self.route = Route(RouteConfig(
                radius=R, cell=o.route_cell_radii * R, spread=o.route_spread_radii * R,
                weight=o.route_weight, max_cells=o.route_max_cells,
                world_margin=o.world_margin_radii * R, refresh_s=o.route_refresh_steps * dt))
        route = self.route
        route.update(now, p, goal, fence, pts, tracks)
        if not route.reachable(p):                                 # try what is seen now only
            route.replan_with(now, p, pts_now, tracks_now)
            if not route.reachable(p):
                self.prev = None
                ev = self._event(now, odom, "blocked", "target unreachable: no route on the "
                                 "map seen so far", "blocked", {"x": odom.x, "y": odom.y})
                return self._stop(now, odom, "blocked", ev)
            self.points.clear()                                    # the memory was wrong
            self.points.add(pts_now, point_sigmas(pts_now, obstacles))
            self.tracks = {}
        # ---- local problem
        soft, margin, smargin = o.soft_radii * R, o.margin_radii * R, o.static_margin_radii * R
        reach = sc.max_speed * T + R + soft + margin
        movers = movers.near(p, reach, T)
        t = dt * np.arange(1, J + 1)
        infl = movers.inflation(t, o.k_sigma, o.manoeuvre_frac, o.inflation_cap_radii * R)
        pred = movers.predict(t, infl, fence).prune(p, sc.max_speed * t, R + max(soft, margin))
        CT, r_ttc = pred.C[-1], R + margin + movers.extent
        self.points.local(p, reach + soft)
        uni = odom.drive == "unicycle"
        vmax = sc.max_speed * SHRINK
        wmax = (odom.max_omega or o.omega_per_radius * sc.max_speed / R) * SHRINK
        vmin = -o.reverse_frac * vmax if uni else 0.0
        tk = np.linspace(0.0, (J - 1) * dt, K)                      # knot times
        Mi = interp_matrix(dt * np.arange(J), tk)                  # (J, K)
        v0 = np.array([odom.vx, odom.vy], float)
        L = max(sc.max_speed * T, 1e-12)
        V0 = float(route.value(p[None])[0])
        gfade = R * max(o.goal_fade_radii, 1e-9)
        kn = np.round(np.linspace(0, J - 1, K)).astype(int)
        gam = o.violation_discount ** np.arange(J)[None]
        cone = blind_cone(obstacles) if o.blind_tolerance_radii is not None else None
        blind_tol = (o.blind_tolerance_radii or 0.0) * R
        far = R + max(soft, smargin) + o.static_k_sigma * self.points.sigma   # farther: no cost

        def decode(U):                                             # (N, 2K) -> (N, K, 2) physical
            u = U.reshape(len(U), K, 2)
            if uni:
                return np.stack([vmin + (u[..., 0] + 1) * 0.5 * (vmax - vmin), u[..., 1] * wmax], -1)
            n2 = np.hypot(u[..., 0], u[..., 1])
            ninf = np.abs(u).max(axis=-1)
            return u * (vmax * ninf / np.where(n2 > 0, n2, 1.0))[..., None]   # square -> disc

        def encode(X):                                             # (M, K, 2) physical -> (M, 2K)
            if uni:
                u = np.stack([2 * (X[..., 0] - vmin) / max(vmax - vmin, 1e-12) - 1,
                              X[..., 1] / wmax], -1)
            else:
                w = X / vmax
                n2, ninf = np.hypot(w[..., 0], w[..., 1]), np.abs(w).max(axis=-1)
                u = w * (n2 / np.where(ninf > 0, ninf, 1.0))[..., None]
            return np.clip(u, -1, 1).reshape(len(X), 2 * K)

        def rollout(X):                                            # knots -> (Q, world vel) (N, J, 2)
            S = np.einsum("jk,nkc->njc", Mi, X)                    # per-step controls
            if uni:
                th = odom.theta + np.cumsum(S[..., 1], axis=1) * dt - 0.5 * S[..., 1] * dt
                Vw = S[..., :1] * np.stack([np.cos(th), np.sin(th)], -1)
            else:
                Vw = S
            if odom.max_accel > 0.0:                                # |dv| <= a dt per step
                Vw = accel_clamp(Vw, v0, odom.max_accel * dt)
            return p[None, None] + np.cumsum(Vw, axis=1) * dt, Vw

        def cost(U, full=False):
            X = decode(U)
            Q, Vw = rollout(X)
            dm = pred.sdf(Q) - R                                   # (N, J)
            dw = np.minimum(self.points.sdf(Q, o.static_k_sigma, far), fence_sdf(Q, fence)) - R
            clr = np.minimum(dm, dw)
            g = np.clip(np.hypot(Q[..., 0] - goal[0], Q[..., 1] - goal[1]) / gfade, 0, 1)
            deficit = (np.maximum(margin * g - dm, 0.0)             # hard constraint: movers
                       + o.static_violation_weight * np.maximum(smargin * g - dw, 0.0))  # walls
            if cone is not None:                                   # not where it cannot see
                deficit = deficit + np.maximum(blind_depth(Q - p, cone) - blind_tol, 0.0)
            viol = (deficit * gam).sum(axis=1) / R
            Vq = np.minimum(route.value(Q[:, kn].reshape(-1, 2)).reshape(len(U), K), V0 + 2 * L)
            prog = 0.5 * (Vq[:, -1] + Vq.mean(axis=1)) / L
            clear = (g * (phi(dm, soft) + phi(dw, soft))).mean(axis=1)
            if len(movers):
                tau = ttc(Q[:, -1, None] - CT[None], Vw[:, -1, None] - movers.v[None], r_ttc[None])
                risk = np.exp(-tau / T).max(axis=1)
            else:
                risk = np.zeros(len(U))
            scale = np.array([max(vmax, 1e-12), wmax if uni else max(vmax, 1e-12)])
            first = (np.array([float(np.hypot(*v0)), odom.omega]) if uni else v0)
            dX = np.diff(np.concatenate([np.broadcast_to(first, (len(U), 1, 2)), X], 1), axis=1) / scale
            smooth = (dX ** 2).sum(axis=(1, 2)) / K
            speed_end = np.hypot(*Vw[:, -1].T) / max(vmax, 1e-12)
            term = speed_end * phi(clr[:, -1], soft)
            Jc = (o.w_progress * prog + o.w_ttc * risk + o.w_clear * clear
                  + o.w_smooth * smooth + o.w_terminal * term)
            f = np.where(viol > 0.0, PENALTY * (1.0 + viol) + Jc, Jc)
            return (f, Q, Vw, viol) if full else f

        route_row = 2 if self.prev is not None else 1             # the route at full speed
        seeds = self._seeds(p, goal, odom, vmax, wmax, vmin, tk, dt, uni)
        rng = stream_rng(self.seed, f"planner.{NAME}", odom.seq if odom.seq >= 0 else self.cycle)
        sw = GOASwarm(cost, -np.ones(2 * K), np.ones(2 * K), max(o.swarm_size, len(seeds)),
                      rng=rng, variant=o.goa_variant, init=encode(seeds))
        res = sw.run(o.iterations)
        self.last = (cost, encode(seeds), res)     # (cost, initial agents, GOA result): inspection
        f, Q, Vw, viol = cost(res.best_x[None], full=True)
        X = decode(res.best_x[None])[0]
        self.prev = X
        cmd_v = Vw[0, 0]
        infeasible = bool(viol[0] > 0.0)
        if infeasible and float(np.hypot(*cmd_v)) <= 1e-9 * vmax and (not uni or abs(X[0, 1]) <= 1e-9):
            ev = self._event(now, odom, "blocked", "no admissible motion: every candidate "
                             "breaks the clearance", "blocked", {"x": odom.x, "y": odom.y})
            return self._stop(now, odom, "blocked", ev)
        mode = "recovery" if infeasible else "optimised"
        if self._stalled(now, V0, R, T) and not len(pred.pairs[0]):  # no mover explains it
            Qr = rollout(seeds[route_row][None])[0][0]
            dw = np.minimum(self.points.sdf(Qr[None], o.static_k_sigma, far), fence_sdf(Qr[None], fence))[0] - R
            g = np.clip(np.hypot(Qr[:, 0] - goal[0], Qr[:, 1] - goal[1]) / gfade, 0, 1)
            bad = np.flatnonzero(dw < smargin * g)
            if len(bad):                                           # the route's way is closed
                route.ban(Qr[bad[0]])
                self.progress.clear()
        Qe, fe = (Q[0, :, :], res.fitness) if o.debug_swarm else (np.zeros((0, 2)), [])
        ends = np.vstack([route.path[:: max(1, len(route.path) // 40)], Qe]) if o.debug_swarm else Qe
        return self._result(now, odom, "optimised", cmd_v, X[0] if uni else None, mode,
                            chosen=Q[0, 0], swarm=ends, fitness=fe, best=float(f[0]))

    def _stalled(self, now: float, V0: float, R: float, T: float) -> bool:
        """True when the distance to go along the route has not fallen by R over the
        last horizon T (s)."""
        self.progress.append((now, V0))
        while len(self.progress) > 1 and now - self.progress[1][0] >= T:
            self.progress.popleft()
        t0, v0 = self.progress[0]
        return now - t0 >= T and v0 - V0 < R

    # ----------------------------------------------------------------- candidates
    def _seeds(self, p, goal, odom, vmax, wmax, vmin, tk, dt, uni) -> np.ndarray:
        """Initial knots (M, K, 2): shifted previous, brake, route at full and half speed,
        straight to the target, evasive motions."""
        K, route = len(tk), self.route
        rows = []
        if self.prev is not None:
            rows.append(np.stack([np.interp(tk + dt, tk, self.prev[:, c]) for c in (0, 1)], -1))
        rows.append(np.zeros((K, 2)))                              # brake (the rollout limits decel)
        for frac in (1.0, 0.5):
            s = frac * vmax * tk
            P = route.lookahead(p, s)
            Pn = route.lookahead(p, s + frac * vmax * dt)
            Vk = (Pn - P) / dt
            rows.append(to_unicycle(Vk, odom.theta, tk, wmax, vmin, vmax) if uni else Vk)
        d = goal - p
        n = float(np.hypot(*d))
        Vg = np.tile(d / max(n, 1e-12) * min(vmax, n / max(tk[-1] + dt, dt)), (K, 1))
        rows.append(to_unicycle(Vg, odom.theta, tk, wmax, vmin, vmax) if uni else Vg)
        E = self.opt.evasive_directions
        r0 = route.lookahead(p, vmax * dt * 4.0)[0] - p           # the route's direction
        a0 = math.atan2(r0[1], r0[0]) if float(np.hypot(*r0)) > 0 else 0.0
        rows.extend(evasive_knots(a0, K, E, vmax, vmin, wmax, uni))
        return np.array(rows)

    # ----------------------------------------------------------------- outputs
    def _event(self, now, odom, kind, detail, status, data=None) -> list[Event]:
        return self.gate.event(now, odom.seq, kind, detail, data, status)

    def _result(self, now, odom, status, v, knot=None, mode=None, events=None, chosen=None,
                swarm=None, fitness=(), best=None) -> PlanResult:
        self.gate.status = status
        v = np.where(np.isfinite(v), v, 0.0)
        s = float(np.hypot(*v))
        if s > odom.max_speed * SHRINK:
            v = v * (odom.max_speed * SHRINK / s)
        body = {}
        if knot is not None:                                       # unicycle: body frame
            body = {"frame": "body", "forward": float(knot[0]), "omega": float(knot[1])}
        cmd = VelocityCommand(stamp=max(now, 0.0), seq=odom.seq, vx=float(v[0]), vy=float(v[1]),
                              planner=NAME, status=status, **body)
        sw = [] if swarm is None else np.asarray(swarm, float).reshape(-1, 2)
        dbg = PlanDebug(stamp=max(now, 0.0), seq=odom.seq, planner=NAME, mode=mode or status,
                        swarm=[list(map(float, r)) for r in sw if np.isfinite(r).all()],
                        fitness=[float(x) if np.isfinite(x) else math.inf for x in fitness],
                        chosen=[] if chosen is None else [float(x) for x in chosen],
                        best_fitness=best if best is not None and math.isfinite(best) else None)
        return PlanResult(cmd=cmd, debug=dbg, events=events or [])

    def _stop(self, now, odom, status, events=None) -> PlanResult:
        knot = np.zeros(2) if odom.drive == "unicycle" else None
        return self._result(now, odom, status, np.zeros(2), knot, events=events,
                            chosen=[odom.x, odom.y])


# --------------------------------------------------------------------------- helpers
def _shapes(tracks) -> tuple:
    """(cc, cr, bc, bh, bt) arrays of tracked shapes (circles, boxes)."""
    tr = list(tracks)
    c = [t for t in tr if t.shape == "circle"]
    b = [t for t in tr if t.shape == "box"]
    return (np.array([(t.x, t.y) for t in c], float).reshape(-1, 2),
            np.array([t.radius for t in c], float),
            np.array([(t.x, t.y) for t in b], float).reshape(-1, 2),
            0.5 * np.array([(t.length, t.width) for t in b], float).reshape(-1, 2),
            np.array([t.theta for t in b], float))
