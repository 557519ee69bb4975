"""The GOA planner core with hand-built obstacle lists and a simple integration of its own
commands (tests/planner/sim.py)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from services.planner import base
from services.planner.base import PlannerParams, PlanResult, make_planner
from services.planner.core import PLANNERS, GOAPlanner, ObstacleSet
from shared import messages as m
from shared.geometry import box_sdf, circle_sdf

from . import sim

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)


def target(x, y, tol=1.0, stamp=0.0):
    return m.Target(stamp=stamp, x=x, y=y, tolerance=tol)


def plan_once(planner, p, goal, obs, t=0.0, seq=0, bounds=B, obs_stamp=None):
    ol = sim.obstacle_list(obs, seq, t if obs_stamp is None else obs_stamp)
    return planner.plan(t, sim.odom(p, seq, t, bounds), target(*goal), ol)


def straight_line_collides(obs, start, goal, steps=400) -> bool:
    """Would a robot driving straight at full speed hit an obstacle? (the test's threat)"""
    p, g = np.array(start, float), np.array(goal, float)
    obs = [sim.Obs(**vars(o)) for o in obs]
    for _ in range(steps):
        d = g - p
        n = np.hypot(*d)
        if n < 1.0:
            return False
        p = p + d / n * min(sim.V_MAX * sim.DT, n)
        for o in obs:
            o.x += o.vx * sim.DT
            o.y += o.vy * sim.DT
        if min(o.sdf(p) for o in obs) < sim.R_ROBOT:
            return True
    return False


# --------------------------------------------------------------------------- modes
def test_goes_straight_when_clear_at_full_speed():
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (10, 10), (60, 10), [sim.Obs("circle", 30, 40, radius=5)])
    assert res.cmd.status == "straight" and res.debug.mode == "straight"
    assert res.cmd.vx == pytest.approx(sim.V_MAX, rel=1e-6) and res.cmd.vy == pytest.approx(0.0)
    assert res.cmd.planner == "goa" and res.cmd.seq == 0 and not res.events


def test_straight_does_not_overshoot_the_target():
    pl = GOAPlanner(PlannerParams())
    res = pl.plan(0.0, sim.odom((49.7, 10), 3, 0.3, B), target(50, 10, tol=0.1),
                  sim.obstacle_list([], 3, 0.3))
    assert res.cmd.status == "straight"
    assert res.cmd.vx * sim.DT == pytest.approx(0.3, rel=1e-6)     # lands on the target


def test_arrived_within_tolerance_stops():
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (50, 50), (50.5, 50), [])
    assert res.cmd.status == "arrived" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)


def test_no_target_is_idle():
    pl = GOAPlanner(PlannerParams())
    res = pl.plan(0.0, sim.odom((5, 5), 0, 0.0, B), None, sim.obstacle_list([], 0, 0.0))
    assert res.cmd.status == "idle" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)


def test_an_obstacle_on_the_segment_switches_to_goa():
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (20, 50), (80, 50), [sim.Obs("circle", 50, 50, radius=5)])
    assert res.cmd.status == "optimised"
    assert len(res.debug.swarm) == 100 and len(res.debug.fitness) == 100
    assert np.hypot(res.cmd.vx, res.cmd.vy) <= sim.V_MAX * (1 + 1e-9)
    assert res.debug.best_fitness is not None and res.debug.best_fitness < 1e6


def test_a_crossing_obstacle_predicted_on_the_segment_prevents_straight():
    pl = GOAPlanner(PlannerParams())
    # static it would be clear; at 3 cm/s it reaches the line when the robot does (t = 2 s,
    # within straight_horizon_s)
    obs = [sim.Obs("circle", 50, 44, radius=3, vy=3.0)]
    res = plan_once(pl, (40, 50), (80, 50), obs)
    assert res.cmd.status == "optimised"
    still = [sim.Obs("circle", 50, 44, radius=3)]
    assert plan_once(GOAPlanner(PlannerParams()), (40, 50), (80, 50), still).cmd.status == "straight"


# --------------------------------------------------------------------------- avoidance runs
def test_gets_around_a_circle_in_the_way_without_touching_it():
    obs = [sim.Obs("circle", 50, 50, radius=6)]
    assert straight_line_collides(obs, (20, 20), (80, 80))
    ep = sim.run(GOAPlanner(PlannerParams(seed=1)), obs, (20, 20), (80, 80), bounds=B, steps=400)
    assert ep.success and not ep.collision
    assert ep.min_clearance >= 0.0
    assert ep.statuses.get("optimised", 0) > 0 and ep.statuses.get("straight", 0) > 0
    assert ep.path_length < 1.3 * np.hypot(60, 60)


def test_avoids_a_moving_obstacle_crossing_its_path():
    obs = [sim.Obs("circle", 50, 32, radius=3, vy=3.0), sim.Obs("box", 65, 75, length=6,
                                                                  width=4, vy=-3.0)]
    assert straight_line_collides(obs, (20, 50), (80, 50))
    ep = sim.run(GOAPlanner(PlannerParams(seed=2)), obs, (20, 50), (80, 50), bounds=B, steps=400)
    assert ep.success and not ep.collision and ep.min_clearance >= 0.0


def test_stops_blocked_when_boxed_in():
    # a closed ring of discs around the robot, 0.3 cm away: inside the 0.5 cm margin
    ring = [sim.Obs("circle", 50 + 3.8 * np.cos(a), 50 + 3.8 * np.sin(a), radius=2.0)
            for a in np.linspace(0, 2 * np.pi, 10, endpoint=False)]
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (50, 50), (80, 50), ring)
    assert res.cmd.status == "blocked" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)
    assert [e.kind for e in res.events] == ["blocked"]
    again = plan_once(pl, (50, 50), (80, 50), ring, t=0.1, seq=1)
    assert again.cmd.status == "blocked" and not again.events       # rate-limited


def test_blocked_when_every_step_collides():
    # the robot already overlaps a large obstacle: no collision-free next position
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (50, 50), (80, 50), [sim.Obs("box", 50, 50, length=20, width=20)])
    assert res.cmd.status == "blocked" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)


def test_moves_out_of_the_margin_when_an_obstacle_intrudes():
    # an obstacle 0.2 cm away (inside the margin), free space behind: recover, not block
    pl = GOAPlanner(PlannerParams())
    res = plan_once(pl, (50, 50), (80, 50), [sim.Obs("circle", 53.7, 50, radius=2.0)])
    assert res.cmd.status == "optimised" and res.debug.mode == "recovery"
    assert res.cmd.vx < 0.0                                          # away from it


def test_never_leaves_the_geofence():
    fence = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
    pl = GOAPlanner(PlannerParams())
    p = np.array([98.0, 50.0])
    for k in range(20):
        od = sim.odom(p, k, 0.1 * k, fence)
        res = pl.plan(0.1 * k, od, target(130, 50), sim.obstacle_list(
            [sim.Obs("circle", 99.0, 60.0, radius=1.0)], k, 0.1 * k))
        p = p + np.array([res.cmd.vx, res.cmd.vy]) * sim.DT
        assert p[0] <= fence.xmax - sim.R_ROBOT + 1e-9


# --------------------------------------------------------------------------- local minima
def test_u_trap_needs_the_escape_and_the_escape_gets_out():
    obs, start, goal = sim.trap("u")
    stuck = sim.run(GOAPlanner(PlannerParams(escape_enabled=False)), obs, start, goal,
                    bounds=B, steps=500)
    assert not stuck.success and not stuck.collision                # trapped in the U
    ep = sim.run(GOAPlanner(PlannerParams()), obs, start, goal, bounds=B, steps=500)
    assert ep.success and not ep.collision and ep.min_clearance >= 0.0


def test_trap_raises_an_info_event():
    obs, start, goal = sim.trap("u")
    pl = GOAPlanner(PlannerParams())
    events = []
    p = np.array(start)
    for k in range(150):
        res = pl.plan(0.1 * k, sim.odom(p, k, 0.1 * k, B), target(*goal), sim.obstacle_list(obs, k, 0.1 * k))
        events += res.events
        p = p + np.array([res.cmd.vx, res.cmd.vy]) * sim.DT
    assert any(e.kind == "info" and "trapped" in e.detail for e in events)


# --------------------------------------------------------------------------- inputs
def test_stale_inputs_stop_the_robot_and_are_reported_rate_limited():
    pl = GOAPlanner(PlannerParams(stale_after_s=0.5, event_period_s=2.0))
    obs = [sim.Obs("circle", 50, 50, radius=5)]
    res = plan_once(pl, (20, 20), (80, 80), obs, t=5.0, seq=50, obs_stamp=4.0)
    assert res.cmd.status == "stale" and (res.cmd.vx, res.cmd.vy) == (0.0, 0.0)
    assert [e.kind for e in res.events] == ["stale_inputs"]
    res2 = plan_once(pl, (20, 20), (80, 80), obs, t=5.1, seq=51, obs_stamp=4.0)
    assert res2.cmd.status == "stale" and not res2.events
    res3 = plan_once(pl, (20, 20), (80, 80), obs, t=7.5, seq=75, obs_stamp=4.0)
    assert [e.kind for e in res3.events] == ["stale_inputs"]
    none = pl.plan(8.0, sim.odom((20, 20), 80, 8.0, B), target(80, 80), None)
    assert none.cmd.status == "stale"
    fresh = plan_once(pl, (20, 20), (80, 80), obs, t=8.1, seq=81, obs_stamp=7.9)
    assert fresh.cmd.status in ("straight", "optimised")


def test_obstacles_are_extrapolated_to_the_odometry_time():
    msg = m.ObstacleList(stamp=1.0, obstacles=[m.TrackedObstacle(id=0, x=10, y=0, vx=2, radius=1)])
    s = ObstacleSet.from_message(msg, 1.5)
    np.testing.assert_allclose(s.cc, [[11.0, 0.0]])
    np.testing.assert_allclose(s.sdf(np.array([[11.0, 3.0]]), np.array([0.0, 1.0])),
                               [[2.0, np.hypot(2, 3) - 1]])


def test_determinism_for_a_seed():
    obs = sim.random_field(3, 20, 10)

    def run(seed):
        pl = GOAPlanner(PlannerParams(seed=seed))
        p, out = np.array([5.0, 5.0]), []
        for k in range(60):
            res = pl.plan(0.1 * k, sim.odom(p, k, 0.1 * k, B), target(95, 95),
                          sim.obstacle_list(obs, k, 0.1 * k))
            out.append((res.cmd.vx, res.cmd.vy, res.cmd.status, tuple(map(tuple, res.debug.swarm))))
            p = p + np.array([res.cmd.vx, res.cmd.vy]) * sim.DT
        return out

    a, b, c = run(4), run(4), run(5)
    assert a == b
    assert [x[3] for x in a if x[3]] != [x[3] for x in c if x[3]]  # other swarms


# --------------------------------------------------------------------------- safety property
obstacle_st = st.builds(
    lambda shape, x, y, size, w, th, vx, vy: sim.Obs(
        shape, x, y, radius=size if shape == "circle" else 0.0,
        length=2 * size if shape == "box" else 0.0, width=w if shape == "box" else 0.0,
        theta=th, vx=vx, vy=vy),
    st.sampled_from(["circle", "box"]), st.floats(40, 60), st.floats(40, 60),
    st.floats(0.5, 6.0), st.floats(0.5, 6.0), st.floats(0, 3.2),
    st.floats(-4, 4), st.floats(-4, 4))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obs=st.lists(obstacle_st, min_size=1, max_size=12),
       goal=st.tuples(st.floats(0, 100), st.floats(0, 100)), seed=st.integers(0, 1000))
def test_never_commands_into_a_predicted_collision(obs, goal, seed):
    pl = GOAPlanner(PlannerParams(seed=seed, iterations=3))
    p = np.array([50.0, 50.0])
    res = plan_once(pl, p, goal, obs)
    v = np.array([res.cmd.vx, res.cmd.vy])
    assert np.hypot(*v) <= sim.V_MAX * (1 + 1e-9)
    if not v.any():
        return
    nxt = p + v * sim.DT
    for o in obs:                                      # obstacle one step ahead: x + v dt
        c = [[o.x + o.vx * sim.DT, o.y + o.vy * sim.DT]]
        if o.shape == "circle":
            d = circle_sdf(nxt, c, [o.radius])[0, 0]
        else:
            d = box_sdf(nxt, c, [[o.length / 2, o.width / 2]], [o.theta])[0, 0]
        assert d - sim.R_ROBOT >= 0.0, (res.cmd.status, res.debug.mode)


# --------------------------------------------------------------------------- registry
def test_registry_by_logical_name():
    assert PLANNERS["goa"] is GOAPlanner
    assert isinstance(make_planner("goa", PlannerParams(swarm_size=10)), GOAPlanner)
    with pytest.raises(KeyError, match="known: .*goa"):
        make_planner("no-such-planner")


def test_a_plugin_registers_by_name():
    @base.register("test-still")
    class Still(base.Planner):
        name = "test-still"

        def __init__(self, settings):
            self.settings = settings

        def plan(self, now, odom, target, obstacles) -> PlanResult:
            return PlanResult(cmd=m.VelocityCommand(stamp=now, seq=odom.seq, vx=0.0, vy=0.0,
                                                    planner=self.name, status="idle"),
                              debug=m.PlanDebug(stamp=now, planner=self.name, mode="idle"))

    try:
        pl = make_planner("test-still", PlannerParams())
        assert pl.plan(0.0, sim.odom((1, 1), 0, 0.0), None, None).cmd.status == "idle"
    finally:
        del base.PLANNERS["test-still"]


def test_settings_objects_with_the_same_names_are_accepted():
    class Obj:
        swarm_size = 12
        lambda1 = 0.5

    pl = GOAPlanner(Obj())
    assert pl.params.swarm_size == 12 and pl.params.lambda1 == 0.5
    assert GOAPlanner({"iterations": 4}).params.iterations == 4
