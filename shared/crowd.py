"""Walking people for the scenarios (``people:`` in a scenario file): seeded placement,
a walk simulated with ORCA (rvo2) among the people and the static obstacles, and an
optional two-leg gait. Pure functions of a spec, the scene and a numpy Generator.

Lengths in the scenario's unit, times in s, velocities in length unit/s.

The walker: a body disc of radius r with a preferred speed v_pref towards its current
goal, turned by a heading wander phi (an Ornstein-Uhlenbeck process of stationary std
``heading_noise_deg`` and correlation time ``wander_time``):
    phi(k+1) = phi(k) a + sigma sqrt(1 - a^2) N(0, 1),  a = exp(-dt / tau)
    v_pref = min(v, |g - p| / dt) R(phi) (g - p) / |g - p|
ORCA (rvo2) turns the preferred velocities into collision-free ones among the people, the
static obstacles and the walls. The robot is invisible to the people (as in the usual
crowd-navigation protocol), so the walk is simulated once when the scenario is resolved and
replayed as trajectories: closed-form in time, identical for every planner.

Legs (``legs:``): the stance leg stays on the ground while the swing leg travels twice
the body's distance. With s the body's path length and L the step length, during step
m = floor(s / L) the stance leg is at path length (m + 1/2) L and the swing leg at
(m - 1/2) L + 2 (s - m L); the legs swap roles each step, and sit ``spacing`` / 2 to
either side of the heading (and never closer than ``spacing``, also where a turn folds the
path).
"""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

ORCA_MARGIN = 0.05          # ORCA radius = body radius x (1 + this): true gaps stay >= 0
MAX_NEIGHBOURS = 10
GOAL_REACHED = 0.5          # body radii: a goal within this is reached (cycle mode)


class CrowdError(ValueError):
    """People that cannot be placed in this scenario."""


def _draw_count(rng: np.random.Generator, count: Any) -> int:
    if isinstance(count, tuple):
        return int(rng.integers(count[0], count[1] + 1))
    return int(count)


def _uniform_in(rng: np.random.Generator, region: Any) -> np.ndarray:
    return np.array([rng.uniform(region.xmin, region.xmax), rng.uniform(region.ymin, region.ymax)])


def place(spec: Any, rng: np.random.Generator, robot_points: np.ndarray, robot_radius: float,
          free: Callable[[np.ndarray, float], bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts (N, 2), first goals (N, 2), goal region index (N,)) of a group, by rejection
    sampling: every start (circle layout: and goal) keeps ``separation`` from the other
    people's starts and goals and ``clearance`` from the robot disc at ``robot_points``
    (P, 2); ``free(p, r)`` says whether a disc of radius r at p is clear of the static
    obstacles, the walls and the people of the groups placed before."""
    n = _draw_count(rng, spec.count)
    r = spec.radius
    sep = r if spec.separation is None else spec.separation
    clear = 2.0 * robot_radius if spec.clearance is None else spec.clearance
    lay = spec.layout
    starts, goals, regions = [], [], []
    tries = 0
    while len(starts) < n:
        if tries >= spec.max_tries:
            raise CrowdError(f"placed only {len(starts)} of {n} people in {spec.max_tries} tries "
                             f"(separation {sep:g}, clearance {clear:g}): lower count or "
                             "separation, or give them more room")
        tries += 1
        if lay.kind == "circle":
            a = rng.uniform(0.0, 2.0 * math.pi)
            e = np.array([math.cos(a), math.sin(a)]) * lay.radius
            c = np.asarray(lay.centre, float)
            p = c + e + rng.uniform(-lay.jitter, lay.jitter, 2)
            g = c - e + rng.uniform(-lay.jitter, lay.jitter, 2)
            k = 0
        else:
            p = _uniform_in(rng, lay.start)
            k = int(rng.integers(len(lay.goals)))
            g = _uniform_in(rng, lay.goals[k])
        circle = lay.kind == "circle"          # regions: goals may be shared (ORCA)
        if not (_keeps(p, starts + goals if circle else starts, 2 * r + sep)
                and (not circle or _keeps(g, starts + goals, 2 * r + sep))):
            continue
        if not (_keeps(p, list(robot_points), r + robot_radius + clear)
                and (not circle or _keeps(g, list(robot_points), r + robot_radius + clear))):
            continue
        if not (free(p, r) and free(g, r)):
            continue
        starts.append(p)
        goals.append(g)
        regions.append(k)
    return (np.asarray(starts, float).reshape(-1, 2), np.asarray(goals, float).reshape(-1, 2),
            np.asarray(regions, int))


def _keeps(p: np.ndarray, others: list, gap: float) -> bool:
    if not others:
        return True
    o = np.asarray(others, float)
    return bool(np.all(np.hypot(o[:, 0] - p[0], o[:, 1] - p[1]) >= gap))


def _polygon(shape: str, c, radius: float, width: float, height: float,
             theta: float) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of an obstacle (a circle: the circumscribed octagon)."""
    if shape == "circle":
        k = 1.0 / math.cos(math.pi / 8)
        a = np.arange(8) * math.pi / 4
        return [(c[0] + radius * k * math.cos(t), c[1] + radius * k * math.sin(t)) for t in a]
    cs, sn = math.cos(theta), math.sin(theta)
    hx, hy = width / 2, height / 2
    return [(c[0] + cs * x - sn * y, c[1] + sn * x + cs * y)
            for x, y in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]


def _walls(b: Any, t: float) -> list[list[tuple[float, float]]]:
    """Four slabs of thickness t just outside the bounds (counter-clockwise)."""
    x0, x1, y0, y1 = b.xmin, b.xmax, b.ymin, b.ymax
    boxes = ((x0 - t, x1 + t, y0 - t, y0), (x0 - t, x1 + t, y1, y1 + t),
             (x0 - t, x0, y0, y1), (x1, x1 + t, y0, y1))
    return [[(a, c), (bb, c), (bb, d), (a, d)] for a, bb, c, d in boxes]


def simulate(specs: list, rng: np.random.Generator, starts: np.ndarray, goals: np.ndarray,
             regions: np.ndarray, speeds: np.ndarray, statics: list, bounds: Any,
             dt: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) and body positions (T, N, 2) of N people walking together from
    ``starts`` to ``goals`` at preferred ``speeds`` (N,), every ``dt`` s until ``t_end``;
    ``specs`` (N,): each person's group spec. ``statics``: static obstacles as (shape,
    centre, radius, width, height, theta). People of an ``avoid: none`` group walk straight
    (the others still avoid them)."""
    import rvo2

    n = len(starts)
    steps = int(math.ceil(t_end / dt - 1e-9))
    times = np.arange(steps + 1) * dt
    P = np.empty((steps + 1, n, 2))
    P[0] = starts
    if n == 0:
        return times, P
    r = np.array([sp.radius for sp in specs], float)
    straight = np.array([sp.avoid == "none" for sp in specs], bool)
    cycle = np.array([sp.at_goal == "cycle" for sp in specs], bool)
    sigma = np.radians([sp.heading_noise_deg for sp in specs])
    decay = np.exp(-dt / np.array([sp.wander_time for sp in specs], float))
    horizon = max(sp.time_horizon for sp in specs)
    vmax = float(speeds.max())
    sim = rvo2.PyRVOSimulator(dt, 2 * r.max() + 2 * vmax * horizon, MAX_NEIGHBOURS,
                              horizon, max(dt, horizon / 2), float(r.max()), vmax)
    for poly in _walls(bounds, 4 * r.max()) + [_polygon(*s) for s in statics]:
        sim.addObstacle(poly)
    sim.processObstacles()
    ids = [sim.addAgent(tuple(map(float, p))) for p in starts]
    for i, a in enumerate(ids):
        sim.setAgentRadius(a, float(r[i] * (1 + ORCA_MARGIN)))
        sim.setAgentMaxSpeed(a, float(speeds[i]))
        sim.setAgentTimeHorizon(a, float(specs[i].time_horizon))
    goal, first, region = goals.copy(), starts.copy(), regions.copy()
    phi = rng.normal(0.0, 1.0, n) * sigma
    for k in range(steps):
        p = P[k]
        dist = np.hypot(*(goal - p).T)
        for i in np.flatnonzero(cycle & (dist < GOAL_REACHED * r)):
            goal[i], first[i], region[i] = _next_goal(specs[i].layout, rng, goal[i], first[i],
                                                      region[i])
        d = goal - p
        dist = np.hypot(d[:, 0], d[:, 1])
        phi = phi * decay + sigma * np.sqrt(1 - decay * decay) * rng.normal(0.0, 1.0, n)
        v = np.minimum(speeds, dist / dt)
        unit = d / np.maximum(dist, 1e-12)[:, None]
        cs, sn = np.cos(phi), np.sin(phi)
        pref = v[:, None] * np.c_[cs * unit[:, 0] - sn * unit[:, 1], sn * unit[:, 0] + cs * unit[:, 1]]
        for i, a in enumerate(ids):
            sim.setAgentPrefVelocity(a, (float(pref[i, 0]), float(pref[i, 1])))
        sim.doStep()
        P[k + 1] = [sim.getAgentPosition(a) for a in ids]
        for i in np.flatnonzero(straight):
            P[k + 1, i] = p[i] + pref[i] * dt
            sim.setAgentPosition(ids[i], (float(P[k + 1, i, 0]), float(P[k + 1, i, 1])))
            sim.setAgentVelocity(ids[i], (float(pref[i, 0]), float(pref[i, 1])))
    return times, P


def _next_goal(layout: Any, rng: np.random.Generator, goal: np.ndarray, first: np.ndarray,
               region: int) -> tuple[np.ndarray, np.ndarray, int]:
    """cycle mode: (new goal, the goal after it, region index). Circle: back and forth
    between the start and the opposite point; regions: a point in the next region."""
    if layout.kind == "circle":
        return first, goal, region
    k = (region + 1) % len(layout.goals)
    return _uniform_in(rng, layout.goals[k]), first, k


def headings(P: np.ndarray, towards: np.ndarray) -> np.ndarray:
    """Walking direction (T, N, 2) of bodies (T, N, 2): the direction of travel, held while
    standing, ``towards`` (N, 2) before the first step."""
    d = np.diff(P, axis=0, prepend=P[:1])
    d[1:-1] = P[2:] - P[:-2]
    out = np.empty_like(P)
    last = towards / np.maximum(np.hypot(*towards.T), 1e-12)[:, None]
    for k in range(len(P)):
        n = np.hypot(d[k, :, 0], d[k, :, 1])
        moving = n > 1e-9
        last = np.where(moving[:, None], d[k] / np.maximum(n, 1e-12)[:, None], last)
        out[k] = last
    return out


def legs(P: np.ndarray, H: np.ndarray, step: float, spacing: float) -> np.ndarray:
    """Leg positions (T, N, 2 legs, 2) of bodies walking through P (T, N, 2) with headings
    H (T, N, 2) (the gait of the module docstring)."""
    T, n, _ = P.shape
    seg = np.hypot(*np.diff(P, axis=0).transpose(2, 0, 1))              # (T-1, N)
    s = np.vstack([np.zeros((1, n)), np.cumsum(seg, axis=0)])           # path length (T, N)
    m = np.floor(s / step)
    swing = (m - 0.5) * step + 2.0 * (s - m * step)
    stance = (m + 0.5) * step
    even = (m % 2) == 0                                                 # leg 0 swings
    u = np.stack([np.where(even, swing, stance), np.where(even, stance, swing)], -1)   # (T, N, 2)
    out = np.empty((T, n, 2, 2))
    for j in range(n):
        ext_s = np.concatenate([[-2 * step], s[:, j], [s[-1, j] + 2 * step]])
        x = np.concatenate([[P[0, j, 0] - 2 * step * H[0, j, 0]], P[:, j, 0],
                            [P[-1, j, 0] + 2 * step * H[-1, j, 0]]])
        y = np.concatenate([[P[0, j, 1] - 2 * step * H[0, j, 1]], P[:, j, 1],
                            [P[-1, j, 1] + 2 * step * H[-1, j, 1]]])
        keep = np.concatenate([[True], np.diff(ext_s) > 1e-12])          # strictly increasing s
        for leg in range(2):
            out[:, j, leg, 0] = np.interp(u[:, j, leg], ext_s[keep], x[keep])
            out[:, j, leg, 1] = np.interp(u[:, j, leg], ext_s[keep], y[keep])
    normal = np.stack([-H[..., 1], H[..., 0]], -1)                      # left of the heading
    out[:, :, 0] += normal * spacing / 2
    out[:, :, 1] -= normal * spacing / 2
    # turning on the spot folds the path: keep the legs at least `spacing` apart there
    d = out[:, :, 0] - out[:, :, 1]
    n = np.hypot(d[..., 0], d[..., 1])
    axis = np.where((n > 1e-9)[..., None], d / np.maximum(n, 1e-12)[..., None], normal)
    push = np.maximum(spacing - n, 0.0)[..., None] / 2 * axis
    out[:, :, 0] += push
    out[:, :, 1] -= push
    return out
