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
