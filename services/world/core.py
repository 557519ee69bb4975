"""World core: the simulation of one episode, pure (no I/O, no clock, no Zenoh).

Time is ``k * dt`` (step index k, s). The robot is a disc with a holonomic velocity
command, clamped to ``max_speed``; obstacles and the target follow closed-form motions
(:mod:`services.world.motion`). Lengths in the scenario's unit, times in simulation s.

    core = WorldCore(load_scenario("deploy/scenarios/static30.yaml"), seed=3)
    core.step(vx, vy, cmd_status="straight", plan_ms=4.2)   # -> "running" / outcome
    core.truth(), core.odom(), core.target(), core.clock("lockstep"), core.outcome_event()

Collisions are detected on the swept motion: each step is cut into sub-steps in which
neither the robot nor any obstacle travels more than ``SUBSTEP_FRACTION`` robot radii
(so a collision stops the robot within that distance of the contact, and an orbit stays
within 1/8 of a sub-step's travel of its chord), and in each sub-step the
robot-relative motion is taken as linear and tested exactly (closest approach of a
segment to a circle; segment against a rotated rectangle: slab intersection test, else
the nearest of end points and corners). The bounds are convex, so the end of each
sub-step decides for them.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from shared.linspace import linspace
from shared.messages import (Clock, Event, ObstacleTruth, Odometry, RobotTruth, Target,
                             TargetTruth, WorldTruth)
from shared.scenario import ResolvedWorld, Scenario
from shared.trusted import trusted

from .drive import make_base, turn_limit, wrap
from .motion import MotionSet

OUTCOMES = ("success", "collision", "timeout", "blocked")
SUBSTEP_FRACTION = 0.25     # obstacles travel at most this many robot radii per sub-step
MAX_SUBSTEPS = 4096
_EPS_T = 1e-9               # s, tolerance on time comparisons (k * dt is not exact)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) into [-pi, pi), rad."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


_RESOLVED: list[tuple[Scenario, int | None, ResolvedWorld]] = []
_RESOLVED_KEEP = 4


def resolved_world(scenario: Scenario, seed: int | None) -> ResolvedWorld:
    """``scenario.resolve(seed)``, kept for the last few (scenario object, seed): resolving
    is seeded (the same world every time) and costs tens of ms (placing the population),
    so an episode's world core and its evaluation (the reference path) share one. The
    world is read, never changed."""
    for sc, sd, world in _RESOLVED:
        if sc is scenario and sd == seed:
            return world
    world = scenario.resolve(seed)
    _RESOLVED.insert(0, (scenario, seed, world))   # holding the scenario keeps its id unique
    del _RESOLVED[_RESOLVED_KEEP:]
    return world


def _finite(*xs: float) -> bool:
    """Every value a finite number (what the schema's floats require)."""
    return all(math.isfinite(x) for x in xs)


def _plain_constants(core: "WorldCore") -> bool:
    """Whether the world's constant message fields are what the schema validates (plain
    floats, radius, max speed, dt and tolerance > 0, a unit it knows): then truth, odometry,
    target and clock are built trusted (``shared.trusted``) whenever their state is finite."""
    consts = (core.radius, core.max_speed, core.dt, core.tolerance)
    return (all(type(x) is float and math.isfinite(x) and x > 0.0 for x in consts)
            and core.unit in ("m", "cm", "mm"))


def _valid_parts(static: list[dict]) -> bool:
    """True when every obstacle's fixed fields pass the schema (with finite positions and
    velocities the whole ObstacleTruth then does) and have its exact Python types: truth()
    then builds them trusted (shared.trusted)."""
    try:
        for st in static:
            ObstacleTruth(x=0.0, y=0.0, vx=0.0, vy=0.0, **st)
    except ValueError:
        return False
    kinds = {"id": int, "shape": str, "theta": float, "radius": float, "width": float,
             "height": float, "moving": bool}
    return all(type(st[k]) is t for st in static for k, t in kinds.items())


class WorldCore:
    """One episode of a scenario for one seed.

    ``blocked_timeout``: s of continuous "blocked" commands that end the episode;
    ``safety_distance``: clearance (length unit) below which time counts as unsafe
    (default: the robot radius); ``world``: an already resolved world (else
    ``scenario.resolve(seed)``).
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, *,
                 blocked_timeout: float = 10.0, safety_distance: float | None = None,
                 world: ResolvedWorld | None = None):
        self.scenario = scenario
        self.world = world if world is not None else resolved_world(scenario, seed)
        self.seed = self.world.seed
        sc = scenario
        self.dt = float(sc.dt)
        self.time_limit = float(sc.time_limit)
        self.tolerance = float(sc.goal_tolerance)
        self.radius = float(sc.robot.radius)
        self.max_speed = float(sc.robot.max_speed)
        self.unit = sc.units   # declared on truth and odometry (shared.units)
        self.blocked_timeout = float(blocked_timeout)
        self.safety_distance = self.radius if safety_distance is None else float(safety_distance)
        self.bounds = sc.bounds
        self.start = np.asarray(sc.robot.start, float)
        self.max_steps = int(math.ceil(self.time_limit / self.dt - 1e-9))
        obs = self.world.obstacles
        self.obstacles = obs
        half = np.array([o.half_extents() for o in obs], float).reshape(-1, 2)
        tg = self.world.target
        self.n_obs = len(obs)
        # obstacles 0..N-1 and the target as body N: one evaluation per step
        self.motion = MotionSet([o.motion for o in obs] + [tg.motion],
                                [o.start for o in obs] + [tg.start],
                                np.vstack([half, np.zeros((1, 2))]), sc.bounds)
        self.moving = self.motion.moving[:-1]
        self.obs_vmax = float(self.motion.max_speeds()[:-1].max()) if obs else 0.0
        is_c = np.array([o.shape == "circle" for o in obs], bool)
        self.ci, self.bi = np.flatnonzero(is_c), np.flatnonzero(~is_c)
        self.c_rad = np.array([obs[i].radius for i in self.ci], float)
        self.b_half = np.array([[obs[i].width / 2, obs[i].height / 2] for i in self.bi],
                               float).reshape(-1, 2)
        th = np.array([obs[i].theta for i in self.bi], float)
        self.b_cos, self.b_sin = np.cos(th), np.sin(th)
        # the truth's values as sensing reads them (truth_shapes: width / 2.0 of float(width))
        self.b_half_truth = np.array([[float(obs[i].width) / 2.0, float(obs[i].height) / 2.0]
                                      for i in self.bi], float).reshape(-1, 2)
        self._b_theta = np.array([float(obs[i].theta) for i in self.bi], float)
        self.c_rad_truth = np.array([float(obs[i].radius) for i in self.ci], float)
        self._bounds_msg = sc.bounds.as_message()
        self._obs_static = [dict(id=o.id, shape=o.shape, theta=float(o.theta),
                                 radius=float(o.radius), width=float(o.width),
                                 height=float(o.height), moving=o.moving) for o in obs]
        self._static_valid = _valid_parts(self._obs_static)   # then truth() builds them trusted
        self._obs_fields = [{k: st.get(k, 0.0) for k in ObstacleTruth.model_fields}
                            for st in self._obs_static]          # x, y, vx, vy: set per truth
        self.straight_distance = self.world.straight_distance
        self.base = make_base(sc.robot)   # None: holonomic disc; else a unicycle (drive.py)
        self.max_omega = turn_limit(sc.robot)   # rad/s: the holonomic heading's turn limit
        self.theta0 = math.radians(sc.robot.start_heading_deg)
        self._plain = _plain_constants(self)   # then the messages are built trusted
        self.reset()

    # -- episode --------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0: robot at the start, metrics cleared."""
        self.k = 0
        self.p = self.start.copy()
        self.v = np.zeros(2)
        self.status = "running"
        self.detail = ""
        p, v = self.motion.state(0.0)
        self.obs_p, self.obs_v = p[:-1], v[:-1]
        self.tgt_p, self.tgt_v = p[-1], v[-1]
        self.path_length = 0.0
        self.arrival_time: float | None = None
        self.unsafe_time = 0.0
        self.turning = 0.0                  # sum of |heading changes|, rad
        self._heading: float | None = None
        self.plan_ms: list[float] = []
        self.commands = 0
        self.bad_commands = 0
        self.deadlines_missed = 0
        self.blocked_since: float | None = None
        self.collided_with: int | str | None = None
        self.contact: dict[str, Any] | None = None   # who closed in at the collision
        self.substeps_max = 1
        c0 = self._swept(self.p[None].repeat(2, 0), np.stack([self.obs_p, self.obs_p]))
        self.min_clearance = float(c0.min()) if c0.size else math.inf
        self.min_wall_clearance = self._wall_clearance(self.p[None])[0]
        self.theta, self.omega = self.theta0, 0.0   # holonomic heading (rad), its rate (rad/s)
        if self.base is not None:
            self.base.reset()

    @property
    def heading(self) -> float:
        """The robot's heading, world frame, rad: the unicycle's, or the holonomic one."""
        return float(self.base.theta) if self.base is not None else float(self.theta)

    @property
    def t(self) -> float:
        """Simulation time, s (= k * dt)."""
        return self.k * self.dt

    @property
    def done(self) -> bool:
        return self.status != "running"

    def clamp(self, vx: float, vy: float) -> np.ndarray:
        """The command limited to max_speed (direction kept); non-finite -> 0."""
        v = np.array([vx, vy], float)
        if not np.all(np.isfinite(v)):
            self.bad_commands += 1
            return np.zeros(2)
        s = float(np.hypot(*v))
        return v * (self.max_speed / s) if s > self.max_speed else v

    def step(self, cmd_vx: float, cmd_vy: float, cmd_status: str | None = None,
             plan_ms: float | None = None, deadline_missed: bool = False,
             body: tuple[float, float] | None = None, turn: float = 0.0) -> str:
        """Apply the velocity command (length unit/s) for one dt and advance to k + 1.

        ``cmd_status``: status of the planner command applied (None: no command this
        step); ``plan_ms``: its planning time, ms (counted in the percentiles);
        ``deadline_missed``: the lockstep command did not come in time (the robot holds).
        ``body``: a body-frame command (forward speed, length unit/s; turn rate, rad/s)
        instead of (cmd_vx, cmd_vy) (see :meth:`_robot_path`). ``turn``: a holonomic base's
        heading rate, rad/s (a world-frame command's omega), limited to ``max_omega``; the
        heading turns by it over the step (a laser on the robot turns with it).
        Returns the status: "running" or the outcome. A finished episode does not move.
        """
        if self.done:
            return self.status
        if deadline_missed:
            self.deadlines_missed += 1
        if cmd_status is not None:
            self.commands += 1
        if plan_ms is not None and math.isfinite(plan_ms):
            self.plan_ms.append(float(plan_ms))
        t0, t1 = self.k * self.dt, (self.k + 1) * self.dt
        p0 = self.p
        path, robot_travel, fw = self._robot_path(cmd_vx, cmd_vy, body)
        # longest travel this step: the robot's, or the fastest obstacle's (upper bound)
        travel = max(robot_travel, self.obs_vmax * self.dt)
        n = int(min(MAX_SUBSTEPS, max(1, math.ceil(travel / (SUBSTEP_FRACTION * self.radius)))))
        self.substeps_max = max(self.substeps_max, n)
        frac = linspace(0.0, 1.0, n + 1)
        PV, VV = self.motion.positions(linspace(t0, t1, n + 1))    # (n+1, N+1, 2)
        P = PV[:, :-1]
        R, TH = path(frac)                                            # robot at the sub-steps
        clear = self._swept(R, P)                                     # (n, N)
        wall = self._wall_clearance(R[1:])                            # (n,)
        per_sub = clear.min(1) if clear.shape[1] else np.full(n, math.inf)
        bad = np.flatnonzero((per_sub < 0.0) | (wall < 0.0))
        last = int(bad[0]) if len(bad) else n - 1
        p_new = R[last + 1]
        step_clear = float(per_sub[:last + 1].min())
        self.min_clearance = min(self.min_clearance, step_clear)
        self.min_wall_clearance = min(self.min_wall_clearance, float(wall[:last + 1].min()))
        if step_clear < self.safety_distance:
            self.unsafe_time += self.dt
        disp = p_new - p0
        dist = float(np.hypot(*disp))
        self.path_length += dist
        if dist > 1e-12:
            h = math.atan2(disp[1], disp[0])
            if self._heading is not None:
                self.turning += abs(float(wrap_angle(h - self._heading)))
            self._heading = h
        v = self._commit_base(TH, last + 1, fw)
        if self.base is None:
            w = float(turn) if math.isfinite(turn) else 0.0
            self.omega = max(-self.max_omega, min(self.max_omega, w))
            if self.omega != 0.0:
                self.theta = wrap(self.theta + self.omega * self.dt)
        self.p, self.v = p_new, v
        self.k += 1
        self.obs_p, self.obs_v = PV[-1, :-1], VV[-1, :-1]
        self.tgt_p, self.tgt_v = PV[-1, -1], VV[-1, -1]
        if len(bad):
            j = int(bad[0])
            sub_dt = self.dt / n
            if per_sub[j] < 0.0 and (wall[j] >= 0.0 or per_sub[j] <= wall[j]):
                idx = int(np.argmin(clear[j]))
                self.collided_with = self.obstacles[idx].id
                self.contact = self._closing(R[j], R[j + 1], P[j], P[j + 1], idx, sub_dt)
                self._finish("collision", f"collision with obstacle {idx} "
                             f"({self.obstacles[idx].source}) at t={t1:.2f} s")
            else:
                self.collided_with = "bounds"
                self.contact = self._closing(R[j], R[j + 1], None, None, None, sub_dt)
                self._finish("collision", f"collision with the bounds at t={t1:.2f} s")
            return self.status
        if float(np.hypot(*(self.p - self.tgt_p))) <= self.tolerance:
            self.arrival_time = t1
            self._finish("success", f"reached the target at t={t1:.2f} s, path "
                         f"{self.path_length:.2f}")
            return self.status
        if self.k >= self.max_steps:
            self._finish("timeout", f"time limit {self.time_limit:g} s reached")
            return self.status
        if cmd_status == "blocked":
            if self.blocked_since is None:
                self.blocked_since = t0
            if t1 - self.blocked_since >= self.blocked_timeout - _EPS_T:
                self._finish("blocked", f"the planner was blocked for {t1 - self.blocked_since:.1f} s")
        elif cmd_status is not None:
            self.blocked_since = None
        return self.status

    def _finish(self, status: str, detail: str) -> None:
        self.status = status
        self.detail = detail
        self.v = np.zeros(2)
        self.omega = 0.0
        if self.base is not None:
            self.base.stop()

    # -- robot base -----------------------------------------------------------------
    def _robot_path(self, cmd_vx: float, cmd_vy: float, body: tuple[float, float] | None):
        """(path(frac) -> (positions (n+1, 2), headings (n+1,) or None), travel this step
        (length unit), (v, omega) applied or the world velocity) for one command.

        Holonomic: (vx, vy) clamped to max_speed, a straight segment; a body command
        moves it ``forward`` along its last direction of travel. Unicycle: the base's
        limits and exact arc (:class:`services.world.drive.UnicycleBase`)."""
        p0, dt = self.p, self.dt
        if self.base is None:
            if body is not None:
                h = self._heading if self._heading is not None else 0.0
                cmd_vx, cmd_vy = body[0] * math.cos(h), body[0] * math.sin(h)
            v = self.clamp(cmd_vx, cmd_vy)
            d = (p0 + v * dt) - p0                                    # x' = x + v dt
            return (lambda frac: (p0[None] + frac[:, None] * d[None], None),
                    float(np.hypot(*d)), v)
        fwd, w = body if body is not None else (0.0, 0.0)
        frame = "body" if body is not None else "world"
        vw = self.base.body_command(frame, cmd_vx, cmd_vy, fwd, w, dt)
        if vw is None:
            self.bad_commands += 1
            vw = (0.0, 0.0) if self.base.max_accel <= 0.0 else self.base.limit(0.0, 0.0, dt)
        v, w = vw
        return (lambda frac: self.base.path(p0, v, w, frac, dt)), abs(v) * dt, (v, w)

    def _commit_base(self, TH, i: int, applied) -> np.ndarray:
        """World velocity after the step; a unicycle takes the heading at sub-step i."""
        if self.base is None:
            return applied
        v, w = applied
        th = float(TH[i])
        self.base.commit(th, v, w)
        return np.array([v * math.cos(th), v * math.sin(th)])

    # -- geometry -------------------------------------------------------------------
    def _swept(self, R: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Signed clearance (n, N) between the robot disc moving through R (n+1, 2) and
        each obstacle moving through P (n+1, N, 2), per sub-step, length unit: closest
        approach of the robot-relative segment to each circle, slab test against each
        box (one compiled pass, ``swept_kernel.swept``; the numpy form:
        tests/world/swept_reference.py)."""
        from . import swept_kernel

        return swept_kernel.swept(np.ascontiguousarray(R, float), np.ascontiguousarray(P, float),
                                  self.ci, self.c_rad, self.bi, self.b_cos, self.b_sin,
                                  self.b_half, self.radius)

    def _closing(self, a: np.ndarray, b: np.ndarray, pa: np.ndarray | None,
                 pb: np.ndarray | None, idx: int | None, sub_dt: float) -> dict[str, Any]:
        """Who closed the gap in the sub-step of a collision: the rate at which the
        robot's own motion (a -> b, obstacles held at pa) and the obstacle's (pa -> pb,
        robot held at a) shrank the clearance, length unit/s (positive: closing in).
        ``kind``: "active" when the robot closed in; else "at_rest" when it did not move
        in that sub-step (passive safety in Fraichard's sense: at rest when hit) or
        "overtaken" when it moved away more slowly than the obstacle came (a person
        catching it up from behind). The bounds never move."""
        if idx is None:
            w = self._wall_clearance(np.stack([a, b]))
            robot, obstacle = (float(w[0]) - float(w[1])) / sub_dt, 0.0
        else:
            def gap(r: np.ndarray, P: np.ndarray) -> float:
                return float(self._swept(np.stack([r, r]), np.stack([P, P]))[0, idx])

            c0 = gap(a, pa)
            robot = (c0 - gap(b, pa)) / sub_dt                         # -dc/dt, robot's part
            obstacle = (c0 - gap(a, pb)) / sub_dt                      # -dc/dt, obstacle's part
        still = float(np.hypot(*(b - a))) <= 1e-12 * self.radius
        kind = "active" if robot > 0.0 else ("at_rest" if still else "overtaken")
        return {"kind": kind,
                "robot_speed": robot, "obstacle_speed": obstacle}

    def _wall_clearance(self, pts: np.ndarray) -> np.ndarray:
        """Gap (P,) between the robot disc at pts (P, 2) and the nearest wall, length unit."""
        b = self.bounds
        return np.minimum.reduce([pts[:, 0] - b.xmin, b.xmax - pts[:, 0],
                                  pts[:, 1] - b.ymin, b.ymax - pts[:, 1]]) - self.radius

    def clearance(self) -> float:
        """Signed clearance now, robot disc to the nearest obstacle surface (inf if none)."""
        c = self._swept(self.p[None].repeat(2, 0), np.stack([self.obs_p, self.obs_p]))
        return float(c.min()) if c.size else math.inf

    # -- messages -------------------------------------------------------------------
    def shapes(self) -> tuple[tuple[np.ndarray, np.ndarray],
                              tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
        """The obstacles' geometry now as ``sensing.core.truth_shapes(self.truth())`` gives
        it (the same values in arrays of the same layout: circles (x, y), radius; boxes
        (x, y), half sizes, theta), without the truth's obstacle messages; None when truth()
        would validate them (a non-finite value): then read them from the truth."""
        if not (self._static_valid and np.isfinite(self.obs_p).all()
                and np.isfinite(self.obs_v).all()):
            return None
        ca = np.empty((len(self.ci), 3))
        ca[:, :2], ca[:, 2] = self.obs_p[self.ci], self.c_rad_truth
        ra = np.empty((len(self.bi), 5))
        ra[:, :2], ra[:, 2:4], ra[:, 4] = self.obs_p[self.bi], self.b_half_truth, self._b_theta
        return (ca[:, :2], ca[:, 2]), (ra[:, :2], ra[:, 2:4], ra[:, 4])

    def truth(self, obstacles: bool = True) -> WorldTruth:
        """goanav/world/truth now. The contract's status has no "blocked": it shows as
        "timeout" there (the outcome event says "blocked"). ``obstacles``: False leaves
        the obstacle list empty (for a reader of :meth:`shapes`, in process)."""
        P, V = (self.obs_p.tolist(), self.obs_v.tolist()) if obstacles else ([], [])  # floats
        if self._static_valid and np.isfinite(self.obs_p).all() and np.isfinite(self.obs_v).all():
            obs = []
            for tpl, p, v in zip(self._obs_fields, P, V):             # every field, in order
                d = dict(tpl)
                d["x"], d["y"], d["vx"], d["vy"] = p[0], p[1], v[0], v[1]
                obs.append(trusted(ObstacleTruth, d))
        else:
            obs = [ObstacleTruth(x=p[0], y=p[1], vx=v[0], vy=v[1], **st)
                   for st, p, v in zip(self._obs_static, P, V)]
        status = "timeout" if self.status == "blocked" else self.status
        robot = dict(x=float(self.p[0]), y=float(self.p[1]), vx=float(self.v[0]),
                     vy=float(self.v[1]), radius=self.radius, theta=self.heading)
        target = dict(x=float(self.tgt_p[0]), y=float(self.tgt_p[1]), vx=float(self.tgt_v[0]),
                      vy=float(self.tgt_v[1]), tolerance=self.tolerance)
        given = dict(stamp=self.t, seq=self.k, unit=self.unit, bounds=self._bounds_msg)
        if self._plain and _finite(self.t, *robot.values(), *target.values()):
            return trusted(WorldTruth, {**given, "robot": trusted(RobotTruth, robot),
                                        "target": trusted(TargetTruth, target),
                                        "obstacles": obs, "status": status})
        return WorldTruth(**given, robot=RobotTruth(**robot), target=TargetTruth(**target),
                          obstacles=obs, status=status)

    def odom(self) -> Odometry:
        b = self.base
        given = dict(stamp=self.t, seq=self.k, x=float(self.p[0]), y=float(self.p[1]),
                     vx=float(self.v[0]), vy=float(self.v[1]), radius=self.radius,
                     max_speed=self.max_speed, dt=self.dt, geofence=self._bounds_msg,
                     unit=self.unit)
        if b is None:                           # a holonomic heading turned by omega
            given.update(theta=float(self.theta), omega=float(self.omega),
                         max_omega=float(self.max_omega))
        if b is None and self._plain and _finite(self.t, given["x"], given["y"], given["vx"],
                                                 given["vy"], given["max_omega"]):
            return trusted(Odometry, given)
        extra = {} if b is None else dict(
            theta=b.theta, omega=b.omega, forward=b.v, drive="unicycle",
            max_omega=b.max_omega, max_accel=b.max_accel)
        return Odometry(**given, **extra)

    def target(self) -> Target:
        given = dict(stamp=self.t, seq=self.k, x=float(self.tgt_p[0]), y=float(self.tgt_p[1]),
                     vx=float(self.tgt_v[0]), vy=float(self.tgt_v[1]), tolerance=self.tolerance)
        if self._plain and _finite(*given.values()):
            return trusted(Target, given)
        return Target(**given)

    def clock(self, mode: str) -> Clock:
        if self._plain and mode in ("realtime", "lockstep") and _finite(self.t):
            return trusted(Clock, dict(stamp=self.t, seq=self.k, dt=self.dt, mode=mode))
        return Clock(stamp=self.t, seq=self.k, dt=self.dt, mode=mode)

    # -- metrics --------------------------------------------------------------------
    def metrics(self) -> dict[str, Any]:
        """The episode's figures (JSON-like; None where undefined). See docs/world.md."""
        pm = np.asarray(self.plan_ms, float)
        p50, p99 = (float(x) for x in np.percentile(pm, [50, 99])) if pm.size else (None, None)

        def fin(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "outcome": self.status,
            "scenario": self.scenario.name,
            "seed": self.seed,
            "time": self.t,
            "steps": self.k,
            "path_length": self.path_length,
            "arrival_time": self.arrival_time,
            "straight_distance": self.straight_distance,
            "path_ratio": (self.path_length / self.straight_distance
                           if self.straight_distance > 0 else None),
            "final_distance": float(np.hypot(*(self.p - self.tgt_p))),
            "min_clearance": fin(self.min_clearance),
            "min_wall_clearance": fin(self.min_wall_clearance),
            "safety_distance": self.safety_distance,
            "unsafe_time": self.unsafe_time,
            "smoothness": self.turning / self.path_length if self.path_length > 0 else 0.0,
            "turning": self.turning,
            "plan_ms_p50": p50,
            "plan_ms_p99": p99,
            "commands": self.commands,
            "bad_commands": self.bad_commands,
            "deadlines_missed": self.deadlines_missed,
            "collided_with": self.collided_with,
            "collision_kind": self.contact["kind"] if self.contact else None,
            "collision_robot_speed": self.contact["robot_speed"] if self.contact else None,
            "collision_obstacle_speed": (self.contact["obstacle_speed"] if self.contact
                                         else None),
            "obstacles": len(self.obstacles),
            "moving_obstacles": int(self.moving.sum()),
        }

    def outcome_event(self) -> Event:
        """The outcome (kind success / collision / timeout / blocked) with the metrics."""
        if not self.done:
            raise RuntimeError("the episode is still running")
        return Event(stamp=self.t, seq=self.k, kind=self.status, source="world",
                     detail=self.detail, data=self.metrics())

    def episode_start_event(self, clock_mode: str) -> Event:
        return Event(stamp=self.t, seq=self.k, kind="episode_start", source="world",
                     detail=f"{self.scenario.name} seed {self.seed} ({clock_mode})",
                     data={"scenario": self.scenario.name, "seed": self.seed,
                           "clock_mode": clock_mode, "dt": self.dt,
                           "time_limit": self.time_limit, "obstacles": len(self.obstacles),
                           "moving_obstacles": int(self.moving.sum()),
                           "straight_distance": self.straight_distance,
                           "start": [float(x) for x in self.start],
                           "target": [float(x) for x in self.tgt_p]})
