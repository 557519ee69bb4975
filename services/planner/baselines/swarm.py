"""PSO and GA baselines: GOA's planner with another optimiser, nothing else changed.

Both subclass :class:`services.planner.core.GOAPlanner` and override only
:meth:`~services.planner.core.GOAPlanner.optimise`: the same reachability check and
straight move, the same candidate next positions (the reachable disc, search coordinates
in [-1, 1]^2), the same objective (eq. 12 with the look-ahead feasibility tiers), the same
warm start (standing still, straight to the goal, the previous step), the same escape from
local minima and the same budget: ``swarm_size`` agents, ``iterations`` updates, so
``swarm_size x (iterations + 1)`` objective evaluations per cycle (GA: at most that, the
elites are not re-evaluated). Differences in the results come from the optimiser alone.

- ``pso``: particle swarm optimisation as used by Mandava et al. (2019) (global-best PSO
  with a linearly decreasing inertia weight):

      v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)       r1, r2 ~ U(0, 1) per coordinate
      x <- clip(x + v, lb, ub)                               |v| clipped to v_max (ub - lb)
      w  = w_start - (w_start - w_end) k / L                 k = 1..L

- ``ga``: a real-coded genetic algorithm after Nazarahari et al. (2019): tournament
  selection, simulated binary crossover (SBX, Deb & Agrawal) or blend crossover
  (BLX-alpha), Gaussian mutation (standard deviation decreasing linearly over the
  generations), elitism (the best ``n_elite`` kept unchanged).

Random draws: ``stream_rng(seed, "planner.pso" / "planner.ga", seq)`` (GOAPlanner.plan
names the stream after the planner). Parameters: ``options.pso.*`` / ``options.ga.*``
(models below, units in the descriptions). Vectorised: one numpy expression per update
for the whole population, no Python loop over particles.
"""
from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from ..base import PlannerOptions, register
from ..core import GOAPlanner
from ..goa import GOAResult, Objective, _evaluate

__all__ = ["PSOOptions", "GAOptions", "pso_minimise", "ga_minimise", "PSOPlanner", "GAPlanner"]


# --------------------------------------------------------------------------- options
class PSOOptions(PlannerOptions):
    """``options.pso``: particle swarm parameters (search coordinates are dimensionless:
    the box [-1, 1]^2 mapped onto the reachable disc of radius max_speed x dt)."""

    w_start: float = Field(0.9, ge=0.0, le=2.0, description="inertia weight at the first "
                           "update, dimensionless (Shi & Eberhart: 0.9)")
    w_end: float = Field(0.4, ge=0.0, le=2.0, description="inertia weight at the last update, "
                         "dimensionless (0.4)")
    c1: float = Field(1.5, ge=0.0, le=4.0, description="cognitive acceleration (towards the "
                      "particle's own best), dimensionless")
    c2: float = Field(1.5, ge=0.0, le=4.0, description="social acceleration (towards the "
                      "swarm's best), dimensionless")
    v_max: float = Field(0.5, gt=0.0, le=2.0, description="largest velocity per update per "
                         "coordinate, fraction of the search range (ub - lb)")
    v_init: float = Field(0.1, ge=0.0, le=2.0, description="initial velocities uniform in "
                          "+-v_init (ub - lb), fraction of the search range")


class GAOptions(PlannerOptions):
    """``options.ga``: real-coded genetic algorithm parameters (dimensionless search
    coordinates, as for PSO)."""

    tournament: int = Field(3, ge=1, le=100, description="tournament size, individuals")
    crossover: Literal["sbx", "blend"] = Field("sbx", description="SBX (simulated binary) or "
                                               "BLX-alpha (blend) crossover")
    p_crossover: float = Field(0.9, ge=0.0, le=1.0, description="probability that a pair of "
                               "parents is crossed (else copied)")
    eta_c: float = Field(15.0, ge=0.0, description="SBX distribution index, dimensionless "
                         "(larger: children nearer their parents)")
    blend_alpha: float = Field(0.5, ge=0.0, le=2.0, description="BLX-alpha: children uniform "
                               "in the parents' interval widened by alpha on each side")
    p_mutation: float = Field(0.5, ge=0.0, le=1.0, description="probability per gene "
                              "(coordinate) of a Gaussian mutation")
    sigma_start: float = Field(0.2, ge=0.0, description="mutation standard deviation at the "
                               "first generation, fraction of the search range")
    sigma_end: float = Field(0.02, ge=0.0, description="mutation standard deviation at the "
                             "last generation, fraction of the search range")
    n_elite: int = Field(2, ge=0, description="best individuals copied unchanged into the "
                         "next generation")

    @model_validator(mode="after")
    def _sigmas(self) -> "GAOptions":
        if self.sigma_end > self.sigma_start:
            raise ValueError("sigma_end must not exceed sigma_start")
        return self


# --------------------------------------------------------------------------- optimisers
def _initial(lb: np.ndarray, ub: np.ndarray, n: int, init: np.ndarray | None,
             rng: np.random.Generator) -> np.ndarray:
    """n agents uniform in the box, the first ones replaced by ``init`` (as GOA does)."""
    X = rng.uniform(lb, ub, size=(n, lb.size))
    if init is not None:
        init = np.atleast_2d(np.asarray(init, float))
        m = min(len(init), n)
        X[:m] = init[:m]
    return np.clip(X, lb, ub)


def pso_minimise(f: Objective, lb, ub, n_agents: int, iterations: int, *,
                 rng: np.random.Generator, init: np.ndarray | None = None,
                 opts: PSOOptions | None = None) -> GOAResult:
    """Global-best PSO with linearly decreasing inertia (module doc). f: (N, D) -> (N,),
    +inf/NaN infeasible. n_agents x (iterations + 1) evaluations."""
    o = opts or PSOOptions()
    lb, ub = np.atleast_1d(np.asarray(lb, float)), np.atleast_1d(np.asarray(ub, float))
    n, D = int(n_agents), lb.size
    span = ub - lb
    X = _initial(lb, ub, n, init, rng)
    V = rng.uniform(-1.0, 1.0, size=(n, D)) * (o.v_init * span)[None]
    F = _evaluate(f, X, n)
    P, PF = X.copy(), F.copy()                                        # personal bests
    g = int(np.argmin(PF))
    gx, gf = P[g].copy(), float(PF[g])                                # global best
    history = [gf]
    vmax = o.v_max * span
    L = int(iterations)
    for k in range(1, L + 1):                                         # loop over updates only
        w = o.w_start - (o.w_start - o.w_end) * k / L                 # w = w0 - (w0 - w1) k / L
        r1, r2 = rng.random((2, n, D))
        V = w * V + o.c1 * r1 * (P - X) + o.c2 * r2 * (gx[None] - X)  # v <- w v + c1 r1 (p - x) + c2 r2 (g - x)
        V = np.clip(V, -vmax, vmax)
        X = np.clip(X + V, lb, ub)                                    # x <- x + v, in the box
        F = _evaluate(f, X, n)
        better = F < PF                                               # strict: ties keep the old best
        P[better], PF[better] = X[better], F[better]
        g = int(np.argmin(PF))
        if PF[g] < gf:
            gx, gf = P[g].copy(), float(PF[g])
        history.append(gf)
    return GOAResult(best_x=gx, best_f=gf, history=np.asarray(history), positions=X,
                     fitness=F, iterations=L, n_evals=n * (L + 1), variant="pso",
                     options=o.model_dump())


def _sbx(p1: np.ndarray, p2: np.ndarray, eta: float,
         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Simulated binary crossover per gene (Deb & Agrawal 1995)."""
    u = rng.random(p1.shape)
    beta = np.where(u <= 0.5, (2.0 * u) ** (1.0 / (eta + 1.0)),       # spread factor beta
                    (1.0 / (2.0 * (1.0 - u) + 1e-300)) ** (1.0 / (eta + 1.0)))
    c1 = 0.5 * ((1.0 + beta) * p1 + (1.0 - beta) * p2)                # c = ((1 +- b) p1 + (1 -+ b) p2) / 2
    c2 = 0.5 * ((1.0 - beta) * p1 + (1.0 + beta) * p2)
    return c1, c2


def _blend(p1: np.ndarray, p2: np.ndarray, alpha: float,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """BLX-alpha: c = p1 + u (p2 - p1), u ~ U(-alpha, 1 + alpha) per gene."""
    u = rng.uniform(-alpha, 1.0 + alpha, size=(2,) + p1.shape)
    return p1 + u[0] * (p2 - p1), p1 + u[1] * (p2 - p1)


def ga_minimise(f: Objective, lb, ub, n_agents: int, iterations: int, *,
                rng: np.random.Generator, init: np.ndarray | None = None,
                opts: GAOptions | None = None) -> GOAResult:
    """Real-coded GA (module doc): ``iterations`` generations of ``n_agents``; each
    generation keeps ``n_elite`` and evaluates n_agents - n_elite children."""
    o = opts or GAOptions()
    lb, ub = np.atleast_1d(np.asarray(lb, float)), np.atleast_1d(np.asarray(ub, float))
    n, D = int(n_agents), lb.size
    span = ub - lb
    X = _initial(lb, ub, n, init, rng)
    F = _evaluate(f, X, n)
    n_elite = min(o.n_elite, n)
    n_child = n - n_elite
    n_pairs = (n_child + 1) // 2
    i = int(np.argmin(F))
    bx, bf = X[i].copy(), float(F[i])
    history, evals = [bf], n
    L = int(iterations)
    for k in range(1, L + 1):                                         # loop over generations only
        order = np.argsort(F, kind="stable")
        elite_X, elite_F = X[order[:n_elite]], F[order[:n_elite]]
        # tournament selection: 2 n_pairs winners, each the best of `tournament` random picks
        picks = rng.integers(0, n, size=(2 * n_pairs, o.tournament))
        win = picks[np.arange(2 * n_pairs), np.argmin(F[picks], axis=1)]
        p1, p2 = X[win[:n_pairs]], X[win[n_pairs:]]
        if o.crossover == "sbx":
            c1, c2 = _sbx(p1, p2, o.eta_c, rng)
        else:
            c1, c2 = _blend(p1, p2, o.blend_alpha, rng)
        cross = rng.random(n_pairs) < o.p_crossover                   # else the parents are copied
        c1 = np.where(cross[:, None], c1, p1)
        c2 = np.where(cross[:, None], c2, p2)
        C = np.concatenate([c1, c2])[:n_child]
        # Gaussian mutation, sigma decreasing linearly over the generations
        sigma = o.sigma_start - (o.sigma_start - o.sigma_end) * (k - 1) / max(L - 1, 1)
        mut = rng.random(C.shape) < o.p_mutation
        C = C + mut * rng.standard_normal(C.shape) * (sigma * span)[None]   # x += N(0, sigma^2)
        C = np.clip(C, lb, ub)
        FC = _evaluate(f, C, n_child)
        evals += n_child
        X = np.concatenate([elite_X, C])
        F = np.concatenate([elite_F, FC])
        i = int(np.argmin(F))
        if F[i] < bf:
            bx, bf = X[i].copy(), float(F[i])
        history.append(bf)
    return GOAResult(best_x=bx, best_f=bf, history=np.asarray(history), positions=X,
                     fitness=F, iterations=L, n_evals=evals, variant="ga", options=o.model_dump())


# --------------------------------------------------------------------------- planners
@register("pso")
class PSOPlanner(GOAPlanner):
    """GOA's planner with PSO as the optimiser (module doc)."""

    name = "pso"
    Options = PSOOptions

    def optimise(self, f, lb, ub, init, rng) -> GOAResult:
        prm = self.params
        return pso_minimise(f, lb, ub, prm.swarm_size, prm.iterations, rng=rng, init=init,
                            opts=self.opt)


@register("ga")
class GAPlanner(GOAPlanner):
    """GOA's planner with a real-coded GA as the optimiser (module doc)."""

    name = "ga"
    Options = GAOptions

    def optimise(self, f, lb, ub, init, rng) -> GOAResult:
        prm = self.params
        return ga_minimise(f, lb, ub, prm.swarm_size, prm.iterations, rng=rng, init=init,
                           opts=self.opt)
