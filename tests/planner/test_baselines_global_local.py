"""The global and local baselines (dstar-lite, rrt-star, dwa, orca) as planner plug-ins:
whole episodes through services.compose.run_episode (world -> sensing -> tracking ->
planner) on small scenarios built here, the common contract (stale inputs, options,
speed cap, odd input), and the algorithms' own pieces (D* Lite repair, ORCA programs,
the dynamic window)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.compose import run_episode
from services.planner.base import OptionsError, PlannerParams, make_planner
from services.planner.baselines import dstar_lite, orca
from services.planner.baselines._grid import Grid, rasterise
from shared import messages as m
from shared.scenario import scenario_from_dict

NAMES = ["dstar-lite", "rrt-star", "dwa", "orca"]
START, GOAL = (8.0, 8.0), (40.0, 40.0)
R, VMAX = 1.5, 5.0


def scenario(obstacles=(), time_limit=30.0):
    """A 50 x 50 cm arena, start (8, 8) -> target (40, 40), a 20 cm laser."""
    return scenario_from_dict({
        "name": "baseline-test", "units": "cm", "seed": 1,
        "bounds": {"xmin": 0, "xmax": 50, "ymin": 0, "ymax": 50}, "dt": 0.1,
        "time_limit": time_limit, "goal_tolerance": 1.0,
        "robot": {"start": list(START), "radius": R, "max_speed": VMAX},
        "target": {"at": list(GOAL)}, "obstacles": list(obstacles),
        "sensor": {"beams": 180, "range_max": 20.0}}, "baseline-test.yaml")


ON_THE_LINE = [{"shape": "circle", "radius": 4.0, "at": [24.0, 24.0]}]
WALL_ACROSS = [{"shape": "rect", "width": 10.0, "height": 3.0, "theta_deg": -45, "at": [24.0, 24.0]}]


def speeds(ep):
    return np.array([math.hypot(vx, vy) for _, vx, vy, _ in ep.commands])


@pytest.mark.parametrize("name", NAMES)
def test_reaches_the_target_in_an_empty_world(name):
    ep = run_episode(scenario(), seed=0, planner=name)
    r = ep.result
    assert r["outcome"] == "success", r
    assert r["path_length"] == pytest.approx(r["straight_distance"], rel=0.05)
    assert speeds(ep).max() <= VMAX


ORCA_AT_A_WALL = pytest.mark.xfail(strict=True, reason=(
    "pure ORCA is a local method without a route: in front of a wall across its straight "
    "line it slides along the wall and stalls near its end; docs/baselines-global-local.md"))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("obstacles", [ON_THE_LINE, WALL_ACROSS], ids=["circle", "wall"])
def test_goes_around_an_obstacle_on_the_straight_line(name, obstacles, request):
    if name == "orca" and obstacles is WALL_ACROSS:
        request.applymarker(ORCA_AT_A_WALL)
    ep = run_episode(scenario(obstacles), seed=0, planner=name)
    r = ep.result
    assert r["outcome"] == "success", r                               # no collision, no timeout
    assert r["min_clearance"] > 0.0
    assert r["path_length"] > r["straight_distance"] + 0.5            # it had to go round
    statuses = {s for *_, s in ep.commands}
    assert "optimised" in statuses and statuses <= {"straight", "optimised", "stale"}
    assert not [e for e in ep.events if e.kind == "error"]
    assert speeds(ep).max() <= VMAX


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_gives_the_same_episode(name):
    sc = scenario(ON_THE_LINE + [{"shape": "circle", "radius": 2.0, "at": [30.0, 12.0],
                                  "motion": {"kind": "constant_velocity", "vx": -1.0, "vy": 2.0}}])
    a = run_episode(sc, seed=3, planner=name)
    b = run_episode(sc, seed=3, planner=name)
    assert a.trajectory == b.trajectory
    assert a.commands == b.commands
    drop = ("plan_ms_p50", "plan_ms_p99", "plan_ms_max", "plan_ms_mean")
    ra = {k: v for k, v in a.result.items() if k not in drop}
    rb = {k: v for k, v in b.result.items() if k not in drop}
    assert ra == rb


# --------------------------------------------------------------------------- contract
def odom(x=10.0, y=10.0, t=5.0, seq=50, vx=0.0, vy=0.0, fence=True):
    return m.Odometry(stamp=t, seq=seq, x=x, y=y, vx=vx, vy=vy, radius=R, max_speed=VMAX, dt=0.1,
                      geofence=m.Bounds(xmin=0, xmax=50, ymin=0, ymax=50) if fence else None)


def target(x=40.0, y=40.0):
    return m.Target(stamp=0.0, x=x, y=y, tolerance=1.0)


def tracks(t, *obs):
    return m.ObstacleList(stamp=t, seq=int(t * 10), obstacles=list(obs))


def circle(i, x, y, r, vx=0.0, vy=0.0):
    return m.TrackedObstacle(id=i, x=x, y=y, vx=vx, vy=vy, radius=r, shape="circle",
                             motion="moving" if (vx or vy) else "static")


@pytest.mark.parametrize("name", NAMES)
def test_stale_or_missing_obstacles_stop_the_robot(name):
    pl = make_planner(name, PlannerParams(stale_after_s=0.5))
    for obs in (None, tracks(4.0)):                                  # none yet; 1 s old
        out = pl.plan(5.0, odom(vx=3.0, vy=1.0), target(), obs)
        assert (out.cmd.vx, out.cmd.vy, out.cmd.status) == (0.0, 0.0, "stale")
    assert any(e.kind == "stale_inputs" for e in
               make_planner(name).plan(5.0, odom(), target(), None).events)
    fresh = pl.plan(5.0, odom(), target(), tracks(4.8))              # 0.2 s old: moves
    assert fresh.cmd.status in ("straight", "optimised") and math.hypot(fresh.cmd.vx, fresh.cmd.vy) > 0


@pytest.mark.parametrize("name", NAMES)
def test_options_are_validated_by_the_planners_own_model(name):
    with pytest.raises(OptionsError, match=rf"planner '{name}': options\.{name}\.bogus"):
        make_planner(name, PlannerParams(options={name: {"bogus": 1.0}}))
    first = next(iter(type(make_planner(name).opt).model_fields))          # a real option is taken
    default = getattr(make_planner(name).opt, first)
    new = default * 2 if not isinstance(default, bool) else not default
    assert getattr(make_planner(name, PlannerParams(options={name: {first: new}})).opt, first) == new
    make_planner(name, PlannerParams(options={"someone-else": {"bogus": 1}}))   # not its entry


@pytest.mark.parametrize("name", NAMES)
def test_odd_inputs_give_a_command_and_no_exception(name):
    pl = make_planner(name)
    ok = {"straight", "optimised", "blocked", "stale", "arrived", "idle"}
    cases = [
        (odom(), None, tracks(5.0)),                                  # no target: idle
        (odom(x=40.0, y=40.5), target(), tracks(5.0)),                # arrived
        (odom(), target(), tracks(5.0, circle(1, 10.5, 10.0, 2.0))),  # robot inside an obstacle
        (odom(), target(80.0, 80.0), tracks(5.0)),                    # target outside the fence
        (odom(fence=False), target(), tracks(5.0, circle(1, 20, 20, 3, 2.0, 2.0))),   # no geofence
        (odom(x=10.0, y=10.0), target(10.0, 12.5), tracks(5.0, circle(1, 10.0, 12.5, 0.5))),  # target on an obstacle
        (odom(vx=5.0), target(), tracks(5.0, *[circle(i, 10 + 3 * math.cos(a), 10 + 3 * math.sin(a), 1.0)
                                                  for i, a in enumerate(np.linspace(0, 6, 12))])),  # boxed in
    ]
    for od, tg, ob in cases:
        out = pl.plan(od.stamp, od, tg, ob)
        assert out.cmd.status in ok and math.hypot(out.cmd.vx, out.cmd.vy) <= VMAX
        assert not [e for e in out.events if e.kind == "error"]       # handled, not caught
        if out.cmd.status in ("blocked", "stale", "arrived", "idle"):
            assert (out.cmd.vx, out.cmd.vy) == (0.0, 0.0)
    assert pl.plan(5.0, odom(), None, tracks(5.0)).cmd.status == "idle"
    assert pl.plan(5.0, odom(x=40.0, y=40.5), target(), tracks(5.0)).cmd.status == "arrived"


# --------------------------------------------------------------------------- D* Lite
def test_dstar_lite_repair_equals_a_fresh_search():
    grid = Grid(0.0, 0.0, 1.0, 30, 30)
    occ = np.zeros(grid.size, bool)
    start, goal = grid.cell_of(np.array([2.5, 2.5])), grid.cell_of(np.array([27.5, 27.5]))
    ds = dstar_lite.DStarLite(grid, occ, start, goal)
    ds.compute_shortest_path(10**6)
    assert ds.g[start] == pytest.approx(25 * math.sqrt(2))          # octile: the diagonal
    rng = np.random.default_rng(0)
    for step in range(4):                                             # the robot moves, cells change
        new = occ.copy()
        new[rasterise(grid, rng.uniform(5, 25, (3, 2)), rng.uniform(1, 4, 3), np.zeros((1, 2)),
                      np.array([[4.0, 1.0]]), np.array([0.3 * step]), 0.0)] = True
        start = grid.cell_of(np.array([2.5 + step, 2.5]))
        new[[start, goal]] = False
        changed = np.flatnonzero(new != occ)
        ds.move_to(start)
        ds.change_cells(changed.tolist(), new[changed].tolist())
        ds.compute_shortest_path(10**6)
        fresh = dstar_lite.DStarLite(grid, new, start, goal)
        fresh.compute_shortest_path(10**6)
        assert ds.g[start] == pytest.approx(fresh.g[start])
        cells = ds.path(10**4)
        assert cells[-1] == goal and not new[cells].any()
        occ = new
    # a cell of the path blocked: the repair expands fewer vertices than a new search
    cell = cells[len(cells) // 2]
    new = occ.copy()
    new[cell] = True
    before = ds.expansions
    ds.change_cells([cell], [True])
    ds.compute_shortest_path(10**6)
    fresh = dstar_lite.DStarLite(grid, new, start, goal)
    fresh.compute_shortest_path(10**6)
    assert ds.g[start] == pytest.approx(fresh.g[start])
    assert ds.expansions - before < fresh.expansions, (ds.expansions - before, fresh.expansions)


def test_rasterise_marks_the_inflated_shapes_only():
    grid = Grid(0.0, 0.0, 0.5, 40, 40)
    occ = rasterise(grid, np.array([[5.0, 5.0]]), np.array([2.0]), np.array([[15.0, 15.0]]),
                    np.array([[3.0, 1.0]]), np.array([math.pi / 2]), 1.0)
    c = grid.centres()
    d_circle = np.hypot(*(c - [5.0, 5.0]).T) - 2.0
    in_box = (np.abs(c[:, 0] - 15.0) <= 1.0 + 1.0) & (np.abs(c[:, 1] - 15.0) <= 3.0 + 1.0)
    assert np.all(occ[d_circle <= 1.0])
    assert not np.any(occ[(d_circle > 1.0) & ~in_box])
    assert occ[grid.cell_of(np.array([15.0, 17.8]))] and not occ[grid.cell_of(np.array([17.3, 15.0]))]


# --------------------------------------------------------------------------- ORCA
def test_orca_program_keeps_every_half_plane_when_feasible():
    rng = np.random.default_rng(1)
    for _ in range(50):
        lines = []
        for _ in range(5):                                            # lines keeping v = 0 allowed
            a = rng.uniform(0, 2 * math.pi)
            n = np.array([math.cos(a), math.sin(a)])
            lines.append((-rng.uniform(0.1, 2.0) * n, np.array([n[1], -n[0]])))
        pref = rng.uniform(-5, 5, 2)
        v = orca.solve(lines, 0, 5.0, pref)
        assert math.hypot(*v) <= 5.0 + 1e-9
        assert all(orca.det(d, p - v) <= 1e-9 for p, d in lines)
        if all(orca.det(d, p - pref) <= 0 for p, d in lines) and math.hypot(*pref) <= 5.0:
            assert np.allclose(v, pref)


def test_orca_takes_full_responsibility_for_a_head_on_obstacle():
    rel = np.array([10.0, 0.0])                                      # obstacle 10 ahead, coming at 2
    line_full = orca.agent_line(rel, np.array([5.0, 0.0]) - np.array([-2.0, 0.0]),
                                np.array([5.0, 0.0]), 4.0, 3.0, 0.1, 1.0)
    line_half = orca.agent_line(rel, np.array([7.0, 0.0]), np.array([5.0, 0.0]), 4.0, 3.0, 0.1, 0.5)
    v_full = orca.solve([line_full], 0, 5.0, np.array([5.0, 0.0]))
    v_half = orca.solve([line_half], 0, 5.0, np.array([5.0, 0.0]))
    # keeping v_full for the horizon, the relative motion stays outside the combined radius
    t = np.linspace(0, 3.0, 301)[:, None]
    gap = np.hypot(*(rel[None] - t * (v_full - np.array([-2.0, 0.0]))[None]).T).min()
    assert gap >= 4.0 - 1e-6
    gap_half = np.hypot(*(rel[None] - t * (v_half - np.array([-2.0, 0.0]))[None]).T).min()
    assert gap_half < 4.0                                             # half the job is not enough


def test_dwa_samples_stay_in_the_dynamic_window_and_the_speed_disc():
    pl = make_planner("dwa", PlannerParams(options={"dwa": {"accel": 2.0, "samples": 7}}))   # 2 max_speed/s
    od = odom(vx=4.5, vy=0.0)
    out = pl.plan(5.0, od, target(), tracks(5.0))
    v = np.array([out.cmd.vx, out.cmd.vy])
    assert np.all(np.abs(v - [4.5, 0.0]) <= 10.0 * 0.1 + 1e-9)       # one period of acceleration
    assert math.hypot(*v) <= VMAX
