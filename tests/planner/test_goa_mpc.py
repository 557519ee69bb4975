"""goa-mpc: the obstacle model, the route layer, the trajectory planner (in a small
kinematic loop and with the real pipeline)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from shared.scenario import scenario_from_dict
from services.planner.base import make_planner
from services.planner.goa_mpc import GoaMpcOptions, GoaMpcPlanner
from services.planner.obstacles import (Movers, ScanView, StaticPoints, fold, point_sigmas,
                                        segment_points, ttc)
from services.planner.trajectory import horizon_samples
from services.planner.route import Route, RouteConfig


def track(i, x, y, r=1.0, vx=0.0, vy=0.0, shape="circle", length=0.0, width=0.0, theta=0.0,
          pos_var=0.0, vel_var=0.0):
    return m.TrackedObstacle(id=i, x=x, y=y, vx=vx, vy=vy, radius=r, shape=shape, length=length,
                             width=width, theta=theta, pos_cov=[pos_var, 0, 0, pos_var],
                             vel_cov=[vel_var, 0, 0, vel_var],
                             motion="moving" if (vx or vy) else "static")


# --------------------------------------------------------------------------- obstacles
def test_movers_predicted_with_growing_uncertainty():
    msg = m.ObstacleList(stamp=1.0, obstacles=[track(0, 10.0, 0.0, r=1.0, vx=-2.0, pos_var=0.25,
                                                     vel_var=1.0)])
    mv = Movers.from_message(msg, t0=1.5)                       # extrapolated by 0.5 s
    assert mv.c[0] == pytest.approx([9.0, 0.0])
    t = np.array([0.0, 1.0, 2.0])
    infl = mv.inflation(t, k_sigma=2.0, manoeuvre=0.0, cap=100.0)
    assert infl[:, 0] == pytest.approx(2.0 * np.sqrt(0.25 + t ** 2))   # k sqrt(P + V t^2)
    Q = np.zeros((1, 3, 2))                                     # a robot at the origin
    d = mv.sdf(Q, t, infl)
    assert d[0] == pytest.approx([9.0 - 1.0 - infl[0, 0], 7.0 - 1.0 - infl[1, 0],
                                  5.0 - 1.0 - infl[2, 0]])
    assert mv.inflation(t, 2.0, 0.0, cap=1.5).max() == pytest.approx(1.5)


def test_box_distance_and_bounce():
    msg = m.ObstacleList(stamp=0.0, obstacles=[track(0, 0.0, 0.0, shape="box", length=4.0,
                                                     width=2.0, theta=math.pi / 2)])
    mv = Movers.from_message(msg, 0.0)
    Q = np.array([[[0.0, 5.0], [3.0, 0.0]]])                    # box is 2 wide in x, 4 in y
    d = mv.sdf(Q, np.zeros(2), np.zeros((2, 1)))
    assert d[0] == pytest.approx([3.0, 2.0])
    assert fold(np.array([12.0, -3.0]), np.array([0.0, 0.0]), np.array([10.0, 10.0])) == \
        pytest.approx([8.0, 3.0])


def test_ttc_head_on_and_missing():
    p = np.array([[10.0, 0.0], [10.0, 5.0], [0.5, 0.0]])
    w = np.array([[-2.0, 0.0], [-2.0, 0.0], [1.0, 0.0]])
    tau = ttc(p, w, np.array([2.0, 2.0, 2.0]))
    assert tau[0] == pytest.approx(4.0)                         # |10 - 2 t| = 2
    assert math.isinf(tau[1]) and tau[2] == 0.0


def test_static_points_dedupe_and_distance():
    sp = StaticPoints(resolution=0.5)
    assert sp.add(np.array([[1.0, 1.0], [1.1, 1.1], [3.0, 1.0]]), sigma=0.1) == 2
    assert sp.add(np.array([[1.05, 1.05]]), sigma=0.1) == 0     # same cell, no better
    sp.local(np.zeros(2), reach=10.0)
    d = sp.sdf(np.array([[[1.0, 2.0]]]), k_sigma=2.0, upper=5.0)
    assert d[0, 0] == pytest.approx(1.0 - 0.2)
    assert sp.add(np.array([[1.2, 1.2]]), sigma=0.02) == 0      # seen closer: it replaces
    sp.local(np.zeros(2), reach=10.0)
    d = sp.sdf(np.array([[[1.2, 2.0]]]), k_sigma=2.0, upper=5.0)
    assert d[0, 0] == pytest.approx(0.8 - 0.04)
    assert len(segment_points(np.array([[0, 0, 1, 0]]), 0.25)) == 5


def test_points_the_scan_saw_through_are_forgotten():
    """A remembered point with a return behind it (or none, inside the field of view)
    is forgotten; one hidden behind a track, or outside the field of view, is kept."""
    sp = StaticPoints(resolution=0.1)
    sp.add(np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]]), sigma=0.0)
    ring = 5.0 * np.stack([np.cos(np.linspace(-2.0, 2.0, 400)), np.sin(np.linspace(-2.0, 2.0, 400))], 1)
    returns = ring[np.abs(ring[:, 1]) > 1.0]                    # none straight ahead (+x)
    disc = np.array([[0.0, 1.0, 0.3]])                          # a track in front of (0, 2)
    view = ScanView(np.zeros(2), 0.0, returns, disc, bin_w=0.02, half_fov=2.2, range_max=8.0)
    n = sp.forget_seen_free(np.zeros(2), reach=6.0, view=view, tol=0.1, near=0.5)
    kept = {tuple(np.round(q, 1)) for q in sp.array()}
    assert n == 2                                               # ahead (no return) and (0, -2)
    assert kept == {(0.0, 2.0), (-2.0, 0.0)}                    # occluded; behind, out of view


def test_near_static_returns_get_their_own_sigma():
    msg = m.ObstacleList(stamp=0.0, sensor_pose=m.Pose2D(x=0.0, y=0.0), range_max=10.0,
                         static_points=[[1.0, 0.0], [0.0, 4.0]], static_sigma=0.08)
    assert point_sigmas(np.array(msg.static_points), msg) == pytest.approx([0.02, 0.08])


# --------------------------------------------------------------------------- route
def _route(R=1.0):
    return Route(RouteConfig(radius=R, cell=0.5 * R, spread=2.0 * R, refresh_s=0.0))


FENCE = m.Bounds(xmin=0, xmax=40, ymin=0, ymax=20)


def _wall(x, y0, y1, step=0.25):
    ys = np.arange(y0, y1 + 1e-9, step)
    return np.stack([np.full_like(ys, x), ys], 1)


def test_route_goes_round_a_wall_and_replans_when_blocked():
    r = _route()
    p, goal = np.array([5.0, 10.0]), np.array([35.0, 10.0])
    r.update(0.0, p, goal, FENCE, np.zeros((0, 2)), None)
    assert r.value(p[None])[0] == pytest.approx(30.0, rel=0.03)
    wall = _wall(20.0, 4.0, 20.0)                               # a gap only below y = 4
    assert r.update(1.0, p, goal, FENCE, wall, None)            # the route crossed it: replan
    v = r.value(p[None])[0]
    assert v > 30.0 + 8.0                                        # round the end of the wall
    assert r.path[:, 1].min() < 4.0                              # through the gap
    assert r.reachable(p)
    closed = np.concatenate([wall, _wall(20.0, 0.0, 4.0)])
    r.update(2.0, p, goal, FENCE, closed, None)
    assert not r.reachable(p)                                    # no way through: unreachable


def test_route_value_decreases_towards_goal():
    r = _route()
    p, goal = np.array([5.0, 10.0]), np.array([35.0, 10.0])
    r.update(0.0, p, goal, FENCE, _wall(20.0, 4.0, 20.0), None)
    V = r.value(r.path[:-1])
    assert np.all(np.diff(V) < 0.5)                              # monotone along the route (cells)
    assert r.value(goal[None])[0] == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- planner loop
def loop(planner, start, goal, tracks=(), points=(), *, R=1.5, vmax=5.0, dt=0.1,
         steps=400, fence=None, unit="cm", drive="holonomic", tol=2.0, theta=0.0):
    """Integrate the planner's commands (perfect tracking). Returns (path, statuses, events,
    min clearance to the circles / points)."""
    p, th = np.array(start, float), theta
    path, statuses, events = [p.copy()], [], []
    clr = math.inf
    pts = np.asarray(points, float).reshape(-1, 2)
    for k in range(steps):
        t = k * dt
        od = m.Odometry(stamp=t, seq=k, x=float(p[0]), y=float(p[1]), radius=R, max_speed=vmax,
                        dt=dt, geofence=fence, unit=unit, drive=drive, theta=th,
                        max_omega=2.0 if drive == "unicycle" else 0.0)
        tg = m.Target(stamp=t, x=goal[0], y=goal[1], tolerance=tol)
        ol = m.ObstacleList(stamp=t, obstacles=list(tracks), unit=unit,
                            static_points=pts.tolist(), static_sigma=0.0)
        out = planner.plan(t, od, tg, ol)
        statuses.append(out.cmd.status)
        events += out.events
        if out.cmd.status in ("arrived", "blocked"):
            break
        if drive == "unicycle":
            assert out.cmd.frame == "body" and abs(out.cmd.omega) <= 2.0
            th += out.cmd.omega * dt
            p = p + out.cmd.forward * dt * np.array([math.cos(th), math.sin(th)])
        else:
            p = p + dt * np.array([out.cmd.vx, out.cmd.vy])
        for o in tracks:
            clr = min(clr, math.hypot(p[0] - o.x, p[1] - o.y) - o.radius - R)
        if len(pts):
            clr = min(clr, float(np.hypot(*(pts - p[None]).T).min()) - R)
        path.append(p.copy())
    return np.array(path), statuses, events, clr


def test_options_are_validated_by_name():
    with pytest.raises(ValueError, match="options.goa-mpc.knots"):
        GoaMpcPlanner({"options": {"goa-mpc": {"knots": 1}}})
    assert isinstance(make_planner("goa-mpc"), GoaMpcPlanner)
    o = GoaMpcOptions()                                         # 2.4 s for R / v = 0.3 s
    assert horizon_samples(o.horizon_radii * 1.5 / 5.0, 0.1) == 24
    assert horizon_samples(o.horizon_radii * 0.3 / 1.0, 0.25) == 10


def test_free_space_goes_to_the_goal_and_arrives():
    path, st, _, _ = loop(GoaMpcPlanner({}), (10, 10), (40, 30))
    assert st[-1] == "arrived"
    L = np.hypot(*np.diff(path, axis=0).T).sum()
    assert L <= 1.05 * math.hypot(30, 20)


def test_avoids_a_static_disc_and_static_points():
    disc = [track(0, 25.0, 20.0, r=4.0)]
    path, st, _, clr = loop(GoaMpcPlanner({}), (10, 20), (40, 20), tracks=disc)
    assert st[-1] == "arrived" and clr > 0.0
    pts = np.concatenate([_wall(25.0, 12.0, 28.0, 0.3)])        # a wall seen as points
    path, st, _, clr = loop(GoaMpcPlanner({}), (10, 20), (40, 20), points=pts,
                            fence=m.Bounds(xmin=0, xmax=50, ymin=0, ymax=40))
    assert st[-1] == "arrived" and clr > 0.0


def test_u_dead_end_left_via_the_route():
    # a U open towards the robot across the straight line; points as a laser would see it
    U = np.concatenate([_wall(30.0, 10.0, 30.0, 0.3),
                        np.stack([np.arange(18, 30, 0.3), np.full(40, 10.0)], 1),
                        np.stack([np.arange(18, 30, 0.3), np.full(40, 30.0)], 1)])
    path, st, _, clr = loop(GoaMpcPlanner({}), (20, 20), (45, 20), points=U, steps=500,
                            fence=m.Bounds(xmin=0, xmax=60, ymin=0, ymax=40))
    assert st[-1] == "arrived" and clr > 0.0


def test_unreachable_target_ends_blocked_with_event():
    box = np.concatenate([_wall(35.0, 10.0, 30.0, 0.3), _wall(55.0, 10.0, 30.0, 0.3),
                          np.stack([np.arange(35, 55, 0.3), np.full(67, 10.0)], 1),
                          np.stack([np.arange(35, 55, 0.3), np.full(67, 30.0)], 1)])
    path, st, ev, _ = loop(GoaMpcPlanner({}), (10, 20), (45, 20), points=box, steps=50,
                           fence=m.Bounds(xmin=0, xmax=60, ymin=0, ymax=40))
    assert st[-1] == "blocked"
    assert any(e.kind == "blocked" and "unreachable" in e.detail for e in ev)


def test_moves_away_from_a_mover_instead_of_freezing():
    # a mover comes straight at a robot whose target is behind it: the robot must not wait
    mover = track(0, 30.0, 20.0, r=2.0, vx=-3.0)
    pl = GoaMpcPlanner({})
    clr = math.inf
    p = np.array([20.0, 20.0])
    for k in range(40):
        t = k * 0.1
        mv = mover.model_copy(update={"x": 30.0 - 3.0 * t})
        od = m.Odometry(stamp=t, seq=k, x=p[0], y=p[1], radius=1.5, max_speed=5.0, dt=0.1, unit="cm")
        out = pl.plan(t, od, m.Target(stamp=t, x=40.0, y=20.0, tolerance=1.0),
                      m.ObstacleList(stamp=t, obstacles=[mv], unit="cm"))
        p = p + 0.1 * np.array([out.cmd.vx, out.cmd.vy])
        clr = min(clr, math.hypot(p[0] - mv.x + 0.3, p[1] - 20.0) - 3.5)
    assert clr > 0.0


def test_unicycle_knots_give_body_commands():
    path, st, _, _ = loop(GoaMpcPlanner({}), (10, 10), (30, 30), drive="unicycle",
                          theta=-math.pi / 2, steps=400)
    assert st[-1] == "arrived"


def test_same_path_in_cm_and_in_m():
    disc_cm = [track(0, 25.0, 21.0, r=4.0)]
    disc_m = [track(0, 0.25, 0.21, r=0.04)]
    fence_cm = m.Bounds(xmin=0, xmax=50, ymin=0, ymax=40)
    fence_m = m.Bounds(xmin=0, xmax=0.5, ymin=0, ymax=0.4)
    a, sa, _, _ = loop(GoaMpcPlanner({}), (10, 20), (40, 20), tracks=disc_cm, fence=fence_cm)
    b, sb, _, _ = loop(GoaMpcPlanner({}), (0.10, 0.20), (0.40, 0.20), tracks=disc_m, R=0.015,
                       vmax=0.05, fence=fence_m, unit="m", tol=0.02)
    assert sa[-1] == sb[-1] == "arrived"
    n = min(len(a), len(b))
    assert abs(len(a) - len(b)) <= 0.01 * len(a) + 1
    assert np.abs(a[:n] - 100.0 * b[:n]).max() <= 0.01 * 30.0  # within 1 % of the course


# --------------------------------------------------------------------------- real pipeline
@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["static30", "comparison"])
def test_reaches_the_target_in_the_paper_scenarios(scenario):
    from services.compose import run_episode
    ep = run_episode(f"deploy/scenarios/{scenario}.yaml", seed=1, planner="goa-mpc")
    assert ep.outcome.kind == "success", ep.outcome.detail


@pytest.mark.slow
def test_u_dead_end_with_the_real_pipeline():
    from services.compose import run_episode
    sc = scenario_from_dict({
        "name": "u-dead-end", "units": "m", "seed": 1,
        "bounds": {"xmin": 0, "xmax": 8, "ymin": 0, "ymax": 5}, "dt": 0.1, "time_limit": 60,
        "goal_tolerance": 0.2, "robot": {"start": [1.5, 2.5], "radius": 0.15, "max_speed": 0.8},
        "target": {"at": [6.5, 2.5]},
        "obstacles": [   # a U open towards the robot, across the straight line
            {"name": "back", "shape": "rect", "width": 0.2, "height": 2.4, "at": [4.0, 2.5]},
            {"name": "top", "shape": "rect", "width": 1.6, "height": 0.2, "at": [3.3, 3.6]},
            {"name": "bottom", "shape": "rect", "width": 1.6, "height": 0.2, "at": [3.3, 1.4]}],
        "sensor": {"beams": 180, "fov_deg": 360, "range_min": 0.05, "range_max": 4.0,
                   "noise_std": 0.0}})
    ep = run_episode(sc, seed=1, planner="goa-mpc")
    assert ep.outcome.kind == "success", ep.outcome.detail


def test_not_herded_into_a_corner():
    # a mover sweeps diagonally into the corner where the robot stands; the target is
    # behind the mover: fleeing ahead of it into the corner would be a dead end
    fence = m.Bounds(xmin=0, xmax=60, ymin=0, ymax=60)
    pl = GoaMpcPlanner({})
    p = np.array([8.0, 8.0])
    worst_mover, worst_wall = math.inf, math.inf
    for k in range(120):
        t = k * 0.1
        c = np.array([30.0, 30.0]) - 2.5 / math.sqrt(2) * t      # towards the corner, 2.5 cm/s
        mv = track(0, float(c[0]), float(c[1]), r=5.0, vx=-2.5 / math.sqrt(2), vy=-2.5 / math.sqrt(2))
        od = m.Odometry(stamp=t, seq=k, x=p[0], y=p[1], radius=1.5, max_speed=5.0, dt=0.1,
                        geofence=fence, unit="cm")
        out = pl.plan(t, od, m.Target(stamp=t, x=50.0, y=50.0, tolerance=2.0),
                      m.ObstacleList(stamp=t, obstacles=[mv], unit="cm"))
        assert out.cmd.status != "blocked"
        p = p + 0.1 * np.array([out.cmd.vx, out.cmd.vy])
        c_next = c - 0.1 * 2.5 / math.sqrt(2)
        worst_mover = min(worst_mover, float(np.hypot(*(p - c_next))) - 5.0 - 1.5)
        worst_wall = min(worst_wall, float(min(p[0], p[1])) - 1.5)
    assert worst_mover > 0.0 and worst_wall > 0.0
    assert float(np.hypot(p[0] - 50.0, p[1] - 50.0)) < math.hypot(42.0, 42.0) - 10.0   # got past it


def test_a_vanished_mover_is_coasted_then_dropped():
    from shared.units import RobotScale
    pl, sc = GoaMpcPlanner({}), RobotScale(radius=1.5, max_speed=5.0, dt=0.1)
    mv = track(7, 10.0, 0.0, r=1.0, vx=2.0, pos_var=0.1)
    pl.known.remembered(m.ObstacleList(stamp=1.0, obstacles=[mv]), sc, pl.cycle)
    out = pl.known.remembered(m.ObstacleList(stamp=1.5, obstacles=[]), sc, pl.cycle)   # the tracker lost it
    (ghost,) = out.obstacles
    assert (ghost.id, ghost.x) == (7, pytest.approx(11.0))
    assert ghost.pos_cov[0] == pytest.approx(0.1 + (2.0 * 0.5) ** 2)
    assert not pl.known.remembered(m.ObstacleList(stamp=2.5, obstacles=[]), sc, pl.cycle).obstacles  # > 1 s


def test_a_phantom_wall_the_scan_sees_through_is_forgotten():
    """The first scan reports a wall across the way (a mover's returns before the tracker
    called it moving); the next scans see nothing there. The robot forgets the wall and
    drives straight instead of going round it (dynamic45's phantom maze)."""
    pl = GoaMpcPlanner({})
    fence = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
    ys = np.arange(20.0, 80.0, 0.5)
    wall = np.stack([np.full_like(ys, 30.0), ys], 1).tolist()
    p, goal, path = np.array([10.0, 50.0]), (90.0, 50.0), []
    for k in range(260):
        t = 0.1 * k
        od = m.Odometry(stamp=t, seq=k, x=float(p[0]), y=float(p[1]), radius=1.5, max_speed=5.0,
                        dt=0.1, geofence=fence, unit="cm")
        ol = m.ObstacleList(stamp=t, unit="cm", sensor_pose=m.Pose2D(x=float(p[0]), y=float(p[1])),
                            range_max=60.0, static_points=wall if k == 0 else [])
        out = pl.plan(t, od, m.Target(stamp=t, x=goal[0], y=goal[1], tolerance=2.0), ol)
        if out.cmd.status == "arrived":
            break
        p = p + 0.1 * np.array([out.cmd.vx, out.cmd.vy])
        path.append(p.copy())
    assert out.cmd.status == "arrived"
    assert len(pl.points) <= 0.1 * len(wall)                    # at most the wall's ends
    length = float(np.hypot(*np.diff(np.array(path), axis=0).T).sum())
    assert length <= 1.05 * 80.0                                # straight, not round


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_route_prefers_the_way_it_has_seen(scale):
    """A wall with two gaps: the left one a little nearer the straight line. Before any
    scan the route takes the left gap; once a scan has seen the right half free (a
    sensor looking +x, 180 deg) and ``unknown`` makes an unseen cell dearer, it takes the
    right one. Without ``unknown`` a scan changes nothing."""
    R = 1.0 * scale
    fence = m.Bounds(xmin=0, xmax=20 * R, ymin=0, ymax=20 * R)
    xs = np.arange(0.0, 20.0 * R, 0.25 * R)
    wall = np.array([(x, 10.0 * R) for x in xs if not (3 * R <= x <= 6 * R or 13 * R <= x <= 16 * R)])
    p, goal = np.array([9.0 * R, 2.0 * R]), np.array([9.0 * R, 18.0 * R])
    view = ScanView(p, 0.0, np.zeros((0, 2)), np.zeros((0, 3)), 0.02, 0.5 * math.pi, 40.0 * R)
    for unknown, side in ((0.0, "left"), (1.0, "right")):
        rt = Route(RouteConfig(radius=R, cell=0.5 * R, spread=2 * R, world_margin=40 * R,
                               unknown=unknown))
        rt.update(0.0, p, goal, fence, wall, None)
        assert rt.path[np.argmin(np.abs(rt.path[:, 1] - 10 * R)), 0] < 9 * R   # left first
        rt.observe(view)
        rt.update(100.0, p, goal, fence, wall, None)                # refresh: replanned
        at_wall = rt.path[np.argmin(np.abs(rt.path[:, 1] - 10 * R)), 0]
        assert (at_wall > 9 * R) == (side == "right")
