"""A tiny kinematic simulation for planner tests and measurements (no world service).

The robot is a holonomic disc that integrates its own commands (x += v dt); obstacles
are circles and boxes moving at constant velocity (bouncing off the area's walls).
The planner sees them as a perfect tracker would (true positions and velocities): these
runs measure the planner alone.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shared import messages as m
from shared.geometry import box_sdf, circle_sdf
from shared.seeding import stream_rng

R_ROBOT = 1.5      # cm
V_MAX = 5.0        # cm/s
DT = 0.1           # s


@dataclass
class Obs:
    shape: str          # "circle" or "box"
    x: float
    y: float
    radius: float = 0.0
    length: float = 0.0
    width: float = 0.0
    theta: float = 0.0
    vx: float = 0.0
    vy: float = 0.0

    def tracked(self, i: int) -> m.TrackedObstacle:
        r = self.radius if self.shape == "circle" else 0.5 * float(np.hypot(self.length, self.width))
        return m.TrackedObstacle(id=i, x=self.x, y=self.y, vx=self.vx, vy=self.vy,
                                 shape=self.shape, radius=r, length=self.length,
                                 width=self.width, theta=self.theta,
                                 motion="moving" if (self.vx or self.vy) else "static")

    def sdf(self, p: np.ndarray) -> float:
        if self.shape == "circle":
            return float(circle_sdf(p, [[self.x, self.y]], [self.radius])[0, 0])
        return float(box_sdf(p, [[self.x, self.y]], [[self.length / 2, self.width / 2]],
                             [self.theta])[0, 0])


def odom(p, seq: int, t: float, bounds: m.Bounds | None = None, R: float = R_ROBOT,
         vmax: float = V_MAX, dt: float = DT) -> m.Odometry:
    return m.Odometry(stamp=t, seq=seq, x=float(p[0]), y=float(p[1]), radius=R,
                      max_speed=vmax, dt=dt, geofence=bounds)


def obstacle_list(obs: list[Obs], seq: int, t: float, p=None,
                  sense_range: float | None = None) -> m.ObstacleList:
    """What a perfect tracker reports: every obstacle, or (``sense_range``) those whose
    surface is within that range of the robot position p."""
    keep = [(i, o) for i, o in enumerate(obs)
            if sense_range is None or o.sdf(np.asarray(p, float)) <= sense_range]
    return m.ObstacleList(stamp=t, seq=seq, obstacles=[o.tracked(i) for i, o in keep])


@dataclass
class Episode:
    success: bool
    collision: bool
    steps: int
    path_length: float
    min_clearance: float
    statuses: dict[str, int] = field(default_factory=dict)
    path: list[tuple[float, float]] = field(default_factory=list)
    plan_ms: list[float] = field(default_factory=list)


def run(planner, obstacles: list[Obs], start, goal, *, steps: int = 800, tolerance: float = 1.0,
        bounds: m.Bounds | None = None, R: float = R_ROBOT, vmax: float = V_MAX, dt: float = DT,
        timer=None, stop_on_collision: bool = True, sense_range: float | None = None) -> Episode:
    """Run ``planner`` from start to goal; obstacles move (and bounce in ``bounds``);
    the planner sees those within ``sense_range`` (None: all)."""
    obs = [Obs(**vars(o)) for o in obstacles]
    p = np.array(start, float)
    goal = np.asarray(goal, float)
    tgt = m.Target(stamp=0.0, x=float(goal[0]), y=float(goal[1]), tolerance=tolerance)
    length, min_clr, collided = 0.0, np.inf, False
    statuses: dict[str, int] = {}
    path = [tuple(p)]
    times: list[float] = []
    k = 0
    for k in range(steps):
        t = k * dt
        od = odom(p, k, t, bounds, R, vmax, dt)
        ol = obstacle_list(obs, k, t, p, sense_range)
        if timer is not None:
            t0 = timer()
            res = planner.plan(t, od, tgt, ol)
            times.append((timer() - t0) * 1e3)
        else:
            res = planner.plan(t, od, tgt, ol)
        statuses[res.cmd.status] = statuses.get(res.cmd.status, 0) + 1
        if res.cmd.status == "arrived":
            return Episode(True, collided, k, length, float(min_clr), statuses, path, times)
        v = np.array([res.cmd.vx, res.cmd.vy])
        assert np.hypot(*v) <= vmax * (1 + 1e-9), "command above max speed"
        p = p + v * dt
        length += float(np.hypot(*v)) * dt
        for o in obs:                                   # obstacles move, bounce at walls
            o.x += o.vx * dt
            o.y += o.vy * dt
            if bounds is not None:
                if not bounds.xmin < o.x < bounds.xmax:
                    o.vx = -o.vx
                if not bounds.ymin < o.y < bounds.ymax:
                    o.vy = -o.vy
        clr = min((o.sdf(p) for o in obs), default=np.inf) - R
        min_clr = min(min_clr, clr)
        path.append(tuple(p))
        if clr < 0:
            collided = True
            if stop_on_collision:
                break
    return Episode(False, collided, k + 1, length, float(min_clr), statuses, path, times)


def random_field(seed: int, n_static: int = 30, n_moving: int = 0, size: float = 100.0,
                 start=(5.0, 5.0), goal=(95.0, 95.0), keep_clear: float = 8.0,
                 v_obs: float = 2.5) -> list[Obs]:
    """A paper-like field: circles and boxes (radius / half sides 2-6 cm), none within
    ``keep_clear`` of the start or the goal; moving ones at up to ``v_obs`` cm/s."""
    rng = stream_rng(seed, "tests.planner.field")
    out: list[Obs] = []
    tries = 0
    while len(out) < n_static + n_moving and tries < 10_000:
        tries += 1
        x, y = rng.uniform(0.0, size, 2)
        if min(np.hypot(x - start[0], y - start[1]), np.hypot(x - goal[0], y - goal[1])) < keep_clear + 6:
            continue
        moving = len(out) >= n_static
        v = rng.uniform(-v_obs, v_obs, 2) if moving else np.zeros(2)
        if rng.uniform() < 0.5:
            o = Obs("circle", x, y, radius=float(rng.uniform(2.0, 6.0)), vx=v[0], vy=v[1])
        else:
            o = Obs("box", x, y, length=float(rng.uniform(4.0, 12.0)), width=float(rng.uniform(4.0, 12.0)),
                    theta=float(rng.uniform(0, np.pi)), vx=v[0], vy=v[1])
        out.append(o)
    return out


def trap(kind: str) -> tuple[list[Obs], tuple[float, float], tuple[float, float]]:
    """Local-minimum layouts for the paper's objective: (obstacles, start, goal).

    ``wall``: a 40 cm wall across the straight line; ``u``: a U open towards the robot
    (30 cm wide, 15 cm deep); ``gap``: two overlapping discs across the way (the gap
    between them is closed: a blob wider than either).
    """
    if kind == "wall":
        return [Obs("box", 50.0, 50.0, length=40.0, width=2.0)], (50.0, 20.0), (50.0, 80.0)
    if kind == "u":
        return ([Obs("box", 50.0, 50.0, length=30.0, width=2.0),
                 Obs("box", 35.0, 42.5, length=2.0, width=15.0),
                 Obs("box", 65.0, 42.5, length=2.0, width=15.0)], (50.0, 20.0), (50.0, 80.0))
    if kind == "gap":
        return ([Obs("circle", 46.0, 50.0, radius=5.0), Obs("circle", 54.0, 50.0, radius=5.0)],
                (50.0, 20.0), (50.0, 80.0))
    raise ValueError(kind)
