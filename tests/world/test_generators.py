"""Seeded static generators: cylinder clutter with a carved route, walls with doors, U
traps; the scenario families resolve for several seeds and run a short episode."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.evaluation.shortest import shortest_length
from shared.scenario import ScenarioError, load_scenario

from ..conftest import SCENARIOS
from .util import make_scenario, static_free_space_connects

M = {"units": "m", "bounds": {"xmin": -0.5, "xmax": 5.0, "ymin": -1.0, "ymax": 11.0},
     "dt": 0.1, "time_limit": 100.0, "goal_tolerance": 0.25,
     "robot": {"start": [2.25, 0.0], "radius": 0.25, "max_speed": 0.5},
     "target": {"at": [2.25, 10.0]}}
FIELD = {"kind": "cylinder_field", "region": {"xmin": 0, "xmax": 4.5, "ymin": 2, "ymax": 8},
         "cell": 0.15, "cylinder_radius": 0.075}
FAMILIES = ("crowd", "clutter", "doors", "dead-ends", "herding", "corridor-people",
            "crowd-crossing")


def connects(world) -> bool:
    return static_free_space_connects(world, h=world.scenario.robot.radius / 4)


def test_clutter_cylinders_sit_on_the_grid_and_touch():
    w = load_scenario(SCENARIOS / "clutter.yaml").resolve(4)
    c = np.array([o.start for o in w.obstacles])
    assert all(o.radius == 0.075 and o.shape == "circle" and not o.moving for o in w.obstacles)
    q = (c - [0.0, 2.0]) / 0.15 - 0.5                        # cell indices of the centres
    assert np.allclose(q, np.round(q), atol=1e-9)
    d = np.hypot(*(c[:, None] - c[None]).transpose(2, 0, 1)) + np.eye(len(c)) * 9
    assert d.min() == pytest.approx(0.15)                    # neighbours touch
    assert 0.1 * 1200 < len(c) < 0.35 * 1200


def test_clutter_always_leaves_a_passable_route_even_when_nearly_full():
    """With 90-95 % of the cells filled only the carved lane is free: still connected."""
    sc = make_scenario(**M, generators=[{**FIELD, "fill": [0.9, 0.95]}])
    for seed in range(6):
        w = sc.resolve(seed)
        assert len(w.obstacles) > 500
        assert connects(w), seed


def test_clutter_without_a_route_would_be_blocked():
    """The same full field with the lane narrower than the robot (route_radii just above
    1 leaves a lane the inflated cylinders close): the free-space check does fail, so the
    test above can fail."""
    sc = make_scenario(**M, generators=[{**FIELD, "fill": [0.97, 0.99], "route_radii": 1.01}])
    assert not all(connects(sc.resolve(s)) for s in range(4))


def test_clutter_family_is_passable_and_deterministic():
    sc = load_scenario(SCENARIOS / "clutter.yaml")
    for seed in range(8):
        assert connects(sc.resolve(seed)), seed
    a, b, c = ([o.start for o in sc.resolve(s).obstacles] for s in (5, 5, 6))
    assert a == b and a != c
    L = shortest_length(sc.resolve(0))                      # the score's reference exists
    assert L is not None and 10.0 <= L < 14.0


def test_doors_are_one_and_a_half_robot_widths_wide():
    sc = load_scenario(SCENARIOS / "doors.yaml")
    r = sc.robot.radius
    for seed in range(6):
        w = sc.resolve(seed)
        walls = w.obstacles
        assert len(walls) in (4, 6) and connects(w)
        for a, b in zip(walls[0::2], walls[1::2]):              # the two halves of a wall
            assert a.height == b.height and 0.1 <= a.height <= 1.2
            gap = abs(b.start[0] - a.start[0]) - (a.width + b.width) / 2
            assert gap == pytest.approx(1.5 * 2 * r)
            assert a.width + b.width + gap == pytest.approx(8.0)    # wall to wall


def test_u_trap_opens_towards_the_robot_across_the_line():
    sc = load_scenario(SCENARIOS / "dead-ends.yaml")
    for seed in range(6):
        w = sc.resolve(seed)
        back, arm1, arm2 = w.obstacles
        assert connects(w)
        mouth = min(arm1.start[1] - arm1.width / 2, arm2.start[1] - arm2.width / 2)
        assert back.start[1] > mouth + 1.4                       # arms reach towards the start
        lo, hi = sorted((arm1.start[0], arm2.start[0]))
        assert lo < 5.0 < hi                                     # the straight line enters it


def test_impossible_layouts_are_clear_errors():
    u = {"kind": "u_trap", "inner_width": [9, 9], "depth": [2, 2], "thickness": 0.2}
    with pytest.raises(ScenarioError, match=r"test.yaml: generators.0: u_trap: no way around"):
        make_scenario(**M, generators=[u]).resolve(0)
    walls = {"kind": "walls", "count": 6, "thickness": [1.0, 2.0], "span": [0.4, 0.6]}
    with pytest.raises(ScenarioError, match=r"generators.0: 6 walls do not fit"):
        make_scenario(**M, generators=[walls]).resolve(0)
    with pytest.raises(ScenarioError, match=r"generators.0.cell: Input should be greater than 0"):
        make_scenario(**M, generators=[{**FIELD, "cell": 0}])
    with pytest.raises(ScenarioError, match=r"people.0.layout.radius: Field required"):
        make_scenario(**M, people=[{"count": 1, "radius": 0.3, "speed": 1.0,
                                    "layout": {"kind": "circle"}}])


@pytest.mark.parametrize("name", FAMILIES)
def test_family_resolves_for_several_seeds_and_runs_a_short_goa_episode(name):
    from services.compose import run_episode

    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    for seed in (1, 2, 3):
        w = sc.resolve(seed)
        assert w.obstacles and connects(w)
    short = sc.model_copy(update={"time_limit": 10 * sc.dt})
    short._source = sc.source
    ep = run_episode(short, seed=2, planner="goa")
    assert ep.result["outcome"] in ("success", "collision", "timeout", "blocked")
    assert ep.result["steps"] <= 10 and math.isfinite(ep.result["path_length"])
