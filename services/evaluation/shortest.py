"""Reference path: the shortest collision-free path among the static obstacles, with full
knowledge of them (evaluation only: it reads the scenario's ground truth; planners never
do).

Visibility graph: every static obstacle is inflated by the robot radius (Minkowski sum with
the robot disc) and the free space is the bounds shrunk by the radius. The nodes are the
start, the target and the vertices of the inflated obstacles; two nodes are joined when the
segment between them does not enter the interior of any inflated obstacle; Dijkstra
(networkx) gives the length. The round parts of the inflated shapes are polygons
*circumscribing* the arcs (``quad_segs`` segments per quarter circle), so the reference
path is collision-free and at most (tan(a)/a - 1) of its arc part longer than the exact
one, a = pi / (4 quad_segs): 0.5 % of the arcs for quad_segs = 8. Moving obstacles are
ignored (the reference is the static problem). Undefined (None) for a moving target or
when the target cannot be reached.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Sequence

import numpy as np

QUAD_SEGS = 8
_EPS = 1e-7   # length unit: obstacles shrunk by this for the "enters the interior" test
TANGENT_TOL = -1e-9   # the supporting-line test's tolerance on its product of cross products


def inflated_polygon(shape: str, centre: Sequence[float], radius: float = 0.0,
                     width: float = 0.0, height: float = 0.0, theta: float = 0.0,
                     inflate: float = 0.0, quad_segs: int = QUAD_SEGS):
    """The obstacle grown by ``inflate`` (length unit) as a shapely Polygon whose round
    parts circumscribe the true arcs. ``theta``: rect rotation, rad."""
    from shapely import affinity
    from shapely.geometry import Point, box

    k = 1.0 / math.cos(math.pi / (4 * quad_segs))    # circumscribed: apothem = true radius
    cx, cy = float(centre[0]), float(centre[1])
    if shape == "circle":
        return Point(cx, cy).buffer((radius + inflate) * k, quad_segs=quad_segs)
    core = box(cx - width / 2, cy - height / 2, cx + width / 2, cy + height / 2)
    core = affinity.rotate(core, theta, origin=(cx, cy), use_radians=True)
    if inflate <= 0:
        return core
    # round corners only: flat sides grown by exactly `inflate`, corner arcs circumscribed
    grown = core.buffer(inflate, quad_segs=quad_segs)
    corners = [Point(x, y).buffer(inflate * k, quad_segs=quad_segs)
               for x, y in list(core.exterior.coords)[:-1]]
    from shapely.ops import unary_union
    return unary_union([grown, *corners]).convex_hull


def visibility_shortest(start: Sequence[float], goal: Sequence[float], polygons: list,
                        bounds: tuple[float, float, float, float] | None = None,
                        ) -> tuple[float | None, list[tuple[float, float]]]:
    """(length, path points) of the shortest path from ``start`` to ``goal`` avoiding the
    interiors of ``polygons`` (already inflated) and staying in ``bounds`` = (xmin, xmax,
    ymin, ymax) (already shrunk); (None, []) when there is none."""
    import networkx as nx
    import shapely
    from shapely.geometry import box

    s = np.asarray(start, float)
    g = np.asarray(goal, float)
    shrunk = [p.buffer(-_EPS) for p in polygons]
    shrunk = [p for p in shrunk if not p.is_empty]
    tree = shapely.STRtree(shrunk)
    pts, prev, nxt = [s, g], [s, g], [s, g]      # start/goal: no tangency condition
    for p in polygons:
        v = np.asarray(p.exterior.coords)[:-1]
        pts.extend(v)
        prev.extend(np.roll(v, 1, axis=0))
        nxt.extend(np.roll(v, -1, axis=0))
    P = np.asarray(pts, float)
    A, B = np.asarray(prev, float), np.asarray(nxt, float)
    keep = np.ones(len(P), bool)
    if bounds is not None:
        xmin, xmax, ymin, ymax = bounds
        keep &= (P[:, 0] >= xmin - _EPS) & (P[:, 0] <= xmax + _EPS) & \
                (P[:, 1] >= ymin - _EPS) & (P[:, 1] <= ymax + _EPS)
    if shrunk:
        inside = tree.query(shapely.points(P), predicate="intersects")[0]
        keep[inside] = False
    if not keep[0] or not keep[1]:
        return None, []
    idx = np.flatnonzero(keep)
    P, A, B = P[idx], A[idx], B[idx]
    n = len(P)
    # a shortest path only bends at a polygon vertex along a supporting line: both
    # neighbours of the vertex on one side of the segment's line (cross products agree;
    # start, goal: their own neighbours, always), compiled (shortest_kernel.py)
    from .shortest_kernel import tangent_pairs

    i, j = tangent_pairs(np.ascontiguousarray(P), np.ascontiguousarray(A),
                         np.ascontiguousarray(B), TANGENT_TOL)
    lines = shapely.linestrings(np.stack([P[i], P[j]], axis=1))
    blocked = np.zeros(len(i), bool)
    if shrunk:
        hit = tree.query(lines, predicate="intersects")[0]
        blocked[hit] = True
    ok = ~blocked
    w = np.hypot(*(P[i[ok]] - P[j[ok]]).T)
    G = nx.Graph()
    G.add_nodes_from(range(n))
    G.add_weighted_edges_from(zip(i[ok].tolist(), j[ok].tolist(), w.tolist()))
    try:
        length, path = nx.single_source_dijkstra(G, 0, 1)
    except nx.NetworkXNoPath:
        return None, []
    return float(length), [(float(P[k, 0]), float(P[k, 1])) for k in path]


def static_problem(world) -> tuple | None:
    """(start, goal, polygons, shrunk bounds) of a ResolvedWorld's static problem; None
    when the target moves."""
    sc = world.scenario
    if world.target.motion.kind != "static":
        return None
    r = float(sc.robot.radius)
    polys = [inflated_polygon(o.shape, o.start, o.radius, o.width, o.height, o.theta, r)
             for o in world.obstacles if not o.moving]
    b = sc.bounds
    return (tuple(sc.robot.start), tuple(world.target.start), polys,
            (b.xmin + r, b.xmax - r, b.ymin + r, b.ymax - r))


def _key(world) -> tuple:
    sc = world.scenario
    obs = tuple((o.shape, tuple(o.start), o.radius, o.width, o.height, o.theta)
                for o in world.obstacles if not o.moving)
    b = sc.bounds
    return (tuple(sc.robot.start), float(sc.robot.radius), tuple(world.target.start),
            world.target.motion.kind, (b.xmin, b.xmax, b.ymin, b.ymax), obs)


@lru_cache(maxsize=256)
def _shortest_cached(key: tuple) -> tuple[float | None, tuple]:
    start, r, goal, kind, (xmin, xmax, ymin, ymax), obs = key
    if kind != "static":
        return None, ()
    polys = [inflated_polygon(s, c, rad, w, h, th, r) for s, c, rad, w, h, th in obs]
    L, path = visibility_shortest(start, goal, polys, (xmin + r, xmax - r, ymin + r, ymax - r))
    return L, tuple(path)


def shortest_path(world) -> tuple[float | None, list[tuple[float, float]]]:
    """(length, points) of the reference path of a ResolvedWorld (cached by layout);
    (None, []) for a moving target or when no path exists."""
    L, path = _shortest_cached(_key(world))
    return L, list(path)


def shortest_length(world) -> float | None:
    """Length of the reference path, length unit (None where undefined)."""
    return shortest_path(world)[0]
