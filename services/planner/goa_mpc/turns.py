"""Walkers that turn before a wall: a mover cannot walk on through the geofence, and where
it turns is not known. The horizon's prediction (obstacles.Movers.centres) reflects it off
the fence itself, the latest it can turn; a person who turns a metre before the wall (at
its goal, at a corridor's end) comes back sooner, walking at the robot while it is still
predicted walking away. So a mover whose straight path meets the fence within the
horizon gets a second prediction beside the first: its mirror image about that wall's
normal, turned now (the earliest it can turn), at the same speed:

    t_m = min over the axes a with v_a != 0 of (wall_a - c_a) / v_a    (the wall its path meets first)
    v'_m = v_m with the component along that axis negated,   if t_m <= T

wall_a: the fence on the side v_a points to, less the mover's half extent. The two
predictions bracket where it turns; the robot keeps the margin to both. Pure.
"""
from __future__ import annotations

import numpy as np

from shared.messages import Bounds

from ..obstacles import Movers


def wall_time(mv: Movers, fence: Bounds | None) -> tuple[np.ndarray, np.ndarray]:
    """(t (M,), axis (M,)): the time s at which each mover's straight path (c + v t) meets
    the geofence (less its half extent), +inf for a standing one or without a fence, and
    the axis (0: x, 1: y) of that wall."""
    M = len(mv)
    if fence is None or not M:
        return np.full(M, np.inf), np.zeros(M, int)
    half = np.abs(mv.h) + mv.r[:, None]                               # as Movers.centres
    lo = np.array([fence.xmin, fence.ymin])[None] + half
    hi = np.maximum(np.array([fence.xmax, fence.ymax])[None] - half, lo)
    v = mv.v
    gap = np.where(v > 0.0, hi - mv.c, np.where(v < 0.0, mv.c - lo, np.inf))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(v != 0.0, np.maximum(gap, 0.0) / np.abs(v), np.inf)
    axis = np.argmin(t, axis=1)
    return t[np.arange(M), axis], axis


def turned(mv: Movers, fence: Bounds | None, T: float) -> Movers:
    """The movers whose straight path meets the fence within T s, turned off that wall
    now: their velocity's component along its normal negated (the rest as they are)."""
    t, axis = wall_time(mv, fence)
    hit = (t <= T) & ~mv.static
    if not hit.any():
        return Movers.empty()
    g = mv.select(hit)
    v = g.v.copy()
    v[np.arange(len(v)), axis[hit]] *= -1.0
    return Movers(g.c, v, g.h, g.theta, g.r, g.var_p, g.var_v, g.static)


def with_turns(mv: Movers, fence: Bounds | None, T: float) -> Movers:
    """``mv`` and, after them, :func:`turned` (the earliest turn of those meeting a wall)."""
    g = turned(mv, fence, T)
    if not len(g):
        return mv
    return Movers(*(np.concatenate([a, b]) for a, b in zip(
        (mv.c, mv.v, mv.h, mv.theta, mv.r, mv.var_p, mv.var_v, mv.static),
        (g.c, g.v, g.h, g.theta, g.r, g.var_p, g.var_v, g.static))))
