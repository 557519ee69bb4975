"""The numpy form of the command guard's clearance (``guard.Scene.clearance`` before it was
compiled): the reference that tests/planner/test_guard_kernel.py compares the kernel with."""
from __future__ import annotations

import numpy as np

from services.planner.obstacles import fence_sdf


def scene_clearance(scene, Q: np.ndarray, t: np.ndarray, radius: float) -> np.ndarray:
    """Least clearance (N,) of the robot disc at Q (N, S, 2) at times t (S,)."""
    c = np.full(Q.shape[:2], np.inf)
    if len(scene.points):
        d = Q[:, :, None, :] - scene.points[None, None]               # (N, S, P, 2)
        c = np.minimum(c, np.sqrt((d * d).sum(-1)).min(-1))
    if len(scene.movers):
        c = np.minimum(c, scene.movers.sdf(Q, t, np.zeros((len(t), len(scene.movers)))))
    if scene.fence is not None:
        c = np.minimum(c, fence_sdf(Q, scene.fence))
    return (c - radius).min(axis=1)


def movers_from_message(msg, t0: float, use_unconfirmed: bool = True, velocity_hits: int = 0):
    """``Movers.from_message`` as it was (one list per field), the reference of its one pass."""
    from services.planner.obstacles import Movers, lam_max

    if msg is None:
        return Movers.empty()
    obs = [o for o in msg.obstacles if use_unconfirmed or o.confirmed]
    if not obs:
        return Movers.empty()
    lag = t0 - msg.stamp
    v = np.array([(o.vx, o.vy) for o in obs], float)
    young = np.array([o.motion == "moving" and 0 < o.hits < velocity_hits for o in obs])
    var_v = lam_max(np.array([o.vel_cov for o in obs])) + np.where(young, (v * v).sum(axis=1), 0.0)
    v[young] = 0.0
    c = np.array([(o.x, o.y) for o in obs], float) + v * lag
    box = np.array([o.shape == "box" for o in obs])
    h = np.where(box[:, None], 0.5 * np.array([(o.length, o.width) for o in obs], float), 0.0)
    r = np.where(box, 0.0, np.array([o.radius for o in obs], float))
    return Movers(c=c, v=v, h=h, theta=np.array([o.theta for o in obs], float), r=r,
                  var_p=lam_max(np.array([o.pos_cov for o in obs])),
                  var_v=var_v, static=np.array([o.motion == "static" for o in obs]))
