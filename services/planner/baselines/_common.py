"""Helpers shared by the baseline planners (pure: no I/O, no clock).

- :func:`planner_options`: a planner's own parameters, validated from
  ``settings.options[name]`` with its pydantic model (unknown keys refused).
- :func:`predict_target`: the target at the odometry time, and one step ahead.
- :func:`obstacle_sdf`: signed distance from points to EACH tracked obstacle (not only the
  nearest), at predicted positions x + v t (shared.geometry circle_sdf / box_sdf).
- :func:`cast_rays`: free distance along rays from the robot centre to the obstacles
  inflated by the robot radius and to the geofence (analytic, vectorised over rays x
  obstacles).
- :func:`guard_step`: the last-moment step check of the reactive baselines.
- :class:`ReactiveBase`: what every reactive baseline does around its own rule (idle,
  arrived, stale, results and rate-limited events), with the same vocabulary as GOA.

Units: the scenario's length unit (cm in the paper's scenarios), s, rad.
"""
from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from shared.geometry import bounds_sdf, box_sdf, circle_sdf
from shared.messages import (Bounds, Event, ObstacleList, Odometry, PlanDebug, Target,
                             VelocityCommand)

from ..base import EventGate, Planner, PlanResult
from ..core import ObstacleSet, params_from

__all__ = ["planner_options", "predict_target", "obstacle_sdf", "sdf_gradient", "cast_rays",
           "guard_step", "ReactiveBase", "OptionsError"]

M = TypeVar("M", bound=BaseModel)


class OptionsError(ValueError):
    """Bad ``options.<name>`` entry: the message names the planner and the field."""


def planner_options(settings: Any, name: str, model: type[M]) -> M:
    """``model`` validated from ``settings.options.get(name, {})`` (dict of dicts; missing:
    defaults). Raises :class:`OptionsError` naming ``options.<name>.<field>``."""
    opts = getattr(settings, "options", None) or {}
    if isinstance(settings, dict):
        opts = settings.get("options", {}) or {}
    raw = opts.get(name, {}) if isinstance(opts, dict) else {}
    if raw is None:
        raw = {}
    if isinstance(raw, BaseModel):
        raw = raw.model_dump()
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        where = "; ".join(f"options.{name}." + ".".join(str(x) for x in e["loc"]) + f": {e['msg']}"
                          for e in exc.errors())
        raise OptionsError(f"planner {name!r}: {where}") from None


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
                 h: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """(distance (M,) from point p to each obstacle, unit outward gradient (M, 2)) by
    central differences of step h (length unit): grad d = [(d(p+h ex) - d(p-h ex)),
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
    reach = max(speed, max_speed or 0.0) * max(dt, H) + R + margin + obs.max_speed() * max(dt, H) + 1e-6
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


class ReactiveBase(Planner):
    """Common frame of the reactive baselines (APF, neuro-fuzzy): the caller implements
    :meth:`steer`. Vocabulary as GOA: ``idle`` (no target), ``arrived`` (within the
    tolerance), ``stale`` (no obstacle list or one older than ``stale_after_s``: zero
    command, event ``stale_inputs``), ``straight`` (nothing shaped the command: straight at
    the target), ``optimised`` (the method's command), ``blocked`` (no clear step: zero,
    event ``blocked``)."""

    name = ""

    def __init__(self, settings: Any = None):
        self.params = params_from(settings)
        self.reset()

    def reset(self) -> None:
        self._events = EventGate(self.params.event_period_s)
        self._cycle_no = 0

    # subclasses: return (velocity (2,), status "straight"/"optimised", debug mode)
    def steer(self, now: float, odom: Odometry, p: np.ndarray, goal: np.ndarray,
              tgt_now: np.ndarray, dist: float, obs: ObstacleSet) -> tuple[np.ndarray, str, str]:
        raise NotImplementedError

    def on_stop(self) -> None:
        """Called when the robot is stopped (arrived, stale, idle, blocked)."""

    def plan(self, now: float, odom: Odometry, target: Target | None,
             obstacles: ObstacleList | None) -> PlanResult:
        prm = self.params
        self._cycle_no += 1
        if target is None:
            self.on_stop()
            return self._result(now, odom, "idle", np.zeros(2))
        p = np.array([odom.x, odom.y], float)
        tgt_now, goal, dist = predict_target(odom, target)
        if dist <= target.tolerance:
            self.on_stop()
            return self._result(now, odom, "arrived", np.zeros(2), chosen=p)
        if obstacles is None or odom.stamp - obstacles.stamp > prm.stale_after_s:
            age = math.inf if obstacles is None else odom.stamp - obstacles.stamp
            ev = self._event(now, odom, "stale_inputs",
                             "no obstacle list yet" if obstacles is None else
                             f"obstacle list {age:.3f} s older than odometry",
                             {"age_s": age if math.isfinite(age) else -1.0,
                              "stale_after_s": prm.stale_after_s}, status="stale")
            self.on_stop()
            return self._result(now, odom, "stale", np.zeros(2), events=ev)
        obs = ObstacleSet.from_message(obstacles, odom.stamp, use_unconfirmed=prm.use_unconfirmed)
        v, status, mode = self.steer(now, odom, p, goal, tgt_now, dist, obs)
        v = np.asarray(v, float)
        cap = min(odom.max_speed, dist / odom.dt)                     # never above max, no overshoot
        sp = float(np.hypot(*v))
        if sp > cap:
            v = v * (cap / sp)
        if not np.all(np.isfinite(v)):
            v = np.zeros(2)
        if float(np.hypot(*v)) <= 0.0 and status != "blocked":
            status = "blocked"
        if status == "blocked":
            ev = self._event(now, odom, "blocked", f"{self.name}: no clear step",
                             {"x": odom.x, "y": odom.y}, status="blocked")
            self.on_stop()
            return self._result(now, odom, "blocked", np.zeros(2), mode=mode, events=ev, chosen=p)
        return self._result(now, odom, status, v, mode=mode, chosen=p + v * odom.dt)

    def _event(self, now: float, odom: Odometry, kind: str, detail: str,
               data: dict | None = None, status: str = "") -> list[Event]:
        return self._events.event(now, odom.seq, kind, detail, data, status)

    def _result(self, now: float, odom: Odometry, status: str, v: np.ndarray,
                mode: str | None = None, events: list[Event] | None = None,
                chosen: np.ndarray | None = None, best: float | None = None) -> PlanResult:
        self._events.status = status
        cmd = VelocityCommand(stamp=max(now, 0.0), seq=odom.seq, vx=float(v[0]), vy=float(v[1]),
                              planner=self.name, status=status)
        dbg = PlanDebug(stamp=max(now, 0.0), seq=odom.seq, planner=self.name, mode=mode or status,
                        chosen=[] if chosen is None else [float(x) for x in chosen],
                        best_fitness=None if best is None else float(best))
        return PlanResult(cmd=cmd, debug=dbg, events=events or [])
