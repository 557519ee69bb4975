"""The Grasshopper Optimisation Algorithm (GOA), vectorised numpy, usable on its own.

Saremi, Mirjalili & Lewis (2017), as used by the paper (eqs. 3, 7, 8):

    s(r) = f exp(-r / l) - exp(-r)                                            (3)
    X_i^d = c * ( sum_{j != i} c (ub_d - lb_d) / 2 * s(|x_j - x_i|^) (x_j - x_i)/d_ij ) + T_d   (7)
    c = c_max - l (c_max - c_min) / L                                         (8)

where ``^`` is the distance normalisation and T the target (best position so far).

Two variants (``variant=``), which differ in three choices:

===============  ==========================================  ============================
choice           ``"reference"`` (the authors' MATLAB code)   ``"paper"`` (the paper's text)
===============  ==========================================  ============================
distance map     ``2 + (d mod 2)``  (into [2, 4))             ``1 + 3 d / max_ij d``  (into [1, 4])
distance         per pair of dimensions (2k, 2k+1); odd D     one D-dimensional distance
                 padded with a dummy dimension in [-100, 100]
c schedule       MATLAB: ``l = 2..L+1`` over ``L + 1``        eq. (8) with ``l = 1..L``
c_min            4e-5                                         1e-5 (Table 1)
===============  ==========================================  ============================

``distance=`` and ``normalise=`` override the variant's choice one by one. Everything
else is common: synchronous update (all new positions from the old ones), clamping to
``[lb, ub]``, the target is elitist with a strict ``<`` and ``eps`` stays in the unit
vector (coincident agents exert no force). There is NO Python loop over agents: one
iteration is a handful of (N, N, ...) array operations; only iterations are looped.

In a changing world (the planner), the objective changes between calls: pass the previous
best as ``target=`` (it is re-scored with the new objective before the first iteration)
or keep a :class:`GOASwarm` and call :meth:`GOASwarm.rescore` with the new objective.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np

from shared.seeding import stream_rng

Objective = Callable[[np.ndarray], np.ndarray]   # (N, D) -> (N,); +inf = infeasible
Variant = Literal["reference", "paper"]
Distance = Literal["pairs", "full"]
Normalise = Literal["mod2", "max", "minmax"]

EPS = float(np.finfo(float).eps)   # MATLAB's eps, kept in the unit vector
PAD_BOUND = 100.0                  # MATLAB's bounds of the dummy dimension for odd D
F_ATTR = 0.5                       # attraction intensity f of eq. (3)
L_ATTR = 1.5                       # attractive length scale l of eq. (3)

VARIANTS: dict[str, dict] = {
    "reference": {"distance": "pairs", "normalise": "mod2", "c_min": 4e-5, "schedule": "matlab"},
    "paper": {"distance": "full", "normalise": "max", "c_min": 1e-5, "schedule": "eq8"},
}
DEFAULT_VARIANT: Variant = "paper"   # chosen by measurement: see docs/planner.md


# --------------------------------------------------------------------------- pieces
def social_force(r: np.ndarray, f: float = F_ATTR, l: float = L_ATTR) -> np.ndarray:
    """s(r) of eq. (3): attraction (> 0) far, repulsion (< 0) near; r dimensionless."""
    nr = -np.asarray(r)
    return f * np.exp(nr / l) - np.exp(nr)   # (3) s(r) = f e^(-r/l) - e^(-r)


def c_schedule(iterations: int, c_max: float = 1.0, c_min: float = 1e-5,
               schedule: Literal["eq8", "matlab"] = "eq8") -> np.ndarray:
    """The coefficient c of eq. (8) for each of ``iterations`` position updates.

    ``eq8``: l = 1..L over L (ends at c_min). ``matlab``: the authors' code counts the
    initial evaluation as iteration 1, so l = 2..L+1 over L+1 (also ends at c_min).
    """
    L = int(iterations)
    if L < 1:
        return np.zeros(0)
    l = np.arange(1, L + 1, dtype=float)
    if schedule == "matlab":
        return c_max - (l + 1.0) * (c_max - c_min) / (L + 1.0)   # (8) with MATLAB's l, L
    return c_max - l * (c_max - c_min) / L                       # (8) c = cmax - l (cmax - cmin) / L


def normalise_distances(d: np.ndarray, how: Normalise) -> np.ndarray:
    """Map raw distances d (P, N, N) to the argument of s, per block p (first axis).

    ``mod2``: 2 + (d mod 2) (MATLAB). ``max``: 1 + 3 d / max_ij d, so the farthest pair
    maps to 4 and coincident agents to 1. ``minmax``: 1 + 3 (d - min_{i!=j} d) /
    (max d - min_{i!=j} d). A block whose distances are all equal maps to 1.
    """
    if how == "mod2":
        # MATLAB: xj_xi = 2 + rem(Dist, 2); d - 2 floor(d / 2) is rem exactly for d >= 0
        return 2.0 + (d - 2.0 * np.floor(d * 0.5))
    dmax = d.max(axis=(1, 2))[:, None, None]       # (P, 1, 1)
    if how == "max":
        scale = np.where(dmax > 0.0, 3.0 / np.where(dmax > 0.0, dmax, 1.0), 0.0)
        return 1.0 + d * scale                     # d^ = 1 + 3 d / max d, in [1, 4]
    if how == "minmax":
        n = d.shape[1]
        off = ~np.eye(n, dtype=bool)
        dmin = (d[:, off].min(axis=1) if n > 1 else np.zeros(d.shape[0]))[:, None, None]
        span = dmax - dmin
        scale = np.where(span > 0.0, 3.0 / np.where(span > 0.0, span, 1.0), 0.0)
        return 1.0 + np.clip(d - dmin, 0.0, None) * scale   # d^ = 1 + 3 (d - dmin) / (dmax - dmin)
    raise ValueError(f"unknown distance normalisation {how!r}")


NORMALISE = {"mod2": 0, "max": 1, "minmax": 2}   # the kernel's codes


def goa_update(X: np.ndarray, T: np.ndarray, c: float, lb: np.ndarray, ub: np.ndarray, *,
               distance: Distance = "full", normalise: Normalise = "max",
               f_attr: float = F_ATTR, l_attr: float = L_ATTR) -> np.ndarray:
    """One synchronous GOA position update, eq. (7), then clamping to [lb, ub].

    X (N, D) positions, T (D,) target, lb/ub (D,). With ``distance="pairs"`` D must be
    even (pad first: :func:`pad_problem`); D = 2 is one pair either way. Returns the new
    (N, D) positions. Compiled (services/planner/goa_kernels.py: the distances, the
    normalisation, the social force of eq. (3) and its weights on the upper triangle of
    the symmetric N x N matrix, the sums over j), no loop in Python; the numpy
    formulation it reproduces bit for bit is tests/planner/goa_reference.py.
    """
    X = np.ascontiguousarray(X, dtype=float)
    n, dim = X.shape
    if distance == "pairs" and dim % 2:
        raise ValueError("pairs distance needs an even dimension count (pad it)")
    if normalise not in NORMALISE:
        raise ValueError(f"unknown distance normalisation {normalise!r}")
    lb, ub, T = _vector(lb, dim), _vector(ub, dim), _vector(T, dim)
    return _kernels().goa_update(X, T, float(c), lb, ub, distance == "pairs",
                                 NORMALISE[normalise], float(f_attr), float(l_attr), fast_libm())


def _vector(v, dim: int) -> np.ndarray:
    """v as a contiguous float (dim,) array (a scalar broadcast)."""
    if isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == (dim,):
        return np.ascontiguousarray(v)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), (dim,)))


@functools.lru_cache(maxsize=1)
def fast_libm() -> bool:
    """Whether the kernels' inlined exp and hypot give this process's libm bits (checked
    once: shared/libm.py); else they call libm."""
    from shared.libm import matches_libm
    return matches_libm()


@functools.lru_cache(maxsize=1)
def _kernels():
    """services.planner.goa_kernels, imported when first needed (numba is not light)."""
    from . import goa_kernels
    return goa_kernels


def pad_problem(lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """MATLAB's handling of an odd dimension count for pairs: one dummy dimension with
    bounds [-100, 100]. Returns (lb, ub, padded)."""
    if lb.size % 2 == 0:
        return lb, ub, False
    return np.append(lb, -PAD_BOUND), np.append(ub, PAD_BOUND), True


# --------------------------------------------------------------------------- swarm
@dataclass
class SwarmSetup:
    """A swarm's options resolved from its variant, its box (padded for pairs of an odd
    dimension count) and its initial population X (N, D'), before any evaluation."""

    variant: str
    distance: Distance
    normalise: Normalise
    schedule: str
    c_max: float
    c_min: float
    f_attr: float
    l_attr: float
    dim: int                         # the problem's dimension count (D' = dim + padded)
    n: int
    padded: bool
    lb: np.ndarray
    ub: np.ndarray
    X: np.ndarray


def swarm_setup(lb, ub, n_agents: int, *, rng: np.random.Generator,
                variant: Variant = DEFAULT_VARIANT, init: np.ndarray | None = None,
                c_max: float = 1.0, c_min: float | None = None, f_attr: float = F_ATTR,
                l_attr: float = L_ATTR, distance: Distance | None = None,
                normalise: Normalise | None = None) -> SwarmSetup:
    """What :class:`GOASwarm` starts from (its arguments, the same meaning): the options,
    the box and the initial population, uniform in the box (``rng``: N x D' draws) with
    ``init``'s rows first, clamped."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown GOA variant {variant!r}; known: {', '.join(VARIANTS)}")
    v = VARIANTS[variant]
    lb = np.atleast_1d(np.asarray(lb, float))
    ub = np.atleast_1d(np.asarray(ub, float))
    if lb.shape != ub.shape or lb.ndim != 1 or np.any(ub <= lb):
        raise ValueError("lb and ub must be 1-D of equal length with lb < ub")
    if n_agents < 2:
        raise ValueError("GOA needs at least 2 agents")
    dim, n = lb.size, int(n_agents)
    dist: Distance = distance or v["distance"]
    padded = False
    if dist == "pairs":
        lb, ub, padded = pad_problem(lb, ub)
    X = rng.uniform(lb, ub, size=(n, lb.size))   # initialization.m: rand .* (ub-lb) + lb
    if init is not None:
        init = np.atleast_2d(np.asarray(init, float))
        m = min(len(init), n)
        if init.shape[1] != dim:
            raise ValueError(f"init has {init.shape[1]} columns, the problem {dim}")
        X[:m, :dim] = init[:m]
    return SwarmSetup(variant=variant, distance=dist, normalise=normalise or v["normalise"],
                      schedule=v["schedule"], c_max=float(c_max),
                      c_min=float(v["c_min"] if c_min is None else c_min),
                      f_attr=float(f_attr), l_attr=float(l_attr), dim=dim, n=n,
                      padded=padded, lb=lb, ub=ub, X=np.clip(X, lb, ub))


@dataclass
class GOAResult:
    """Outcome of a run. ``history[k]``: best value after k updates (k = 0: initial)."""

    best_x: np.ndarray
    best_f: float
    history: np.ndarray
    positions: np.ndarray            # final population (N, D)
    fitness: np.ndarray              # its objective values (N,)
    iterations: int                  # position updates done
    n_evals: int
    variant: str = ""
    options: dict = field(default_factory=dict)


def _evaluate(f: Objective, X: np.ndarray, n: int) -> np.ndarray:
    y = np.asarray(f(X), float).reshape(-1)
    if y.shape[0] != n:
        raise ValueError(f"objective returned {y.shape[0]} values for {n} agents")
    return np.where(np.isnan(y), np.inf, y)   # NaN counts as infeasible


class GOASwarm:
    """A GOA population that can be stepped, and re-scored when the objective changes.

    ``f`` evaluates a whole population: (N, D) -> (N,). ``init`` (M, D), M <= N, gives
    the first M agents (the rest uniform in the bounds). ``target`` (D,): a previous best,
    re-scored with ``f`` and kept as the target if no agent is strictly better.
    """

    def __init__(self, f: Objective, lb, ub, n_agents: int = 100, *,
                 rng: np.random.Generator, variant: Variant = DEFAULT_VARIANT,
                 init: np.ndarray | None = None, target: np.ndarray | None = None,
                 c_max: float = 1.0, c_min: float | None = None,
                 f_attr: float = F_ATTR, l_attr: float = L_ATTR,
                 distance: Distance | None = None, normalise: Normalise | None = None):
        s = swarm_setup(lb, ub, n_agents, rng=rng, variant=variant, init=init, c_max=c_max,
                        c_min=c_min, f_attr=f_attr, l_attr=l_attr, distance=distance,
                        normalise=normalise)
        self.variant, self.distance, self.normalise = s.variant, s.distance, s.normalise
        self.schedule, self.c_max, self.c_min = s.schedule, s.c_max, s.c_min
        self.f_attr, self.l_attr = s.f_attr, s.l_attr
        self.dim, self.n, self.padded = s.dim, s.n, s.padded
        self.lb, self.ub = s.lb, s.ub
        self.f = f
        self.X = s.X
        self.n_evals = 0
        self.fit = self._eval(self.X)
        i = int(np.argmin(self.fit))                       # first of the best (MATLAB's sort)
        self.best_x, self.best_f = self.X[i].copy(), float(self.fit[i])
        if target is not None:
            t = np.clip(np.asarray(target, float).reshape(-1), self.lb[: self.dim], self.ub[: self.dim])
            tx = self.best_x.copy()
            tx[: self.dim] = t
            tf = float(self._eval(tx[None, :])[0])
            if tf <= self.best_f:        # the carried-over target keeps its place on ties
                self.best_x, self.best_f = tx, tf

    def _eval(self, X: np.ndarray) -> np.ndarray:
        self.n_evals += len(X)
        return _evaluate(self.f, X[:, : self.dim], len(X))

    def rescore(self, f: Objective | None = None) -> float:
        """Adopt a new objective (or re-evaluate under the same one): the target and the
        population are re-scored; the target stays unless an agent is strictly better.
        Returns the new best value."""
        if f is not None:
            self.f = f
        self.best_f = float(self._eval(self.best_x[None, :])[0])
        self.fit = self._eval(self.X)
        self._update_target()
        return self.best_f

    def _update_target(self) -> None:
        i = int(np.argmin(self.fit))
        if self.fit[i] < self.best_f:   # strict <: only a better agent replaces the target
            self.best_x, self.best_f = self.X[i].copy(), float(self.fit[i])

    def step(self, c: float) -> None:
        """One update of every agent (eq. 7) with coefficient c, evaluation, target."""
        self.X = goa_update(self.X, self.best_x, c, self.lb, self.ub, distance=self.distance,
                            normalise=self.normalise, f_attr=self.f_attr, l_attr=self.l_attr)
        self.fit = self._eval(self.X)
        self._update_target()

    def run(self, iterations: int,
            callback: Callable[[int, "GOASwarm"], bool | None] | None = None) -> GOAResult:
        """``iterations`` updates with c from eq. (8). ``callback(k, swarm)`` after each;
        returning True stops early."""
        cs = c_schedule(iterations, self.c_max, self.c_min, self.schedule)
        history = [self.best_f]
        done = 0
        for k, c in enumerate(cs, start=1):
            self.step(float(c))
            history.append(self.best_f)
            done = k
            if callback is not None and callback(k, self):
                break
        return GOAResult(best_x=self.best_x[: self.dim].copy(), best_f=self.best_f,
                         history=np.asarray(history), positions=self.X[:, : self.dim].copy(),
                         fitness=self.fit.copy(), iterations=done, n_evals=self.n_evals,
                         variant=self.variant,
                         options={"distance": self.distance, "normalise": self.normalise,
                                  "c_max": self.c_max, "c_min": self.c_min,
                                  "schedule": self.schedule})


def goa_minimise(f: Objective, lb, ub, n_agents: int = 100, iterations: int = 100, *,
                 seed: int | None = None, rng: np.random.Generator | None = None,
                 variant: Variant = DEFAULT_VARIANT, init: np.ndarray | None = None,
                 target: np.ndarray | None = None, c_max: float = 1.0,
                 c_min: float | None = None, f_attr: float = F_ATTR, l_attr: float = L_ATTR,
                 distance: Distance | None = None, normalise: Normalise | None = None,
                 callback: Callable[[int, GOASwarm], bool | None] | None = None) -> GOAResult:
    """Minimise ``f`` over the box [lb, ub] with GOA.

    f: population objective (N, D) -> (N,) (+inf or NaN: infeasible). lb, ub: (D,) or
    scalars with D taken from the longer. n_agents: N. iterations: position updates L.
    seed / rng: the random initial population (``rng`` wins; ``seed`` draws from
    ``stream_rng(seed, "goa")``). variant: ``"reference"`` or ``"paper"`` (module doc);
    c_min None: the variant's value. init: first agents' positions (warm start). target:
    a previous best to re-score (changing objective). callback(k, swarm) -> stop?
    """
    if rng is None:
        rng = stream_rng(0 if seed is None else seed, "goa")
    lb_a, ub_a = np.atleast_1d(np.asarray(lb, float)), np.atleast_1d(np.asarray(ub, float))
    if lb_a.size != ub_a.size:
        size = max(lb_a.size, ub_a.size)
        lb_a, ub_a = np.broadcast_to(lb_a, size).copy(), np.broadcast_to(ub_a, size).copy()
    swarm = GOASwarm(f, lb_a, ub_a, n_agents, rng=rng, variant=variant, init=init,
                     target=target, c_max=c_max, c_min=c_min, f_attr=f_attr, l_attr=l_attr,
                     distance=distance, normalise=normalise)
    return swarm.run(iterations, callback)


# --------------------------------------------------------------------------- test functions
def sphere(X: np.ndarray) -> np.ndarray:
    """sum x^2; minimum 0 at the origin."""
    return np.sum(np.asarray(X, float) ** 2, axis=1)


def rastrigin(X: np.ndarray) -> np.ndarray:
    """10 D + sum (x^2 - 10 cos 2 pi x); minimum 0 at the origin, usual box [-5.12, 5.12]."""
    X = np.asarray(X, float)
    return 10.0 * X.shape[1] + np.sum(X ** 2 - 10.0 * np.cos(2.0 * np.pi * X), axis=1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    """sum 100 (x_{k+1} - x_k^2)^2 + (1 - x_k)^2; minimum 0 at (1, ..., 1)."""
    X = np.asarray(X, float)
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


def ackley(X: np.ndarray) -> np.ndarray:
    """Ackley; minimum 0 at the origin, usual box [-32.768, 32.768]."""
    X = np.asarray(X, float)
    d = X.shape[1]
    return (-20.0 * np.exp(-0.2 * np.sqrt(np.sum(X ** 2, axis=1) / d))
            - np.exp(np.sum(np.cos(2.0 * np.pi * X), axis=1) / d) + 20.0 + np.e)


FUNCTIONS: dict[str, tuple[Objective, float]] = {
    # name: (function, half-width of the usual symmetric box)
    "sphere": (sphere, 100.0),
    "rastrigin": (rastrigin, 5.12),
    "rosenbrock": (rosenbrock, 30.0),
    "ackley": (ackley, 32.768),
}
