"""GOA as a general optimiser: known optima, bounds, determinism, shapes, and one
iteration against a slow loop-based oracle of eq. (7)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner import goa
from shared.seeding import stream_rng


# --------------------------------------------------------------------------- oracle
def oracle_update(X, T, c, lb, ub, *, pairs: bool, normalise: str, f=0.5, l=1.5):
    """Eq. (7) written out with loops, as in the authors' GOA.m (pairs) or with one
    D-dimensional distance (full). X must already be padded for pairs."""
    X = np.asarray(X, float)
    n, dim = X.shape
    blocks = [(k, k + 2) for k in range(0, dim, 2)] if pairs else [(0, dim)]
    # raw distances per block, for the normalisations that need the population's range
    raw = {}
    for (a, b) in blocks:
        for i in range(n):
            for j in range(n):
                raw[(a, i, j)] = math.sqrt(sum((X[j, k] - X[i, k]) ** 2 for k in range(a, b)))
    out = np.zeros_like(X)
    for i in range(n):
        S_total = np.zeros(dim)
        for (a, b) in blocks:
            dists = [raw[(a, ii, jj)] for ii in range(n) for jj in range(n)]
            off = [raw[(a, ii, jj)] for ii in range(n) for jj in range(n) if ii != jj]
            dmax, dmin = max(dists), min(off)
            S_i = np.zeros(b - a)
            for j in range(n):
                if i == j:
                    continue
                dist = raw[(a, i, j)]
                r_ij = (X[j, a:b] - X[i, a:b]) / (dist + np.finfo(float).eps)
                if normalise == "mod2":
                    xj_xi = 2.0 + math.fmod(dist, 2.0)
                elif normalise == "max":
                    xj_xi = 1.0 + 3.0 * dist / dmax if dmax > 0 else 1.0
                else:  # minmax
                    xj_xi = 1.0 + 3.0 * (dist - dmin) / (dmax - dmin) if dmax > dmin else 1.0
                s = f * math.exp(-xj_xi / l) - math.exp(-xj_xi)
                S_i = S_i + ((ub[a:b] - lb[a:b]) * c / 2.0) * s * r_ij
            S_total[a:b] = S_i
        X_new = c * S_total + T
        out[i] = np.minimum(np.maximum(X_new, lb), ub)
    return out


@pytest.mark.parametrize("pairs,normalise,dim", [
    (True, "mod2", 4), (True, "mod2", 2), (False, "max", 3), (False, "max", 2),
    (False, "mod2", 5), (True, "max", 6), (False, "minmax", 3),
])
def test_one_update_matches_the_loop_oracle(pairs, normalise, dim):
    rng = np.random.default_rng(dim + 10 * pairs)
    n = 7
    lb, ub = -3.0 * np.ones(dim), 5.0 * np.ones(dim)
    X = rng.uniform(lb, ub, size=(n, dim))
    X[3] = X[2]                      # coincident agents: eps keeps them force-free
    T = rng.uniform(lb, ub)
    for c in (1.0, 0.37, 1e-3):
        fast = goa.goa_update(X, T, c, lb, ub, distance="pairs" if pairs else "full",
                              normalise=normalise)
        slow = oracle_update(X, T, c, lb, ub, pairs=pairs, normalise=normalise)
        np.testing.assert_allclose(fast, slow, rtol=1e-10, atol=1e-12)


def test_a_first_swarm_iteration_is_the_oracle_step_with_eq8_c():
    """GOASwarm: init, one run iteration == oracle with c of eq. (8), target = best."""
    f = goa.sphere
    lb, ub = -10.0 * np.ones(3), 10.0 * np.ones(3)
    for variant in ("reference", "paper"):
        rng = np.random.default_rng(5)
        init = rng.uniform(lb, ub, size=(9, 3))
        sw = goa.GOASwarm(f, lb, ub, 9, rng=stream_rng(0, "t"), variant=variant, init=init)
        X0, T0 = sw.X.copy(), sw.best_x.copy()
        v = goa.VARIANTS[variant]
        res = sw.run(1)
        lbp, ubp = sw.lb, sw.ub                  # padded for pairs (odd D)
        c1 = goa.c_schedule(1, 1.0, v["c_min"], v["schedule"])[0]   # eq. (8) for L = 1
        expect = oracle_update(X0, T0, c1, lbp, ubp, pairs=v["distance"] == "pairs",
                               normalise=v["normalise"])
        np.testing.assert_allclose(sw.X, expect, rtol=1e-10, atol=1e-12)
        assert res.best_f == min(float(f(X0[:, :3]).min()), float(f(expect[:, :3]).min()))
        if variant == "reference":
            assert sw.X.shape[1] == 4 and lbp[-1] == -100.0   # MATLAB's dummy dimension


def test_c_schedule_eq8():
    c = goa.c_schedule(10, 1.0, 1e-5, "eq8")
    assert len(c) == 10 and c[-1] == pytest.approx(1e-5)
    np.testing.assert_allclose(np.diff(c), -(1.0 - 1e-5) / 10)
    m = goa.c_schedule(10, 1.0, 4e-5, "matlab")
    assert m[0] == pytest.approx(1.0 - 2 * (1.0 - 4e-5) / 11) and m[-1] == pytest.approx(4e-5)
    assert len(goa.c_schedule(0)) == 0


def test_social_force_shape():
    # repulsion near, attraction far, zero near 2.079 for f = 0.5, l = 1.5
    assert goa.social_force(np.array(1.0)) < 0 < goa.social_force(np.array(4.0))
    assert goa.social_force(np.array(2.0794)) == pytest.approx(0.0, abs=1e-4)


# --------------------------------------------------------------------------- optima
@pytest.mark.parametrize("variant", ["reference", "paper"])
def test_sphere_2d_reaches_the_optimum(variant):
    """Threshold 1e-4 on [-100, 100]^2 (measured: ~1e-7 typical, 1e-4 worst of 10 seeds)."""
    res = goa.goa_minimise(goa.sphere, -100 * np.ones(2), 100 * np.ones(2), 100, 100,
                           seed=0, variant=variant)
    assert res.best_f < 1e-4
    assert np.all(np.abs(res.best_x) < 1e-2)
    assert np.all(np.diff(res.history) <= 0) and len(res.history) == 101


@pytest.mark.parametrize("variant", ["reference", "paper"])
def test_sphere_10d_reaches_near_the_optimum(variant):
    """Threshold 0.1 on [-100, 100]^10 after 200 iterations (the start is ~3e4; measured
    5e-3 paper / 1.3e-2 reference median over 10 seeds)."""
    res = goa.goa_minimise(goa.sphere, -100 * np.ones(10), 100 * np.ones(10), 100, 200,
                           seed=0, variant=variant)
    assert res.best_f < 0.1
    assert res.history[0] > 1e3


def test_rastrigin_2d_global_optimum():
    res = goa.goa_minimise(goa.rastrigin, -5.12 * np.ones(2), 5.12 * np.ones(2), 100, 200, seed=0)
    assert res.best_f == pytest.approx(0.0, abs=1e-4)
    assert np.all(np.abs(res.best_x) < 1e-3)


# --------------------------------------------------------------------------- behaviour
def test_bounds_are_respected_and_the_optimum_outside_is_met_at_the_bound():
    seen = []

    def f(X):
        seen.append(X.copy())
        return np.sum((X - 200.0) ** 2, axis=1)          # optimum beyond ub

    lb, ub = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 3.0, 0.5])
    for variant in ("reference", "paper"):
        seen.clear()
        res = goa.goa_minimise(f, lb, ub, 30, 40, seed=1, variant=variant)
        allx = np.concatenate(seen)
        assert allx.shape[1] == 3                        # the dummy dimension never shows
        assert np.all(allx >= lb) and np.all(allx <= ub)
        assert np.all(res.best_x >= lb) and np.all(res.best_x <= ub)
        if variant == "paper":
            np.testing.assert_allclose(res.best_x, ub)   # pushed against the bounds


def test_determinism_for_a_seed():
    a = goa.goa_minimise(goa.rastrigin, -5 * np.ones(3), 5 * np.ones(3), 40, 30, seed=7)
    b = goa.goa_minimise(goa.rastrigin, -5 * np.ones(3), 5 * np.ones(3), 40, 30, seed=7)
    c = goa.goa_minimise(goa.rastrigin, -5 * np.ones(3), 5 * np.ones(3), 40, 30, seed=8)
    np.testing.assert_array_equal(a.best_x, b.best_x)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)


@pytest.mark.parametrize("n", [2, 7, 100])
@pytest.mark.parametrize("dim", [1, 2, 3, 5])
@pytest.mark.parametrize("variant", ["reference", "paper"])
def test_shapes_for_any_n_and_d(n, dim, variant):
    shapes = set()

    def f(X):
        shapes.add(X.shape)
        return goa.sphere(X)

    res = goa.goa_minimise(f, -np.ones(dim), np.ones(dim), n, 3, seed=0, variant=variant)
    assert shapes == {(n, dim)}
    assert res.best_x.shape == (dim,) and res.positions.shape == (n, dim)
    assert res.fitness.shape == (n,) and res.history.shape == (4,) and res.iterations == 3
    assert res.n_evals == 4 * n


def test_coincident_agents_stay_finite():
    init = np.zeros((10, 2))
    res = goa.goa_minimise(goa.sphere, -np.ones(2), np.ones(2), 10, 5, seed=0, init=init)
    assert np.all(np.isfinite(res.positions))
    assert res.best_f == 0.0


def test_target_is_elitist_with_strict_less_than():
    # a flat objective: the first agent of the initial population stays the target
    init = np.array([[0.5, 0.5], [0.1, 0.2]])
    res = goa.goa_minimise(lambda X: np.ones(len(X)), -np.ones(2), np.ones(2), 20, 10,
                           seed=0, init=init)
    np.testing.assert_array_equal(res.best_x, [0.5, 0.5])


def test_infeasible_and_nan_values_never_become_the_target():
    def f(X):
        y = goa.sphere(X - 0.5)
        y[X[:, 0] > 0.0] = np.inf                      # right half infeasible
        y[X[:, 1] > 0.5] = np.nan                      # NaN counts as infeasible
        return y

    res = goa.goa_minimise(f, -np.ones(2), np.ones(2), 50, 30, seed=3)
    assert np.isfinite(res.best_f) and res.best_x[0] <= 0.0 and res.best_x[1] <= 0.5
    assert res.best_f == pytest.approx(0.25, abs=1e-3)        # the feasible optimum (0, 0)


def test_rescore_adopts_a_new_objective():
    lb, ub = -np.ones(2), np.ones(2)
    sw = goa.GOASwarm(lambda X: goa.sphere(X - 0.5), lb, ub, 30, rng=stream_rng(0, "t"))
    sw.run(30)
    old_best = sw.best_x.copy()
    moved = lambda X: goa.sphere(X + 0.5)              # the world moved
    new_f = sw.rescore(moved)
    assert new_f <= float(moved(old_best[None])[0]) + 1e-12
    assert new_f == pytest.approx(min(float(moved(old_best[None])[0]), float(moved(sw.X).min())))
    sw.run(30)
    assert np.all(np.abs(sw.best_x + 0.5) < 0.05)


def test_target_argument_is_rescored_and_kept_when_best():
    f = lambda X: goa.sphere(X - 0.3)
    res = goa.goa_minimise(f, -np.ones(2), np.ones(2), 10, 0, seed=0, target=[0.3, 0.3])
    np.testing.assert_allclose(res.best_x, [0.3, 0.3])
    assert res.best_f == 0.0
    bad = goa.goa_minimise(f, -np.ones(2), np.ones(2), 10, 0, seed=0, target=[-1, -1])
    assert bad.best_f < float(f(np.array([[-1.0, -1.0]]))[0])


def test_callback_can_stop_early():
    calls = []
    res = goa.goa_minimise(goa.sphere, -np.ones(2), np.ones(2), 10, 50, seed=0,
                           callback=lambda k, sw: calls.append(k) or k == 5)
    assert calls == [1, 2, 3, 4, 5] and res.iterations == 5


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        goa.goa_minimise(goa.sphere, [1.0, 0.0], [0.0, 1.0], 10, 1)
    with pytest.raises(ValueError):
        goa.goa_minimise(lambda X: np.zeros(3), -np.ones(2), np.ones(2), 10, 1)
    with pytest.raises(ValueError):
        goa.goa_minimise(goa.sphere, -np.ones(2), np.ones(2), 10, 1, variant="nope")
    with pytest.raises(ValueError):
        goa.goa_minimise(goa.sphere, -np.ones(2), np.ones(2), 1, 1)
