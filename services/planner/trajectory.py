"""The trajectory side of ``goa-mpc``: how many samples a horizon has, control knots
interpolated to per-step controls, the acceleration limit, and unicycle knots that follow
world velocities. Pure numpy; lengths in the scene's unit, times in s."""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


def horizon_samples(T: float, dt: float, most: int = 25) -> int:
    """Samples J (one per control period) covering a horizon of T s: round(T / dt) in
    [4, most] (enough for a trajectory, few enough for one cycle)."""
    return int(min(max(round(T / max(dt, 1e-12)), 4), most))


def interp_matrix(ts: np.ndarray, tk: np.ndarray) -> np.ndarray:
    """(J, K) weights: controls at times ts linear between knots at tk (held after)."""
    M = np.zeros((len(ts), len(tk)))
    idx = np.clip(np.searchsorted(tk, ts, side="right") - 1, 0, len(tk) - 2)
    f = np.clip((ts - tk[idx]) / (tk[idx + 1] - tk[idx]), 0.0, 1.0)
    M[np.arange(len(ts)), idx] = 1.0 - f
    M[np.arange(len(ts)), idx + 1] += f
    return M


def accel_clamp(V: np.ndarray, v0: np.ndarray, dv: float) -> np.ndarray:
    """Velocities (N, J, 2) with every step's change capped at dv (loop over steps)."""
    out = np.empty_like(V)
    prev = np.broadcast_to(v0, V[:, 0].shape)
    for j in range(V.shape[1]):
        d = V[:, j] - prev
        n = np.hypot(d[:, 0], d[:, 1])
        prev = prev + d * np.minimum(1.0, dv / np.where(n > 0, n, 1.0))[:, None]
        out[:, j] = prev
    return out


def to_unicycle(Vk, theta, tk, wmax, vmin, vmax) -> np.ndarray:
    """(v, omega) knots (K, 2) that follow world velocities Vk (K, 2) from heading theta:
    turn towards each velocity within the knot interval, forward speed by the cosine."""
    out, th = [], theta
    gaps = np.diff(np.append(tk, tk[-1] + (tk[-1] - tk[-2] if len(tk) > 1 else 1.0)))
    for vk, gap in zip(Vk, gaps):
        s = float(np.hypot(*vk))
        err = (math.atan2(vk[1], vk[0]) - th + math.pi) % (2 * math.pi) - math.pi if s > 0 else 0.0
        w = float(np.clip(err / max(gap, 1e-9), -wmax, wmax))
        out.append([float(np.clip(s * math.cos(err), vmin, vmax)), w])
        th += w * gap
    return np.array(out)


@lru_cache(maxsize=16)
def _fan(E: int) -> np.ndarray:
    """Offsets (E,) of the fan's directions from the route's, rad (denser ahead)."""
    u = np.linspace(-1.0, 1.0, E + 2)[1:-1] if E else np.zeros(0)
    out = math.pi * np.sign(u) * np.abs(u) ** 1.5
    out.flags.writeable = False
    return out


ASIDE = tuple(np.array([-0.5, 0.5, -0.25, 0.25]) * math.pi)   # step-aside directions, rad


def evasive_knots(a0: float, K: int, E: int, vmax: float, vmin: float, wmax: float,
                  uni: bool) -> np.ndarray:
    """Evasive candidates (M, K, 2), each K knots about the route's direction a0 (rad): a
    fan of E directions, denser ahead, at full speed; and (E > 0) straight back plus
    step-aside-then-stop (one or two knots sideways, then 0) for a holonomic robot, or
    arcs aside that end stopped for a unicycle (knots (v, omega))."""
    fan = [float(a) for a in a0 + _fan(E)]
    if uni:
        first = [(vmax if abs(a - a0) < math.pi / 2 else vmin, wmax * math.sin(a - a0)) for a in fan]
    else:
        first = [(vmax * math.cos(a), vmax * math.sin(a)) for a in fan]
    rows = np.repeat(np.array(first, float).reshape(-1, 1, 2), K, axis=1)
    if not E:
        return rows
    if uni:                                                   # arc aside, then stop
        steps = [(vmax, w) for w in (-wmax, -0.5 * wmax, 0.5 * wmax, wmax)]
        back = np.zeros((0, K, 2))
    else:                                                     # straight back, step aside
        back = np.tile([-vmax * math.cos(a0), -vmax * math.sin(a0)], (1, K, 1))
        steps = [(vmax * math.cos(a), vmax * math.sin(a)) for a in (a0 + b for b in ASIDE)]
    aside = np.zeros((2 * len(steps), K, 2))
    for k, st in enumerate(steps):
        aside[2 * k, :1] = st
        aside[2 * k + 1, :2] = st
    return np.concatenate([rows, back, aside])
