"""Any length unit: robot-relative planner settings, one plug-in front, the goal tolerance
winning over the margin, and the sensor's default minimum range."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner.base import (PLANNERS, OptionsError, Planner, PlannerOptions,
                                   PlannerParams, PlanResult, load_plugins, make_planner,
                                   params_from, register, scale_of, scaled)
from services.planner.core import snap_seeds
from services.sensing.core import SensingCore
from shared import messages as m
from shared.scenario import SensorSpec
from shared.units import RobotScale

from . import sim

load_plugins()
NAMES = ("goa", "pso", "ga", "apf", "neuro-fuzzy", "dwa", "orca", "dstar-lite", "rrt-star")
PAPER = RobotScale(radius=1.5, max_speed=5.0, dt=0.1, unit="cm")     # one step = 0.5 cm


def _models():
    yield "settings", PlannerParams
    for name in NAMES:
        opt = getattr(PLANNERS[name], "Options", None)
        if opt is not None:
            yield name, opt


# --------------------------------------------------------------------------- settings
def test_no_planner_setting_is_an_absolute_length():
    absolute = [f"{who}.{field}" for who, model in _models()
                for field, info in model.model_fields.items()
                if scale_of(model, field) is None and "length unit" in (info.description or "")]
    assert absolute == []


# the former absolute defaults (cm, the paper's robot); every other setting is unit-free
FORMER = {
    "settings": {"lambda1": 0.1, "lambda2": 0.1, "safety_margin": 0.5, "max_cov_inflation": 2.0,
                 "straight_guard": 5.0, "stall_moving_guard": 5.0},
    "apf": {"d_star": 5.0, "eta": 8.0, "rho0": 4.0, "rho_min": 0.05, "guard_margin": 0.2},
    "neuro-fuzzy": {"d_near": 1.0, "d_mid": 3.0, "d_far": 6.0, "range_max": 25.0,
                    "guard_margin": 0.2},
    "dwa": {"accel": 25.0, "clearance_cap": 5.0},
    "orca": {"neighbor_dist": 15.0},
    "dstar-lite": {"cell": 1.0, "cell_pad": 0.5, "lookahead": 2.5, "moving_range": 15.0,
                   "world_margin": 20.0},
    "rrt-star": {"window": 30.0, "range": 3.0, "goal_threshold": 0.5, "resolution": 0.5,
                 "lookahead": 2.5},
}


@pytest.mark.parametrize("who", sorted(FORMER))
def test_relative_defaults_equal_the_former_values_for_the_paper_robot(who):
    model = dict(_models())[who]
    scaled_fields = {f for f in model.model_fields if scale_of(model, f)}
    assert scaled_fields == set(FORMER[who])
    at = model().at(PAPER)
    assert {f: getattr(at, f) for f in scaled_fields} == FORMER[who]   # exactly, no rounding
    in_m = model().at(RobotScale(radius=0.015, max_speed=0.05, dt=0.1, unit="m"))
    for f, v in FORMER[who].items():                                   # the same robot in metres
        power = -1 if f == "lambda2" else 4 if f == "eta" else 1
        assert getattr(in_m, f) == pytest.approx(v * 0.01 ** power, rel=1e-9)


def _scene(k: float):
    """Obstacles (still and moving) near the way, start, goal, fence, scaled by k (1: cm)."""
    obs = [sim.Obs("circle", 26 * k, 25 * k, radius=2.5 * k),
           sim.Obs("box", 34 * k, 31 * k, length=8 * k, width=3 * k, theta=0.5),
           sim.Obs("circle", 30 * k, 42 * k, radius=2 * k, vx=-0.5 * k, vy=-2.0 * k),
           sim.Obs("circle", 45 * k, 30 * k, radius=2.5 * k, vx=-2.0 * k)]
    fence = m.Bounds(xmin=0.0, xmax=100 * k, ymin=0.0, ymax=100 * k)
    return obs, (20 * k, 20 * k), (60 * k, 55 * k), fence


@pytest.mark.parametrize("name", NAMES)
def test_one_set_of_defaults_gives_the_same_motion_in_cm_and_in_m(name):
    runs = []
    for k in (1.0, 0.01):
        obs, start, goal, fence = _scene(k)
        pl = make_planner(name, PlannerParams(swarm_size=20, iterations=3))   # (a smaller swarm)
        runs.append(sim.run(pl, obs, start, goal, steps=30, tolerance=2.0 * k, bounds=fence,
                            R=1.5 * k, vmax=5.0 * k))
    cm, metres = runs
    assert cm.statuses == metres.statuses and cm.steps == metres.steps
    assert cm.statuses.get("optimised", 0) > 0                        # the obstacles shaped it
    # the same path up to float rounding (amplified by the optimisers): 1/50 of a step
    assert np.allclose(np.array(metres.path) * 100.0, np.array(cm.path), rtol=0, atol=0.01)
    assert np.hypot(*np.subtract(cm.path[-1], cm.path[0])) > 1.0      # it did move


def test_goa_with_its_defaults_takes_the_same_path_in_cm_and_in_m_up_to_rounding():
    """The full default swarm, warm-started from the previous choice. A moving obstacle
    beside the way: GOA runs (the straight guard) and often picks the straight step, so
    the next cycle's seeds "previous choice" and "straight" differ by rounding only; they
    are one seed (snap_seeds), else GOA turns that rounding into 1e-3 step differences."""
    runs = []
    for k in (1.0, 0.01):
        obs = [sim.Obs("circle", 20 * k, 30 * k, radius=2 * k, vx=1.0 * k)]
        fence = m.Bounds(xmin=0.0, xmax=100 * k, ymin=0.0, ymax=100 * k)
        runs.append(sim.run(make_planner("goa", PlannerParams()), obs, (20 * k, 20 * k),
                            (60 * k, 55 * k), steps=30, tolerance=2.0 * k, bounds=fence,
                            R=1.5 * k, vmax=5.0 * k))
    cm, metres = runs
    assert cm.statuses == metres.statuses and cm.statuses.get("optimised", 0) > 0
    step = 0.5                                                          # cm
    assert np.allclose(np.array(metres.path) * 100.0, np.array(cm.path), rtol=0, atol=1e-6 * step)


def test_snap_seeds_makes_rounding_twins_exact_copies():
    D = np.array([[0.0, 0.0], [0.6, 0.8], [0.6 + 1e-13, 0.8 - 1e-13], [0.6, 0.79]])
    S = snap_seeds(D)
    assert np.array_equal(S[2], S[1])                                   # twins: one seed
    assert np.array_equal(S[[0, 1, 3]], D[[0, 1, 3]])                   # distinct ones kept


# --------------------------------------------------------------------------- one front
class _LineOptions(PlannerOptions):
    reach: float = scaled(4.0, "steps", "how far it goes per cycle", gt=0.0)
    gain: float = scaled(0.5, "max_speed", "speed", gt=0.0, le=1.0)


def test_a_new_planner_is_one_class_with_one_options_model():
    @register("test-line")
    class LinePlanner(Planner):
        name = "test-line"
        Options = _LineOptions

        def plan(self, now, odom, target, obstacles) -> PlanResult:
            self.rescale(odom)
            cmd = m.VelocityCommand(stamp=now, vx=self.opt.gain, vy=self.opt.reach,
                                    planner=self.name, status="straight")
            return PlanResult(cmd=cmd, debug=m.PlanDebug(stamp=now, planner=self.name,
                                                         mode="straight"))

    try:
        pl = make_planner("test-line", PlannerParams(options={"test-line": {"reach": 2.0}}))
        od = sim.odom((0.0, 0.0), 0, 0.0, R=0.3, vmax=1.0, dt=0.1)
        out = pl.plan(0.0, od, None, None).cmd
        assert (out.vx, out.vy) == pytest.approx((0.5, 0.2))          # 0.5 max_speed, 2 steps
        with pytest.raises(OptionsError, match=r"planner 'test-line': options\.test-line\.gain"):
            make_planner("test-line", PlannerParams(options={"test-line": {"gain": 2.0}}))
    finally:
        PLANNERS.pop("test-line", None)


@pytest.mark.parametrize("name", NAMES)
def test_every_planner_refuses_a_bad_option_with_one_error_type(name):
    with pytest.raises(OptionsError, match=rf"planner '{name}': options\.{name}\.no_such"):
        make_planner(name, PlannerParams(options={name: {"no_such": 1}}))
    with pytest.raises(OptionsError, match=rf"options\.{name}"):
        make_planner(name, {"options": {name: "not a mapping"}})
    with pytest.raises(OptionsError, match="safety_margin"):
        make_planner(name, {"safety_margin": -1.0})


def test_params_from_keeps_the_relative_values_and_names_a_bad_field():
    assert params_from({"safety_margin": 2.0}).safety_margin == 2.0
    with pytest.raises(OptionsError, match="swarm_size"):
        params_from({"swarm_size": 1})


# --------------------------------------------------------------------------- goal first
def _person_beside_the_goal(name: str, goal_first: bool) -> sim.Episode:
    """Metres: a 0.3 m robot at 1 m/s, a standing person (r 0.25 m) 0.3 m from the centre
    of a 0.3 m goal disc: no point of the disc keeps the default margin (one step, 0.1 m)."""
    person = [sim.Obs("circle", 0.3, 0.0, radius=0.25)]
    pl = make_planner(name, PlannerParams(goal_first=goal_first, swarm_size=30))
    return sim.run(pl, person, (-3.0, 0.4), (0.0, 0.0), steps=100, tolerance=0.3,
                   R=0.3, vmax=1.0, dt=0.1)


@pytest.mark.parametrize("name", ["goa", "dwa"])
def test_near_the_goal_the_tolerance_wins_over_the_margin(name):
    ep = _person_beside_the_goal(name, goal_first=True)
    assert ep.success and not ep.collision and ep.min_clearance > 0.0
    stuck = _person_beside_the_goal(name, goal_first=False)          # the margin alone
    assert not stuck.success and stuck.min_clearance >= 0.09


# --------------------------------------------------------------------------- sensing
def _scan_with(spec: SensorSpec, gap: float, R: float = 0.3):
    """A scan of one obstacle whose surface is ``gap`` from the robot's surface (m)."""
    core = SensingCore(spec)
    truth = m.WorldTruth(stamp=0.0, seq=0, unit="m",
                         bounds=m.Bounds(xmin=-5, xmax=5, ymin=-5, ymax=5),
                         robot=m.RobotTruth(x=0.0, y=0.0, radius=R),
                         target=m.TargetTruth(x=3, y=3, tolerance=0.3),
                         obstacles=[m.ObstacleTruth(id=0, shape="circle", x=R + gap + 0.1,
                                                    y=0.0, radius=0.1)])
    return core.scan(truth)


def test_the_default_minimum_range_hides_only_the_robot_itself():
    assert SensorSpec().min_range(1.5) == 0.5                          # paper robot: as before
    scan = _scan_with(SensorSpec(range_max=5.0), gap=0.05)
    assert scan.range_min == pytest.approx(0.1)                        # R / 3
    assert min(scan.ranges) == pytest.approx(0.35)                     # 5 cm from its surface: seen
    old = _scan_with(SensorSpec(range_min=0.5, range_max=5.0), gap=0.05)
    assert not any(math.isfinite(r) for r in old.ranges)               # the former default hid it
