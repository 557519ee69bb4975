"""The compiled kernels (services/planner/kernels.py, goa_kernels.py) against the numpy
formulations they replace, bit for bit (np.array_equal): numpy's sums, GOA's update, the
candidates' map, one swarm evaluation of eq. (12) (distances, look-ahead assessment,
tiers) and the straight check; numba is imported only when a planner needs it."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.planner import goa, goa_kernels
from services.planner.base import PlannerParams
from services.planner.core import GOAPlanner, square_to_disc
from shared import messages as m
from shared.npsum import np_sum
from tests.planner import goa_reference, sim

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)


def test_sums_are_numpys_pairwise_sums_in_its_chunks():
    rng = np.random.default_rng(0)
    for n in list(range(0, 300)) + [1000, 8191, 8192, 8193, 20000]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)
        assert np_sum(a, 0, n) == a.sum()
        if n > 5:
            assert np_sum(a, 3, n - 5) == a[3:n - 2].sum()
    for n in range(1, 40):                                            # einsum's dot (SSE2 lanes)
        u, v = rng.standard_normal((2, n)) * 10.0 ** rng.uniform(-6, 6, (2, n))
        assert goa_kernels._dot_sse2(u, v, n) == np.einsum("i,i->", u, v)


@pytest.mark.parametrize("seed", range(6))
def test_goa_update_equals_the_numpy_formulation(seed):
    """Random swarms, N 2-169 (rows of more than 128 terms summed in numpy's halves), D
    1-30, every distance and normalisation, coincident agents (ties, zero distances) and
    a collapsed swarm."""
    rng = np.random.default_rng(seed)
    for trial in range(40):
        n, D = int(rng.integers(2, 121) if trial % 10 else rng.integers(121, 170)), int(rng.integers(1, 31))
        pairs = D % 2 == 0 and bool(rng.integers(2))
        norm = ("mod2", "max", "minmax")[trial % 3]
        lb, ub = -rng.uniform(0.5, 50, D), rng.uniform(0.5, 50, D)
        X = rng.uniform(lb, ub, (n, D))
        X[n // 2:n // 2 + 2] = X[0]                                   # coincident agents
        if trial == 7:
            X[:] = X[0]                                               # all in one point
        T, c = rng.uniform(lb, ub), float(rng.choice([1.0, rng.uniform(1e-5, 1.0), 1e-5]))
        kw = dict(distance="pairs" if pairs else "full", normalise=norm)
        np.testing.assert_array_equal(goa.goa_update(X, T, c, lb, ub, **kw),
                                      goa_reference.goa_update(X, T, c, lb, ub, **kw))


def test_candidates_map_equals_square_to_disc():
    rng = np.random.default_rng(1)
    U = np.concatenate([rng.uniform(-1, 1, (500, 2)), [[0, 0], [1, 1], [-1, 0], [0, 1e-300]]])
    pl = GOAPlanner(PlannerParams())
    cy = pl._make_cycle(sim.odom((50, 50), 0, 0.0, B), np.array([80.0, 50.0]),
                        sim.obstacle_list([], 0, 0.0))
    np.testing.assert_array_equal(pl.candidates(U, cy), cy.p[None] + cy.step * square_to_disc(U))


def _scene(rng: np.random.Generator, n_obs: int, moving: bool) -> list:
    obs = []
    for i in range(n_obs):
        x, y = rng.uniform(38, 62, 2)
        v = rng.uniform(-4, 4, 2) if moving and i % 2 else np.zeros(2)
        if i % 3 == 2:                                                # a twin: exact ties
            o = dataclasses.replace(obs[-1])
        elif rng.uniform() < 0.5:
            o = sim.Obs("circle", x, y, radius=float(rng.uniform(0.5, 3)), vx=v[0], vy=v[1])
        else:
            o = sim.Obs("box", x, y, length=float(rng.uniform(1, 7)), width=float(rng.uniform(1, 4)),
                        theta=float(rng.uniform(0, np.pi)), vx=v[0], vy=v[1])
        obs.append(o)
    return obs


def random_cycles(pl: GOAPlanner, rng: np.random.Generator, trials: int):
    """(trial, cycle) of ``pl`` in random scenes: 0, 1, 6 or 30 obstacles (still or
    moving, twins among them), with and without a geofence, a goal disc, the fence check."""
    for trial in range(trials):
        moving, fence = trial % 2 == 0, B if trial % 3 else None
        obs = _scene(rng, [0, 1, 6, 30][trial % 4], moving)
        p = rng.uniform(47, 53, 2)
        od = sim.odom(p, trial, 0.1 * trial, fence)
        cy = pl._make_cycle(od, p + rng.uniform(-30, 30, 2), sim.obstacle_list(obs, trial, 0.1 * trial),
                            p + rng.uniform(-3, 3, 2), float(rng.uniform(0.5, 3)))
        if trial % 5 == 4:
            cy.goal_weight, cy.arrive = 0.3, np.array([p[0] + 1.0, p[1], 2.0])
        if trial % 4 == 3:
            cy.fence_here = 0.5 * cy.step                             # the fence check on
        yield trial, cy


CASES = [dict(), dict(contingency="hold"), dict(search_region="box"), dict(recovery_flee=False),
         dict(objective_lookahead=1), dict(lookahead_steps=1), dict(safety_margin=3.0),
         dict(contingency="hold", objective_lookahead=20)]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_one_swarm_evaluation_equals_the_numpy_objective(case):
    """objective (kernel) against objective_reference (numpy, plain distances): f, the
    assessment and eq. (12)'s clearance, for swarms spread and contracted, single
    points, beyond the step disc, with and without a geofence, a goal disc, escape
    weights, moving or still obstacles, no obstacle at all."""
    rng = np.random.default_rng(case)
    pl = GOAPlanner(PlannerParams(straight_guard=0.0, **CASES[case]))
    for trial, cy in random_cycles(pl, rng, 12):
        for spread in (1.0, 0.2, 1e-3, 2.5):                          # 2.5: beyond the step disc
            U = np.clip(rng.uniform(-spread, spread, (int(rng.integers(4, 120)), 2)), -3, 3)
            C = cy.p[None] + cy.step * U
            for pts in (C, C[:1], C[:3]):
                f = pl.objective(pts, cy)
                got = (f, *pl._assessed, pl._clr_obj)
                ref = pl.objective_reference(pts, cy)
                want = (ref, *pl._assessed, pl._clr_obj)
                for a, b in zip(got, want):
                    np.testing.assert_array_equal(a, b)


def test_non_finite_obstacles_take_the_numpy_objective():
    pl = GOAPlanner(PlannerParams())
    ol = sim.obstacle_list([sim.Obs("circle", 55, 50, radius=1)], 0, 0.0)
    cy = pl._make_cycle(sim.odom((50, 50), 0, 0.0, B), np.array([80.0, 50.0]), ol)
    C = cy.p[None] + cy.step * np.random.default_rng(0).uniform(-0.7, 0.7, (20, 2))
    C[3, 0] = np.nan
    f = pl.objective(C, cy)
    assert np.isinf(f[3]) or np.isnan(f[3])
    np.testing.assert_array_equal(f, pl.objective_reference(C, cy))


def test_numba_is_imported_only_when_a_planner_needs_it():
    """`goanav --help` and importing the planner's modules load no numba; the first GOA
    planner made loads the kernels (so that no cycle pays for it)."""
    import subprocess
    import sys
    probe = ("import sys\n{}\nprint('numba' in sys.modules, "
             "'services.planner.kernels' in sys.modules)")
    cases = {"from services.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
             "import services.planner.core, services.planner.goa, services.planner.shell":
             "False False",
             "from services.planner.core import GOAPlanner\nGOAPlanner()": "True True"}
    for code, want in cases.items():
        out = subprocess.run([sys.executable, "-c", probe.format(code)], capture_output=True,
                             text=True, check=True).stdout.split("\n")[-2]
        assert out == want, code


def test_straight_check_equals_the_numpy_one(monkeypatch):
    """straight_clear (kernels.straight_below) against its numpy form (taken when the
    prepared set says it is not finite) on random scenes: static and moving, clear and
    blocked, targets near and beyond the horizon."""
    from services.planner.obstacle_set import ObstacleSet
    rng = np.random.default_rng(3)
    pl = GOAPlanner(PlannerParams())
    cases = []
    for trial in range(60):
        obs = _scene(rng, int(rng.integers(1, 12)), trial % 2 == 0)
        p = rng.uniform(45, 55, 2)
        cy = pl._make_cycle(sim.odom(p, trial, 0.0, B), p, sim.obstacle_list(obs, trial, 0.0))
        target = p + rng.uniform(-40, 40, 2) * rng.choice([0.1, 1.0])
        cases.append((p, target, float(rng.uniform(0.5, 8.0)), cy))
    got = [pl.straight_clear(*c) for c in cases]
    prepare = ObstacleSet.prepare

    def not_finite(self, *a, **k):
        out = prepare(self, *a, **k)
        out.finite = False
        return out

    monkeypatch.setattr(ObstacleSet, "prepare", not_finite)
    want = [pl.straight_clear(*c) for c in cases]
    assert got == want and 10 < sum(got) < 50                         # both outcomes seen


@pytest.mark.parametrize("seed", range(3))
def test_inlined_distances_are_libms(seed):
    """kernels.sdf_rows with libm's hypot inlined (every exact distance of a column in
    selects, the rest of the range by libm's call) against the plain calls: columns of 1
    to 9 rows (twins: ties), points on faces and corners (a zero offset), and offsets
    tiny (1e-300) and huge (1e200), where the inlined form hands over to libm."""
    from services.planner import kernels

    rng = np.random.default_rng(seed)
    for trial in range(30):
        R = int(rng.integers(1, 10))
        par = np.zeros((9, R))
        par[0:2] = rng.uniform(-5, 5, (2, R))
        th = rng.uniform(0, np.pi, R)
        par[2], par[3] = np.cos(th), np.sin(th)
        par[4:6] = rng.uniform(0, 2, (2, R)) * (rng.uniform(size=R) < 0.7)   # circles: 0 extents
        par[6] = rng.uniform(0, 1, R)
        par[7] = np.hypot(par[4], par[5]) + par[6]
        par[8] = np.minimum(par[4], par[5]) + par[6]
        if R > 2:
            par[:, 1] = par[:, 0]                                    # a twin row: exact ties
        P = int(rng.integers(1, 60))
        X, Y = rng.uniform(-8, 8, (2, 1, P))
        X[0, 0], Y[0, 0] = par[0, 0] + par[4, 0], par[1, 0]          # on a face or the centre
        if P > 3:
            X[0, 1], Y[0, 1] = par[0, 0] + 1e-300, par[1, 0] + 1e-300  # tiny offsets
            X[0, 2], Y[0, 2] = 1e200, -1e200                         # huge offsets
        args = (np.zeros(1, np.int64), np.array([R]), np.full(1, -1), par, 2.0 * 7.0)
        got = kernels.sdf_rows(X, Y, *args, np.empty((1, P)), True)
        want = kernels.sdf_rows(X, Y, *args, np.empty((1, P)), False)
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))
