"""The PSO, GA, APF and neuro-fuzzy baselines: through the whole lockstep pipeline
(services.compose.run_episode: world -> sensing -> tracking -> planner) on small scenarios
built here, and as planner cores (stale inputs, options, speed cap, the optimisers)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.compose import run_episode
from services.planner.base import PlannerParams, make_planner
from services.planner.baselines import swarm
from services.planner.base import OptionsError
from services.planner.baselines._common import cast_rays, guard_step
from services.planner.baselines.apf import APFPlanner
from services.planner.baselines.neuro_fuzzy import NeuroFuzzyOptions, infer, rule_table
from services.planner.core import GOAPlanner, ObstacleSet
from services.planner.goa import sphere
from shared import messages as m
from shared.scenario import scenario_from_dict
from shared.seeding import stream_rng

from . import sim

BASELINES = ["pso", "ga", "apf", "neuro-fuzzy"]
MAX_SPEED = 5.0
TIMING = ("plan_ms_p50", "plan_ms_p99")


def small_scenario(obstacles=(), name="small") -> object:
    """A 40 x 30 cm area, start (5, 15) -> target (35, 15): 30 cm, about 6 s at 5 cm/s."""
    return scenario_from_dict({
        "name": name, "units": "cm", "seed": 0,
        "bounds": {"xmin": 0, "xmax": 40, "ymin": 0, "ymax": 30},
        "dt": 0.1, "time_limit": 25, "goal_tolerance": 1.0,
        "robot": {"start": [5, 15], "radius": 1.5, "max_speed": MAX_SPEED},
        "target": {"at": [35, 15]},
        "obstacles": list(obstacles),
        "sensor": {"beams": 180, "fov_deg": 360, "range_min": 0.5, "range_max": 15.0},
    }, f"{name}.yaml")


ON_THE_LINE = [{"name": "c", "shape": "circle", "radius": 3.0, "at": [20.0, 15.0]}]


def check_clean_success(ep) -> None:
    r = ep.result
    assert r["outcome"] == "success", (r["outcome"], r)
    assert r["min_clearance"] is None or r["min_clearance"] > 0.0
    speeds = [math.hypot(vx, vy) for _, vx, vy, _ in ep.commands]
    assert max(speeds) <= MAX_SPEED * (1 + 1e-9)
    assert {s for *_, s in ep.commands} <= {"straight", "optimised", "blocked", "stale",
                                            "arrived", "idle"}


# --------------------------------------------------------------------------- episodes
@pytest.mark.parametrize("planner", BASELINES)
def test_reaches_the_target_in_an_empty_world(planner):
    ep = run_episode(small_scenario(name="empty"), seed=0, planner=planner)
    check_clean_success(ep)
    r = ep.result
    assert r["path_length"] < 1.15 * r["straight_distance"]           # nothing to go around
    assert ep.planner == planner
    assert "straight" in {s for *_, s in ep.commands}


@pytest.mark.parametrize("planner", BASELINES)
def test_goes_around_an_obstacle_on_the_straight_line_without_collision(planner):
    ep = run_episode(small_scenario(ON_THE_LINE, name="one"), seed=0, planner=planner)
    check_clean_success(ep)
    ys = np.array([y for _, _, y in ep.trajectory])
    assert np.abs(ys - 15.0).max() > 3.0 + 1.5                        # it did leave the line
    assert "optimised" in {s for *_, s in ep.commands}


@pytest.mark.parametrize("planner", BASELINES)
def test_same_seed_gives_the_same_episode(planner):
    sc = small_scenario(ON_THE_LINE, name="one")
    a = run_episode(sc, seed=4, planner=planner)
    b = run_episode(sc, seed=4, planner=planner)
    assert a.trajectory == b.trajectory and a.commands == b.commands
    ra = {k: v for k, v in a.result.items() if k not in TIMING}
    rb = {k: v for k, v in b.result.items() if k not in TIMING}
    assert ra == rb


def test_options_reach_the_planner_through_the_settings():
    sc = small_scenario(ON_THE_LINE, name="one")
    base = run_episode(sc, seed=0, planner="apf")
    wide = run_episode(sc, seed=0, planner="apf",
                       overrides={"planner": {"options": {"apf": {"rho0": 16.0, "eta": 48.0}}}})   # 8 cm, 30 cm^4/s
    check_clean_success(wide)
    ys_b = np.abs(np.array([y for _, _, y in base.trajectory]) - 15.0).max()
    ys_w = np.abs(np.array([y for _, _, y in wide.trajectory]) - 15.0).max()
    assert ys_w > ys_b                                                # a wider berth


# --------------------------------------------------------------------------- cores
def _odom(p=(10.0, 10.0), t=5.0, seq=50):
    return sim.odom(p, seq, t, m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100))


@pytest.mark.parametrize("planner", BASELINES)
def test_stale_or_missing_obstacles_give_a_zero_stale_command(planner):
    pl = make_planner(planner, PlannerParams(stale_after_s=0.5))
    tgt = m.Target(stamp=5.0, x=60.0, y=10.0, tolerance=1.0)
    res = pl.plan(5.0, _odom(), tgt, None)                            # none received yet
    assert res.cmd.status == "stale" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)
    assert [e.kind for e in res.events] == ["stale_inputs"]
    old = sim.obstacle_list([], 40, 4.0)                              # 1 s older than odometry
    res = pl.plan(5.1, _odom(t=5.1, seq=51), tgt, old)
    assert res.cmd.status == "stale" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)
    assert res.cmd.planner == planner
    fresh = sim.obstacle_list([], 52, 5.2)                            # fresh again: it moves
    res = pl.plan(5.2, _odom(t=5.2, seq=52), tgt, fresh)
    assert res.cmd.status == "straight" and res.cmd.vx > 0.0


@pytest.mark.parametrize("planner", BASELINES)
def test_idle_without_target_and_arrived_within_tolerance(planner):
    pl = make_planner(planner, PlannerParams())
    ol = sim.obstacle_list([], 50, 5.0)
    assert pl.plan(5.0, _odom(), None, ol).cmd.status == "idle"
    res = pl.plan(5.0, _odom(), m.Target(stamp=5.0, x=10.5, y=10.0, tolerance=1.0), ol)
    assert res.cmd.status == "arrived" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)


@pytest.mark.parametrize("planner", BASELINES)
def test_options_refuse_an_unknown_key_and_a_bad_value(planner):
    with pytest.raises(OptionsError, match=rf"options\.{planner}\.no_such_thing"):
        make_planner(planner, PlannerParams(options={planner: {"no_such_thing": 1.0}}))
    bad = {"pso": {"c1": -1.0}, "ga": {"tournament": 0}, "apf": {"rho0": 0.0},
           "neuro-fuzzy": {"d_near": 5.0, "d_mid": 3.0}}[planner]
    with pytest.raises(OptionsError, match=rf"options\.{planner}"):
        make_planner(planner, PlannerParams(options={planner: bad}))
    make_planner(planner, PlannerParams(options={"other-planner": {"x": 1}}))   # not its entry


@pytest.mark.parametrize("planner", BASELINES)
def test_never_commands_above_max_speed_next_to_obstacles(planner):
    pl = make_planner(planner, PlannerParams())
    obs = [sim.Obs("circle", 14.0, 10.0, radius=1.0, vx=-2.0),
           sim.Obs("box", 10.0, 14.0, length=6.0, width=1.0)]
    tgt = m.Target(stamp=0.0, x=30.0, y=30.0, tolerance=1.0)
    for k in range(20):
        res = pl.plan(0.1 * k, sim.odom((10.0, 10.0), k, 0.1 * k), tgt, sim.obstacle_list(obs, k, 0.1 * k))
        assert math.hypot(res.cmd.vx, res.cmd.vy) <= sim.V_MAX * (1 + 1e-9)


# --------------------------------------------------------------------------- PSO / GA
def test_pso_and_ga_are_goa_with_another_optimiser():
    for name, cls in (("pso", swarm.PSOPlanner), ("ga", swarm.GAPlanner)):
        pl = make_planner(name, PlannerParams())
        assert isinstance(pl, cls) and isinstance(pl, GOAPlanner)
        assert cls.optimise is not GOAPlanner.optimise
        assert cls.plan is GOAPlanner.plan and cls.objective is GOAPlanner.objective
        res = sim_plan_around(pl)
        assert res.cmd.status == "optimised" and res.cmd.planner == name
        assert len(res.debug.swarm) == 100 and len(res.debug.fitness) == 100


def sim_plan_around(pl):
    obs = [sim.Obs("circle", 50.0, 50.0, radius=5.0)]
    return pl.plan(0.0, sim.odom((20.0, 50.0), 0, 0.0), m.Target(stamp=0.0, x=80.0, y=50.0, tolerance=1.0),
                   sim.obstacle_list(obs, 0, 0.0))


@pytest.mark.parametrize("fn", [swarm.pso_minimise, swarm.ga_minimise])
def test_the_optimisers_find_a_shifted_sphere_within_the_budget(fn):
    shift = np.array([0.3, -0.6])
    res = fn(lambda X: sphere(X - shift), -np.ones(2), np.ones(2), 60, 20, rng=stream_rng(1, "t"))
    assert np.hypot(*(res.best_x - shift)) < 0.05
    assert res.n_evals <= 60 * 21 and res.positions.shape == (60, 2)
    assert np.all(np.abs(res.positions) <= 1.0)
    assert res.best_f == pytest.approx(float(sphere((res.best_x - shift)[None])[0]))
    assert np.all(np.diff(res.history) <= 0.0)                        # elitist: never worse


@pytest.mark.parametrize("fn", [swarm.pso_minimise, swarm.ga_minimise])
def test_the_optimisers_keep_warm_start_agents_and_skip_infeasible(fn):
    init = np.array([[0.5, 0.5]])
    f = lambda X: np.where(X[:, 0] < 0.0, np.inf, sphere(X - 0.5))   # left half infeasible
    res = fn(f, -np.ones(2), np.ones(2), 20, 0, rng=stream_rng(0, "t"), init=init)
    assert res.best_f == 0.0 and np.allclose(res.best_x, 0.5)         # the seeded optimum
    res = fn(f, -np.ones(2), np.ones(2), 20, 5, rng=stream_rng(0, "t"))
    assert np.isfinite(res.best_f) and res.best_x[0] >= 0.0


# --------------------------------------------------------------------------- APF / fuzzy parts
def test_rays_measure_free_distance_to_circles_boxes_and_walls():
    obs = ObstacleSet.from_message(sim.obstacle_list(
        [sim.Obs("circle", 20.0, 10.0, radius=2.0), sim.Obs("box", 10.0, 20.0, length=4.0, width=2.0)],
        0, 0.0), 0.0)
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    d = cast_rays(np.array([10.0, 10.0]), dirs, obs, 1.0, 0.0, m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100))
    # +x: circle surface at 18, inflated by R = 1 -> 7; +y: box bottom 19, -1 -> 8;
    # -x and -y: the walls at 0, shrunk by R -> 9
    assert d == pytest.approx([7.0, 8.0, 9.0, 9.0])


def test_guard_turns_a_step_that_would_collide_and_stops_when_nothing_is_clear():
    p = np.array([10.0, 10.0])
    wall = ObstacleSet.from_message(sim.obstacle_list([sim.Obs("box", 12.2, 10.0, length=1.0, width=20.0)], 0, 0.0), 0.0)
    v, changed = guard_step(p, np.array([5.0, 0.0]), wall, 1.5, 0.1, 0.2)
    assert changed and v[0] <= 1e-9 and np.hypot(*v) > 0.0           # turned away from the wall
    ring = ObstacleSet.from_message(sim.obstacle_list(
        [sim.Obs("circle", 10.0 + 1.7 * math.cos(a), 10.0 + 1.7 * math.sin(a), radius=0.2)
         for a in np.linspace(0, 2 * math.pi, 24, endpoint=False)], 0, 0.0), 0.0)
    v, changed = guard_step(p, np.array([5.0, 0.0]), ring, 1.5, 0.1, 0.2)
    assert changed and not np.any(v)


def test_apf_is_trapped_head_on_and_the_tangential_escape_gets_it_out():
    obs = [sim.Obs("circle", 50.0, 50.0, radius=4.0)]
    stuck = sim.run(APFPlanner(PlannerParams(options={"apf": {"k_tan": 0.0}})), obs,
                    (50.0, 30.0), (50.0, 70.0), steps=300)
    assert not stuck.success and not stuck.collision                  # the symmetric local minimum
    free = sim.run(APFPlanner(PlannerParams()), obs, (50.0, 30.0), (50.0, 70.0), steps=600)
    assert free.success and not free.collision


def test_fuzzy_rules_steer_away_from_a_near_front_towards_the_freer_side():
    o = NeuroFuzzyOptions()
    t = rule_table(o)
    d_left_free, s1 = infer(np.array([0.5, 20.0, 1.0]), 0.0, o, t)
    d_right_free, _ = infer(np.array([0.5, 1.0, 20.0]), 0.0, o, t)
    assert d_left_free > math.radians(60) and d_right_free < -math.radians(60)
    delta, s2 = infer(np.array([20.0, 20.0, 20.0]), 0.4, o, t)        # all free: head to target
    assert delta == pytest.approx(0.4) and s2 == pytest.approx(1.0) and s1 < s2
