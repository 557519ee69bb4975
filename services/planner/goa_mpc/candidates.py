"""The initial agents of goa-mpc's swarm: the previous solution shifted by dt (warm start),
a brake, the route at full and half speed, straight to the target, and the evasive motions
of trajectory.evasive_knots (a fan, straight back, steps or arcs aside then stopped).
With a cost (holonomic), also the best of a dense fan of constant full-speed motions
(:func:`heading_knots`). The rest of the swarm is uniform. Knots physical: (vx, vy) or
(v, omega)."""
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


def heading_knots(cost, lim: Limits, a0: float, n: int) -> np.ndarray:
    """The best (1, K, 2) of the constant motions at full speed in n headings a0 + 2 pi i / n
    and the two half-steps a* +- pi / n beside the best a*, by ``cost`` (encoded knots ->
    scores, the cycle's ``Problem.cost``); (0, K, 2) for a unicycle or n = 0.

    Between movers that close in, the feasible motions can be a narrow cone of headings
    (a gap between two walkers, about 10 deg wide at 1.5 m): the evasive fan, 28 deg apart
    beside the route, misses it, and GOA's few updates from a random swarm do not find it;
    the robot then takes the one feasible motion it has among its agents, often backing
    away before the front. Scored by the same cost, the fan's best is what the swarm would
    choose had it an agent there."""
    K = len(lim.tk)
    if n <= 0 or lim.uni:
        return np.zeros((0, K, 2))

    def rows(a: np.ndarray) -> np.ndarray:
        v = lim.vmax * np.stack([np.cos(a), np.sin(a)], -1)                 # (n, 2)
        return np.repeat(v[:, None, :], K, axis=1)

    a = a0 + 2.0 * math.pi * np.arange(n) / n
    f = cost(lim.encode(rows(a)))
    i = int(np.argmin(f))
    b = a[i] + np.array([-math.pi / n, math.pi / n])
    fb = cost(lim.encode(rows(b)))
    j = int(np.argmin(fb))
    best = b[j] if fb[j] < f[i] else a[i]
    return rows(np.array([best]))


def initial_knots(route: Route, prev: np.ndarray | None, goal: np.ndarray, lim: Limits,
                  evasive: int, cost=None, fan: int = 0) -> np.ndarray:
    """Initial knots (M, K, 2): shifted previous, brake, route at full and half speed,
    straight to the target, ``evasive`` evasive motions, and (``cost`` given, ``fan`` > 0,
    holonomic) the best of ``fan`` headings at full speed (:func:`heading_knots`)."""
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
    if cost is not None:
        rows.extend(heading_knots(cost, lim, a0, fan))
    return np.array(rows)
