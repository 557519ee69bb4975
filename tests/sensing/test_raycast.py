"""cast_rays against hand-computed answers and against an independent sphere tracer."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.sensing.core import cast_rays
from shared.geometry import box_sdf, circle_sdf
from shared.seeding import stream_rng

O = np.zeros(2)
NO_CIRCLES = (np.zeros((0, 2)), np.zeros(0))
NO_BOXES = (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))


def circles(*cxr):
    a = np.asarray(cxr, float).reshape(-1, 3)
    return a[:, :2], a[:, 2]


def boxes(*cxhht):
    a = np.asarray(cxhht, float).reshape(-1, 5)
    return a[:, :2], a[:, 2:4], a[:, 4]


def one(angle, c=None, b=None, origin=O, range_max=100.0):
    return float(cast_rays(origin, np.array([angle]), c, b, range_max)[0])


# --------------------------------------------------------------------------- circles
def test_circle_straight_ahead_is_d_minus_r():
    assert one(0.0, circles((10, 0, 2))) == pytest.approx(8.0, abs=1e-12)
    # from another origin and direction: centre at distance 13 along 60 deg, radius 3
    a = math.radians(60)
    c = (5 + 13 * math.cos(a), -2 + 13 * math.sin(a), 3)
    assert one(a, circles(c), origin=np.array([5.0, -2.0])) == pytest.approx(10.0, abs=1e-9)


def test_circle_off_axis_beam_tangent_hits_and_just_outside_misses():
    # the +x beam touches the circle of centre (10, 3), radius 3, at (10, 0)
    assert one(0.0, circles((10, 3, 3))) == pytest.approx(10.0, abs=1e-9)
    assert math.isinf(one(0.0, circles((10, 3, 2.99))))
    # just inside the tangent: chord entry x = 10 - sqrt(r^2 - 3^2)
    assert one(0.0, circles((10, 3, 3.1))) == pytest.approx(10 - math.sqrt(3.1**2 - 9), abs=1e-9)


def test_circle_behind_is_not_seen():
    assert math.isinf(one(0.0, circles((-10, 0, 2))))
    assert one(math.pi, circles((-10, 0, 2))) == pytest.approx(8.0)


# --------------------------------------------------------------------------- boxes
def test_box_axis_aligned_at_0_deg():
    # half extents (2, 1) centred at (10, 0): near face at x = 8
    assert one(0.0, b=boxes((10, 0, 2, 1, 0))) == pytest.approx(8.0, abs=1e-12)


def test_box_at_45_deg_enters_through_the_corner_region():
    # ray y = x, box x in [8, 12], y in [6, 10]: enters at (8, 8), at 8 sqrt 2
    assert one(math.pi / 4, b=boxes((10, 8, 2, 2, 0))) == pytest.approx(8 * math.sqrt(2), abs=1e-9)
    # x in [8, 12], y in [3, 7] does not meet y = x
    assert math.isinf(one(math.pi / 4, b=boxes((10, 5, 2, 2, 0))))


def test_rotated_boxes():
    # a square of half side 1 rotated 45 deg is a diamond: vertex at 10 - sqrt 2
    assert one(0.0, b=boxes((10, 0, 1, 1, math.pi / 4))) == pytest.approx(10 - math.sqrt(2), abs=1e-9)
    # half (2, 1) turned 90 deg: the short half extent faces the ray
    assert one(0.0, b=boxes((10, 0, 2, 1, math.pi / 2))) == pytest.approx(9.0, abs=1e-9)
    # half (3, 1) rotated 30 deg: along the ray |t - 10| cos30 <= 3 and |t - 10| sin30 <= 1,
    # so the ray enters at t = 10 - 1 / sin30 = 8
    assert one(0.0, b=boxes((10, 0, 3, 1, math.radians(30)))) == pytest.approx(8.0, abs=1e-9)


def test_box_parallel_ray_on_the_slab_and_outside_it():
    # ray along +x, box y in [-1, 1]: inside the y slab, parallel
    assert one(0.0, b=boxes((10, 0.5, 2, 1, 0))) == pytest.approx(8.0)
    # the slab y in [2, 4] is never reached by y = 0
    assert math.isinf(one(0.0, b=boxes((10, 3, 2, 1, 0))))


# --------------------------------------------------------------------------- general
def test_nothing_in_range_gives_inf():
    angles = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    assert np.all(np.isinf(cast_rays(O, angles, None, None, 25.0)))
    assert np.all(np.isinf(cast_rays(O, angles, NO_CIRCLES, NO_BOXES, 25.0)))
    # a circle at 30 with range_max 25
    assert math.isinf(one(0.0, circles((32, 0, 2)), range_max=25.0))
    assert one(0.0, circles((32, 0, 2)), range_max=30.0) == pytest.approx(30.0)


def test_shapes_partly_in_range_are_not_culled():
    assert one(0.0, circles((26, 0, 2)), range_max=25.0) == pytest.approx(24.0)
    assert one(0.0, b=boxes((26, 0, 2, 2, 0)), range_max=25.0) == pytest.approx(24.0)
    # a square of half side 2 turned 45 deg: vertex at 27.5 - 2 sqrt 2 = 24.67
    assert one(0.0, b=boxes((27.5, 0, 2, 2, math.pi / 4)), range_max=25.0) == pytest.approx(
        27.5 - 2 * math.sqrt(2))
    assert math.isinf(one(0.0, b=boxes((27.5, 0, 2, 2, 0)), range_max=25.0))


def test_the_nearest_of_two_shapes_wins():
    c = circles((20, 0, 2))
    b = boxes((10, 0, 1, 1, 0))
    assert one(0.0, c, b) == pytest.approx(9.0)
    assert one(0.0, circles((20, 0, 2), (6, 0, 1)), b) == pytest.approx(5.0)
    assert one(0.0, circles((20, 0, 2)), boxes((30, 0, 1, 1, 0))) == pytest.approx(18.0)


def test_origin_inside_a_shape_gives_zero_on_every_beam():
    angles = np.linspace(-math.pi, math.pi, 8, endpoint=False)
    r = cast_rays(O, angles, circles((0.5, 0, 2), (10, 0, 1)), None, 25.0)
    assert np.all(r == 0.0)
    r = cast_rays(O, angles, None, boxes((0.5, 0.5, 1, 1, 0.3)), 25.0)
    assert np.all(r == 0.0)


# --------------------------------------------------------------------------- reference
def sphere_trace(origin, angles, c, b, range_max, iters=1000):
    """Independent reference: march each ray by the scene's signed distance (rays that
    graze a shape converge slowly: they are left unconverged after ``iters`` steps)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    t = np.zeros(len(angles))
    s = np.full(len(angles), np.inf)
    for i in range(iters):
        p = origin[None, :] + t[:, None] * d
        s = np.minimum(circle_sdf(p, *c).min(axis=1), box_sdf(p, *b).min(axis=1))
        t = np.where(t < range_max + 1, t + np.maximum(s, 0.0), t)
        if i % 20 == 0 and np.all((s < 1e-9) | (t >= range_max + 1)):
            break
    return t, s


@pytest.mark.parametrize("scene", range(4))
def test_agrees_with_a_sphere_tracer_on_random_scenes(scene):
    rng = stream_rng(scene, "test.raycast")
    origin = rng.uniform(-5, 5, 2)
    while True:
        c = (rng.uniform(-30, 30, (12, 2)), rng.uniform(0.5, 4, 12))
        b = (rng.uniform(-30, 30, (12, 2)), rng.uniform(0.5, 4, (12, 2)), rng.uniform(-3, 3, 12))
        if min(circle_sdf(origin, *c).min(), box_sdf(origin, *b).min()) > 0.5:
            break
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    got = cast_rays(origin, angles, c, b, 25.0)
    t_ref, s_ref = sphere_trace(origin, angles, c, b, 25.0)
    converged = s_ref < 1e-7
    hit_ref = converged & (t_ref <= 25.0)
    miss_ref = t_ref > 25.0 + 1e-6
    assert hit_ref.sum() > 50 and (hit_ref | miss_ref).mean() > 0.95  # the check checks much
    np.testing.assert_allclose(got[hit_ref], t_ref[hit_ref], atol=1e-5)
    assert np.all(np.isinf(got[miss_ref]))
    # every reported hit lies on a boundary
    fin = np.isfinite(got)
    p = origin[None, :] + got[fin, None] * np.stack([np.cos(angles[fin]), np.sin(angles[fin])], 1)
    s = np.minimum(circle_sdf(p, *c).min(axis=1), box_sdf(p, *b).min(axis=1))
    np.testing.assert_allclose(s, 0.0, atol=1e-9)
