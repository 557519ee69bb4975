"""The reference shortest path on hand-computable layouts."""
from __future__ import annotations

import math

import pytest

from services.evaluation.shortest import inflated_polygon, shortest_path, visibility_shortest
from shared.scenario import load_scenario, scenario_from_dict


def around_rounded_square(L: float, a: float, r: float) -> float:
    """Start (-L, 0) to goal (L, 0) around the square [-a, a]^2 grown by r (corners: arcs of
    radius r about (+-a, +-a)): tangent + arc + top side + arc + tangent."""
    if r == 0:
        return 2 * math.hypot(L - a, a) + 2 * a
    d = math.hypot(L - a, a)                         # start to the corner centre (-a, a)
    t = math.sqrt(d * d - r * r)                     # tangent length
    phi = math.atan2(-a, -(L - a))                   # direction corner centre -> start
    tangent_angle = (phi - math.acos(r / d)) % (2 * math.pi)   # upper tangent point
    arc = tangent_angle - math.pi / 2                # from there to the top point (-a, a + r)
    return 2 * (t + r * arc) + 2 * a


def test_square_between_start_and_goal_point_robot():
    sq = inflated_polygon("rect", (0.0, 0.0), width=4.0, height=4.0)
    L, path = visibility_shortest((-5.0, 0.0), (5.0, 0.0), [sq])
    assert L == pytest.approx(2 * math.sqrt(13) + 4, abs=1e-9)   # 2 * |(-5,0)-(-2,2)| + 4
    assert path[0] == (-5.0, 0.0) and path[-1] == (5.0, 0.0)
    assert len(path) == 4
    assert visibility_shortest((-5.0, 3.0), (5.0, 3.0), [sq])[0] == pytest.approx(10.0)


@pytest.mark.parametrize("r", [0.5, 1.0, 1.5])
def test_square_inflated_by_the_robot_radius(r):
    sq = inflated_polygon("rect", (0.0, 0.0), width=4.0, height=4.0, inflate=r)
    L, _ = visibility_shortest((-11.0, 0.0), (11.0, 0.0), [sq])
    exact = around_rounded_square(11.0, 2.0, r)
    assert L >= exact - 1e-9                         # circumscribed arcs: never shorter
    assert L == pytest.approx(exact, rel=1e-3)


def test_circle_and_rotated_rect():
    # a circle of radius 2 on the line, robot radius 1: around a radius-3 disc
    c = inflated_polygon("circle", (0.0, 0.0), radius=2.0, inflate=1.0)
    L, _ = visibility_shortest((-6.0, 0.0), (6.0, 0.0), [c])
    t = math.sqrt(36 - 9)
    exact = 2 * t + 3 * (math.pi - 2 * math.acos(3 / 6))
    assert exact - 1e-9 <= L == pytest.approx(exact, rel=2e-3)
    # a 45 deg rotated square (a diamond) of half-diagonal 2*sqrt(2)
    d = inflated_polygon("rect", (0.0, 0.0), width=4.0, height=4.0, theta=math.pi / 4)
    L, _ = visibility_shortest((-6.0, 0.0), (6.0, 0.0), [d])
    h = 2 * math.sqrt(2)
    assert L == pytest.approx(2 * math.hypot(6, h), abs=1e-9)


def test_no_path_and_start_inside():
    wall = inflated_polygon("rect", (0.0, 0.0), width=1.0, height=30.0)
    assert visibility_shortest((-5, 0), (5, 0), [wall], bounds=(-10, 10, -10, 10)) == (None, [])
    sq = inflated_polygon("rect", (0.0, 0.0), width=4.0, height=4.0)
    assert visibility_shortest((0, 0), (5, 0), [sq])[0] is None


def test_scenario_reference_uses_static_obstacles_and_the_robot_radius(tiny):
    sc = load_scenario(tiny)                         # square 4x4 at (14, 10), robot r = 1
    L, path = shortest_path(sc.resolve(1))
    assert L == pytest.approx(around_rounded_square(11.0, 2.0, 1.0), rel=1e-3)
    assert path[0] == tuple(sc.robot.start)
    # the moving circle is ignored: the same for another seed (other speed and heading)
    assert shortest_path(sc.resolve(7))[0] == pytest.approx(L)


def test_moving_target_has_no_reference(tiny):
    data = load_scenario(tiny).model_dump(mode="json", exclude_none=True)
    data["target"] = {"motion": {"kind": "orbit", "centre": [24, 10], "radius": 2.0, "speed": 1.0}}
    sc = scenario_from_dict(data)
    assert shortest_path(sc.resolve(1)) == (None, [])


def _tangent_pairs_numpy(P, A, B, tol):
    """The numpy formulation the compiled candidate edges replace (shortest_kernel)."""
    import numpy as np

    i, j = np.triu_indices(len(P), k=1)
    d = P[j] - P[i]
    cross = lambda u, w: u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]  # noqa: E731
    tan_i = cross(d, A[i] - P[i]) * cross(d, B[i] - P[i]) >= tol
    tan_j = cross(d, A[j] - P[j]) * cross(d, B[j] - P[j]) >= tol
    return i[tan_i & tan_j], j[tan_i & tan_j]


@pytest.mark.parametrize("seed", range(4))
def test_candidate_edges_equal_the_numpy_formulation(seed):
    """Polygon vertices of random layouts (circles and boxes, m and cm sizes), with the
    start and goal as their own neighbours, repeated and collinear points."""
    import numpy as np

    from services.evaluation.shortest import TANGENT_TOL
    from services.evaluation.shortest_kernel import tangent_pairs

    rng = np.random.default_rng(seed)
    scale = (1.0, 100.0)[seed % 2]
    pts, prev, nxt = [], [], []
    for k in range(int(rng.integers(1, 9))):
        c = rng.uniform(0, 50, 2) * scale
        poly = inflated_polygon("circle", c, radius=float(rng.uniform(0.5, 3)) * scale) if k % 2 else \
            inflated_polygon("rect", c, width=float(rng.uniform(1, 5)) * scale,
                             height=float(rng.uniform(1, 5)) * scale, theta=float(rng.uniform(0, 3)),
                             inflate=0.5 * scale)
        v = np.asarray(poly.exterior.coords)[:-1]
        pts.extend(v), prev.extend(np.roll(v, 1, axis=0)), nxt.extend(np.roll(v, -1, axis=0))
    s, g = rng.uniform(0, 50, (2, 2)) * scale
    P = np.asarray([s, g, *pts, pts[0], 0.5 * (pts[0] + pts[1])], float)
    A = np.asarray([s, g, *prev, prev[0], pts[0]], float)
    B = np.asarray([s, g, *nxt, nxt[0], pts[1]], float)
    got = tangent_pairs(P, A, B, TANGENT_TOL)
    want = _tangent_pairs_numpy(P, A, B, TANGENT_TOL)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    assert 0 < len(got[0]) < len(P) * (len(P) - 1) // 2
