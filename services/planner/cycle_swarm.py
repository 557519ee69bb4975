"""The GOA planner's swarm over one cycle in one compiled call (services/planner/
swarm_kernel.py): what ``goa.goa_minimise(objective, ...)`` gives, the same bits, without
a Python round per iteration.

``core.GOAPlanner.plan`` hands its optimiser a :class:`CycleObjective` (a callable: the
objective of eq. (12) over GOA coordinates, as before, for planners that override
``optimise``); ``GOAPlanner.optimise`` runs it through :func:`minimise`, which falls back
to the Python swarm where the compiled one cannot follow the objective exactly (non-finite
obstacles, a swarm of other dimensions, or a swarm the cycle's culled rows do not cover:
the random generator is then put back as it was, so the fallback draws the same agents).
"""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

from . import goa
from .prepared import CULL_MIN_POINTS

if TYPE_CHECKING:   # pragma: no cover
    from .core import GOAPlanner, _Cycle


class CycleObjective:
    """Eq. (12) of one cycle over GOA coordinates U (N, 2) -> (N,): the planner's
    ``objective(candidates(U, cy), cy)``."""

    def __init__(self, planner: "GOAPlanner", cy: "_Cycle"):
        self.planner, self.cy = planner, cy

    def __call__(self, U: np.ndarray) -> np.ndarray:
        return self.planner.objective(self.planner.candidates(U, self.cy), self.cy)


@functools.lru_cache(maxsize=1)
def _kernel():
    from . import swarm_kernel
    return swarm_kernel


def minimise(f: CycleObjective, lb, ub, n_agents: int, iterations: int,
             rng: np.random.Generator, variant: goa.Variant, init: np.ndarray | None,
             c_max: float, c_min: float | None) -> goa.GOAResult:
    """``goa.goa_minimise(f, lb, ub, n_agents, iterations, rng=rng, variant=variant,
    init=init, c_max=c_max, c_min=c_min)``, compiled where it can be (module doc)."""
    pl, cy = f.planner, f.cy
    state = rng.bit_generator.state
    s = goa.swarm_setup(lb, ub, n_agents, rng=rng, variant=variant, init=init, c_max=c_max,
                        c_min=c_min)
    got = None
    if s.dim == 2 and not s.padded and cy.prep.finite:
        culled = s.n >= CULL_MIN_POINTS
        cont, *rows, _step, _fast = pl._cycle_rows(cy, culled)   # given below as cy.step, fast
        K = len(cy.t_hold)
        cs = goa.c_schedule(iterations, s.c_max, s.c_min, s.schedule)
        got = _kernel().cycle_swarm(
            np.ascontiguousarray(s.X), cs, np.ascontiguousarray(s.lb), np.ascontiguousarray(s.ub),
            s.distance == "pairs", goa.NORMALISE[s.normalise], s.f_attr, s.l_attr, goa.fast_libm(),
            pl.params.search_region == "disc", cy.p, float(cy.step), culled, float(cy.reach),
            np.asarray(cy.goal, float), K if cy.moving else 1, K, cont, *rows)
    if got is None or not got[-1]:
        rng.bit_generator.state = state                    # the Python swarm draws the same
        return goa.goa_minimise(f, lb, ub, n_agents=n_agents, iterations=iterations, rng=rng,
                                variant=variant, init=init, c_max=c_max, c_min=c_min)
    X, fit, best_x, best_f, hist, _ = got
    return goa.GOAResult(best_x=best_x[: s.dim].copy(), best_f=float(best_f), history=hist,
                         positions=X[:, : s.dim].copy(), fitness=fit.copy(),
                         iterations=len(cs), n_evals=s.n * (len(cs) + 1), variant=s.variant,
                         options={"distance": s.distance, "normalise": s.normalise,
                                  "c_max": s.c_max, "c_min": s.c_min, "schedule": s.schedule})
