"""The numpy form of the world's swept clearance (``WorldCore._swept`` before it was
compiled): the reference that tests/world/test_swept_kernel.py compares the kernel with."""
from __future__ import annotations

import numpy as np


def box_sdf_local(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance (...) from points (..., 2) in a box's own frame to the box of half
    sizes ``half`` (..., 2), length unit."""
    q = np.abs(p) - half                                              # q = |p| - h
    outside = np.hypot(np.maximum(q[..., 0], 0.0), np.maximum(q[..., 1], 0.0))
    return outside + np.minimum(np.maximum(q[..., 0], q[..., 1]), 0.0)


def segment_origin_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Closest approach (...) to the origin of the segments a-b (..., 2)."""
    d = b - a
    dd = (d * d).sum(-1)
    s = np.clip(-(a * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)   # s* = -a.d / |d|^2
    q = a + s[..., None] * d
    return np.hypot(q[..., 0], q[..., 1])


def segment_box_signed(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Smallest signed distance (...) along the segments a-b (..., 2), given in each box's
    own frame, to axis-aligned boxes centred at the origin with half sizes ``half``.

    Exact when the segment misses the box (nearest of end points and box corners); when it
    crosses the box, min(0, sdf(a), sdf(b)): <= 0, a collision for any robot radius."""
    d = b - a
    flat = d == 0.0
    inv = 1.0 / np.where(flat, 1.0, d)
    t1 = (-half - a) * inv                                            # slab entry/exit times
    t2 = (half - a) * inv
    inside = np.abs(a) <= half
    t_lo = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_hi = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    t_min = np.maximum(np.maximum(t_lo[..., 0], t_lo[..., 1]), 0.0)
    t_max = np.minimum(np.minimum(t_hi[..., 0], t_hi[..., 1]), 1.0)
    hit = t_min <= t_max
    sa, sb = box_sdf_local(a, half), box_sdf_local(b, half)
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], float)
    corners = signs * half[..., None, :]                              # (..., 4, 2)
    corner_d = segment_origin_distance(a[..., None, :] - corners, b[..., None, :] - corners).min(-1)
    miss = np.minimum(np.minimum(sa, sb), corner_d)
    return np.where(hit, np.minimum(0.0, np.minimum(sa, sb)), miss)


def swept(core, R: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Signed clearance (n, N) between the robot disc moving through R (n+1, 2) and
    each obstacle of ``core`` (a WorldCore) moving through P (n+1, N, 2), per sub-step."""
    n = R.shape[0] - 1
    out = np.empty((n, P.shape[1]))
    rel = R[:, None, :] - P                                       # robot - obstacle centre
    if len(core.ci):
        rc = rel[:, core.ci]
        out[:, core.ci] = segment_origin_distance(rc[:-1], rc[1:]) - core.c_rad - core.radius
    if len(core.bi):
        rb = rel[:, core.bi]
        c, s = core.b_cos, core.b_sin
        local = np.stack([c * rb[..., 0] + s * rb[..., 1],       # R(-theta) (p - c)
                          -s * rb[..., 0] + c * rb[..., 1]], -1)
        out[:, core.bi] = segment_box_signed(local[:-1], local[1:], core.b_half) - core.radius
    return out
