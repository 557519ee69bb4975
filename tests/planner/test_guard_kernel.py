"""The guard's compiled clearance (services/planner/guard_kernel.py) against its numpy form
(tests/planner/guard_reference.py), bit for bit: random scenes in cm and m, with and
without static points, movers (circles, boxes, rounded, rotated) and a geofence, samples
inside shapes, on points and on the fence, NaN and inf."""
from __future__ import annotations

import numpy as np
import pytest

from services.planner.guard import Scene
from services.planner.obstacles import Movers
from shared.messages import Bounds

from .guard_reference import scene_clearance


def movers(rng, M: int, scale: float) -> Movers:
    box = rng.random(M) < 0.5
    h = np.where(box[:, None], rng.uniform(0.1, 1.0, (M, 2)) * scale, 0.0)
    r = np.where(box, np.where(rng.random(M) < 0.3, 0.2 * scale, 0.0), rng.uniform(0.1, 1.0, M) * scale)
    return Movers(c=rng.uniform(-3, 3, (M, 2)) * scale, v=rng.normal(0, 1, (M, 2)) * scale,
                  h=h, theta=rng.uniform(-np.pi, np.pi, M), r=r, var_p=np.zeros(M),
                  var_v=np.zeros(M), static=np.zeros(M, bool))


def scene(rng, scale: float, P: int, M: int, fence: bool) -> Scene:
    pts = rng.uniform(-3, 3, (P, 2)) * scale
    f = Bounds(xmin=-4 * scale, xmax=4 * scale, ymin=-3.5 * scale, ymax=5 * scale) if fence else None
    return Scene(points=pts, movers=movers(rng, M, scale) if M else Movers.empty(), fence=f)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values, NaN where NaN, and the same sign of zero."""
    ok = ~np.isnan(a)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a[ok]), np.signbit(b[ok]))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_compiled_clearance_is_the_numpy_one_bit_for_bit(scale):
    rng = np.random.default_rng(7)
    for trial in range(120):
        P, M = int(rng.integers(0, 40)), int(rng.integers(0, 12))
        sc = scene(rng, scale, P, M, fence=bool(trial % 3))
        N, S = int(rng.integers(1, 7)), int(rng.integers(1, 12))
        Q = rng.uniform(-4, 4, (N, S, 2)) * scale
        if P and trial % 4 == 0:
            Q[0, 0] = sc.points[0]                                 # on a static point
        if M and trial % 5 == 0:
            Q[-1, -1] = sc.movers.c[0]                             # at a mover's centre
        t = np.linspace(0.0, 0.5, S + 1)[1:]
        R = float(rng.uniform(0.1, 0.5) * scale)
        assert same(sc.clearance(Q, t, R), scene_clearance(sc, Q, t, R)), trial


def test_the_compiled_clearance_handles_an_empty_scene_and_non_finite_points():
    rng = np.random.default_rng(3)
    empty = Scene(points=np.zeros((0, 2)), movers=Movers.empty(), fence=None)
    Q = rng.uniform(-1, 1, (3, 4, 2))
    t = np.linspace(0.1, 0.4, 4)
    assert same(empty.clearance(Q, t, 0.2), scene_clearance(empty, Q, t, 0.2))
    assert np.all(np.isinf(empty.clearance(Q, t, 0.2)))
    sc = scene(rng, 1.0, 10, 4, fence=True)
    Q[0, 1] = np.nan
    Q[1, 2, 0] = np.inf
    Q[2, 0] = sc.movers.c[1] + sc.movers.v[1] * t[0]                 # at the mover's centre then
    got, ref = sc.clearance(Q, t, 0.2), scene_clearance(sc, Q, t, 0.2)
    assert same(got, ref) and np.isnan(got[0])
