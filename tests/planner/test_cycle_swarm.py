"""The GOA planner's compiled swarm (services/planner/cycle_swarm.py, swarm_kernel.py)
against the Python swarm (goa.goa_minimise over the same objective), bit for bit: the
result (best, history, positions, fitness) and the random generator's state after, on
cycles with still and moving obstacles, none, a geofence, a goal disc, an escape's
weights, every search region and contingency, both GOA variants, a small swarm and warm
starts; the fallback (a swarm the culled rows do not cover); and whole planned runs, command by command."""
from __future__ import annotations

import numpy as np
import pytest

from services.planner import goa
from services.planner.base import PlannerParams
from services.planner.core import GOAPlanner
from services.planner.cycle_swarm import CycleObjective, minimise
from shared import messages as m
from shared.seeding import stream_rng
from tests.planner import sim
from tests.planner.test_kernels import _scene, random_cycles

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
CASES = [dict(), dict(contingency="hold"), dict(search_region="box"), dict(recovery_flee=False),
         dict(goa_variant="reference"), dict(swarm_size=3, iterations=4),
         dict(swarm_size=40, iterations=0), dict(lookahead_steps=1, safety_margin=3.0)]


def _both(pl: GOAPlanner, cy, init, seed: int):
    prm = pl.params
    f = CycleObjective(pl, cy)
    lb, ub = -np.ones(2), np.ones(2)
    rng_a, rng_b = stream_rng(seed, "t"), stream_rng(seed, "t")
    a = minimise(f, lb, ub, prm.swarm_size, prm.iterations, rng_a, prm.goa_variant, init,
                 prm.c_max, prm.c_min)
    b = goa.goa_minimise(f, lb, ub, n_agents=prm.swarm_size, iterations=prm.iterations,
                         rng=rng_b, variant=prm.goa_variant, init=init, c_max=prm.c_max,
                         c_min=prm.c_min)
    for k in ("best_x", "history", "positions", "fitness"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert (a.best_f, a.iterations, a.n_evals, a.variant, a.options) == \
        (b.best_f, b.iterations, b.n_evals, b.variant, b.options)
    assert rng_a.bit_generator.state == rng_b.bit_generator.state
    return a


@pytest.mark.parametrize("case", range(len(CASES)))
def test_compiled_swarm_equals_the_python_swarm(case):
    rng = np.random.default_rng(case)
    pl = GOAPlanner(PlannerParams(straight_guard=0.0, **CASES[case]))
    for trial, cy in random_cycles(pl, rng, 10):
        init = None if trial % 3 == 0 else np.array([[0.0, 0.0], [0.6, -0.2], [0.6, -0.2]])
        _both(pl, cy, init, trial)


def test_a_swarm_beyond_the_culled_disc_takes_the_python_swarm():
    """Where the objective would leave the cycle's culled rows (here: a culling disc
    smaller than the step), the compiled swarm gives up and the Python one runs from the
    same random state: the same result."""
    pl = GOAPlanner(PlannerParams())
    obs = _scene(np.random.default_rng(9), 12, True)
    cy = pl._make_cycle(sim.odom((50, 50), 0, 0.0, B), np.array([80.0, 50.0]),
                        sim.obstacle_list(obs, 0, 0.0))
    cy.reach = 0.5 * cy.step
    _both(pl, cy, None, 3)


def test_planned_runs_are_the_python_swarms_command_by_command(monkeypatch):
    """A field of still and moving obstacles: every command of a run with the compiled
    swarm equals that of a run with the Python swarm (the planner's optimiser patched)."""
    obs = sim.random_field(4, n_static=12, n_moving=6)
    runs = []
    for compiled in (True, False):
        if not compiled:
            monkeypatch.setattr(GOAPlanner, "optimise", lambda self, f, lb, ub, init, rng: goa.goa_minimise(
                f, lb, ub, n_agents=self.params.swarm_size, iterations=self.params.iterations,
                rng=rng, variant=self.params.goa_variant, init=init, c_max=self.params.c_max,
                c_min=self.params.c_min))
        ep = sim.run(GOAPlanner(PlannerParams(seed=5)), obs, (5.0, 5.0), (90.0, 90.0), steps=150,
                     bounds=B)
        runs.append(ep)
    a, b = runs
    assert len(a.path) > 20 and a.statuses.get("optimised", 0) > 5
    np.testing.assert_array_equal(np.asarray(a.path), np.asarray(b.path))
    assert a.statuses == b.statuses
