"""A walking person is one detection at a low scan rate (legs.py): the two legs of a
walker seen at 4 Hz (each leg stays put or jumps twice the walking speed between scans)
are one track moving at the walking speed within 1 s; static leg-size posts beside each
other never arrive, so they stay two static tracks. Metres and centimetres."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.legs import LegParams, arrived, leg_pairs, merge
from shared.crowd import legs
from shared.seeding import stream_rng

from .synth import Circle, circle_detections, make_scan

DT = 0.25                                   # s: a 4 Hz laser
LEG_R, SPACING, STEP = 0.045, 0.2, 0.3      # m: the gait of deploy/scenarios/corridor-people
UNITS = {"m": 1.0, "cm": 100.0}


def scan_in(unit, shapes, pose, k, rng):
    """A 720-beam, 270-degree scan (1 cm range noise at 3 m) of ``shapes`` in ``unit``."""
    s = make_scan(shapes, pose=pose, stamp=k * DT, seq=k, beams=720, fov_deg=270.0,
                  range_min=0.05 * UNITS[unit], range_max=10.0 * UNITS[unit], noise=0.003,
                  rng=rng)
    return s.model_copy(update={"unit": unit})


def walker(speed, scans, start=(3.0, -2.0)):
    """Body positions (T, 2) and leg positions (T, 2, 2) of a person walking along +y, m."""
    t = np.arange(scans) * DT
    P = np.zeros((scans, 1, 2))
    P[:, 0, 0], P[:, 0, 1] = start[0], start[1] + speed * t
    H = np.zeros((scans, 1, 2))
    H[..., 1] = 1.0
    return P[:, 0], legs(P, H, STEP, SPACING)[:, 0]


def track_walker(unit, speed, scans=20, **settings):
    """Per scan: the body (unit) and the published obstacles within 0.5 m of it."""
    k = UNITS[unit]
    body, feet = walker(speed, scans)
    core = TrackingCore(TrackingParams(**settings))
    rng = stream_rng(7, "test.legs.walker")
    out = []
    for i in range(scans):
        shapes = [Circle(k * x, k * y, k * LEG_R) for x, y in feet[i]]
        ol = core.step(scan_in(unit, shapes, (0.0, 0.0, 0.0), i, rng)).obstacles
        b = k * body[i]
        out.append((b, [o for o in ol.obstacles if math.hypot(o.x - b[0], o.y - b[1]) < 0.5 * k]))
    return core, out


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_a_walker_at_4_hz_is_one_track_moving_at_its_speed_within_1_s(unit):
    k, speed = UNITS[unit], 1.1
    core, out = track_walker(unit, speed)
    assert core.params.legs == (unit == "m")
    if unit == "cm":
        # the option follows people (off by default in cm): asked for, it works the same
        core, out = track_walker(unit, speed, people=True)
        assert core.params.legs
    ids, speeds = set(), []
    for b, near in out[4:]:                    # from t = 1 s on
        assert len(near) == 1, near            # one track, not one per leg
        o = near[0]
        ids.add(o.id)
        assert o.confirmed and o.motion == "moving"
        assert math.hypot(o.x - b[0], o.y - b[1]) < 0.25 * k
        speeds.append(math.hypot(o.vx, o.vy) / k)
        assert o.vy > 0.0 and abs(o.vx) < 0.5 * speed * k
    assert len(ids) == 1                       # one identity throughout
    assert abs(np.median(speeds) - speed) < 0.15 * speed
    assert min(speeds) > 0.4 * speed and max(speeds) < 1.6 * speed


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_two_static_posts_beside_each_other_stay_two_static_tracks(unit):
    """Two leg-size posts, 0.15 m between their surfaces, seen by a laser driving past at
    0.5 m/s (their outlines change with the view, they never arrive): two detections and
    two static tracks."""
    k = UNITS[unit]
    posts = [(3.0, 0.5), (3.0, 0.5 + 2 * LEG_R + 0.15)]
    core = TrackingCore(TrackingParams(people=True))
    assert core.settings.people
    rng = stream_rng(11, "test.legs.posts")
    for i in range(24):
        pose = (0.0, k * (-1.0 + 0.5 * DT * i), 0.0)
        shapes = [Circle(k * x, k * y, k * LEG_R) for x, y in posts]
        res = core.step(scan_in(unit, shapes, pose, i, rng))
        assert core.params.legs
        assert res.detections.k == 2              # never merged into one detection
        if i < 3:
            continue
        tab = core.tracker.tab                    # the tracks (people.py may publish a pair)
        for x, y in posts:
            near = np.hypot(tab["x"][:, 0] - k * x, tab["x"][:, 1] - k * y) < 0.1 * k
            assert near.sum() == 1, (i, tab["x"])
            assert not tab["moving"][near].any() and (tab["radius"][near] < 0.1 * k).all()
        assert tab.size == 2


def dets_with_points(centres, radius=0.045, std=0.01):
    """Circle detections with 3 returns each (on the near side), cluster by cluster."""
    from services.tracking.segmentation import Clusters

    d = circle_detections(centres, radius=radius, std=std)
    xy = np.concatenate([np.asarray(c) + radius * np.array([[-1, 0], [-0.7, -0.7], [0, -1]])
                         for c in centres])
    n = np.full(len(centres), 3)
    d.xy, d.n = xy, n
    d.clusters = Clusters(order=np.arange(xy.shape[0]), starts=3 * np.arange(len(centres)),
                          counts=n, label=np.repeat(np.arange(len(centres)), 3))
    return d


def test_merge_makes_one_detection_reaching_both_legs():
    d = dets_with_points([(1.0, 0.0), (5.0, 5.0), (1.3, 0.0)])
    out, src = merge(d, [(0, 2)])
    assert out.k == 2 and list(src) == [1, 0, 1]
    np.testing.assert_allclose(out.centre[1], [1.15, 0.0])
    assert out.radius[1] == pytest.approx(0.15 + 0.045)
    assert out.n[1] == 6 and out.points_of(1).shape == (6, 2)
    np.testing.assert_array_equal(out.points_of(0), d.points_of(1))
    # the spread of a point between the legs along their axis, the mean's across it
    assert out.R[1, 0, 0] == pytest.approx(0.5 * 0.01 ** 2 + 0.3 ** 2 / 12)
    assert out.R[1, 1, 1] == pytest.approx(0.5 * 0.01 ** 2)
    same, src0 = merge(d, [])
    assert same is d and list(src0) == [0, 1, 2]


def test_only_a_leg_that_arrived_or_a_person_gate_pairs_legs():
    d = dets_with_points([(1.0, 0.0), (1.3, 0.0), (1.0, 2.0), (1.3, 2.0), (3.0, 0.0)])
    p = LegParams(leg_max=0.3, pair_dist=0.5)
    free_xy = d.points_of(1)[:2]              # two returns of detection 1 in earlier free space
    come = arrived(d, free_xy, 2)
    assert list(come) == [False, True, False, False, False]
    none = np.full(d.k, -1)
    assert leg_pairs(d, come, none, np.zeros(d.k, bool), p) == [(0, 1)]
    gate = np.array([-1, -1, 4, 4, -1])       # detections 2 and 3 in one person's gate
    assert sorted(leg_pairs(d, come, gate, np.zeros(d.k, bool), p)) == [(0, 1), (2, 3)]
    # a detection on an established static track is no leg
    assert leg_pairs(d, come, none, np.array([True, False, False, False, False]), p) == []
    assert leg_pairs(d, np.zeros(d.k, bool), none, np.zeros(d.k, bool), p) == []


def test_legs_merge_only_where_a_swinging_leg_outruns_the_pair_distance():
    """A leg swinging at 3 m/s moves 0.75 m between 4 Hz scans (more than the 0.5 m
    between a person's legs: merge) and 0.4 m between 7.5 Hz scans (its track holds: no
    merge); in cm the same; swing 0 merges at any rate."""
    from services.tracking.legs import needed
    from services.tracking.settings import TrackingParams

    for unit in ("m", "cm"):
        p = TrackingParams().legs_params(unit)
        assert needed(p, 0.25) and not needed(p, 1 / 7.5) and not needed(p, 0.1)
        assert not needed(p, 0.0)
    p = TrackingParams(legs_swing_m_s=0.0).legs_params("m")
    assert needed(p, 0.1) and needed(p, 0.0)
