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
