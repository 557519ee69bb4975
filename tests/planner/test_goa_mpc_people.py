"""goa-mpc among people: tracks lost where the laser does not look (memory.py), the blind
sector as a constraint, and giving way to people walking head-on in a corridor (step
aside, not back away); a gap the route grid lets through but the margin does not is
banned from the route when the robot stalls there. In cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.guard import GuardOptions
from services.planner.memory import MoverMemory
from services.planner.obstacles import blind_cone, blind_depth


def leg(i, x, y, vx, vy=0.0, r=0.045):
    return m.TrackedObstacle(id=i, x=x, y=y, vx=vx, vy=vy, radius=r, motion="moving",
                             pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0])


# --------------------------------------------------------------------------- memory
def _list(stamp, tracks, x=0.0, fov=(-0.75 * math.pi, 0.75 * math.pi)):
    return m.ObstacleList(stamp=stamp, obstacles=tracks, sensor_pose=m.Pose2D(x=x, y=0.0, theta=0.0),
                          range_max=10.0, fov=list(fov))


def test_a_track_lost_behind_the_robot_is_coasted_while_unseen():
    """A person the robot overtook (walking +x at 0.5 behind it) drops out of the list:
    it is predicted on for as long as its prediction stays in the blind sector, far
    longer than the coasting of a track lost in view, and dropped once it would be seen."""
    mem = MoverMemory(coast=0.5, blind_keep=20.0)
    mem.update(_list(0.0, [leg(4, -1.0, 0.0, 0.5)]))
    (ghost,) = mem.update(_list(2.0, [], x=2.0)).obstacles       # 4 coast periods later
    assert (ghost.id, ghost.x) == (4, pytest.approx(-1.0 + 0.5 * 2.0))
    assert ghost.pos_cov[0] == pytest.approx((0.5 * 2.0) ** 2)   # uncertainty grown
    # the robot drives on at 1 m/s: the prediction stays behind it, still unseen
    assert mem.update(_list(4.0, [], x=4.0)).obstacles
    # the robot stops; the prediction catches up into the field of view: dropped
    assert not mem.update(_list(12.0, [], x=4.0)).obstacles


def test_the_memory_says_how_fast_a_mover_lost_in_the_blind_sector_walks():
    """``blind_speed``: the speed of the fastest track coasted in the blind sector now (a
    person who walked into what the laser does not see, and may come back from it at
    that speed); 0 for one lost in view, or once it is dropped."""
    mem = MoverMemory(coast=0.5, blind_keep=20.0)
    mem.update(_list(0.0, [leg(4, -1.0, 0.0, -1.2), leg(5, 3.0, 0.0, 0.3)]))
    mem.update(_list(0.25, []))
    assert mem.blind_speed == pytest.approx(1.2)             # 4 behind, 5 in view (coasted)
    assert not mem.update(_list(30.0, [])).obstacles and mem.blind_speed == 0.0  # dropped
    ahead = MoverMemory(coast=0.5, blind_keep=20.0)
    ahead.update(_list(0.0, [leg(6, 3.0, 0.0, 0.3)]))
    assert ahead.update(_list(0.25, [])).obstacles and ahead.blind_speed == 0.0  # lost in view


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_with_a_mover_lost_behind_slowing_down_costs(scale):
    """The rear term (``w_rear``): with a mover lost in the blind sector at 1.2 x the
    robot's speed, a candidate that slows or stops costs more than one driving on at
    full speed away from the sector (0), by the mean squared shortfall; nothing with no
    such mover, none near the target (the goal fade)."""
    from services.planner.goa_mpc.options import GoaMpcOptions
    from services.planner.goa_mpc.problem import Problem
    R, vmax, dt, J, K = 0.3 * scale, 1.0 * scale, 0.25, 8, 4
    goal = np.array([40.0 * R, 0.0])
    fence = m.Bounds(xmin=-10 * R, xmax=50 * R, ymin=-5 * R, ymax=5 * R)
    mem, exact, route, mv, pred, lim = _points_problem_scene([[0.0, 4.5 * R]], R, vmax, dt, J, K,
                                                             goal, fence)
    on, half, stop = (np.tile([f * vmax, 0.0], (K, 1)) for f in (1.0, 0.5, 0.0))
    U = lim.encode(np.array([on, half, stop]))
    cone = blind_cone(_list(0.0, []))
    f = {}
    for rear, w in ((0.0, 1.0), (1.2 * vmax, 0.0), (1.2 * vmax, 1.0)):
        pb = Problem(opt=GoaMpcOptions(w_rear=w), lim=lim, R=R, T=J * dt, goal=goal, fence=fence,
                     movers=mv, pred=pred, points=mem, route=route, cone=cone, rear_speed=rear)
        f[rear, w] = pb.cost(U)
    assert f[0.0, 1.0] == pytest.approx(f[1.2 * vmax, 0.0], abs=0.0)   # no lost mover: off
    extra = f[1.2 * vmax, 1.0] - f[1.2 * vmax, 0.0]
    assert extra[0] == pytest.approx(0.0, abs=1e-6)
    assert 0.0 < extra[1] < extra[2] == pytest.approx(1.0, rel=1e-2)
    near = Problem(opt=GoaMpcOptions(w_rear=1.0), lim=lim, R=R, T=J * dt, goal=np.zeros(2),
                   fence=fence, movers=mv, pred=pred, points=mem, route=route, cone=cone,
                   rear_speed=1.2 * vmax)
    assert near.rear_shortfall(*near.cost(U, full=True)[1:3])[2] == 0.0   # at the target


def test_a_track_lost_in_view_or_with_an_all_round_sensor_is_dropped_after_coasting():
    for fov in ((-0.75 * math.pi, 0.75 * math.pi), (-math.pi, math.pi)):
        mem = MoverMemory(coast=0.5, blind_keep=20.0)
        ahead = 1.0 if fov[1] < math.pi else -1.0                 # in view / behind, 360 deg
        mem.update(_list(0.0, [leg(2, 3.0 * ahead, 0.0, 0.2 * ahead)], fov=fov))
        assert mem.update(_list(0.4, [], fov=fov)).obstacles      # within the coast
        assert not mem.update(_list(1.0, [], fov=fov)).obstacles  # the sensor would see it


def _view(returns, x=0.0, scale=1.0):
    """What a 270 deg scan from (x, 0) saw: its returns (a wall at y = 2 scale from x - 5
    to x + 5 scale, one point every 0.02 scale), no track."""
    from services.planner.obstacles import ScanView
    E = np.asarray(returns, float).reshape(-1, 2)
    return ScanView(np.array([x, 0.0]), 0.0, E, np.zeros((0, 3)), 0.01, 0.75 * math.pi,
                    10.0 * scale)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_a_coasted_track_the_scan_saw_through_is_dropped_at_once(scale):
    """A leg track lost in view is coasted, unless the newest scan saw past where it is
    predicted (the beams there went on to the wall behind): then it is gone at once. A
    track predicted behind the wall (no beam went past it) is still coasted."""
    wall = np.stack([np.arange(-5.0, 5.0, 0.02) * scale, np.full(500, 2.0 * scale)], axis=1)
    lost = [leg(7, 0.5 * scale, 1.0 * scale, 0.0, 0.4 * scale),       # in front of the wall
            leg(8, 0.5 * scale, 2.6 * scale, 0.0, 0.4 * scale)]       # behind it
    for view, kept in ((None, {7, 8}), (_view(wall, scale=scale), {8})):
        mem = MoverMemory(coast=0.5, blind_keep=20.0)
        mem.update(_list(0.0, lost))
        out = mem.update(_list(0.25, []), view, near=0.3 * scale).obstacles
        assert {t.id for t in out} == kept


def test_a_young_moving_track_stays_where_seen_with_its_speed_as_uncertainty():
    """A leg track moving at 1.2 after two detections is not extrapolated along that
    heading (it may be a swing leg): it stays put, its speed squared added to its velocity
    variance; from ``velocity_hits`` detections on its velocity is followed."""
    from services.planner.obstacles import Movers
    young = leg(3, 2.0, 0.0, -1.2).model_copy(update={"hits": 2})
    old = young.model_copy(update={"id": 4, "hits": 3})
    unsaid = young.model_copy(update={"id": 5, "hits": 0})        # the producer did not say
    msg = _list(0.0, [young, old, unsaid])
    mv = Movers.from_message(msg, 0.5, velocity_hits=3)
    assert mv.v.tolist() == [[0.0, 0.0], [-1.2, 0.0], [-1.2, 0.0]]
    assert mv.c.tolist() == [[2.0, 0.0], [pytest.approx(1.4), 0.0], [pytest.approx(1.4), 0.0]]
    assert mv.var_v.tolist() == [pytest.approx(1.44), 0.0, 0.0]
    assert Movers.from_message(msg, 0.5).v[0].tolist() == [-1.2, 0.0]             # 0: off


# --------------------------------------------------------------------------- blind sector
def test_blind_cone_of_a_270_degree_laser():
    pose = m.Pose2D(x=0.0, y=0.0, theta=0.0)
    msg = m.ObstacleList(stamp=0.0, sensor_pose=pose, range_max=10.0,
                         fov=[-0.75 * math.pi, 0.75 * math.pi])
    axis, half = blind_cone(msg)
    assert (math.cos(axis), half) == (pytest.approx(-1.0), pytest.approx(0.25 * math.pi))
    d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 1.0]])
    assert blind_depth(d, (axis, half)) == pytest.approx([math.sin(0.25 * math.pi), 0, 0, 0])
    assert blind_cone(msg.model_copy(update={"fov": [-math.pi, math.pi]})) is None
    assert blind_cone(msg.model_copy(update={"fov": []})) is None      # the list does not say


# --------------------------------------------------------------------------- closed loop
def _legs(s: float, x0: float, y: float, direction: float, step: float, spacing: float,
          leg_r: float, ids: tuple[int, int]) -> list:
    """The two legs of a person who has walked s from x0 along +x (direction 1) or -x
    (-1): the stance leg stays, the swing leg travels at twice the walking speed; they
    swap every ``step`` (docs/world.md, people's legs). Velocities per unit walking speed."""
    n = math.floor(s / step)
    stance = x0 + direction * (n + 0.5) * step
    swing = x0 + direction * ((n - 0.5) * step + 2.0 * (s - n * step))
    xs = [(stance, 0.0), (swing, 2.0 * direction)] if n % 2 == 0 else [(swing, 2.0 * direction), (stance, 0.0)]
    return [(i, x, y + (k - 0.5) * spacing, v, leg_r) for k, (i, (x, v)) in enumerate(zip(ids, xs))]


def _corridor_walk(scale: float, unit: str, people: list[tuple[float, float, float]],
                   turns: bool = False):
    """A robot (R = 0.3 scale, 1 scale/s) from x = 4 R to x = 26 R along the middle of a
    corridor 10 R wide; people (x0, y, direction), lengths in R, each two legs (docs/world.md)
    walking at 0.9 x the robot's speed; the laser sees 270 deg about +x, the planner gets
    every leg as a track with its velocity now. Returns the robot's path, the least
    clearance to a leg over the swept motion, and the longest backward step (scene unit).
    ``turns``: the base turns its heading (max_omega = max_speed / R) by the command's
    omega and the laser turns with it (goa_mpc/look.py)."""
    R, vmax, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=30.0 * R, ymin=0.0, ymax=10.0 * R)
    goal = np.array([26.0 * R, 5.0 * R])
    pl = GoaMpcPlanner({"seed": 1})
    p = np.array([4.0 * R, 5.0 * R])
    u = 0.9 * vmax
    worst, back, path = math.inf, 0.0, [p.copy()]
    fov = [-0.75 * math.pi, 0.75 * math.pi]
    theta, headings = 0.0, []
    for k in range(100):
        t = k * dt
        legs = [g for j, (x0, y, d) in enumerate(people)
                for g in _legs(u * t, x0 * R, y * R, d, 1.0 * R, 0.67 * R, 0.15 * R, (2 * j, 2 * j + 1))]
        tracks = [leg(i, x, y, v * u, r=r) for i, x, y, v, r in legs]
        od = m.Odometry(stamp=t, seq=k, x=float(p[0]), y=float(p[1]), radius=R, max_speed=vmax,
                        dt=dt, geofence=fence, unit=unit, theta=theta,
                        max_omega=vmax / R if turns else 0.0)
        msg = m.ObstacleList(stamp=t, obstacles=tracks, unit=unit, range_max=30.0 * R, fov=fov,
                             sensor_pose=m.Pose2D(x=float(p[0]), y=float(p[1]), theta=theta))
        out = pl.plan(t, od, m.Target(stamp=t, x=float(goal[0]), y=float(goal[1]), tolerance=R), msg)
        p0 = p.copy()
        p = p + dt * np.array([out.cmd.vx, out.cmd.vy])
        theta += dt * out.cmd.omega
        headings.append(theta)
        path.append(p.copy())
        back = max(back, p0[0] - p[0])
        for i, x, y, v, r in legs:                         # swept: start and end of the step
            for a in (0.0, 0.5, 1.0):
                q = p0 + a * (p - p0)
                worst = min(worst, math.hypot(q[0] - x - a * dt * v * u, q[1] - y) - R - r)
        if out.cmd.status == "arrived":
            break
    return np.array(path), worst, back, goal, np.array(headings)


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_gives_way_to_two_people_walking_head_on(scale, unit):
    """Two people side by side come head-on: the robot steps aside into the free lane and
    lets them pass, instead of backing away into what it cannot see (before: 0.6 R
    backward steps)."""
    path, worst, back, goal, _ = _corridor_walk(scale, unit, [(20.0, 3.5, -1.0), (20.0, 6.5, -1.0)])
    R = 0.3 * scale
    assert worst > 0.0                                     # never touches a leg
    assert back < 0.25 * R                                 # no backing into the blind sector
    assert float(np.hypot(*(path[-1] - goal))) <= R        # and on to the target


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_with_the_laser_turned_to_see_behind_it_still_gives_way_aside(scale, unit):
    """The same walk with a base that turns its laser (look.py): the heading leaves +x to
    look behind (the blind sector faces a wall), and the robot still steps aside rather
    than backing away along its way (look_way), untouched, on to the target."""
    path, worst, back, goal, th = _corridor_walk(scale, unit, [(20.0, 3.5, -1.0), (20.0, 6.5, -1.0)],
                                                 turns=True)
    R = 0.3 * scale
    assert np.abs(np.cos(th)).min() < math.cos(math.radians(60.0))   # it looked aside
    assert worst > 0.0 and back < 0.25 * R
    assert float(np.hypot(*(path[-1] - goal))) <= R



# --------------------------------------------------------------------------- route ban
@pytest.mark.parametrize("R, unit", [(0.25, "m"), (1.5, "cm")])
def test_a_gap_the_grid_lets_through_but_the_margin_does_not_is_banned(R, unit):
    """A wall across the straight line with a gap exactly one robot width wide (2 R) on
    the straight line, open on the route grid (optimistic by half a cell) but closed by
    the static margin, and a wide opening far to one side. The robot, stalled at the gap
    for a horizon, bans the gap's cells and goes round through the opening."""
    from tests.planner.test_goa_mpc import loop
    ys = np.arange(0.0, 40.0 * R + 1e-9, 0.25 * R)
    keep = (np.abs(ys - 20.0 * R) >= 1.0 * R) & (ys < 32.0 * R)  # gap 2 R at y = 20 R; open above 32 R
    wall = np.c_[np.full(keep.sum(), 20.0 * R), ys[keep]]
    fence = m.Bounds(xmin=0.0, xmax=40.0 * R, ymin=0.0, ymax=40.0 * R)
    vmax = 2.0 * R
    path, st, _, clr = loop(GoaMpcPlanner({}), (8.0 * R, 20.0 * R), (32.0 * R, 20.0 * R),
                            points=wall, R=R, vmax=vmax, dt=0.1, steps=1200, fence=fence,
                            unit=unit, tol=R)
    assert st[-1] == "arrived" and clr > 0.0
    assert path[:, 1].max() > 32.0 * R                            # round through the opening


def test_a_unicycle_is_offered_arcs_aside_that_end_stopped():
    """The initial agents of a unicycle include arcs at full speed turning either way for
    one or two knots and then stopped (its way to step aside and wait)."""
    R, vmax = 0.3, 1.0
    pl = GoaMpcPlanner({"seed": 1})
    od = m.Odometry(stamp=0.0, seq=0, x=1.0, y=1.5, radius=R, max_speed=vmax, dt=0.25,
                    geofence=m.Bounds(xmin=0, xmax=10, ymin=0, ymax=3), unit="m",
                    drive="unicycle", theta=0.0, max_omega=2.0)
    msg = m.ObstacleList(stamp=0.0, obstacles=[], unit="m")
    out = pl.plan(0.0, od, m.Target(stamp=0.0, x=9.0, y=1.5, tolerance=R), msg)
    assert out.cmd.frame == "body" and abs(out.cmd.omega) <= 2.0
    cost, init, _ = pl.last
    K = init.shape[1] // 2
    X = init.reshape(len(init), K, 2)                  # encoded knots in [-1, 1]: (v, omega)
    forward = X[..., 0] > 0.99                         # full speed (encoded 1)
    stopped = np.isclose(X[..., 0], 2 * 0.3 / 1.3 - 1)   # v = 0 in [-0.3 vmax, vmax]
    arcs = [k for k in range(len(X)) if forward[k, 0] and stopped[k, -1] and abs(X[k, 0, 1]) > 0.4]
    turns = {float(np.sign(X[k, 0, 1])) for k in arcs}
    assert len(arcs) >= 4 and turns == {-1.0, 1.0}


# --------------------------------------------------------------------------- exact returns
@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_returns_are_kept_as_they_are_beside_the_cell_memory(scale):
    """Two returns in one memory cell (R / 4): the cell keeps the better-seen one, so a
    wall's corner can go missing by up to a cell; with ``exact_returns`` the planner also
    keeps the returns as they are (what the command guard checks), and the nearer one
    counts. Once the laser no longer looks there (behind), it is still known."""
    from shared.units import RobotScale
    from services.planner.goa_mpc.knowledge import Knowledge
    from services.planner.goa_mpc.options import GoaMpcOptions
    from services.planner.obstacles import Movers
    R = 0.3 * scale
    sc = RobotScale(radius=R, max_speed=1.0 * scale, dt=0.25)
    near, far = [1.0 * R, 0.05 * R], [1.0 * R + 0.2 * R, 0.2 * R]          # one cell of R / 4
    pose = m.Pose2D(x=0.0, y=0.0, theta=0.0)
    msg = m.ObstacleList(stamp=0.0, unit="m", sensor_pose=pose, range_max=30.0 * R,
                         fov=[-0.75 * math.pi, 0.75 * math.pi], static_points=[far, near],
                         static_sigma=0.0)
    for exact in (False, True):
        kn = Knowledge(GoaMpcOptions(exact_returns=exact))
        kn.static(msg, Movers.empty(), sc, np.zeros(2), cycle=1)
        assert len(kn.points) == 1
        if exact:
            kn.exact.local(np.zeros(2), 10.0 * R)
            d = kn.exact.sdf(np.array([[0.0, 0.05 * R]]), 10.0 * R)[0]
            assert d == pytest.approx(1.0 * R)                  # the nearer return, exactly
            later = msg.model_copy(update={"stamp": 0.25, "static_points": [],
                                           "sensor_pose": m.Pose2D(x=3.0 * R, y=0.0, theta=0.0)})
            kn.static(later, Movers.empty(), sc, np.array([3.0 * R, 0.0]), cycle=2)
            assert len(kn.exact.points) == 2                    # behind the robot now: kept


def _points_problem_scene(pts, R, vmax, dt, J, K, goal, fence):
    """What a goa-mpc Problem needs around a robot at rest at the origin with static
    returns ``pts`` and no mover: (memory, exact returns, route, movers, prediction, limits)."""
    from services.planner.goa_mpc.problem import Limits
    from services.planner.obstacles import ExactPoints, Movers, StaticPoints
    from services.planner.route import Route, RouteConfig

    p = np.zeros(2)
    mem = StaticPoints(0.25 * R)
    mem.add(np.asarray(pts, float), 0.0)
    mem.local(p, 20 * R)
    exact = ExactPoints(np.asarray(pts, float))
    exact.local(p, 20 * R)
    route = Route(RouteConfig(radius=R, cell=0.5 * R, spread=2 * R, world_margin=40 * R))
    route.update(0.0, p, goal, fence, mem.array(), None)
    t = dt * np.arange(1, J + 1)
    mv = Movers.empty()
    pred = mv.predict(t, np.zeros((J, 0)), fence).prune(p, vmax * t, R)
    lim = Limits(K=K, J=J, dt=dt, uni=False, speed=vmax, vmax=vmax, wmax=1.0, vmin=0.0, p=p,
                 v0=np.zeros(2), theta=0.0, omega=0.0, max_accel=0.0)
    return mem, exact, route, mv, pred, lim


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_no_plan_the_command_guard_would_refuse(scale):
    """A return B just beyond the robot's surface (0.02 R) shares a memory cell with a
    return A farther away, and the cell keeps A: a slow creep towards B keeps the
    memory's clearance, yet the guard (margin 0.05 R, or no closer than now) would stop
    it, for good. With ``exact_returns`` that creep breaks the constraint; moving away
    does not."""
    from services.planner.goa_mpc.options import GoaMpcOptions
    from services.planner.goa_mpc.problem import Problem
    R, vmax, dt, J, K = 0.3 * scale, 1.0 * scale, 0.25, 4, 2
    A, B = np.array([1.24 * R, 0.2 * R]), np.array([1.02 * R, 0.0])
    goal = np.array([0.0, 20.0 * R])
    fence = m.Bounds(xmin=-10 * R, xmax=10 * R, ymin=-10 * R, ymax=30 * R)
    mem, exact, route, mv, pred, lim = _points_problem_scene([A, B], R, vmax, dt, J, K, goal, fence)
    assert len(mem) == 1 and mem.array()[0] == pytest.approx(A)   # the cell kept A
    creep, away = np.tile([0.02 * vmax, 0.0], (K, 1)), np.tile([-0.02 * vmax, 0.0], (K, 1))
    U = lim.encode(np.array([creep, away]))
    for on in (False, True):
        opt = GoaMpcOptions(exact_returns=on)
        pb = Problem(opt=opt, lim=lim, R=R, T=J * dt, goal=goal, fence=fence, movers=mv, pred=pred,
                     points=mem, route=route, cone=None, exact=exact if on else None)
        viol = pb.cost(U, full=True)[3]
        assert viol[1] == 0.0                                      # away: fine either way
        assert (viol[0] > 0.0) == on                               # the creep: only with the guard's points


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_no_plan_the_guard_refuses_between_its_samples(scale, unit):
    """A door's corner C beside the way, just beyond the guard's margin now: a command
    that passes it keeps the clearance at the end of the period (the first sample) but
    not a quarter of the way along, where the guard (4 points per period) checks too and
    stops the robot (doors seed 41: 50 s standing in a door, timeout). The planner checks
    the exact returns at the guard's points of the first period: the command breaks the
    constraint; checked at the first sample alone (1 point per period) it did not."""
    from services.planner.guard import CommandGuard
    from services.planner.goa_mpc.options import GoaMpcOptions
    from services.planner.goa_mpc.problem import Problem
    R, vmax, dt, J, K = 0.25 * scale, 0.5 * scale, 0.1, 4, 2
    C = np.array([1.04 * R, 0.1 * R])
    goal = np.array([0.0, 20.0 * R])
    v = np.array([0.0, 2.2 * R])                                 # 0.22 R in the period
    fence = m.Bounds(xmin=-10 * R, xmax=10 * R, ymin=-10 * R, ymax=30 * R)
    od = m.Odometry(stamp=0.0, seq=0, x=0.0, y=0.0, radius=R, max_speed=vmax, dt=dt,
                    geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, unit=unit, static_points=[C.tolist()])
    cmd = m.VelocityCommand(stamp=0.0, vx=float(v[0]), vy=float(v[1]))
    guarded, _ = CommandGuard().check(cmd, od, msg)
    assert guarded.vy < cmd.vy                                   # the guard refuses it
    mem, exact, route, mv, pred, lim = _points_problem_scene([C], R, vmax, dt, J, K, goal, fence)
    U = lim.encode(np.array([np.tile(v, (K, 1))]))
    first_exact = {}
    for S in (1, 4):
        pb = Problem(opt=GoaMpcOptions(static_margin_radii=0.0, static_k_sigma=0.0), lim=lim,
                     R=R, T=J * dt, goal=goal, fence=fence, movers=mv, pred=pred, points=mem,
                     route=route, cone=None, exact=exact,
                     guard_opt=GuardOptions(samples_per_step=S))
        first_exact[S] = pb.cost(U, full=True)[3][0]
    assert first_exact[1] == 0.0 < first_exact[4]


def test_the_planner_checks_with_the_guard_s_own_margin_and_points():
    """goa-mpc reads the command guard's margin and points per period from the planner
    service's ``guard.*`` settings (one place), and its options no longer copy them."""
    from services.compose import planner_settings
    from services.planner.base import OptionsError, make_planner

    st = planner_settings(1, "goa-mpc", {"planner": {"guard": {"margin_radii": 0.2,
                                                               "samples_per_step": 6}}})
    pl = make_planner("goa-mpc", st)
    assert (pl.guard_opt.margin_radii, pl.guard_opt.samples_per_step) == (0.2, 6)
    assert make_planner("goa-mpc", planner_settings(1, "goa-mpc", {})).guard_opt == GuardOptions()
    bad = planner_settings(1, "goa-mpc", {"planner": {"options": {"goa-mpc": {"guard_margin_radii": 0.2}}}})
    with pytest.raises(OptionsError, match="guard_margin_radii"):
        make_planner("goa-mpc", bad)


def test_the_rear_term_needs_a_blind_sector_wider_than_the_beams():
    """The rear term's speed: the memory's lost mover's with a 270 deg laser; none with a
    360 deg one whose field stops one beam short of the circle (fov [-pi, pi - 1 deg]: a
    gap of one beam, narrower than the robot at the horizon's reach, asin(R / (v T)) =
    asin(1/8) for the 8 R horizon), none with an all-round field or no memory yet."""
    from services.planner.goa_mpc.problem import rear_speed
    mem = MoverMemory(coast=0.5, blind_keep=20.0)
    mem.update(_list(0.0, [leg(4, -1.0, 0.0, -1.2)]))
    mem.update(_list(0.25, []))
    least = math.asin(1.0 / 8.0)
    wide = blind_cone(_list(0.0, []))
    gap = blind_cone(_list(0.0, [], fov=(-math.pi, math.pi - math.radians(1.0))))
    assert gap is not None and rear_speed(gap, least, mem) == 0.0
    assert rear_speed(wide, least, mem) == pytest.approx(1.2)
    assert rear_speed(None, least, mem) == 0.0 and rear_speed(wide, least, None) == 0.0
