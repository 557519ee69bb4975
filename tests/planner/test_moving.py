"""Moving obstacles: the manoeuvre allowance, the straight guard, the hold-or-continue
look-ahead and the multi-step clearance of eq. (12)."""
from __future__ import annotations

import numpy as np
import pytest

from services.planner.base import PlannerParams
from services.planner.core import PENALTY, GOAPlanner, ObstacleSet
from shared import messages as m

from . import sim
from .test_core import B, plan_once


def _one_circle(vx, vy, manoeuvre, cap):
    msg = m.ObstacleList(stamp=0.0, seq=0, obstacles=[sim.Obs("circle", 10, 10, radius=2,
                                                              vx=vx, vy=vy).tracked(0)])
    return ObstacleSet.from_message(msg, 0.0, manoeuvre=manoeuvre, cap=cap)


def test_manoeuvre_allowance_grows_with_speed_and_time_and_is_capped():
    s = _one_circle(2.0, 0.0, 0.5, 1.5)
    t = np.array([0.0, 0.5, 1.0, 10.0])
    r = s.prepare(t).cr
    assert r == pytest.approx([2.0, 2.5, 3.0, 3.5])                 # r + min(0.5 |v| t, cap)
    assert s.prepare(t).cc[:, 0] == pytest.approx(10 + 2.0 * t)      # centre still x + v t
    still = _one_circle(0.0, 0.0, 0.5, 1.5)
    assert still.prepare(t).cr == pytest.approx([2.0] * 4)           # no speed: no allowance
    fixed, moving = still.split_static()
    assert len(fixed) == 1 and len(moving) == 0
    off = _one_circle(2.0, 0.0, 0.0, 1.5)
    assert off.prepare(t).cr == pytest.approx([2.0] * 4)


def test_straight_guard_refuses_straight_next_to_a_closing_obstacle():
    # beside the segment, predicted to pass 2.5 cm from it (clear), but closing in
    def status(guard, obs):
        pl = GOAPlanner(PlannerParams(straight_guard=guard, manoeuvre_frac=0.0))
        return plan_once(pl, (40, 50), (80, 50), obs).cmd.status

    closing = [sim.Obs("circle", 46, 53.5, radius=1, vx=-1.0)]
    assert status(0.0, closing) == "straight"
    assert status(16.0, closing) == "optimised"          # 16 steps = 8 cm
    # one running away faster than the robot, or a still one, does not trigger it
    for o in (sim.Obs("circle", 46, 53.5, radius=1, vx=6.0), sim.Obs("circle", 46, 53.5, radius=1)):
        assert status(16.0, [o]) == "straight"


def test_manoeuvre_allowance_refuses_straight_just_clear_of_a_moving_obstacle():
    # predicted to pass 2.5 cm from the segment (2.0 needed): clear only if it keeps its course
    passing = [sim.Obs("circle", 60, 53.5, radius=1, vx=-1.0)]
    def status(frac):
        pl = GOAPlanner(PlannerParams(straight_guard=0.0, manoeuvre_frac=frac))
        return plan_once(pl, (40, 50), (80, 50), passing).cmd.status
    assert status(0.0) == "straight"
    assert status(0.5) == "optimised"


def _head_on(contingency):
    pl = GOAPlanner(PlannerParams(contingency=contingency, straight_guard=0.0))
    obs = [sim.Obs("circle", 56, 50, radius=1, vx=-4.0)]              # 4 cm/s at the robot
    odom = sim.odom((50, 50), 0, 0.0, B)
    ol = sim.obstacle_list(obs, 0, 0.0)
    cy = pl._make_cycle(odom, np.array([80.0, 50.0]), ol)
    flee = np.array([[50.0 - 0.999 * cy.step, 50.0]])                 # full step away from it
    return pl, cy, flee, obs


def test_holding_still_is_doomed_but_fleeing_at_full_speed_is_safe():
    pl, cy, flee, _ = _head_on("hold")
    assert pl.objective(flee, cy)[0] >= PENALTY                      # held: hit within 1 s
    pl, cy, flee, _ = _head_on("hold_or_continue")
    assert pl.objective(flee, cy)[0] < PENALTY                       # kept going: clear
    assert pl.objective(cy.p[None], cy)[0] >= PENALTY                # standing still is not


def test_runs_away_from_a_head_on_obstacle_and_is_not_hit():
    obs = [sim.Obs("circle", 60, 50, radius=2, vx=-4.0)]
    ep = sim.run(GOAPlanner(PlannerParams(seed=3, contingency="hold_or_continue")), obs,
                 (50, 50), (85, 50), bounds=B, steps=400)
    assert not ep.collision and ep.min_clearance >= 0.0


def test_objective_clearance_over_several_steps_prefers_leaving_an_approaching_path():
    # an obstacle coming from +x along y = 50: after the step, sideways is clearer later
    pl1 = GOAPlanner(PlannerParams(objective_lookahead=1, straight_guard=0.0))
    pl5 = GOAPlanner(PlannerParams(objective_lookahead=5, straight_guard=0.0))
    obs = [sim.Obs("circle", 58, 50, radius=1, vx=-3.0)]
    ol = sim.obstacle_list(obs, 0, 0.0)
    odom = sim.odom((50, 50), 0, 0.0, B)
    C = np.array([[50.0, 50.0]])
    for pl in (pl1, pl5):
        cy = pl._make_cycle(odom, np.array([50.0, 90.0]), ol)
        pl.objective(C, cy)
        if pl is pl1:
            c1 = float(pl._clr_obj[0])
        else:
            c5 = float(pl._clr_obj[0])
    assert c5 < c1                                                   # the later, closer time counts
