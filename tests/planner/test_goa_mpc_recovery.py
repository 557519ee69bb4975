"""goa-mpc in recovery (no candidate keeps the margin): infeasible candidates ranked by
their time-weighted violation, the soonest weighing most (problem.violation_weights).
In cm and in m."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import messages as m
from services.planner.goa_mpc import GoaMpcPlanner
from services.planner.goa_mpc.problem import violation_weights


def _problem(scale: float, unit: str):
    """One cycle's problem (R = 0.3 scale, 1 scale/s, dt 0.25 s) in a corridor 10 R wide:
    a standing leg 0.9 R ahead and 1.5 R to the right of the robot, and a person (two
    legs) walking head-on from 10 R ahead at 0.9 x the robot's speed."""
    R, v, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=40.0 * R, ymin=0.0, ymax=10.0 * R)

    def leg(i, x, y, vx):
        return m.TrackedObstacle(id=i, x=x * R, y=y * R, vx=vx, radius=0.15 * R, motion="moving",
                                 hits=10, pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0])

    tracks = [leg(0, 4.9, 3.5, 0.0), leg(1, 14.0, 4.7, -0.9 * v), leg(2, 14.0, 5.3, -0.9 * v)]
    od = m.Odometry(stamp=0.0, seq=0, x=4.0 * R, y=5.0 * R, radius=R, max_speed=v, dt=dt,
                    geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, obstacles=tracks, unit=unit, range_max=30.0 * R,
                         fov=[-math.pi, math.pi], sensor_pose=m.Pose2D(x=4.0 * R, y=5.0 * R))
    pl = GoaMpcPlanner({"seed": 1})
    pl.plan(0.0, od, m.Target(stamp=0.0, x=36.0 * R, y=5.0 * R, tolerance=R), msg)
    return pl.last[0].__self__, R, v


def test_violation_weights_are_a_time_constant_not_a_per_sample_discount():
    """The weights fall with time in seconds, not per sample: at dt 0.25 and 0.1 s the
    ratio of the weights of two times is the same (the old gamma^j fell 2.5 times faster
    per second at dt 0.1 s); the first sample weighs 1; never 0."""
    w1, w2 = violation_weights(10, 0.25, 0.3)[0], violation_weights(25, 0.1, 0.3)[0]
    assert np.all(np.diff(w1) < 0) and w1[0] == 1.0 == w2[0] and w1.min() > 0.0
    r1 = w1[1::2] / w1[1]                                       # t = 0.5, 1, ... 2.5 s
    r2 = w2[4::5] / w2[4]
    assert r2 == pytest.approx(r1, rel=1e-9)
    assert r1[1] == pytest.approx(math.exp(-0.5 / 0.3), rel=1e-9)
    q = math.exp(-0.1 / 0.3)                                    # a geometric series in t
    assert w2.sum() == pytest.approx((1 - q ** 25) / (1 - q), rel=1e-9)
    assert violation_weights(10, 0.25, 1e-3).min() > 0.0      # any deficit still counts


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_recovery_prefers_the_clear_near_future_to_a_leg_it_would_cross_now(scale, unit):
    """Both candidates break the margin. Going straight on keeps clear for a second and
    meets the person only after 1.25 s (the prediction that errs most, and a second to
    replan); stepping aside brushes through the standing leg within 0.5 s. The old rule
    (a sum of 0.9^j deficits: the long late overlap outweighs the short near one) chose
    the step aside through the leg; the time-weighted violation goes straight on."""
    pb, R, v = _problem(scale, unit)
    pb.guard = None                                         # the violations alone
    K = pb.lim.K
    straight = np.tile([0.999 * v, 0.0], (K, 1))
    aside = np.zeros((K, 2))
    aside[:2] = [0.0, -0.999 * v]                          # step right for two knots, stop
    U = pb.lim.encode(np.array([straight, aside]))
    f, Q, _, viol = pb.cost(U, full=True)
    dm = (pb.pred.sdf(Q) - R) / R                           # clearance to the legs, radii
    assert np.all(viol > 0.0)                               # both infeasible
    assert dm[1, :2].min() < 0.0 < dm[0, :4].min()          # the step aside crosses the leg now
    assert f[0] < f[1]                                      # straight on is chosen
    pb.gam_row = 0.9 ** np.arange(pb.lim.J)                 # the old rule ranks them the other way
    f_old = pb.cost(U)
    assert f_old[1] < f_old[0]



def _guarded_scene(scale: float, unit: str, rank: bool):
    """One cycle (R = 0.3 scale, 1 scale/s, dt 0.25 s): a young leg track (2 detections:
    its heading not trusted by the planner, followed by the guard at c + v t) 1.5 R ahead
    and 1.2 R to the left, swinging across the way at twice the robot's speed, and a
    person's other leg standing 1.5 R to the right. Returns the planner, its problem, the
    odometry and the list."""
    R, v = 0.3 * scale, 1.0 * scale
    tracks = [m.TrackedObstacle(id=0, x=5.5 * R, y=6.2 * R, vx=0.0, vy=-2.0 * v, radius=0.15 * R,
                                motion="moving", hits=2, pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0]),
              m.TrackedObstacle(id=1, x=5.0 * R, y=3.5 * R, radius=0.15 * R, motion="moving",
                                hits=10, pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0])]
    return _one_cycle(scale, unit, tracks, {"guard_rank": rank})


def _one_cycle(scale: float, unit: str, tracks: list, options: dict):
    """One planning cycle of goa-mpc with ``options`` (R = 0.3 scale, 1 scale/s, dt
    0.25 s; the robot at (4 R, 5 R) heading for (36 R, 5 R) in a 40 R x 10 R fence, a
    360 deg scan) among ``tracks``. Returns the problem, the odometry and the list."""
    R, v, dt = 0.3 * scale, 1.0 * scale, 0.25
    fence = m.Bounds(xmin=0.0, xmax=40.0 * R, ymin=0.0, ymax=10.0 * R)
    od = m.Odometry(stamp=0.0, seq=0, x=4.0 * R, y=5.0 * R, radius=R, max_speed=v, dt=dt,
                    geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, obstacles=tracks, unit=unit, range_max=30.0 * R,
                         fov=[-math.pi, math.pi], sensor_pose=m.Pose2D(x=4.0 * R, y=5.0 * R))
    pl = GoaMpcPlanner({"seed": 1, "options": {"goa-mpc": options}})
    pl.plan(0.0, od, m.Target(stamp=0.0, x=36.0 * R, y=5.0 * R, tolerance=R), msg)
    return pl.last[0].__self__, od, msg


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_what_the_guard_would_refuse_ranks_below_what_it_admits(scale, unit):
    """Sixteen constant motions at full speed and a stop: the planner's verdict of which
    of them the command guard would slow or stop (Problem.refused) is the real guard's
    (CommandGuard.check on the same command), some are refused (those crossing the swing
    leg's way within the period) and some admitted; with ``guard_rank`` every refused one
    scores above every admitted one (the stop included, which the guard always admits),
    where without it (the version before) a refused one scored best: the planner chose a
    motion the guard then cut, and the robot stood in a walker's way."""
    from services.planner.guard import CommandGuard
    v = 1.0 * scale
    a = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    first = np.concatenate([np.c_[np.cos(a), np.sin(a)] * 0.999 * v, [[0.0, 0.0]]])
    scores = {}
    for rank in (False, True):
        pb, od, msg = _guarded_scene(scale, unit, rank)
        K = pb.lim.K
        U = pb.lim.encode(np.repeat(first[:, None, :], K, axis=1))
        f, Q = pb.cost(U, full=True)[:2]
        scores[rank] = f
    pb, od, msg = _guarded_scene(scale, unit, True)
    refused = pb.refused(Q)
    guard = CommandGuard()
    cut = []
    for vx, vy in first:
        out, _ = guard.check(m.VelocityCommand(stamp=0.0, vx=float(vx), vy=float(vy)), od, msg)
        cut.append(math.hypot(out.vx, out.vy) < math.hypot(vx, vy) - 1e-12)
    assert refused.tolist() == cut
    assert refused.any() and not refused.all() and not refused[-1]
    f_new, f_old = scores[True], scores[False]
    assert f_new[refused].min() > f_new[~refused].max()
    assert f_old[refused].min() < f_old[~refused].min()          # before: a refused one was best


def _walker_scene(scale: float, unit: str, scales: bool):
    """One cycle (R = 0.3 scale, 1 scale/s, dt 0.25 s): a person's leg track 2.05 R ahead
    walking straight at the robot at 1.2 x its speed (clearance now 0.9 R, gone within
    the period): standing still, the clearance falls below the guard's margin. Returns the problem, the odometry and the list."""
    R, v = 0.3 * scale, 1.0 * scale
    tracks = [m.TrackedObstacle(id=0, x=6.05 * R, y=5.0 * R, vx=-1.2 * v, radius=0.15 * R,
                                motion="moving", hits=10, pos_cov=[0, 0, 0, 0], vel_cov=[0, 0, 0, 0])]
    return _one_cycle(scale, unit, tracks, {"guard_scales": scales})


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_with_a_walker_heading_at_the_robot_standing_is_not_what_the_guard_keeps(scale, unit):
    """A walker comes straight at the robot: standing still is not admitted by the
    command guard either, so it sends a motion's own speed when that keeps more clearance
    than its slower versions (its rule: the first admitted speed factor, or none admitted
    the one with the largest clearance). The planner's verdict (Problem.refused) is the
    real guard's for sixteen full-speed steps (two knots, then stopped); those aside or
    away from the walker go through, those into it do not. The rule before (a motion
    refused whenever its full speed was not admitted) also refused some the guard lets
    through, and ranked them below standing in the walker's way (the robot stood and was
    hit: at_rest collisions in corridor-people); now a step out of the way ranks first."""
    from services.planner.guard import CommandGuard
    v = 1.0 * scale
    a = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    first = np.concatenate([np.c_[np.cos(a), np.sin(a)] * 0.999 * v, [[0.0, 0.0]]])
    verdict, scores = {}, {}
    for scales in (False, True):
        pb, od, msg = _walker_scene(scale, unit, scales)
        X = np.repeat(first[:, None, :], pb.lim.K, axis=1)
        X[:, 2:] = 0.0                                               # two knots, then stopped
        f, Q = pb.cost(pb.lim.encode(X), full=True)[:2]
        verdict[scales], scores[scales] = pb.refused(Q), f
    guard = CommandGuard()
    f4 = pb.lim.dt * np.arange(1, 5) / 4                              # the guard's points
    P0 = np.tile(pb.lim.p, (1, 4, 1))
    stand = pb.guard.clearance(P0, f4, pb.R)[0]
    assert stand < min(0.05 * pb.R, pb.guard.clearance(P0[:, :1], np.zeros(1), pb.R)[0])
    cut = []
    for vx, vy in first:
        out, _ = guard.check(m.VelocityCommand(stamp=0.0, vx=float(vx), vy=float(vy)), od, msg)
        cut.append(math.hypot(out.vx, out.vy) < math.hypot(vx, vy) - 1e-12)
    assert verdict[True].tolist() == cut
    admitted = ~verdict[True][:-1]
    ahead = first[:-1, 0] > 0.9 * v                                   # into the walker
    side = np.abs(first[:-1, 0]) < 1e-6 * v                           # straight aside
    assert not admitted[ahead].any() and admitted[side].all() and admitted[0]   # 0: straight back
    newly = verdict[False][:-1] & admitted                            # refused by the rule before
    assert newly.any() and not (~verdict[False][:-1] & ~admitted).any()
    assert scores[False][-1] < scores[False][:-1][newly].min()        # before: standing above them
    assert scores[True][:-1][newly].min() < scores[True][-1]          # now a way out ranks first


def _lane_scene(scale: float, lane: bool, x: float, vx: float):
    """One cycle (R = 0.3 scale, 1 scale/s, dt 0.25 s; 360 deg scan) in a corridor 60 R x
    10 R, the robot at (20 R, 5 R) heading for (50 R, 5 R), a person (two legs 0.6 R
    apart) in its lane x R ahead walking at vx x max_speed along the corridor."""
    R, v, dt = 0.3 * scale, 1.0 * scale, 0.25
    unit = "m" if scale == 1.0 else "cm"
    fence = m.Bounds(xmin=0.0, xmax=60.0 * R, ymin=0.0, ymax=10.0 * R)
    tracks = [m.TrackedObstacle(id=i, x=(20.0 + x) * R, y=y * R, vx=vx * v, radius=0.15 * R,
                                motion="moving", hits=10, pos_cov=[0, 0, 0, 0],
                                vel_cov=[0, 0, 0, 0]) for i, y in enumerate((4.7, 5.3))]
    od = m.Odometry(stamp=0.0, seq=0, x=20.0 * R, y=5.0 * R, radius=R, max_speed=v, dt=dt,
                    geofence=fence, unit=unit)
    msg = m.ObstacleList(stamp=0.0, obstacles=tracks, unit=unit, range_max=30.0 * R,
                         fov=[-math.pi, math.pi], sensor_pose=m.Pose2D(x=20.0 * R, y=5.0 * R))
    pl = GoaMpcPlanner({"seed": 1, "options": {"goa-mpc": {"recovery_lane": lane}}})
    pl.plan(0.0, od, m.Target(stamp=0.0, x=50.0 * R, y=5.0 * R, tolerance=R), msg)
    pb = pl.last[0].__self__
    pb.guard = None                                         # the violations alone
    return pb, R, v


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_recovery_lane_counts_the_meeting_after_the_horizon_of_what_stays_in_the_lane(scale):
    """A person 3 R ahead walking at the robot at 1.2 x its speed (every candidate breaks
    the margin): backing along the lane at full speed ends the horizon in the lane,
    closing at 0.2 x max_speed, so it will be met: its lane deficit is the contact
    distance less the closest approach, over R ((R + margin + the leg's extent - 0.3 R) / R:
    each leg walks 0.3 R beside the lane's middle); a
    step aside that ends out of the lane, 0. With ``recovery_lane`` an infeasible
    candidate's score grows by exactly PENALTY x (the last sample's weight x that
    deficit); off, nothing changes."""
    from services.planner.goa_mpc.problem import PENALTY
    on, R, v = _lane_scene(scale, True, 3.0, -1.2)
    off, _, _ = _lane_scene(scale, False, 3.0, -1.2)
    K = on.lim.K
    back = np.tile([-0.999 * v, 0.0], (K, 1))
    aside = np.zeros((K, 2))
    aside[0], aside[1] = [0.0, 0.999 * v], [0.0, 0.5 * v]
    U = on.lim.encode(np.array([back, aside]))
    f1, Q, Vw, viol1 = on.cost(U, full=True)
    f0, _, _, viol0 = off.cost(U, full=True)
    late = on.lane_deficit(Q, Vw)
    assert np.all(viol0 > 0.0)
    assert late[0] == pytest.approx(1.0 + 1.0 / 3.0 + 0.15 - 0.3, rel=1e-6)   # each leg 0.3 R off
    assert late[1] == 0.0
    add = on.gam_row[-1] * late
    assert viol1 == pytest.approx(viol0 + add, rel=1e-12)
    assert f1 == pytest.approx(f0 + PENALTY * add, rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_recovery_lane_leaves_feasible_candidates_and_walkers_it_does_not_close_on(scale):
    """The same person 9 R ahead walking away at half the robot's speed: driving on at
    full speed closes on it in its lane (a deficit), following at a third of the
    robot's speed draws away (none); the feasible candidates' scores are the same with
    ``recovery_lane`` on and off."""
    on, R, v = _lane_scene(scale, True, 9.0, 0.5)
    off, _, _ = _lane_scene(scale, False, 9.0, 0.5)
    K = on.lim.K
    U = on.lim.encode(np.array([np.tile([0.999 * v, 0.0], (K, 1)), np.tile([0.3 * v, 0.0], (K, 1))]))
    f1, Q, Vw, viol1 = on.cost(U, full=True)
    f0, _, _, viol0 = off.cost(U, full=True)
    late = on.lane_deficit(Q, Vw)
    assert late[0] > 1.0 and late[1] == 0.0
    keep = viol0 == 0.0
    assert keep.any() and np.array_equal(f1[keep], f0[keep])
