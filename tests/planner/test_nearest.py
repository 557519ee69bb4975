"""The compiled nearest-point queries (services/planner/nearest.py) against scipy's cKDTree,
bit for bit: random point sets in cm and m sizes, bounds near, far and infinite, queries
inside and outside the points' box, on a point and not finite; and the planner's two point
memories (StaticPoints, ExactPoints) against their grid versions."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from services.planner.nearest import GridExactPoints, GridStaticPoints, PointGrid
from services.planner.obstacles import ExactPoints, StaticPoints


def _tree(P, sig, Q, ub, k):
    d, i = cKDTree(P).query(Q.reshape(-1, 2), k=1, distance_upper_bound=ub)
    return (d - k * np.append(sig, 0.0)[i]).reshape(Q.shape[:-1])


@pytest.mark.parametrize("seed", range(6))
def test_point_grid_is_the_kd_tree(seed):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.integers(1, 300))
        scale = 10.0 ** rng.uniform(-2, 2.5)                      # m to cm scenes
        P = rng.uniform(0, 1, (n, 2)) * scale * rng.uniform(0.02, 1, 2)   # walls and blobs
        sig = rng.uniform(0, 0.02, n) * scale
        Q = rng.uniform(-0.5, 1.5, (7, 9, 2)) * scale
        Q[0, :min(n, 9)] = P[:min(n, 9)]                            # on a point
        ub = float(rng.choice([rng.uniform(0.01, 0.5) * scale, 3.0 * scale, np.inf]))
        k = float(rng.choice([0.0, 2.0]))
        got = PointGrid(P, sig).sdf(Q, ub, k)
        assert got.shape == Q.shape[:-1]
        assert np.array_equal(got, _tree(P, sig, Q, ub, k))


def test_ties_give_the_same_distance():
    """On a lattice with repeated points the distance is the tree's (which of two equally
    near points is taken can differ; their distance cannot)."""
    rng = np.random.default_rng(7)
    P = np.round(rng.uniform(0, 10, (300, 2)))
    Q = np.round(rng.uniform(-2, 12, (400, 2)) * 2) / 2
    d, _ = cKDTree(P).query(Q, k=1, distance_upper_bound=2.5)
    assert np.array_equal(PointGrid(P).sdf(Q, 2.5), d)


def test_far_and_not_finite_queries_read_inf():
    g = PointGrid(np.array([[0.0, 0.0], [1.0, 0.0]]))
    Q = np.array([[50.0, 50.0], [np.nan, 0.0], [np.inf, 0.0], [0.5, 0.1], [1e300, -1e300]])
    d = g.sdf(Q, 2.0)
    assert np.isinf(d[[0, 1, 2, 4]]).all() and d[3] == np.hypot(0.5, 0.1)


def test_one_point_and_a_line_of_points():
    one = PointGrid(np.array([[3.0, 4.0]]))
    assert one.sdf(np.zeros((1, 2)), 10.0)[0] == 5.0
    assert np.isinf(one.sdf(np.zeros((1, 2)), 5.0)[0])              # strictly nearer than the bound
    line = np.stack([np.linspace(0, 100, 400), np.full(400, 2.0)], 1)
    Q = np.random.default_rng(1).uniform(-10, 110, (300, 2))
    d, _ = cKDTree(line).query(Q, k=1, distance_upper_bound=7.0)
    assert np.array_equal(PointGrid(line).sdf(Q, 7.0), d)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_memories_answer_as_the_trees(scale):
    rng = np.random.default_rng(3)
    P = rng.uniform(0, 5, (500, 2)) * scale
    sig = rng.uniform(0, 0.05, 500) * scale
    old, new = StaticPoints(0.06 * scale), GridStaticPoints(0.06 * scale)
    for mem in (old, new):
        mem.add(P, sig)
    Q = rng.uniform(0, 5, (24, 25, 2)) * scale
    for p in (np.array([2.5, 2.5]) * scale, np.array([-50.0, 0.0]) * scale):
        old.local(p, 1.5 * scale)
        new.local(p, 1.5 * scale)
        assert np.array_equal(old.sdf(Q, 2.0, 1.1 * scale), new.sdf(Q, 2.0, 1.1 * scale))
        eo, en = ExactPoints(P), GridExactPoints(P)
        eo.local(p, 1.5 * scale)
        en.local(p, 1.5 * scale)
        assert np.array_equal(eo.sdf(Q[:, :1], 1.1 * scale), en.sdf(Q[:, :1], 1.1 * scale))
    empty = GridExactPoints(np.zeros((0, 2)))
    empty.local(np.zeros(2), 1.0)
    assert np.isinf(empty.sdf(Q, 1.0)).all() and empty.sdf(Q, 1.0).shape == Q.shape[:-1]


def test_points_within_reach_as_numpy():
    from services.planner.nearest import _near

    rng = np.random.default_rng(4)
    P = rng.uniform(-3, 3, (2000, 3))
    P[:5, :2] = [[1.0, 0.0], [0.0, -1.0], [0.6, 0.8], [1.0 + 1e-16, 0.0], [3.0, 4.0]]
    for reach in (1.0, 0.5, 5.0):
        ref = P[np.hypot(P[:, 0], P[:, 1]) <= reach]
        assert np.array_equal(_near(P, np.zeros(2), reach), ref)
    assert len(_near(np.zeros((0, 3)), np.zeros(2), 1.0)) == 0
