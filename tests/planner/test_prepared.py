"""The prepared obstacle set's one-array distances against the per-obstacle reference
(shared.geometry's circle_sdf / box_sdf, one obstacle and one time at a time), on random
scenes: the same values to the last bit, with and without the culling of far obstacles."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from services.planner.core import ObstacleSet
from services.planner.prepared import PreparedSet, discs
from shared.geometry import box_sdf, circle_sdf


def _random_set(rng: np.random.Generator, n_c: int, n_b: int, scale: float) -> ObstacleSet:
    z = np.zeros((0, 2))
    cc = rng.uniform(0, 100, (n_c, 2)) * scale
    bc = rng.uniform(0, 100, (n_b, 2)) * scale
    return ObstacleSet(
        cc=cc, cr=rng.uniform(0.5, 4, n_c) * scale, cv=rng.uniform(-3, 3, (n_c, 2)) * scale,
        cvar=np.abs(rng.normal(0, 0.3, (n_c, 2))) * scale ** 2,
        bc=bc, bh=rng.uniform(0.3, 4, (n_b, 2)) * scale, bt=rng.uniform(-np.pi, np.pi, n_b),
        bv=rng.uniform(-3, 3, (n_b, 2)) * scale, bvar=np.abs(rng.normal(0, 0.3, (n_b, 2))) * scale ** 2,
        sigma=1.0, cap=2.0 * scale, manoeuvre=0.5) if n_c + n_b else ObstacleSet(z, z[:, 0], z, z, z, z, z[:, 0], z, z)


def _reference(prep: PreparedSet, points: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Nearest obstacle of each point's column, one geometry call per obstacle."""
    P, Q = points.shape[:2]
    out = np.full((P, Q), np.inf)
    nc, nb = len(prep.cr) // prep.T, len(prep.bt) // prep.T
    for q, t in enumerate(cols):
        for j in range(t * nc, (t + 1) * nc):
            out[:, q] = np.minimum(out[:, q], circle_sdf(points[:, q], prep.cc[j], prep.cr[j:j + 1])[:, 0])
        for j in range(t * nb, (t + 1) * nb):
            d = box_sdf(points[:, q], prep.bc[j], prep.bh[j], prep.bt[j:j + 1])[:, 0] - prep.bi[j]
            out[:, q] = np.minimum(out[:, q], d)
    return out


@pytest.mark.parametrize("seed", range(12))
def test_sdf_at_equals_the_per_obstacle_reference(seed):
    rng = np.random.default_rng(seed)
    scale = [1.0, 0.01, 100.0][seed % 3]                            # cm, m, "mm-like" scenes
    obs = _random_set(rng, int(rng.integers(0, 25)), int(rng.integers(0, 25)), scale)
    t = np.sort(rng.uniform(0, 2, int(rng.integers(1, 12))))
    prep = obs.prepare(t)
    P, Q = int(rng.integers(1, 60)), int(rng.integers(1, 30))
    centre = rng.uniform(20, 80, 2) * scale
    spread = rng.uniform(0.1, 30) * scale
    points = centre + rng.uniform(-spread, spread, (P, Q, 2))
    cols = rng.integers(0, prep.T, Q)
    ref = _reference(prep, points, cols)
    np.testing.assert_array_equal(prep.sdf_at(points, cols), ref)   # bit for bit
    np.testing.assert_array_equal(prep.exact_sdf_at(points, cols), ref)
    # pairs culled for discs larger than the points' own: still the same bits
    ctr, rho = discs(points)
    pairs = prep.pairs(ctr, rho * rng.uniform(1, 3), cols)
    np.testing.assert_array_equal(prep.sdf_at(points, cols, pairs), ref)
    # columns holding the same points (one point held over several times), computed once
    same = rng.integers(0, min(3, Q), Q)
    held = points[:, same]                                          # column q: group same[q]'s points
    pairs = prep.pairs(*discs(held), cols, same=same)
    np.testing.assert_array_equal(prep.sdf_at(held, cols, pairs), _reference(prep, held, cols))


def test_culling_leaves_out_far_obstacles_and_keeps_ties():
    rng = np.random.default_rng(5)
    obs = _random_set(rng, 40, 40, 1.0)
    prep = obs.prepare(np.zeros(1))
    points = np.array([50.0, 50.0]) + rng.uniform(-0.5, 0.5, (100, 1, 2))
    pairs = prep.pairs(*discs(points), np.zeros(1, int))
    assert len(pairs.rq) < 80                                   # far ones left out
    np.testing.assert_array_equal(prep.sdf_at(points), _reference(prep, points, [0]))
    # the same points in four columns of the same time: the one nearest obstacle once
    held = np.repeat(points, 4, axis=1)
    pairs = prep.pairs(*discs(held), np.zeros(4, int), same=np.zeros(4))
    assert len(pairs.rq) == 1 and len(pairs.copies[0]) == 3          # one obstacle: 3 copies
    np.testing.assert_array_equal(prep.sdf_at(held, np.zeros(4, int), pairs),
                                  _reference(prep, held, [0] * 4))
    # identical obstacles (exact ties), many points: every tie resolved to the same value
    twin = ObstacleSet(np.full((6, 2), 50.0), np.full(6, 1.0), np.zeros((6, 2)), np.zeros((6, 2)),
                       np.full((3, 2), 52.0), np.full((3, 2), 1.0), np.zeros(3), np.zeros((3, 2)),
                       np.zeros((3, 2)))
    tp = twin.prepare(np.zeros(1))
    pts = rng.uniform(45, 55, (50, 1, 2))
    np.testing.assert_array_equal(tp.sdf_at(pts), _reference(tp, pts, [0]))


def test_stack_puts_the_fixed_obstacles_in_every_column():
    rng = np.random.default_rng(1)
    fixed = _random_set(rng, 4, 3, 1.0).prepare(np.zeros(1))
    moving = _random_set(rng, 5, 2, 1.0).prepare(np.array([0.05, 0.1, 0.2]))
    both = PreparedSet.stack(fixed, moving)
    points = rng.uniform(30, 70, (20, 3, 2))
    expect = np.minimum(fixed.sdf_at(points, np.zeros(3, int)), moving.sdf_at(points))
    np.testing.assert_array_equal(both.sdf_at(points), expect)


def test_non_finite_points_take_the_plain_path():
    rng = np.random.default_rng(2)
    prep = _random_set(rng, 8, 8, 1.0).prepare(np.array([0.0, 0.5]))
    points = rng.uniform(30, 70, (10, 2, 2))
    points[3, 1, 0] = np.nan
    points[4, 0, 1] = np.inf
    got = prep.sdf_at(points)
    ref = _reference(prep, points, [0, 1])
    np.testing.assert_array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_array_equal(got[~np.isnan(ref)], ref[~np.isnan(ref)])
    assert np.isnan(got[3, 1])


def test_swarm_pairs_for_contracted_points_ties_and_copies():
    """The cycle's pairs (culled for a large disc) against points that have contracted
    (a later GOA iteration), exact ties among identical obstacles, copies of columns
    with several pairs (the compiled kernel: nearest by the sqrt form, then exactly)."""
    rng = np.random.default_rng(7)
    obs = _random_set(rng, 20, 20, 1.0)
    fixed = obs.subset(np.arange(20) < 10, np.arange(20) < 10)
    fixed.cv[:], fixed.bv[:] = 0.0, 0.0
    prep = PreparedSet.stack(fixed.prepare(np.zeros(1)), obs.prepare(np.array([0.05, 0.1, 0.2, 0.3])))
    cols = np.array([0, 1, 1, 2, 3])
    same = np.array([0.0, 1.0, 1.0, 2.0, 3.0])
    pairs = prep.pairs(np.full((5, 2), 50.0), np.full(5, 30.0), cols, same=same)
    assert list(pairs.copies[0]) == [2] and (np.bincount(pairs.rq) > 1).any()   # a multi column copied
    for spread in (20.0, 2.0, 0.05):                                  # the swarm contracts
        pts = np.array([50.0, 50.0]) + rng.uniform(-spread, spread, (64, 5, 2))
        pts[:, 2] = pts[:, 1]                                         # same points, same column
        got = prep.sdf_at(pts, cols, pairs)
        np.testing.assert_array_equal(got, _reference(prep, pts, cols))
    twin = ObstacleSet(np.array([[50.0, 50.0]] * 3 + [[60.0, 50.0]]), np.full(4, 1.0),
                       np.zeros((4, 2)), np.zeros((4, 2)), np.full((3, 2), 52.0),
                       np.full((3, 2), 1.0), np.zeros(3), np.zeros((3, 2)), np.zeros((3, 2)))
    tp = twin.prepare(np.zeros(1))
    pts = rng.uniform(40, 60, (80, 2, 2))
    pairs = tp.pairs(np.full((2, 2), 50.0), np.full(2, 15.0), np.zeros(2, int))
    np.testing.assert_array_equal(tp.sdf_at(pts, np.zeros(2, int), pairs),
                                  _reference(tp, pts, [0, 0]))


@pytest.mark.parametrize("seed", range(4))
def test_prepare_cycle_equals_the_stacked_fixed_and_moving_sets(seed):
    rng = np.random.default_rng(seed)
    obs = _random_set(rng, 12, 12, [1.0, 0.01][seed % 2])
    obs.cv[::3], obs.bv[::2] = 0.0, 0.0                               # some still ones
    obs.sigma = 0.0 if seed < 2 else 1.0                              # with sigma: var must be 0 too
    obs.fence = None if seed % 2 else np.array([0.0, 0.0, 100.0, 100.0]) * (1.0 if seed % 2 == 0 else 0.01)
    t = np.array([0.05, 0.1, 0.2, 0.3])
    fixed, moving = obs.split_static()
    expect = PreparedSet.stack(fixed.prepare(np.zeros(1)), moving.prepare(t))
    got, moves = obs.prepare_cycle(t)
    assert moves and got.still == expect.still
    for a, b in zip((got.cc, got.cr, got.bc, got.bh, got.bt, got.bi),
                    (expect.cc, expect.cr, expect.bc, expect.bh, expect.bt, expect.bi)):
        np.testing.assert_array_equal(a, b)
    z = np.zeros_like                                                 # a new set: a set's arrays
    still = replace(obs, cv=z(obs.cv), bv=z(obs.bv),                  # are not changed once made
                    cvar=np.stack([obs.cvar[:, 0], z(obs.cvar[:, 1])], axis=1),
                    bvar=np.stack([obs.bvar[:, 0], z(obs.bvar[:, 1])], axis=1))
    one, moves = still.prepare_cycle(t)
    assert not moves and one.T == 1
    np.testing.assert_array_equal(one.cc, still.prepare(np.zeros(1)).cc)


@pytest.mark.parametrize("seed", range(3))
def test_straight_below_is_the_exact_distances_below_a_level(seed):
    """kernels.straight_below against the exact distances of the samples in their time
    bins (GOAPlanner._straight_reference): levels spread around the distances and exactly
    at them (a distance equal to the level is not below it), ties among twins."""
    from services.planner import kernels
    from services.planner.core import GOAPlanner
    rng = np.random.default_rng(seed)
    s = [1.0, 0.01, 100.0][seed]
    obs = _random_set(rng, 10, 10, s)
    obs.cc[1], obs.cr[1] = obs.cc[0], obs.cr[0]                       # a twin
    edges = np.array([0.0, 0.3, 0.7])
    H = 0.7
    prep = obs.prepare(np.array([0.15, 0.5, 0.7]), np.array([0.15, 0.2, 0.0]))
    par = prep._rows()[0]
    n = par.shape[2]
    for trial in range(30):
        pts = rng.uniform(20, 80, (int(rng.integers(1, 9)), 2)) * s
        tau = rng.choice([0.0, 0.3, 0.5, 0.7, 0.9], len(pts))         # on the edges too
        d = prep.exact_sdf_at(np.repeat(pts[:, None], 3, axis=1), np.arange(3))
        for level in (float(d.min()), float(np.nextafter(d.min(), np.inf)), float(d.mean()),
                      float(d.max()) + s):
            got = kernels.straight_below(pts, tau, edges, H, 2, par.reshape(7, 3 * n), n,
                                         2.0 * prep.r_max, level)
            assert got == (not GOAPlanner._straight_reference(pts, tau, H, 2, edges, prep, level))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_obstacle_state_equals_the_numpy_one(seed):
    """Positions x + v t reflected off the fence (tracks beyond their lane, lanes too
    narrow, still ones), inflation by uncertainty and manoeuvre (capped), time bins."""
    rng = np.random.default_rng(seed)
    scale = [1.0, 0.01, 100.0][seed % 3]
    obs = _random_set(rng, int(rng.integers(0, 12)), int(rng.integers(0, 12)), scale)
    obs.cv[::3], obs.bv[::2] = 0.0, 0.0
    obs.sigma, obs.manoeuvre = [(0.0, 0.0), (1.0, 0.5), (2.0, 0.0)][seed % 3]
    if seed % 2 == 0:
        obs.fence = np.array([10.0, 10.0, 90.0, 60.0]) * scale        # some beyond it
    if len(obs.cr):
        obs.cr[0] = 50.0 * scale                                      # wider than the lane
    if seed == 4 and len(obs.cr) > 1:
        obs.cc[1, 0], obs.cvar[1, 1] = np.nan, np.inf                 # non-finite tracks
    t = np.concatenate([[0.0], np.sort(rng.uniform(0, 40, 7))])
    for extra in (None, rng.uniform(0, 0.5, len(t))):
        with np.errstate(invalid="ignore"):                           # inf x 0 in the reference
            ref = obs._state_reference(t, extra)
        for a, b in zip(obs._state(t, extra), ref):
            np.testing.assert_array_equal(a, b)
