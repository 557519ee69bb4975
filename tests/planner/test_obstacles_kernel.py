"""What the guard reads of an obstacle list, made faster with the same bits: the compiled
``segment_points`` against its numpy form, the one-pass ``Movers.from_message`` and the
flat read of static points against the code they replace (tests/planner/guard_reference.py)."""
from __future__ import annotations

import numpy as np
import pytest

from services.planner.obstacles import (Movers, segment_points, segment_points_numpy,
                                        static_returns)
from shared.messages import ObstacleList, TrackedObstacle

from .guard_reference import movers_from_message


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, dtype and values (NaN where NaN, the same sign of zero)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind != "f":
        return np.array_equal(a, b)
    ok = ~np.isnan(a)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a[ok]), np.signbit(b[ok]))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_compiled_segment_points_are_the_numpy_ones(scale):
    rng = np.random.default_rng(2)
    for trial in range(200):
        K = int(rng.integers(1, 40))
        S = rng.uniform(-5, 5, (K, 4)) * scale
        if trial % 4 == 0:
            S[0, 2:] = S[0, :2]                                      # a zero-length segment
        if trial % 7 == 0:
            S[-1, 3] = S[-1, 1]                                      # along an axis
        spacing = float(rng.choice([0.1, 0.37, 1e-3, 50.0])) * scale
        assert same(segment_points(S, spacing), segment_points_numpy(S, spacing)), trial
    S = np.array([[0.0, 0.0, 1e6, 0.0]])                             # capped at 1000 intervals
    assert same(segment_points(S, 1e-9), segment_points_numpy(S, 1e-9))
    assert len(segment_points(S, 1e-9)) == 1001
    S[0, 2] = np.inf                                                 # non-finite: the numpy path
    assert same(segment_points(S, 0.5), segment_points_numpy(S, 0.5))
    assert segment_points(np.zeros((0, 4)), 0.1).shape == (0, 2)


def obstacle_list(rng, scale: float, M: int) -> ObstacleList:
    obs = []
    for i in range(M):
        box = bool(rng.random() < 0.5)
        cov = rng.normal(0, 0.1 * scale, (2, 2))
        vcov = rng.normal(0, 0.2 * scale, (2, 2))
        obs.append(TrackedObstacle(
            id=i, x=float(rng.uniform(-5, 5) * scale), y=float(rng.uniform(-5, 5) * scale),
            vx=float(rng.normal() * scale), vy=float(rng.normal() * scale),
            pos_cov=(cov @ cov.T).ravel().tolist(), vel_cov=(vcov @ vcov.T).ravel().tolist(),
            shape="box" if box else "circle", radius=float(rng.uniform(0.1, 1) * scale),
            length=float(rng.uniform(0.1, 2) * scale) if box else 0.0,
            width=float(rng.uniform(0.1, 2) * scale) if box else 0.0,
            theta=float(rng.uniform(-3, 3)), motion=str(rng.choice(["static", "moving"])),
            hits=int(rng.integers(0, 6)), confirmed=bool(rng.random() < 0.7)))
    pts = (rng.uniform(-5, 5, (int(rng.integers(0, 30)), 2)) * scale).tolist()
    segs = (rng.uniform(-5, 5, (int(rng.integers(0, 10)), 4)) * scale).tolist()
    return ObstacleList(stamp=1.0, obstacles=obs, static_points=pts, static_segments=segs)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_one_pass_movers_are_the_movers_of_the_per_field_lists(scale):
    rng = np.random.default_rng(4)
    for trial in range(60):
        msg = obstacle_list(rng, scale, int(rng.integers(0, 12)))
        for unconf, hits in ((True, 0), (False, 3), (True, 4)):
            got = Movers.from_message(msg, 1.25, use_unconfirmed=unconf, velocity_hits=hits)
            ref = movers_from_message(msg, 1.25, use_unconfirmed=unconf, velocity_hits=hits)
            for name in ("c", "v", "h", "theta", "r", "var_p", "var_v", "static"):
                assert same(np.asarray(getattr(got, name)), np.asarray(getattr(ref, name))), (trial, name)
    assert len(Movers.from_message(None, 0.0)) == 0


def test_static_returns_read_flat_are_the_arrays_numpy_makes():
    rng = np.random.default_rng(6)
    for _ in range(30):
        msg = obstacle_list(rng, 1.0, 2)
        pts = np.asarray(msg.static_points, float).reshape(-1, 2)
        if msg.static_segments:
            pts = np.concatenate([pts, segment_points_numpy(np.asarray(msg.static_segments), 0.1)])
        assert same(static_returns(msg, 0.1), pts)
    ragged = ObstacleList(stamp=0.0, static_points=[[1.0, 2.0, 3.0, 4.0]])   # not pairs
    assert same(static_returns(ragged, 0.1), np.array([[1.0, 2.0], [3.0, 4.0]]))
