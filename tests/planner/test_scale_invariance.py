"""The six paper scenarios in metres (every length x 0.01, ``units: m``) give every planner,
with its default settings, the same outcome and path length / straight distance (within
1 %) as in cm. Episodes run in process through the whole pipeline (world, sensing,
tracking, planner: services.compose.run_episode), one seed each.

The tracker is given its cm preset expressed in metres (:func:`tracking_in`): these tests
are about the planners and the world; the tracker's own unit handling is tested with it.
Always on: the shortest scenario with GOA. The full matrix (54 pairs of episodes, about
half an hour on a loaded machine) is ``slow`` and runs only with ``GOANAV_SCALE_MATRIX=1``.
"""
from __future__ import annotations

import os

import pytest

from services.compose import run_episode
from services.tracking.core import PRESETS
from shared.scenario import load_scenario, rescale_scenario

from tests.conftest import SCENARIOS

PLANNERS = ("goa", "pso", "ga", "apf", "neuro-fuzzy", "dwa", "orca", "dstar-lite", "rrt-star")
SHORT_FIRST = ("dynamic-target", "comparison", "static30", "dynamic-target-static30",
               "mixed20-15", "dynamic45")
UNITLESS = {"moving_chi2", "static_chi2", "motion_test"}    # the preset's dimensionless entries


def tracking_in(unit: str, per_cm: float) -> dict:
    """The tracker's cm preset with its lengths (speeds, accelerations) in ``unit``
    (``per_cm``: that unit per cm, 0.01 for metres)."""
    return {k: v * per_cm for k, v in PRESETS["cm"].items() if k not in UNITLESS}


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
    m = run_episode(rescale_scenario(sc, "m"), seed=seed, planner=planner,
                    overrides={"tracking": tracking_in("m", 0.01)}).result
    assert m["outcome"] == cm["outcome"]
    if cm["outcome"] == "success":
        assert _ratio(m) == pytest.approx(_ratio(cm), rel=0.01)
        assert m["arrival_time"] == pytest.approx(cm["arrival_time"], rel=0.05)


@pytest.mark.slow
def test_goa_in_metres_as_in_cm():
    _same_in_metres("dynamic-target", "goa")


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("GOANAV_SCALE_MATRIX") != "1",
                    reason="the full cm/m matrix: set GOANAV_SCALE_MATRIX=1")
@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("scenario", SHORT_FIRST)
def test_every_planner_in_metres_as_in_cm(scenario, planner):
    if (scenario, planner) == ("dynamic-target", "goa"):
        pytest.skip("always-on test above")
    _same_in_metres(scenario, planner)
