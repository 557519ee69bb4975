"""eval-tracking: the harness composes world, sensing and tracking and scores the tracks."""
from __future__ import annotations

import json

import numpy as np
import pytest

from services.cli import main as goanav
from services.tracking.evaluation import (Score, SteadyTruth, evaluate, overlapping,
                                          reactive_velocity, score_scan, visible_beams,
                                          visible_runs)
from shared.messages import (Bounds, ObstacleList, ObstacleTruth, RobotTruth, TargetTruth,
                             TrackedObstacle, WorldTruth)

from ..conftest import SCENARIOS


def truth(obstacles, robot=(0.0, 0.0)):
    return WorldTruth(stamp=0.0, seq=0, bounds=Bounds(xmin=-50, xmax=50, ymin=-50, ymax=50),
                      robot=RobotTruth(x=robot[0], y=robot[1], radius=1.0),
                      target=TargetTruth(x=40, y=0, tolerance=1.0), obstacles=obstacles)


def test_scoring_matches_classifies_and_counts():
    tr = truth([ObstacleTruth(id=0, shape="circle", x=10, y=0, radius=1),
                ObstacleTruth(id=1, shape="circle", x=0, y=10, radius=1, vx=2.0, moving=True),
                ObstacleTruth(id=2, shape="circle", x=-10, y=0, radius=1)])
    ol = ObstacleList(stamp=0.0, seq=0, obstacles=[
        TrackedObstacle(id=5, x=10.2, y=0, age=10, motion="static"),          # right
        TrackedObstacle(id=6, x=0, y=10.1, vx=1.0, age=10, motion="static"),  # wrong class
        TrackedObstacle(id=7, x=30, y=30, age=10)])                            # false
    sc = Score()
    score_scan(sc, 0, ol, tr, np.array([10, 10, 10]), gate=3.0, min_points=3, matching="frame")
    r = sc.result()
    assert r["pairs"] == 2 and r["classification_accuracy"] == 0.5
    assert r["accuracy_static"] == 1.0 and r["accuracy_moving"] == 0.0
    assert r["false_tracks"] == 1 and r["missed"] == 1            # obstacle 2 unmatched
    assert r["velocity_rmse_moving"] == pytest.approx(1.0)
    assert r["position_rmse"] == pytest.approx(np.sqrt((0.2 ** 2 + 0.1 ** 2) / 2))
    # the same obstacle under another track id next time: an identity switch
    ol2 = ObstacleList(stamp=0.1, seq=1, obstacles=[TrackedObstacle(id=9, x=10.0, y=0, age=10)])
    score_scan(sc, 0, ol2, tr, np.array([10, 0, 0]), gate=3.0, min_points=3, matching="frame")
    assert sc.result()["id_switches"] == 1


def test_identity_switches_are_told_apart_by_cause():
    """reborn: the old track gone before the new one was born; duplicate: the new one born
    while the old one was still published; off: the old one published away from it;
    handed: a neighbour's track takes it."""
    tr = truth([ObstacleTruth(id=0, shape="circle", x=0, y=0, radius=0.5),
                ObstacleTruth(id=1, shape="circle", x=2, y=0, radius=0.5)])
    vis = np.array([10, 10])

    def T(i, x, age=10, confirmed=True):
        return TrackedObstacle(id=i, x=x, y=0, age=age, confirmed=confirmed)

    def causes(*frames):
        sc = Score()
        for k, obs in enumerate(frames):
            score_scan(sc, 0, ObstacleList(stamp=0.1 * k, seq=k, obstacles=obs), tr, vis,
                       gate=1.0, min_points=3)
        return {c: n for c, n in sc.result()["id_switch_causes"].items() if n}

    assert causes([T(5, 0.0)], [], [T(9, 0.0, age=0)]) == {"reborn": 1}
    assert causes([T(5, 0.0), T(9, 0.1, age=0, confirmed=False)],
                  [T(9, 0.0, age=1)]) == {"duplicate": 1}
    assert causes([T(5, 0.0)], [T(5, -5.0), T(9, 0.0, age=0)]) == {"off": 1}
    assert causes([T(5, 0.0), T(6, 2.0)], [T(6, 0.1)]) == {"handed": 1}
    assert causes([T(5, 0.0), T(6, 2.0)], [T(5, 2.0), T(6, 0.0)]) == {"swap": 2}


def test_persistent_matching_does_not_hand_a_track_to_its_neighbour():
    """Two obstacles 2 apart; the track of A drifts toward B while B's track is lost. Matched
    scan by scan, A's track becomes B's (A missed, an identity switch, B's velocity compared
    with A's); matched persistently (CLEAR MOT) it stays A's."""
    tr = truth([ObstacleTruth(id=0, shape="circle", x=0, y=0, radius=0.5, vx=1.0, moving=True),
                ObstacleTruth(id=1, shape="circle", x=2, y=0, radius=0.5, vx=-1.0, moving=True)])
    first = ObstacleList(stamp=0.0, seq=0, obstacles=[
        TrackedObstacle(id=5, x=0.1, y=0, vx=1.0, age=10, motion="moving"),
        TrackedObstacle(id=6, x=2.1, y=0, vx=-1.0, age=10, motion="moving")])
    drift = ObstacleList(stamp=0.1, seq=1, obstacles=[
        TrackedObstacle(id=5, x=1.2, y=0, vx=1.0, age=11, motion="moving")])
    vis = np.array([10, 10])
    out = {}
    for matching in ("frame", "persistent"):
        sc = Score()
        score_scan(sc, 0, first, tr, vis, gate=3.0, min_points=3, matching=matching)
        score_scan(sc, 0, drift, tr, vis, gate=3.0, min_points=3, matching=matching)
        out[matching] = sc.result()
    assert out["frame"]["id_switches"] == 1 and out["frame"]["velocity_rmse"] > 1.0
    assert out["persistent"]["id_switches"] == 0
    assert out["persistent"]["velocity_rmse"] == pytest.approx(0.0)
    assert out["frame"]["missed"] == out["persistent"]["missed"] == 1
    with pytest.raises(ValueError):
        score_scan(Score(), 0, first, tr, vis, gate=3.0, min_points=3, matching="magic")


def test_observable_means_enough_neighbouring_beams():
    """A far circle seen through the gaps of a nearer comb: many beams hit it, never three
    in a row, so no cluster can be made of them."""
    comb = [ObstacleTruth(id=i + 1, shape="circle", x=5.0, y=-1.0 + 0.1 * i, radius=0.03)
            for i in range(21)]
    tr = truth([ObstacleTruth(id=0, shape="rect", x=10, y=0, width=1, height=4)] + comb)
    ang = np.linspace(-0.25, 0.25, 101)
    total = visible_beams(tr, ang, 25.0)
    runs = visible_runs(tr, ang, 25.0, full_circle=False)
    assert total[0] >= 20 and runs[0] < 3
    assert np.all(runs <= total)
    # a 360-degree scan: a run across the seam counts as one
    tr2 = truth([ObstacleTruth(id=0, shape="circle", x=-10, y=0, radius=2)])
    full = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    assert visible_runs(tr2, full, 25.0)[0] == visible_beams(tr2, full, 25.0)[0]


def test_steady_truth_and_overlaps():
    st = SteadyTruth()
    v = np.array([[1.0, 0.0], [0.0, 2.0]])
    assert st.step(v).tolist() == [0, 0]
    assert st.step(v).tolist() == [1, 1]
    assert st.step(np.array([[-1.0, 0.0], [0.0, 2.0]])).tolist() == [0, 2]  # a reversal
    tr = truth([ObstacleTruth(id=0, shape="circle", x=0, y=0, radius=1),
                ObstacleTruth(id=1, shape="circle", x=1.5, y=0, radius=1),
                ObstacleTruth(id=2, shape="circle", x=10, y=0, radius=1)])
    assert overlapping(tr).tolist() == [True, True, False]


def test_visible_beams_see_the_nearer_obstacle_first():
    tr = truth([ObstacleTruth(id=0, shape="circle", x=5, y=0, radius=1),
                ObstacleTruth(id=1, shape="rect", x=10, y=0, width=1, height=10),
                ObstacleTruth(id=2, shape="circle", x=-40, y=0, radius=1)])  # out of range
    ang = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    vis = visible_beams(tr, ang, 25.0)
    assert vis[0] > 0 and vis[1] > vis[0] and vis[2] == 0


def test_reactive_rule_heads_for_the_target_and_away_from_obstacles():
    free = truth([])
    assert reactive_velocity(free, 5.0, 6.0) == pytest.approx((5.0, 0.0))
    blocked = truth([ObstacleTruth(id=0, shape="circle", x=3, y=0.5, radius=1)])
    vx, vy = reactive_velocity(blocked, 5.0, 6.0)
    assert vy < 0 and np.hypot(vx, vy) == pytest.approx(5.0)
    assert reactive_velocity(blocked, 5.0, 6.0, policy="still") == (0.0, 0.0)


def test_a_short_run_on_a_paper_scenario_scores_both_classifiers():
    r = evaluate(SCENARIOS / "mixed20-15.yaml", seed=1, noise=0.01, steps=120, progress=False)
    assert r["scans"] == 120 and set(r["classifiers"]) == {"kalman", "rings"}
    k, g = r["classifiers"]["kalman"], r["classifiers"]["rings"]
    assert r["matching"] == "persistent"
    assert k["pairs"] > 100 and k["classification_accuracy"] > 0.8
    assert 0 < k["steady_fraction_moving"] < 1 and 0 < k["observed_fraction"] <= 1
    assert k["position_rmse"] < 2.0 and k["missed_rate"] < 0.3 and k["false_rate"] < 0.2
    # the same tracks, only the motion class differs (and with it the published velocity:
    # a static track has none)
    assert g["position_rmse"] == k["position_rmse"] and g["pairs"] == k["pairs"]
    assert k["scan_ms_p50"] > 0


def test_cli_json(capsys):
    rc = goanav(["eval-tracking", "--scenario", str(SCENARIOS / "mixed20-15.yaml"),
                 "--steps", "30", "--json", "--no-progress", "--set", "accel_std=1.5"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scans"] == 30 and "kalman" in out["classifiers"]


def test_cli_refuses_bad_input(capsys):
    assert goanav(["eval-tracking", "--scenario", "/no/such.yaml", "--no-progress"]) == 2
    assert goanav(["eval-tracking", "--scenario", str(SCENARIOS / "mixed20-15.yaml"),
                   "--set", "no_such_setting=1", "--no-progress"]) == 2
    assert "no_such_setting" in capsys.readouterr().err


def test_accuracy_now_scores_a_standing_mover_as_static():
    """A mover of a moving kind standing still (a person at its goal, velocity 0) tracked
    static is wrong by class and right now; one walking tracked static is wrong both ways."""
    tr = truth([ObstacleTruth(id=0, shape="circle", x=10, y=0, radius=1, moving=True),
                ObstacleTruth(id=1, shape="circle", x=0, y=10, radius=1, vx=2.0, moving=True)])
    ol = ObstacleList(stamp=0.0, seq=0, obstacles=[
        TrackedObstacle(id=5, x=10.0, y=0, age=10, motion="static"),
        TrackedObstacle(id=6, x=0, y=10.0, age=10, motion="static")])
    sc = Score()
    score_scan(sc, 0, ol, tr, np.array([10, 10]), gate=3.0, min_points=3, matching="frame")
    r = sc.result()
    assert r["classification_accuracy"] == 0.0 and r["accuracy_now"] == 0.5
