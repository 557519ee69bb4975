"""Metrics against hand-computed trajectories, and the summary against hand-computed rows."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.evaluation import metrics as M
from shared import messages as msg


def test_path_length_and_smoothness_of_an_l_shaped_path():
    # (0,0) -> (1,0) -> (1,1): length 2, one quarter turn
    traj = [(0, 0.0, 0.0), (1, 1.0, 0.0), (2, 1.0, 1.0)]
    assert M.path_length(traj) == pytest.approx(2.0)
    assert M.turning(traj) == pytest.approx(math.pi / 2)
    assert M.smoothness(traj) == pytest.approx(math.pi / 4)      # (pi/2) rad / 2 length


def test_standing_still_neither_adds_length_nor_turns():
    traj = [(0.0, 0.0), (0.5, 0.0), (0.5, 0.0), (0.5, 0.0), (1.0, 0.0), (1.0, 2.0)]
    assert M.path_length(traj) == pytest.approx(3.0)
    assert M.turning(traj) == pytest.approx(math.pi / 2)
    assert M.smoothness(traj) == pytest.approx(math.pi / 6)


def test_heading_changes_are_wrapped():
    # headings +179 deg then -179 deg: a 2 deg turn, not 358 deg
    a, b = math.radians(179.0), math.radians(-179.0)
    traj = [(0.0, 0.0), (math.cos(a), math.sin(a)),
            (math.cos(a) + math.cos(b), math.sin(a) + math.sin(b))]
    assert M.turning(traj) == pytest.approx(math.radians(2.0))
    # a U-turn is pi
    assert M.turning([(0, 0), (1, 0), (0, 0)]) == pytest.approx(math.pi)


def test_circle_smoothness_is_one_over_radius():
    R, n = 4.0, 400
    a = np.linspace(0.0, math.pi / 2, n + 1)
    traj = np.c_[R * np.cos(a), R * np.sin(a)]
    d = (math.pi / 2) / n                       # n chords, n - 1 turns of d each
    assert M.smoothness(traj) == pytest.approx((n - 1) * d / (n * 2 * R * math.sin(d / 2)))
    assert M.smoothness(traj) == pytest.approx(1.0 / R, rel=5e-3)
    assert M.smoothness([(0, 0), (0, 0)]) == 0.0
    assert M.path_length([(3.0, 4.0)]) == 0.0


def test_unsafe_time_counts_steps_below_the_safety_distance():
    c = [2.0, 0.5, 0.4, 1.0, 3.0, math.inf, math.nan, -0.1]
    # below 1.0: 0.5, 0.4, -0.1 -> 3 steps of 0.1 s (1.0 itself is not below)
    assert M.unsafe_time(c, dt=0.1, safety_distance=1.0) == pytest.approx(0.3)
    assert M.unsafe_time([], dt=0.1, safety_distance=1.0) == 0.0


def _truth(robot, obstacles):
    return msg.WorldTruth(stamp=0.0, seq=0, bounds=msg.Bounds(xmin=-10, xmax=10, ymin=-10, ymax=10),
                          robot=msg.RobotTruth(x=robot[0], y=robot[1], radius=1.0),
                          target=msg.TargetTruth(x=9, y=9, tolerance=1.0), obstacles=obstacles)


def test_clearance_series_from_truths():
    circle = msg.ObstacleTruth(id=0, shape="circle", x=3.0, y=0.0, radius=1.0)
    rect = msg.ObstacleTruth(id=1, shape="rect", x=0.0, y=5.0, width=2.0, height=2.0)
    rot = msg.ObstacleTruth(id=2, shape="rect", x=0.0, y=-6.0, width=4.0, height=2.0,
                            theta=math.pi / 2)   # rotated: extends 2 along y -> surface at y=-4
    c = M.clearance_series([_truth((0, 0), [circle, rect]),      # 3-1-1 = 1; 4-1 = 3
                            _truth((0, 2), [circle, rect]),      # circle sqrt(13)-2, rect 2-1 = 1
                            _truth((0, 0), [rot]),               # 4 - 1 = 3
                            _truth((0, 0), [])])
    assert c[0] == pytest.approx(1.0)
    assert c[1] == pytest.approx(min(math.sqrt(13) - 2, 1.0))
    assert c[2] == pytest.approx(3.0)
    assert c[3] == math.inf
    assert M.unsafe_time(c, 0.1, 1.5) == pytest.approx(0.2)


def _row(planner, outcome, L=None, t=None, seed=0, **kw):
    return dict(scenario="s", planner=planner, seed=seed, outcome=outcome, path_length=L,
                arrival_time=t, straight_distance=10.0, shortest_path=12.0,
                ratio_shortest=None if L is None else L / 12.0,
                ratio_straight=None if L is None else L / 10.0, unsafe_time=kw.get("u", 0.0),
                smoothness=kw.get("sm", 0.1), min_clearance=kw.get("c", 1.0),
                plan_ms_p50=kw.get("p50", 1.0), plan_ms_p99=kw.get("p99", 2.0))


def test_summary_counts_and_success_only_statistics():
    rows = [_row("goa", "success", 12.0, 3.0, 1, u=1.0, p50=1.0),
            _row("goa", "success", 16.0, 5.0, 2, u=0.0, p50=3.0),
            _row("goa", "collision", 4.0, None, 3, u=2.0, c=-0.1, p50=2.0),
            _row("goa", "timeout", 30.0, None, 4, u=1.0, p50=5.0),
            _row("apf", "blocked", 1.0, None, 1), _row("apf", "error", None, None, 2)]
    s = {x["planner"]: x for x in M.summarise(rows)}
    g = s["goa"]
    assert (g["runs"], g["successes"], g["collisions"], g["timeouts"], g["blocked"]) == (4, 2, 1, 1, 0)
    assert g["success_rate"] == 0.5
    assert g["path_length_mean"] == pytest.approx(14.0)        # successes only
    assert g["path_length_std"] == pytest.approx(2.0)
    assert g["path_length_median"] == pytest.approx(14.0)
    assert g["ratio_shortest_mean"] == pytest.approx(14.0 / 12.0)
    assert g["ratio_straight_mean"] == pytest.approx(1.4)
    assert g["arrival_time_mean"] == pytest.approx(4.0)
    assert g["unsafe_time_mean"] == pytest.approx(1.0)          # every run
    assert g["min_clearance_min"] == pytest.approx(-0.1)
    assert g["plan_ms_p50"] == pytest.approx(2.5)               # median over runs
    a = s["apf"]
    assert a["success_rate"] == 0.0 and a["blocked"] == 1 and a["errors"] == 1 and a["runs"] == 2
    assert g["errors"] == 0
    assert a["path_length_mean"] is None and a["arrival_time_mean"] is None
    assert M.representative([r for r in rows if r["planner"] == "goa"])["seed"] == 1
    assert M.representative(rows[4:])["seed"] == 1          # no success: the first
