"""True perception: the obstacle list a perfect tracker would give, from WorldTruth."""
from __future__ import annotations

import math

from services.compose import run_episode
from services.evaluation.truth import obstacles_from_truth
from shared import messages as m


def _truth(obstacles):
    return m.WorldTruth(stamp=1.0, bounds=m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100),
                        robot=m.RobotTruth(x=10, y=10, radius=1.0),
                        target=m.TargetTruth(x=90, y=90, tolerance=1.0),
                        obstacles=obstacles, unit="cm")


def _scan(x=10.0, y=10.0, range_max=20.0):
    return m.LaserScan(stamp=1.0, seq=10, run="r1", angle_min=0.0, angle_max=1.0,
                       angle_increment=1.0, range_min=0.1, range_max=range_max,
                       ranges=[1.0, 1.0], pose=m.Pose2D(x=x, y=y, theta=0.0), unit="cm")


def test_circles_and_rects_become_tracks_with_exact_velocities_and_motion():
    truth = _truth([
        m.ObstacleTruth(id=3, shape="circle", x=15, y=10, radius=2, vx=1.5, vy=-0.5, moving=True),
        m.ObstacleTruth(id=7, shape="rect", x=10, y=20, width=6, height=2, theta=0.3),
        m.ObstacleTruth(id=9, shape="circle", x=60, y=60, radius=1)])      # out of range
    ol = m.ObstacleList.model_validate(obstacles_from_truth(truth, _scan()).model_dump())
    assert (ol.stamp, ol.seq, ol.run, ol.unit, ol.range_max) == (1.0, 10, "r1", "cm", 20.0)
    by_id = {o.id: o for o in ol.obstacles}
    assert set(by_id) == {3, 7}
    c, r = by_id[3], by_id[7]
    assert (c.shape, c.x, c.y, c.radius, c.vx, c.vy, c.motion) == ("circle", 15, 10, 2, 1.5, -0.5, "moving")
    assert (r.shape, r.length, r.width, r.theta, r.motion) == ("box", 6, 2, 0.3, "static")
    assert math.isclose(r.radius, math.hypot(6, 2) / 2)
    assert all(o.confirmed and o.pos_cov == [0.0] * 4 for o in ol.obstacles)


def test_true_movers_are_followed_along_their_velocity_by_goa_mpc():
    # goa-mpc does not project a young track (fewer than velocity_hits detections) along
    # its velocity; a true obstacle is known all along, so it is projected
    from services.planner.obstacles import Movers
    truth = _truth([m.ObstacleTruth(id=3, shape="circle", x=15, y=10, radius=2, vx=1.5,
                                    vy=-0.5, moving=True)])
    ol = obstacles_from_truth(truth, _scan())
    mv = Movers.from_message(ol, t0=ol.stamp + 2.0, velocity_hits=3)
    assert mv.v.tolist() == [[1.5, -0.5]] and mv.c.tolist() == [[18.0, 9.0]]
    assert mv.var_v.tolist() == [0.0]


def test_range_counts_to_the_surface_of_a_rotated_rect():
    rect = m.ObstacleTruth(id=1, shape="rect", x=40, y=10, width=20, height=2, theta=0.0)
    assert [o.id for o in obstacles_from_truth(_truth([rect]), _scan(range_max=20.5)).obstacles] == [1]
    assert obstacles_from_truth(_truth([rect]), _scan(range_max=19.5)).obstacles == []
    turned = rect.model_copy(update={"theta": math.pi / 2})     # now 2 wide along x
    assert obstacles_from_truth(_truth([turned]), _scan(range_max=25.0)).obstacles == []


def test_an_episode_with_true_perception_never_runs_the_tracker(tiny, monkeypatch):
    from services.tracking import core

    def no_tracker(self, scan):
        raise AssertionError("the tracker ran with perception truth")

    monkeypatch.setattr(core.TrackingCore, "step", no_tracker)
    ep = run_episode(tiny, seed=5, overrides={"planner": {"swarm_size": 20}}, perception="truth")
    assert ep.outcome is not None and ep.result["outcome"] != "error"
