"""Resolving the scenario's generators and people into obstacles (called by
:meth:`shared.scenario.Scenario.resolve`): the static layouts of :mod:`shared.layouts`
and the walking people of :mod:`shared.crowd`, as :class:`ResolvedObstacle` entries.

Lengths in the scenario's unit, times in s.
"""
from __future__ import annotations

import math

import numpy as np

from .crowd import CrowdError, headings, legs, place, simulate
from .layouts import LayoutError, layout
from .scenario import (ResolvedObstacle, ResolvedTarget, Scenario, StaticMotion,
                       TrajectoryMotion, _draw_speed, _PlaceError, _point_wall_gap, _Shape,
                       _ShapeSet)
from .seeding import stream_rng


def place_generators(sc: Scenario, seed: int, obstacles: list[ResolvedObstacle],
                      placed: _ShapeSet, target: ResolvedTarget) -> None:
    """The static shapes of every generator (appended to ``obstacles``)."""
    b = sc.bounds
    for g, gen in enumerate(sc.generators):
        rng = stream_rng(seed, "scenario.generator", g)
        try:
            shapes = layout(gen, rng, sc.robot.start, target.start, sc.robot.radius,
                            (b.xmin, b.xmax, b.ymin, b.ymax))
        except LayoutError as exc:
            raise _PlaceError(f"generators.{g}: {exc}") from None
        for j, (shape, c, radius, width, height, theta) in enumerate(shapes):
            obstacles.append(ResolvedObstacle(
                id=len(obstacles), source=f"generators.{g}[{j}]", shape=shape, radius=radius,
                width=width, height=height, theta=theta, start=c, motion=StaticMotion()))
            placed.add(_Shape(shape, c, radius, width, height, theta))


PEOPLE_DT = 0.1   # s: the people's simulation step is at most this (an exact divisor of dt)


def place_people(sc: Scenario, seed: int, obstacles: list[ResolvedObstacle],
                  placed: _ShapeSet, target: ResolvedTarget) -> None:
    """Every people group placed (seeded), then walked together (shared.crowd)
    and appended to ``obstacles`` as trajectory bodies (or two legs each)."""
    if not sc.people:
        return
    robot_pts = np.asarray([sc.robot.start, target.start], float)
    taken = _ShapeSet()
    specs, starts, goals, regions, speeds, groups = [], [], [], [], [], []

    def free(p: np.ndarray, r: float) -> bool:
        disc = _Shape("circle", (float(p[0]), float(p[1])), r)
        return (_point_wall_gap(tuple(p), sc.bounds) >= r and placed.min_gap(disc) >= 0
                and taken.min_gap(disc) >= 0)

    for g, ps in enumerate(sc.people):
        rng = stream_rng(seed, "scenario.people", g)
        try:
            s, gl, k = place(ps, rng, robot_pts, sc.robot.radius, free)
        except CrowdError as exc:
            raise _PlaceError(f"people.{g}: {exc}") from None
        for j in range(len(s)):
            for q in (s[j], gl[j]):
                taken.add(_Shape("circle", (float(q[0]), float(q[1])), ps.radius))
            specs.append(ps)
            speeds.append(_draw_speed(rng, ps.speed, sc))
            groups.append((g, j))
        starts += list(s)
        goals += list(gl)
        regions += list(k)
    dt = sc.dt / math.ceil(sc.dt / PEOPLE_DT - 1e-9)
    statics = [(o.shape, o.start, o.radius, o.width, o.height, o.theta)
               for o in obstacles if not o.moving]
    S, G = np.asarray(starts, float).reshape(-1, 2), np.asarray(goals, float).reshape(-1, 2)
    times, P = simulate(specs, stream_rng(seed, "scenario.people.walk"), S, G,
                        np.asarray(regions, int), np.asarray(speeds, float), statics,
                        sc.bounds, dt, sc.time_limit + sc.dt)
    H = headings(P, G - S)
    for i, (ps, (g, j)) in enumerate(zip(specs, groups)):
        if ps.legs is None:
            tracks, radius, names = [P[:, i]], ps.radius, [f"people.{g}[{j}]"]
        else:
            L = legs(P[:, i:i + 1], H[:, i:i + 1], ps.legs.step, ps.legs.spacing)[:, 0]
            tracks, radius = [L[:, 0], L[:, 1]], ps.legs.radius
            names = [f"people.{g}[{j}].leg{m}" for m in (0, 1)]
        for xy, name in zip(tracks, names):
            pts = np.c_[times, xy].tolist()
            obstacles.append(ResolvedObstacle(
                id=len(obstacles), source=name, shape="circle", radius=radius,
                start=(float(xy[0, 0]), float(xy[0, 1])),
                motion=TrajectoryMotion(kind="trajectory", points=pts)))
