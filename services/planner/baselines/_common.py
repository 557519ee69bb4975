"""Geometry helpers shared by the baseline planners (pure: no I/O, no clock). Their one
front (checks, results, events) is services.planner.baselines._plan_common
``BaselinePlanner``; options and their error are services.planner.base's.

- :func:`predict_target`: the target at the odometry time, and one step ahead.
- :func:`obstacle_sdf`: signed distance from points to EACH tracked obstacle (not only the
  nearest), at predicted positions x + v t (shared.geometry circle_sdf / box_sdf).
- :func:`cast_rays`: free distance along rays from the robot centre to the obstacles
  inflated by the robot radius and to the geofence (analytic, vectorised over rays x
  obstacles).
- :func:`guard_step`: the last-moment step check of the reactive baselines.

Units: the scenario's length unit (cm in the paper's scenarios), s, rad.
"""
from __future__ import annotations

import math

import numpy as np

from shared.geometry import bounds_sdf, box_sdf, circle_sdf
from shared.messages import Bounds, Odometry, Target

from ..core import ObstacleSet

__all__ = ["predict_target", "obstacle_sdf", "sdf_gradient", "cast_rays", "clearance",
           "guard_step"]


def predict_target(odom: Odometry, target: Target) -> tuple[np.ndarray, np.ndarray, float]:
    """(target at the odometry time, target one control period later, distance robot ->
    target now). x_T(t) = x_T + v_T (t - stamp)."""
    lag = odom.stamp - target.stamp
    now = np.array([target.x + target.vx * lag, target.y + target.vy * lag])
    nxt = now + odom.dt * np.array([target.vx, target.vy])
    dist = float(math.hypot(now[0] - odom.x, now[1] - odom.y))
    return now, nxt, dist


def obstacle_sdf(points: np.ndarray, obs: ObstacleSet, t: float | np.ndarray) -> np.ndarray:
    """Signed distance (P, M) from each point to each obstacle (circles first, then boxes),
    each obstacle taken at the worst (nearest) of its positions x + v t over the times t
    (scalar or (T,), s after the odometry time). M = 0: shape (P, 0)."""
    p = np.asarray(points, float).reshape(-1, 2)
    ts = np.atleast_1d(np.asarray(t, float))
    out = []
    if len(obs.cr):
        d = circle_sdf(p, obs.cc + ts[0] * obs.cv, obs.cr)           # (P, C)
        for tt in ts[1:]:                                             # loop over times (1-2)
            d = np.minimum(d, circle_sdf(p, obs.cc + tt * obs.cv, obs.cr))
        out.append(d)
    if len(obs.bt):
        d = box_sdf(p, obs.bc + ts[0] * obs.bv, obs.bh, obs.bt)
        for tt in ts[1:]:
            d = np.minimum(d, box_sdf(p, obs.bc + tt * obs.bv, obs.bh, obs.bt))
        out.append(d)
    return np.concatenate(out, axis=1) if out else np.zeros((len(p), 0))


def sdf_gradient(p: np.ndarray, obs: ObstacleSet, t: float | np.ndarray,
                 h: float) -> tuple[np.ndarray, np.ndarray]:
    """(distance (M,) from point p to each obstacle, unit outward gradient (M, 2)) by
    central differences of step h (length unit; e.g. a small fraction of a step): grad d = [(d(p+h ex) - d(p-h ex)),
    (d(p+h ey) - d(p-h ey))] / 2h, normalised."""
    p = np.asarray(p, float)
    pts = p[None] + np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]], float)
    d = obstacle_sdf(pts, obs, t)                                     # (5, M)
    g = np.stack([d[1] - d[2], d[3] - d[4]], axis=1) / (2.0 * h)      # (M, 2)
    n = np.hypot(g[:, 0], g[:, 1])
    g = np.divide(g, n[:, None], out=np.zeros_like(g), where=n[:, None] > 0)
    return d[0], g


def _ray_circles(p: np.ndarray, dirs: np.ndarray, cc: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(K, C) distance along unit rays dirs (K, 2) from p to circles (C) of radius r
    (inf: missed or behind; 0 when p is inside). |p + s u - c|^2 = r^2."""
    m = p[None] - cc                                                  # (C, 2)
    b = dirs @ m.T                                                    # (K, C): u . (p - c)
    c = np.einsum("ij,ij->i", m, m) - r * r                           # (C,)
    disc = b * b - c[None]
    sq = np.sqrt(np.maximum(disc, 0.0))
    s = -b - sq                                                       # nearer root
    s = np.where(c[None] <= 0.0, 0.0, s)                              # inside: 0
    return np.where((disc >= 0.0) & (s >= 0.0), s, np.inf)


def _ray_boxes(p: np.ndarray, dirs: np.ndarray, bc: np.ndarray, bh: np.ndarray,
               bt: np.ndarray) -> np.ndarray:
    """(K, B) distance along unit rays from p to rotated boxes (slab method in each box's
    frame; inf: missed or behind; 0 when p is inside)."""
    cos, sin = np.cos(bt), np.sin(bt)
    d = p[None] - bc                                                  # (B, 2)
    ox = cos * d[:, 0] + sin * d[:, 1]                                # origin in box frame (B,)
    oy = -sin * d[:, 0] + cos * d[:, 1]
    ux = dirs[:, :1] * cos[None] + dirs[:, 1:] * sin[None]            # (K, B)
    uy = -dirs[:, :1] * sin[None] + dirs[:, 1:] * cos[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1x, t2x = (-bh[:, 0] - ox) / ux, (bh[:, 0] - ox) / ux
        t1y, t2y = (-bh[:, 1] - oy) / uy, (bh[:, 1] - oy) / uy
    inx = np.abs(ox) <= bh[:, 0]
    iny = np.abs(oy) <= bh[:, 1]
    # parallel to a slab: inside it -> (-inf, inf), outside -> empty
    lox = np.where(ux == 0.0, np.where(inx, -np.inf, np.inf), np.minimum(t1x, t2x))
    hix = np.where(ux == 0.0, np.where(inx, np.inf, -np.inf), np.maximum(t1x, t2x))
    loy = np.where(uy == 0.0, np.where(iny, -np.inf, np.inf), np.minimum(t1y, t2y))
    hiy = np.where(uy == 0.0, np.where(iny, np.inf, -np.inf), np.maximum(t1y, t2y))
    t_in, t_out = np.maximum(lox, loy), np.minimum(hix, hiy)
    hit = (t_in <= t_out) & (t_out >= 0.0)
    return np.where(hit, np.maximum(t_in, 0.0), np.inf)


def cast_rays(p: np.ndarray, dirs: np.ndarray, obs: ObstacleSet, R: float,
              t: float | np.ndarray = 0.0, fence: Bounds | None = None,
              max_range: float = math.inf) -> np.ndarray:
    """Free distance (K,) the robot centre can travel along each unit ray dirs (K, 2) from
    p before its disc (radius R) touches an obstacle (circles inflated by R exactly; boxes
    by R on each side, square corners: slightly conservative) at its positions x + v t for
    each time t (the nearest kept), or the geofence shrunk by R; capped at max_range."""
    p = np.asarray(p, float)
    dirs = np.asarray(dirs, float).reshape(-1, 2)
    best = np.full(len(dirs), float(max_range))
    for tt in np.atleast_1d(np.asarray(t, float)):                    # loop over prediction times
        if len(obs.cr):
            best = np.minimum(best, _ray_circles(p, dirs, obs.cc + tt * obs.cv, obs.cr + R).min(axis=1))
        if len(obs.bt):
            best = np.minimum(best, _ray_boxes(p, dirs, obs.bc + tt * obs.bv, obs.bh + R,
                                               obs.bt).min(axis=1))
    if fence is not None:                                             # exit of the shrunk area
        lo = np.array([fence.xmin + R, fence.ymin + R])
        hi = np.array([fence.xmax - R, fence.ymax - R])
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(dirs > 0, (hi[None] - p[None]) / dirs,
                         np.where(dirs < 0, (lo[None] - p[None]) / dirs, np.inf))
        best = np.minimum(best, np.maximum(s.min(axis=1), 0.0))
    return best


def clearance(points: np.ndarray, obs: ObstacleSet, R: float, t: float | np.ndarray,
              fence: Bounds | None = None) -> np.ndarray:
    """Clearance (P,) of the robot disc (radius R) at each point: nearest obstacle surface
    (at x + v t, worst over the times t) or geofence wall, minus R."""
    d = obstacle_sdf(points, obs, t)
    out = d.min(axis=1) if d.shape[1] else np.full(len(d), np.inf)
    if fence is not None:
        out = np.minimum(out, bounds_sdf(points, fence.xmin, fence.xmax, fence.ymin, fence.ymax))
    return out - R


def _moving_clearance(Q: np.ndarray, taus: np.ndarray, obs: ObstacleSet, R: float) -> np.ndarray:
    """(C, J) clearance of the robot at Q[c, j] (C, J, 2) to the obstacles at their
    positions x + v taus[j]: one geometry call per shape kind for all times (the time
    blocks on the diagonal are kept)."""
    C, J = Q.shape[:2]
    out = np.full((C, J), np.inf)
    if not len(obs):
        return out
    pts = Q.reshape(-1, 2)
    jj = np.arange(J)
    if len(obs.cr):
        cc = (obs.cc[None] + taus[:, None, None] * obs.cv[None]).reshape(-1, 2)   # x + v t
        d = circle_sdf(pts, cc, np.tile(obs.cr, J)).reshape(C, J, J, -1)[:, jj, jj]
        out = np.minimum(out, d.min(axis=2))
    if len(obs.bt):
        bc = (obs.bc[None] + taus[:, None, None] * obs.bv[None]).reshape(-1, 2)
        d = box_sdf(pts, bc, np.tile(obs.bh, (J, 1)), np.tile(obs.bt, J)).reshape(C, J, J, -1)[:, jj, jj]
        out = np.minimum(out, d.min(axis=2))
    return out - R


def guard_step(p: np.ndarray, v: np.ndarray, obs: ObstacleSet, R: float, dt: float,
               margin: float, fence: Bounds | None = None, fan_deg: float = 15.0,
               horizon_s: float = 0.0, max_speed: float | None = None) -> tuple[np.ndarray, bool]:
    """The reactive baselines' last-moment step check of a proposed velocity v (2,).

    Candidates, in order: v, then v turned by +-fan_deg, +-2 fan_deg, ... up to 180 deg,
    each at |v|, |v| / 2 and ``max_speed`` (None: |v|), and last standing still. A candidate is clear when the
    robot stays ``margin`` clear (or, already inside the margin, gets no closer) at the
    mid-step point and the next position (obstacles predicted at dt/2 and dt, geofence),
    and, keeping that velocity, is not closer than that to a MOVING obstacle (x + v t)
    at any multiple of dt up to ``horizon_s``. The first clear candidate is taken. When
    none is clear: among those without a collision within the step, the one that keeps
    clear of moving obstacles longest (then: the clearest) -- a flight; none: the one with
    the shallowest overlap within the step (often still a hit: a last resort).
    Returns (velocity, changed); standing still gives (0, True)."""
    speed = float(np.hypot(*v))
    if speed <= 0.0:
        return v, False
    H = max(horizon_s, 0.0)
    reach = (max(speed, max_speed or 0.0) * max(dt, H) + R + margin
             + obs.max_speed() * max(dt, H)) * (1.0 + 1e-6)
    obs = obs.near(p, reach)                                          # the reachable ones
    k = int(round(180.0 / fan_deg))
    offs = np.radians(fan_deg) * np.concatenate([[0.0], np.ravel(np.c_[np.arange(1, k + 1),
                                                                      -np.arange(1, k + 1)])])
    a = math.atan2(v[1], v[0]) + offs
    U = np.stack([np.cos(a), np.sin(a)], axis=1)                       # (A, 2) in turn order
    A = len(U)
    vmax = speed if max_speed is None else max(float(max_speed), speed)
    V = np.empty((3 * A + 1, 2))                                      # per turn: |v|, |v|/2, max
    V[0:3 * A:3], V[1:3 * A:3], V[2:3 * A:3], V[-1] = U * speed, U * 0.5 * speed, U * vmax, 0.0
    here = float(clearance(p[None], obs, R, 0.0, fence)[0])
    need = min(margin, here) if np.isfinite(here) else margin
    fixed, moving = obs.split_static()
    n_h = max(int(math.floor(H / dt + 1e-9)), 1)
    taus = np.concatenate([[0.5 * dt], dt * np.arange(1, n_h + 1)])   # mid-step, dt, 2 dt, ...
    Q = p[None, None] + V[:, None, :] * taus[None, :, None]           # (C, J, 2) kept velocity
    c_fix = clearance(Q[:, :2].reshape(-1, 2), fixed, R, 0.0, fence).reshape(len(V), 2)
    c_mov = _moving_clearance(Q, taus, moving, R)                     # (C, J)
    c_step = np.minimum(c_fix, c_mov[:, :2]).min(axis=1)              # within the step
    c_end = np.minimum(c_fix[:, 1], c_mov[:, 1])
    ch = c_mov[:, 2:] if n_h > 1 else np.full((len(V), 1), np.inf)    # beyond the step
    ok = (c_step >= need) & (c_end >= 0.0) & (ch.min(axis=1) >= need)
    if ok.any():
        i = int(np.argmax(ok))
        return V[i], i != 0
    safe_step = c_step >= 0.0
    if not safe_step.any():                                           # hit whatever: the least deep
        i = int(np.argmax(c_step))
        return V[i], True
    hit = ch < 0.0
    survive = np.where(hit.any(axis=1), hit.argmax(axis=1), ch.shape[1])   # steps kept clear
    score = survive * 1e6 + np.minimum(c_step, ch.min(axis=1))
    score = np.where(safe_step, score, -np.inf)
    i = int(np.argmax(score))
    return V[i], True
