"""The world's compiled swept clearance (services/world/swept_kernel.py) against its numpy
form (tests/world/swept_reference.py), bit for bit: random circles and rotated boxes in cm
and m, segments that cross, graze, start inside, stand still (a point) or move along an
axis, robot and obstacles both moving, NaN and inf."""
from __future__ import annotations

import numpy as np
import pytest

from services.world.core import WorldCore

from .swept_reference import swept
from .util import make_scenario


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values, NaN where NaN, and the same sign of zero."""
    ok = ~np.isnan(a)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a[ok]), np.signbit(b[ok]))


def world(rng, scale: float, n_obs: int) -> WorldCore:
    obs = []
    for i in range(n_obs):
        at = [float(rng.uniform(20, 80) * scale), float(rng.uniform(20, 80) * scale)]
        if rng.random() < 0.5:
            obs.append({"shape": "circle", "at": at, "radius": float(rng.uniform(0.5, 5) * scale)})
        else:
            obs.append({"shape": "rect", "at": at, "width": float(rng.uniform(0.5, 8) * scale),
                        "height": float(rng.uniform(0.5, 8) * scale),
                        "theta_deg": float(rng.choice([0.0, 90.0, rng.uniform(-180, 180)]))})
    sc = make_scenario(obstacles=obs, bounds={"xmin": 0, "xmax": 100 * scale, "ymin": 0,
                                              "ymax": 100 * scale},
                       robot={"start": [5.0 * scale, 5.0 * scale], "radius": 1.0 * scale,
                              "max_speed": 5.0 * scale}, target={"at": [95.0 * scale, 95.0 * scale]},
                       goal_tolerance=2.0 * scale)
    return WorldCore(sc, seed=1)


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_the_compiled_swept_clearance_is_the_numpy_one_bit_for_bit(scale):
    rng = np.random.default_rng(11)
    for trial in range(60):
        core = world(rng, scale, int(rng.integers(0, 9)))
        n, N = int(rng.integers(1, 6)), core.n_obs
        centres = np.array([o.start for o in core.obstacles], float).reshape(-1, 2)
        P = centres[None] + rng.normal(0, 2 * scale, (n + 1, N, 2)) * (trial % 2)
        R = rng.uniform(10, 90, (n + 1, 2)) * scale
        if N and trial % 3 == 0:
            R[:] = P[:, 0] + rng.normal(0, 0.5 * scale, (n + 1, 2))   # near / inside obstacle 0
        if trial % 4 == 1:
            R[:] = R[0]                                              # standing still
        if trial % 5 == 2:
            R[:, 1] = R[0, 1]                                        # along an axis
        assert same(core._swept(R, P), swept(core, R, P)), trial


def test_non_finite_positions_give_the_numpy_answer():
    rng = np.random.default_rng(5)
    core = world(rng, 1.0, 6)
    N = core.n_obs
    P = np.repeat(np.array([o.start for o in core.obstacles], float)[None], 7, 0)
    R = rng.uniform(10, 90, (7, 2))
    R[1, 0] = np.nan
    R[4, 1] = np.inf
    P[6, 0] = -np.inf
    got, ref = core._swept(R, P), swept(core, R, P)
    assert got.shape == (6, N) and same(got, ref)
    assert np.isfinite(got[2]).all() and np.isnan(got[0]).all()
