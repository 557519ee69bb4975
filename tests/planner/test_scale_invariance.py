"""The six paper scenarios in metres (every length x 0.01, ``units: m``) give every planner,
with its default settings, the same outcome and path length / straight distance (within
1 %) as in cm. Episodes run in process through the whole pipeline (world, sensing,
tracking, planner: services.compose.run_episode), one seed each.

Every service keeps its defaults: the tracker's lengths follow the robot it is given
(TrackingCore.set_robot), the planners' the odometry's robot. Always on: GOA on the
shortest scenario and on mixed20-15 (moving and static obstacles: the one that once
differed, through GOA warm-start seeds apart by rounding only). The full matrix (54 pairs
of episodes, about half an hour on a loaded machine) is ``slow`` and runs only with
``GOANAV_SCALE_MATRIX=1``.
"""
from __future__ import annotations

import os

import pytest

from services.compose import run_episode
from shared.scenario import load_scenario, rescale_scenario

from tests.conftest import SCENARIOS

PLANNERS = ("goa", "pso", "ga", "apf", "neuro-fuzzy", "dwa", "orca", "dstar-lite", "rrt-star")
SHORT_FIRST = ("dynamic-target", "comparison", "static30", "dynamic-target-static30",
               "mixed20-15", "dynamic45")
ALWAYS_ON = (("dynamic-target", "goa"), ("mixed20-15", "goa"))


def test_rescaled_scenario_is_the_same_world_in_metres():
    sc = load_scenario(SCENARIOS / "mixed20-15.yaml")
    m = rescale_scenario(sc, "m")
    assert (m.units, m.dt, m.time_limit, m.seed) == ("m", sc.dt, sc.time_limit, sc.seed)
    assert m.robot.radius == pytest.approx(0.01 * sc.robot.radius)
    assert m.robot.max_speed == pytest.approx(0.01 * sc.robot.max_speed)
    assert m.goal_tolerance == pytest.approx(0.01 * sc.goal_tolerance)
    assert m.sensor.range_max == pytest.approx(0.01 * sc.sensor.range_max)
    a, b = sc.resolve(3), m.resolve(3)
    assert len(a.obstacles) == len(b.obstacles) > 0
    for oa, ob in zip(a.obstacles, b.obstacles):
        assert ob.start == pytest.approx((0.01 * oa.start[0], 0.01 * oa.start[1]), abs=1e-12)
        assert (ob.radius, ob.width) == pytest.approx((0.01 * oa.radius, 0.01 * oa.width))
        assert ob.motion.kind == oa.motion.kind
    assert rescale_scenario(m, "cm").robot.radius == pytest.approx(sc.robot.radius)


def _ratio(r: dict) -> float:
    return r["path_length"] / r["straight_distance"]


def _same_in_metres(scenario: str, planner: str, seed: int = 1) -> None:
    sc = load_scenario(SCENARIOS / f"{scenario}.yaml")
    cm = run_episode(sc, seed=seed, planner=planner).result
    m = run_episode(rescale_scenario(sc, "m"), seed=seed, planner=planner).result
    assert m["outcome"] == cm["outcome"]
    if cm["outcome"] == "success":
        assert _ratio(m) == pytest.approx(_ratio(cm), rel=0.01)
        assert m["arrival_time"] == pytest.approx(cm["arrival_time"], rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("scenario,planner", ALWAYS_ON)
def test_goa_in_metres_as_in_cm(scenario, planner):
    _same_in_metres(scenario, planner)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("GOANAV_SCALE_MATRIX") != "1",
                    reason="the full cm/m matrix: set GOANAV_SCALE_MATRIX=1")
@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("scenario", SHORT_FIRST)
def test_every_planner_in_metres_as_in_cm(scenario, planner):
    if (scenario, planner) in ALWAYS_ON:
        pytest.skip("always-on test above")
    _same_in_metres(scenario, planner)
