"""The initial agents of goa-mpc's swarm: the previous solution shifted by dt (warm start),
a brake, the route at full and half speed, straight to the target, and the evasive motions
of trajectory.evasive_knots (a fan, straight back, steps or arcs aside then stopped).
The rest of the swarm is uniform. Knots physical: (vx, vy) or (v, omega)."""
from __future__ import annotations

import math

import numpy as np

from ..route import Route
from ..trajectory import evasive_knots, to_unicycle
from .problem import Limits

ROUTE_ROW_WARM = 2       # the row of the route at full speed, after the warm start and the brake


def route_row(prev: np.ndarray | None) -> int:
    """Index of the route-at-full-speed candidate among :func:`initial_knots`' rows."""
    return ROUTE_ROW_WARM if prev is not None else ROUTE_ROW_WARM - 1


def initial_knots(route: Route, prev: np.ndarray | None, goal: np.ndarray, lim: Limits,
                  evasive: int) -> np.ndarray:
    """Initial knots (M, K, 2): shifted previous, brake, route at full and half speed,
    straight to the target, ``evasive`` evasive motions."""
    p, tk, dt, uni = lim.p, lim.tk, lim.dt, lim.uni
    vmax, wmax, vmin = lim.vmax, lim.wmax, lim.vmin
    K = len(tk)
    rows = []
    if prev is not None:
        rows.append(np.stack([np.interp(tk + dt, tk, prev[:, c]) for c in (0, 1)], -1))
    rows.append(np.zeros((K, 2)))                              # brake (the rollout limits decel)
    for frac in (1.0, 0.5):
        s = frac * vmax * tk
        P = route.lookahead(p, s)
        Pn = route.lookahead(p, s + frac * vmax * dt)
        Vk = (Pn - P) / dt
        rows.append(to_unicycle(Vk, lim.theta, tk, wmax, vmin, vmax) if uni else Vk)
    d = goal - p
    n = float(np.hypot(*d))
    Vg = np.tile(d / max(n, 1e-12) * min(vmax, n / max(tk[-1] + dt, dt)), (K, 1))
    rows.append(to_unicycle(Vg, lim.theta, tk, wmax, vmin, vmax) if uni else Vg)
    r0 = route.lookahead(p, vmax * dt * 4.0)[0] - p           # the route's direction
    a0 = math.atan2(r0[1], r0[0]) if float(np.hypot(*r0)) > 0 else 0.0
    rows.extend(evasive_knots(a0, K, evasive, vmax, vmin, wmax, uni))
    return np.array(rows)
