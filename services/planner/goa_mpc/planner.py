"""``goa-mpc``: GOA over a short-horizon trajectory, one cost and one constraint set.

Every cycle GOA (services/planner/goa.py, eqs. 7, 8) optimises K control knots over a
horizon of J control periods (T = J dt): world-frame velocities (vx, vy) for a holonomic
base, (v, omega) for a unicycle (``odom.drive``). Velocities between knots are linear in
time; the rollout applies the speed / turn-rate limits (the knots' box) and the
acceleration limit (``odom.max_accel``), so those hold by construction.

Hard constraint, at every sample j (t_j = j dt) of a candidate's rollout q_j:

    min( d_mov(q_j, t_j), d_static(q_j), d_fence(q_j) ) - R >= m(q_j)

d_mov: signed distance to each track predicted at t_j, inflated by k-sigma of
pos_cov + vel_cov t^2 (+ a manoeuvre allowance), services/planner/obstacles.py (with
``wall_turns``, off by default, a mover meeting the geofence within the horizon is also
predicted turned off that wall now, or inflated by its whole speed: turns.py); d_static:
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
candidate breaking the constraint scores PENALTY (1 + sum_j w(t_j) deficit_j / R) + J,
a deficit to walls (static geometry, geofence) weighted ``static_violation_weight`` over
one to predicted movers: when none is feasible the least (and latest) violation wins, so
the robot moves away rather than freeze, and keeps off walls while it does. The swarm starts from: the previous solution shifted by dt, a brake, the
route at full and half speed, straight to the target, a ring of evasive motions, steps
aside then stopped (a place to wait beside the way), the rest uniform. A stall no mover
explains bans the route's cells where its own way breaks the static clearance. The command is the rollout's first step; a
holonomic base with a turn rate and a laser with a blind sector that turns with it also
gets the heading's rate (``omega``, look.py: the blind sector where the least space is
unseen; the translation then keeps out of the blind sector of a laser facing the way). Every setting is relative to the robot
(radius R, max speed, dt): the same defaults serve cm and m scenes.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from shared.messages import Event, ObstacleList, Odometry, PlanDebug, Target, VelocityCommand
from shared.seeding import stream_rng
from shared.units import RobotScale
from shared.once import run_once

from ..base import EventGate, Planner, PlanResult, register
from ..goa import GOASwarm
from ..guard import GuardOptions, Scene
from ..obstacles import Movers, blind_cone
from ..route import Route, RouteConfig
from ..trajectory import horizon_samples
from .candidates import initial_knots, route_row
from .knowledge import Knowledge
from .look import Look, least_half_angle, route_way, way_cone
from .options import NAME, GoaMpcOptions, options_of
from .problem import SHRINK, Limits, Problem, rear_speed
from .stall import StallWatch
from .turns import wall_time, with_turns




@run_once
def warm_kernels() -> None:
    """Load the compiled kernels of the cost and the route (goa_mpc/kernels.py,
    route_kernels.py, GOA's update; compiled if the cache is empty) with the argument types
    a cycle uses, by planning one cycle of a small synthetic scene (a mover, static returns,
    a sensor that does not look all round) with a planner of its own: once per process, when
    the first goa-mpc planner is made, so that no real cycle pays for it."""
    from shared.messages import Bounds, Pose2D, TrackedObstacle
    fence = Bounds(xmin=0.0, xmax=20.0, ymin=0.0, ymax=20.0)
    od = Odometry(stamp=0.0, seq=0, x=5.0, y=10.0, radius=0.5, max_speed=1.0, dt=0.1,
                  geofence=fence)
    ol = ObstacleList(stamp=0.0, seq=0, obstacles=[
        TrackedObstacle(id=0, x=7.0, y=10.5, vx=-0.5, radius=0.3, motion="moving", hits=5)],
        static_points=[[9.0, 8.0 + 0.1 * k] for k in range(20)],
        sensor_pose=Pose2D(x=5.0, y=10.0, theta=0.0), fov=[-2.0, 2.0], range_max=10.0)
    pl = GoaMpcPlanner({"options": {NAME: {"swarm_size": 8, "iterations": 1}}})
    pl.plan(0.0, od, Target(stamp=0.0, x=15.0, y=10.0, tolerance=0.5), ol)
    if pl.route is not None and pl.route.ctg is not None:
        pl.route.settle(math.inf)


def _setting(settings: Any, name: str, default: Any) -> Any:
    if isinstance(settings, dict):
        return settings.get(name, default)
    return getattr(settings, name, default)


@register(NAME)
class GoaMpcPlanner(Planner):
    """GOA over K knots of a J-step trajectory; see the module doc."""

    name = NAME

    def __init__(self, settings: Any = None):
        self.opt: GoaMpcOptions = options_of(settings or {})
        g = _setting(settings, "guard", None)          # the planner service's command guard
        self.guard_opt = g if isinstance(g, GuardOptions) else GuardOptions.model_validate(g or {})
        self.seed = int(_setting(settings, "seed", 0))
        self.event_period_s = float(_setting(settings, "event_period_s", 2.0))
        self.reset()
        warm_kernels()

    def reset(self) -> None:
        self.gate = EventGate(self.event_period_s)
        self.prev: np.ndarray | None = None           # previous knots (K, 2), physical
        self.route: Route | None = None
        self.known = Knowledge(self.opt)              # static points, scan view, coasting
        self.stall = StallWatch()
        self.look = Look()                            # the heading of a laser with a blind sector
        self.cycle = 0
        self.retreat_from: np.ndarray | None = None   # where the laser's own cone took over

    @property
    def points(self):
        """The remembered static points (obstacles.StaticPoints), None before a list."""
        return self.known.points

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

    # ----------------------------------------------------------------- the cycle
    def _cycle(self, now, odom, target, obstacles, p, goal) -> PlanResult:
        o, sc = self.opt, RobotScale.of(odom)
        R, dt, K = sc.radius, sc.dt, o.knots
        J = o.horizon_steps or horizon_samples(o.horizon_radii * R / max(sc.max_speed, 1e-12), dt,
                                               o.horizon_max_steps)
        T = J * dt
        movers = Movers.from_message(self.known.remembered(obstacles, sc, self.cycle), odom.stamp,
                                     o.use_unconfirmed, o.velocity_hits)
        pts, tracks, pts_now, tracks_now = self.known.static(obstacles, movers, sc, p, self.cycle)
        if len(self.points):
            slow = o.static_speed_frac * sc.max_speed              # statics are the points
            movers = movers.select(~(movers.static & (movers.speed <= slow)))
        route = self._route(now, odom, sc, p, goal, obstacles, pts, tracks, pts_now, tracks_now)
        if route is None:
            self.prev = None
            ev = self._event(now, odom, "blocked", "target unreachable: no route on the "
                             "map seen so far", "blocked", {"x": odom.x, "y": odom.y})
            return self._stop(now, odom, "blocked", ev)
        pb = self._problem(odom, sc, K, J, T, p, goal, movers, obstacles, route)
        lim = pb.lim
        seeds = initial_knots(route, self.prev, goal, lim, o.evasive_directions)
        row = route_row(self.prev)                                 # the route at full speed
        rng = stream_rng(self.seed, f"planner.{NAME}", odom.seq if odom.seq >= 0 else self.cycle)
        init = lim.encode(seeds)
        sw = GOASwarm(pb.cost, -np.ones(2 * K), np.ones(2 * K), max(o.swarm_size, len(seeds)),
                      rng=rng, variant=o.goa_variant, init=init)
        res = sw.run(o.iterations)
        f, Q, Vw, viol = pb.cost(res.best_x[None], full=True)
        if o.recovery_own_cone != "off":       # recovery under the way's cone: the laser's own?
            own = self._own_cone(pb, bool(viol[0] > 0.0), p, sc.max_speed * T)
            if own is not pb:
                pb = own
                rng = stream_rng(self.seed, f"planner.{NAME}.own", odom.seq if odom.seq >= 0 else self.cycle)
                sw = GOASwarm(pb.cost, -np.ones(2 * K), np.ones(2 * K),
                              max(o.swarm_size, len(seeds)), rng=rng, variant=o.goa_variant, init=init)
                res = sw.run(o.iterations)
                f, Q, Vw, viol = pb.cost(res.best_x[None], full=True)
        self.last = (pb.cost, init, res)  # (cost, initial agents, GOA result): inspection
        X = lim.decode(res.best_x[None])[0]
        self.prev = X
        cmd_v = Vw[0, 0]
        infeasible = bool(viol[0] > 0.0)
        if infeasible and float(np.hypot(*cmd_v)) <= 1e-9 * lim.vmax and (not lim.uni or abs(X[0, 1]) <= 1e-9):
            ev = self._event(now, odom, "blocked", "no admissible motion: every candidate "
                             "breaks the clearance", "blocked", {"x": odom.x, "y": odom.y})
            return self._stop(now, odom, "blocked", ev)
        mode = "recovery" if infeasible else "optimised"
        self.stall.check(now, pb, route, seeds[row])               # a way only the grid sees open
        Qe, fe = (Q[0, :, :], res.fitness) if o.debug_swarm else (np.zeros((0, 2)), [])
        ends = np.vstack([route.path[:: max(1, len(route.path) // 40)], Qe]) if o.debug_swarm else Qe
        turn = self._look(odom, sc, T, p, Q[0], route, movers, obstacles, pb.seen_cone) if o.look else 0.0
        return self._result(now, odom, "optimised", cmd_v, X[0] if lim.uni else None, mode,
                            chosen=Q[0, 0], swarm=ends, fitness=fe, best=float(f[0]), turn=turn)

    def _own_cone(self, pb: Problem, recovery: bool, p: np.ndarray, reach: float) -> Problem:
        """``recovery_own_cone``: the problem under the laser's own blind sector when the
        way's cone is in use and the swarm found nothing that keeps the constraints under
        it (``recovery``); with 'reach', only while the robot is within ``reach`` (the
        horizon's, max_speed T) of where this run of such cycles began (a retreat of one
        horizon, not on and on). Else ``pb`` itself."""
        if pb.cone is None or pb.cone is pb.seen_cone or not recovery:
            self.retreat_from = None
            return pb
        if self.opt.recovery_own_cone == "reach":
            if self.retreat_from is None:
                self.retreat_from = p.copy()
            if float(np.hypot(*(p - self.retreat_from))) >= reach:
                return pb
        return replace(pb, cone=pb.seen_cone)    # no way out under the way's cone: the laser's own

    def _look(self, odom, sc, T, p, Q, route, movers, obstacles, cone) -> float:
        """The heading's turn rate (look.py): the blind sector where the least space is
        unseen, the way the chosen trajectory goes (or the route's, standing) in view."""
        o, R = self.opt, sc.radius
        travel = Q[-1] - p
        if float(np.hypot(*travel)) <= 0.1 * R:                    # standing: the route's way
            travel = route_way(route.path, p, R)
        pts = self.known.seen.points if o.exact_returns else self.points.array()
        least = least_half_angle(R, sc.max_speed, T)
        return self.look.omega(odom, obstacles, cone, least, pts, movers.c[~movers.static],
                               travel, o.look_reach_radii * R, math.radians(o.look_margin_deg),
                               o.look_w_movers, o.look_w_turn)

    def _route(self, now, odom, sc, p, goal, obstacles, pts, tracks, pts_now, tracks_now
               ) -> Route | None:
        """The route updated with what is known; None when the target is unreachable even
        on the map of what is seen now (then the memory is reset to it)."""
        o, R = self.opt, sc.radius
        if self.route is None:
            self.route = Route(RouteConfig(
                radius=R, cell=o.route_cell_radii * R, spread=o.route_spread_radii * R,
                weight=o.route_weight, max_cells=o.route_max_cells,
                world_margin=o.world_margin_radii * R, refresh_s=o.route_refresh_steps * sc.dt,
                unknown=o.route_unknown_weight))
        route = self.route
        route.update(now, p, goal, odom.geofence, pts, tracks)
        _, view, fresh = self.known.view(obstacles, sc, self.cycle)
        if fresh and view is not None:                             # what the scan saw free of
            route.observe(self.known.static_view)                  # static things (movers pass)
        if not route.reachable(p):                                 # try what is seen now only
            route.replan_with(now, p, pts_now, tracks_now)
            if not route.reachable(p):
                return None
            self.known.reset_points(pts_now, obstacles)            # the memory was wrong
        return route

    def _problem(self, odom, sc, K, J, T, p, goal, movers, obstacles, route) -> Problem:
        """This cycle's local problem: the movers near enough to matter, predicted over the
        horizon and inflated; the static points near the robot; the knots' limits."""
        o, R, dt = self.opt, sc.radius, sc.dt
        fence = odom.geofence
        soft, margin = o.soft_radii * R, o.margin_radii * R
        reach = sc.max_speed * T + R + soft + margin
        movers = movers.near(p, reach, T)
        if o.wall_turns == "turned":           # who must turn before a wall may turn now
            movers = with_turns(movers, fence, T)
        t = dt * np.arange(1, J + 1)
        infl = movers.inflation(t, o.k_sigma, o.manoeuvre_frac, o.inflation_cap_radii * R)
        if o.wall_turns == "inflated":         # ... or its manoeuvre allowance is its speed
            turning = (wall_time(movers, fence)[0] <= T) & ~movers.static
            if turning.any():
                wide = movers.inflation(t, o.k_sigma, 1.0, o.inflation_cap_radii * R)
                infl = np.where(turning[None], wide, infl)
        pred = movers.predict(t, infl, fence).prune(p, sc.max_speed * t, R + max(soft, margin))
        self.points.local(p, reach + soft)
        lim = Limits.of(odom, sc, K, J, o.omega_per_radius, o.reverse_frac)
        seen = blind_cone(obstacles)
        cone = seen if o.blind_tolerance_radii is not None else None
        least = least_half_angle(R, sc.max_speed, T)
        if o.look:
            self.look.learn(odom, obstacles)          # does the laser turn with the robot?
        if cone is not None and o.look and o.look_way and self.look.turns is True \
                and self.look.steers(odom, seen, least):
            cone = way_cone(cone, route.path, p, R)   # the heading looks; the way is kept
        exact = self.known.exact if o.exact_returns else None
        if exact is not None:
            exact.local(p, reach + soft)
        guard = None
        if o.guard_rank:                       # the guard's own scene: its points, tracks, fence
            gp = self.known.seen.points if o.exact_returns else np.zeros((0, 2))
            guard = Scene.of(odom, obstacles, gp, (2.0 + self.guard_opt.margin_radii) * R + sc.max_speed * dt)
        rear = rear_speed(cone, least, self.known.memory)
        return Problem(opt=o, lim=lim, R=R, T=T, goal=goal, fence=fence, movers=movers, rear_speed=rear,
                       pred=pred, points=self.points, route=route, cone=cone, exact=exact,
                       guard=guard, guard_opt=self.guard_opt, seen_cone=seen)

    # ----------------------------------------------------------------- outputs
    def _event(self, now, odom, kind, detail, status, data=None) -> list[Event]:
        return self.gate.event(now, odom.seq, kind, detail, data, status)

    def _result(self, now, odom, status, v, knot=None, mode=None, events=None, chosen=None,
                swarm=None, fitness=(), best=None, turn=0.0) -> PlanResult:
        self.gate.status = status
        v = np.where(np.isfinite(v), v, 0.0)
        s = float(np.hypot(*v))
        if s > odom.max_speed * SHRINK:
            v = v * (odom.max_speed * SHRINK / s)
        body = {"omega": float(turn)} if turn != 0.0 else {}      # holonomic: the heading's rate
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
