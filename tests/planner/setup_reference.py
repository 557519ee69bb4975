"""The numpy forms of a planning cycle's set-up before it was compiled
(services/planner/setup_kernels.py, obstacle_table.py): the references that
tests/planner/test_setup_kernels.py compares the kernels with, bit for bit."""
from __future__ import annotations

import numpy as np

from services.planner.obstacle_set import ObstacleSet, _lam_max
from services.planner.prepared import PreparedSet
from shared.geometry import box_sdf, circle_sdf, segment_point_distance

MOVING_FRAC = 0.1


def from_message(msg, t0: float, *, sigma: float = 0.0, cap: float = 0.0,
                 use_unconfirmed: bool = True, manoeuvre: float = 0.0, fence=None) -> ObstacleSet:
    """``ObstacleSet.from_message`` as it was: one list read per call, numpy after."""
    if msg is None:
        return ObstacleSet.empty()
    lag = t0 - msg.stamp
    kind = {"circle": 1.0, "box": 2.0}
    A = np.array([(kind.get(o.shape, 0.0), o.x, o.y, o.vx, o.vy, o.radius, o.length, o.width,
                   o.theta, *o.pos_cov, *o.vel_cov)
                  for o in msg.obstacles if use_unconfirmed or o.confirmed], float).reshape(-1, 17)
    var = np.stack([_lam_max(A[:, 9:13]), _lam_max(A[:, 13:17])], axis=1)
    c, b = A[:, 0] == 1.0, A[:, 0] == 2.0
    cv, bv = A[c, 3:5], A[b, 3:5]
    return ObstacleSet(cc=A[c, 1:3] + cv * lag, cr=A[c, 5], cv=cv, cvar=var[c],
                       bc=A[b, 1:3] + bv * lag, bh=0.5 * A[b, 6:8], bt=A[b, 8], bv=bv,
                       bvar=var[b], sigma=sigma, cap=cap, manoeuvre=manoeuvre,
                       fence=None if fence is None else
                       np.array([fence.xmin, fence.ymin, fence.xmax, fence.ymax], float))


def surface(obs: ObstacleSet, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ObstacleSet.near``'s distances from p as they were (circle_sdf, box_sdf)."""
    dc = circle_sdf(p, obs.cc, obs.cr)[0] if len(obs.cr) else np.zeros(0)
    db = box_sdf(p, obs.bc, obs.bh, obs.bt)[0] if len(obs.bt) else np.zeros(0)
    return dc, db


def closing(obs: ObstacleSet, p: np.ndarray, reach: float, v_robot: np.ndarray,
            speed: float) -> bool:
    """``GOAPlanner._guarded`` / ``_pressed`` as they were."""
    if not len(obs):
        return False
    dc, db = surface(obs, p)
    o = obs.subset(dc <= reach, db <= reach)
    if not len(o):
        return False
    x = np.concatenate([o.cc, o.bc])
    v = np.concatenate([o.cv, o.bv])
    moving = np.hypot(*v.T) > speed
    closing_in = np.einsum("ij,ij->i", x - p[None], v - v_robot[None]) < 0.0
    return bool(np.any(moving & closing_in))


def prepare(obs: ObstacleSet, t: np.ndarray, extra: np.ndarray | None = None) -> PreparedSet:
    """``ObstacleSet.prepare`` as it was (the numpy state, then PreparedSet's own arrays)."""
    t = np.atleast_1d(np.asarray(t, float))
    cc, cr, bc, bi = obs._state_reference(t, extra)
    T = len(t)
    bh = np.repeat(obs.bh[None], T, axis=0).reshape(-1, 2)
    bt = np.repeat(obs.bt[None], T, axis=0).reshape(-1)
    return PreparedSet(T, cc.reshape(-1, 2), cr.reshape(-1), bc.reshape(-1, 2), bh, bt,
                       bi.reshape(-1))


def prepare_cycle(obs: ObstacleSet, t: np.ndarray) -> tuple[PreparedSet, bool]:
    """``ObstacleSet.prepare_cycle`` as it was."""
    still = lambda v, var: ~np.any(v != 0.0, axis=1) & ((var[:, 1] == 0.0) if obs.sigma > 0 else True)
    fc, fb = still(obs.cv, obs.cvar), still(obs.bv, obs.bvar)
    if fc.all() and fb.all():
        return prepare(obs, np.zeros(1)), False
    t = np.atleast_1d(np.asarray(t, float))
    T = len(t)
    cc, cr, bc, bi = obs._state_reference(np.concatenate([[0.0], t]))

    def cols(a: np.ndarray, keep: np.ndarray) -> np.ndarray:
        return np.concatenate([np.repeat(a[:1, keep], T, axis=0), a[1:, ~keep]], axis=1)

    bh = np.concatenate([obs.bh[fb], obs.bh[~fb]])
    bt = np.concatenate([obs.bt[fb], obs.bt[~fb]])
    out = PreparedSet(T, cols(cc, fc).reshape(-1, 2), cols(cr, fc).reshape(-1),
                      cols(bc, fb).reshape(-1, 2), np.repeat(bh[None], T, axis=0).reshape(-1, 2),
                      np.repeat(bt[None], T, axis=0).reshape(-1), cols(bi, fb).reshape(-1))
    out.still = (int(fc.sum()), int(fb.sum()))
    return out, True


def along(obs: ObstacleSet, a: np.ndarray, b: np.ndarray, reach: float) -> ObstacleSet:
    """``ObstacleSet.along`` (unchanged: the subset the straight check prepared)."""
    extra = obs.cap if obs.inflates else 0.0
    keep_c = (segment_point_distance(a, b, obs.cc) - obs.cr - extra <= reach
              if len(obs.cr) else np.zeros(0, bool))
    keep_b = (segment_point_distance(a, b, obs.bc) - np.hypot(*obs.bh.T) - extra <= reach
              if len(obs.bt) else np.zeros(0, bool))
    return obs.subset(keep_c, keep_b)
