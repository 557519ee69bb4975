"""Seeded static layouts of the scenario generators (``generators:`` in a scenario file):
dense cylinder clutter with a carved route, walls with doors or corridors, U-shaped dead
ends. Pure functions of a spec, the robot, the bounds and a numpy Generator.

Lengths in the scenario's unit, angles in rad. Each returns a list of shapes
``(shape, (x, y), radius, width, height, theta)`` (a rect's width along its own x axis);
an impossible layout raises :class:`LayoutError` with a one-line reason.

The straight line: from the robot start s to the target g, u = (g - s) / |g - s| its
direction, n = (-u_y, u_x) its left normal, D = |g - s|.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

Shape = tuple[str, tuple[float, float], float, float, float, float]


class LayoutError(ValueError):
    """A generator that cannot be laid out in this scenario."""


def _line(start, goal) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    s, g = np.asarray(start, float), np.asarray(goal, float)
    D = float(np.hypot(*(g - s)))
    if D <= 0:
        raise LayoutError("the robot starts on the target: no straight line to lay out across")
    u = (g - s) / D
    return s, u, np.array([-u[1], u[0]]), D


def _rect(centre: np.ndarray, along: np.ndarray, length: float, width: float) -> Shape:
    """A rect of extent ``length`` along the unit vector ``along`` and ``width`` across it."""
    return ("rect", (float(centre[0]), float(centre[1])), 0.0, float(length), float(width),
            float(math.atan2(along[1], along[0])))


def _span_in_bounds(c: np.ndarray, n: np.ndarray, bounds) -> tuple[float, float]:
    """[a, b]: the line c + t n (t in [a, b]) inside the bounds (xmin, xmax, ymin, ymax)."""
    lo, hi = -math.inf, math.inf
    for k, (bmin, bmax) in enumerate(((bounds[0], bounds[1]), (bounds[2], bounds[3]))):
        if abs(n[k]) < 1e-12:
            if not bmin <= c[k] <= bmax:
                return 0.0, 0.0
            continue
        t1, t2 = (bmin - c[k]) / n[k], (bmax - c[k]) / n[k]
        lo, hi = max(lo, min(t1, t2)), min(hi, max(t1, t2))
    return lo, hi


def _draw_count(rng: np.random.Generator, count: Any) -> int:
    if isinstance(count, tuple):
        return int(rng.integers(count[0], count[1] + 1))
    return int(count)


def segment_distances(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance (P,) from points (P, 2) to the polyline ``poly`` (K, 2)."""
    a, b = poly[:-1][None], poly[1:][None]                              # (1, K-1, 2)
    d = b - a
    dd = np.maximum((d * d).sum(-1), 1e-18)
    t = np.clip(((points[:, None] - a) * d).sum(-1) / dd, 0.0, 1.0)
    q = a + t[..., None] * d
    return np.hypot(*(points[:, None] - q).transpose(2, 0, 1)).min(1)


def carved_route(rng: np.random.Generator, start, goal, bends: int, half_width: float,
                 region, bounds) -> np.ndarray:
    """A polyline (bends + 2, 2) from start to goal through ``bends`` waypoints at even
    fractions of the line, each moved sideways to a uniform point of the region (kept
    ``half_width`` inside the bounds)."""
    s, u, n, D = _line(start, goal)
    pts = [s]
    for i in range(bends):
        c = s + u * D * (i + 1) / (bends + 1)
        a, b = _span_in_bounds(c, n, region)
        a2, b2 = _span_in_bounds(c, n, (bounds[0] + half_width, bounds[1] - half_width,
                                        bounds[2] + half_width, bounds[3] - half_width))
        lo, hi = max(a, a2), min(b, b2)
        pts.append(c + n * (float(rng.uniform(lo, hi)) if lo < hi else 0.0))
    pts.append(np.asarray(goal, float))
    return np.asarray(pts)


def cylinder_field(spec: Any, rng: np.random.Generator, start, goal, robot_radius: float,
                   bounds) -> list[Shape]:
    """Cylinders on the cells of ``spec.region`` (cell ``spec.cell``): each cell filled
    with probability fill ~ U(spec.fill), ``spec.smooth`` cellular-automaton passes, then
    every cell whose cylinder would come within ``route_radii`` robot radii of the carved
    route emptied, so the route stays passable."""
    r = spec.region
    xs = np.arange(r.xmin + spec.cell / 2, r.xmax - spec.cell / 2 + 1e-9, spec.cell)
    ys = np.arange(r.ymin + spec.cell / 2, r.ymax - spec.cell / 2 + 1e-9, spec.cell)
    fill = float(rng.uniform(*spec.fill))
    occ = rng.random((len(ys), len(xs))) < fill
    for _ in range(spec.smooth):
        pad = np.pad(occ, 1).astype(int)
        nb = sum(pad[1 + dy:1 + dy + occ.shape[0], 1 + dx:1 + dx + occ.shape[1]]
                 for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dx, dy) != (0, 0))
        occ = (nb >= 5) | (occ & (nb >= 4))
    half = spec.route_radii * robot_radius
    route = carved_route(rng, start, goal, spec.bends, half,
                         (r.xmin, r.xmax, r.ymin, r.ymax), bounds)
    X, Y = np.meshgrid(xs, ys)
    P = np.c_[X.ravel(), Y.ravel()]
    keep = occ.ravel() & (segment_distances(P, route) >= half + spec.cylinder_radius)
    keep &= _inside(P, bounds, spec.cylinder_radius)
    return [("circle", (float(x), float(y)), float(spec.cylinder_radius), 0.0, 0.0, 0.0)
            for x, y in P[keep]]


def _inside(P: np.ndarray, b, margin: float) -> np.ndarray:
    return ((P[:, 0] - margin >= b[0]) & (P[:, 0] + margin <= b[1]) &
            (P[:, 1] - margin >= b[2]) & (P[:, 1] + margin <= b[3]))


def walls_with_doors(spec: Any, rng: np.random.Generator, start, goal, robot_radius: float,
                     bounds) -> list[Shape]:
    """``count`` walls across the line at even positions of ``span``, wall to wall inside
    the bounds, each with a door ``door_robot_widths`` robot diameters wide at a uniform
    lateral position (at least a robot diameter from the walls' ends)."""
    s, u, n, D = _line(start, goal)
    k = _draw_count(rng, spec.count)
    door = spec.door_robot_widths * 2.0 * robot_radius
    f0, f1 = spec.span
    out: list[Shape] = []
    gap_needed = spec.thickness[1] + 4.0 * robot_radius
    if k > 1 and (f1 - f0) * D / k < gap_needed:
        raise LayoutError(f"{k} walls do not fit in span {f0:g}-{f1:g} of the {D:g} line with "
                          f"thickness up to {spec.thickness[1]:g}: widen span or thin the walls")
    for i in range(k):
        f = f0 + (f1 - f0) * (i + 0.5) / k
        th = float(rng.uniform(*spec.thickness))
        c = s + u * D * f
        a, b = _span_in_bounds(c, n, bounds)
        lo, hi = a + door / 2 + 2 * robot_radius, b - door / 2 - 2 * robot_radius
        if lo > hi:
            raise LayoutError(f"a door {door:g} wide does not fit across the bounds")
        m = float(rng.uniform(lo, hi))
        for t0, t1 in ((a, m - door / 2), (m + door / 2, b)):
            out.append(_rect(c + n * (t0 + t1) / 2, n, t1 - t0, th))
        _check_clear(D, f, th, robot_radius)
    return out


def _check_clear(D: float, f: float, depth: float, robot_radius: float) -> None:
    """The start and the target must lie outside the band a wall occupies along the line."""
    near = min(f * D - depth / 2, D - f * D - depth / 2)
    if near < 2 * robot_radius:
        raise LayoutError("walls: a wall comes within a robot diameter of the start or the "
                          "target: move span/at inwards")


def u_trap(spec: Any, rng: np.random.Generator, start, goal, robot_radius: float,
           bounds) -> list[Shape]:
    """A U: the back wall across the line at fraction ``at``, two arms of length ``depth``
    towards the robot, inner width ``inner_width``, axis offset ``offset`` sideways. The
    bounds must leave a way around it (1.5 robot diameters) on at least one side."""
    s, u, n, D = _line(start, goal)
    f = float(rng.uniform(*spec.at))
    w = float(rng.uniform(*spec.inner_width))
    depth = float(rng.uniform(*spec.depth))
    off = float(rng.uniform(*spec.offset))
    th = spec.thickness
    c = s + u * D * f + n * off                                         # back wall centre
    outer = w / 2 + th
    out = [_rect(c, n, 2 * outer, th)]
    for side in (-1.0, 1.0):
        out.append(_rect(c + n * side * (w / 2 + th / 2) + u * (th / 2 - depth / 2), u, depth, th))
    mouth = f * D + th / 2 - depth                                       # arms' open end
    if mouth < 2 * robot_radius or (1 - f) * D - th / 2 < 2 * robot_radius:
        raise LayoutError("u_trap: the U reaches the start or the target: lower depth or move at")
    a, b = _span_in_bounds(c, n, bounds)
    room = max(-outer - a, b - outer)
    if room < 3.0 * robot_radius:
        raise LayoutError(f"u_trap: no way around the U (widest side gap {room:g}, needs "
                          f"{3 * robot_radius:g}): narrow it or widen the bounds")
    return out


LAYOUTS = {"cylinder_field": cylinder_field, "walls": walls_with_doors, "u_trap": u_trap}


def layout(spec: Any, rng: np.random.Generator, start, goal, robot_radius: float,
           bounds) -> list[Shape]:
    """The shapes of one generator spec (dispatch on ``spec.kind``)."""
    return LAYOUTS[spec.kind](spec, rng, start, goal, robot_radius, bounds)
