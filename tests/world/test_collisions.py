"""Collisions and clearances: disc vs circle, vs rotated rectangle, vs the bounds, and
swept motion (nothing passes through between two steps)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.world import swept_kernel
from services.world.core import WorldCore
from shared.scenario import _Shape, _ShapeSet, shape_gap

from .swept_reference import segment_box_signed
from .util import make_scenario


def core_with(obstacles, start=(10.0, 50.0), radius=1.0, max_speed=5.0, **over):
    sc = make_scenario(obstacles=obstacles, robot={"start": list(start), "radius": radius,
                                                   "max_speed": max_speed}, **over)
    return WorldCore(sc)


def drive(core, vx, vy, steps):
    for _ in range(steps):
        if core.step(vx, vy, cmd_status="straight") != "running":
            break
    return core.status


def test_disc_vs_circle_clearance_and_first_contact_step():
    # circle r 5 at (50, 50), robot r 1 at (50, 39.95): clearance 10.05 - 5 - 1 = 4.05
    core = core_with([{"shape": "circle", "radius": 5.0, "at": [50, 50]}], start=(50, 39.95))
    assert core.clearance() == pytest.approx(4.05)
    drive(core, 0.0, 1.0, 40)            # 4.0 cm closer: 0.05 left, still running
    assert core.status == "running"
    assert core.clearance() == pytest.approx(0.05)
    drive(core, 0.0, 1.0, 1)             # the 41st step crosses the surface
    assert core.status == "collision" and core.k == 41
    assert core.collided_with == 0
    assert core.metrics()["min_clearance"] < 0


@pytest.mark.parametrize("theta_deg,local,expected", [
    (90.0, (0.0, -10.0), 10.0 - 2.0 - 1.0),       # rotated 90 deg: local -y is world +x
    (45.0, (0.0, 6.0), 6.0 - 2.0 - 1.0),          # across the short side
    (45.0, (8.0, 0.0), 8.0 - 5.0 - 1.0),          # along the long side
    (30.0, (8.0, 6.0), math.hypot(3.0, 4.0) - 1.0),   # beyond a corner
    (-20.0, (3.0, 1.0), -1.0 - 1.0),              # inside: sdf -1 (1 from the long edge)
])
def test_disc_vs_rotated_rectangle_at_known_distances(theta_deg, local, expected):
    """Rect 10 x 4 at (50, 50); the robot placed at ``local`` in the rect's own frame."""
    th = math.radians(theta_deg)
    x = 50 + math.cos(th) * local[0] - math.sin(th) * local[1]
    y = 50 + math.sin(th) * local[0] + math.cos(th) * local[1]
    core = WorldCore(make_scenario(obstacles=[{"shape": "rect", "width": 10, "height": 4,
                                               "theta_deg": theta_deg, "at": [50, 50]}]))
    core.p = np.array([x, y])
    assert core.clearance() == pytest.approx(expected, abs=1e-9)


def test_disc_vs_bounds():
    core = core_with([], start=(1.5, 50.0))            # 0.5 from the left wall
    assert core.metrics()["min_wall_clearance"] == pytest.approx(0.5)
    drive(core, -1.0, 0.0, 4)                          # 0.4 cm: 0.1 left
    assert core.status == "running"
    assert core.metrics()["min_wall_clearance"] == pytest.approx(0.1)
    drive(core, -1.0, 0.0, 2)
    assert core.status == "collision" and core.collided_with == "bounds"


def test_fast_robot_through_a_thin_obstacle_is_caught():
    """Both ends of the step are clear; only the swept check sees the obstacle."""
    obs = [{"shape": "circle", "radius": 1.0, "at": [50, 50]}]
    core = core_with(obs, start=(10.0, 50.0), max_speed=1000.0)
    core.step(800.0, 0.0, cmd_status="straight")        # 80 cm in one step, to (90, 50)
    assert core.status == "collision" and core.collided_with == 0
    assert core.p[0] < 50.0                              # stopped at the contact sub-step
    # the same pass 5 cm to the side: no collision, closest approach exactly 5 - 1 - 1
    core = core_with(obs, start=(10.0, 55.0), max_speed=1000.0)
    core.step(800.0, 0.0, cmd_status="straight")
    assert core.status == "running"
    assert core.min_clearance == pytest.approx(3.0, abs=1e-9)


def test_fast_robot_through_a_rotated_rectangle_is_caught():
    obs = [{"shape": "rect", "width": 6, "height": 0.5, "theta_deg": 90, "at": [50, 50]}]
    core = core_with(obs, start=(10.0, 52.0), max_speed=1000.0)
    core.step(800.0, 0.0, cmd_status="straight")
    assert core.status == "collision"


def test_fast_obstacle_through_a_still_robot_is_caught():
    obs = [{"shape": "circle", "radius": 1.0, "at": [20, 50],
            "motion": {"kind": "constant_velocity", "vx": 500.0, "vy": 0.0}}]
    core = core_with(obs, start=(50.0, 50.0))
    core.step(0.0, 0.0)                                 # the obstacle jumps 20 -> 70 cm
    assert core.status == "collision" and core.collided_with == 0
    assert core.substeps_max > 1


def test_segment_box_distance_cases():
    half = np.array([[2.0, 1.0]])
    cases = [  # a, b in the box frame, expected signed value
        ((-5.0, 3.0), (5.0, 3.0), 2.0),          # passes above: 3 - 1
        ((4.0, -5.0), (4.0, 5.0), 2.0),          # passes right: 4 - 2
        ((-5.0, 0.0), (5.0, 0.0), 0.0),          # crosses
        ((5.0, 4.0), (6.0, 4.0), math.hypot(3, 3)),   # nearest to the corner (2, 1)
        ((3.0, 4.0), (3.0, 4.0), math.hypot(1, 3)),   # a point
        ((0.0, 0.5), (0.5, 0.5), -0.5),          # inside
    ]
    for a, b, want in cases:
        got = segment_box_signed(np.array([a]), np.array([b]), half)[0]
        assert got == pytest.approx(want, abs=1e-12), (a, b)
        assert swept_kernel._box_signed(*a, *b, *half[0]) == got, (a, b)   # compiled: same


def test_shape_gaps_are_exact_and_the_vectorised_set_agrees():
    a = _Shape("rect", (0, 0), width=2, height=2)
    assert shape_gap(a, _Shape("rect", (5, 0), width=2, height=2)) == pytest.approx(3.0)
    assert shape_gap(a, _Shape("rect", (5, 5), width=2, height=2)) == pytest.approx(math.hypot(3, 3))
    assert shape_gap(a, _Shape("circle", (0, 4), radius=1)) == pytest.approx(2.0)
    # a cross: no corner of one inside the other, still an overlap
    assert shape_gap(_Shape("rect", (0, 0), width=10, height=1),
                     _Shape("rect", (0, 0), width=1, height=10)) < 0
    rng = np.random.default_rng(7)
    shapes = []
    for _ in range(60):
        if rng.random() < 0.5:
            shapes.append(_Shape("circle", tuple(rng.uniform(0, 30, 2)), radius=rng.uniform(0.5, 3)))
        else:
            shapes.append(_Shape("rect", tuple(rng.uniform(0, 30, 2)), width=rng.uniform(0.5, 6),
                                 height=rng.uniform(0.5, 6), theta=rng.uniform(0, math.pi)))
    for i in range(1, len(shapes)):
        group = _ShapeSet()
        for s in shapes[:i]:
            group.add(s)
        want = min(shape_gap(shapes[i], s) for s in shapes[:i])
        got = group.min_gap(shapes[i])
        if want > 0:
            assert got == pytest.approx(want, abs=1e-9)
        else:
            assert got <= 0
        for gap in (0.0, 1.0, 3.0):
            assert group.keeps_gap(shapes[i], gap) == (want >= gap)


def _mover(vx, x0=20.0):
    return [{"shape": "circle", "radius": 1.0, "at": [x0, 50],
             "motion": {"kind": "constant_velocity", "vx": vx, "vy": 0.0}}]


def test_a_collision_says_who_closed_in():
    """A mover walking into a still robot is an at-rest collision, into one moving away
    more slowly an overtaking; the robot driving into a still obstacle or the bounds is active.
    The closing speeds are each side's share of -d(clearance)/dt."""
    core = core_with(_mover(4.0), start=(50.0, 50.0))            # still robot, mover at 4/s
    drive(core, 0.0, 0.0, 100)
    m = core.metrics()
    assert m["outcome"] == "collision" and m["collision_kind"] == "at_rest"
    assert m["collision_robot_speed"] == pytest.approx(0.0)
    assert m["collision_obstacle_speed"] == pytest.approx(4.0, rel=1e-6)

    core = core_with(_mover(4.0), start=(50.0, 50.0))            # moving away at 1/s
    drive(core, 1.0, 0.0, 100)
    m = core.metrics()
    assert m["collision_kind"] == "overtaken"
    assert m["collision_robot_speed"] == pytest.approx(-1.0, rel=1e-6)

    core = core_with(_mover(0.0), start=(30.0, 50.0))            # robot at a still disc
    drive(core, -1.0, 0.0, 100)
    m = core.metrics()
    assert m["collision_kind"] == "active"
    assert m["collision_robot_speed"] == pytest.approx(1.0, rel=1e-6)
    assert m["collision_obstacle_speed"] == pytest.approx(0.0)

    core = core_with([], start=(1.5, 50.0))                      # into the bounds
    drive(core, -1.0, 0.0, 10)
    m = core.metrics()
    assert m["collided_with"] == "bounds" and m["collision_kind"] == "active"
    assert core_with([], start=(50.0, 50.0)).metrics()["collision_kind"] is None


def test_the_summary_counts_passive_collisions():
    from services.evaluation.metrics import summarise

    rows = [{"scenario": "s", "planner": "p", "outcome": o, "collision_kind": k}
            for o, k in [("collision", "at_rest"), ("collision", "active"),
                         ("success", None), ("collision", "overtaken")]]
    (s,) = summarise(rows)
    assert s["collisions"] == 3 and s["passive_collisions"] == 2
