"""The paper's four-ring sensor: radii, quadrants, intersections, matrix and rule.

Hand-computed reference: a circle of radius 2 centred at (10, 0), rings R = 3, 9, 10, 11
around the origin. Circle and ring meet where x^2 + y^2 = R^2 and (x - 10)^2 + y^2 = 4,
i.e. 20 x - 100 = R^2 - 4:
  R = 3:  x = -4.55, outside the circle's reach (|d - rho| = 8 > 3): no point
  R = 9:  x = 8.85,  y = +-sqrt(81 - 78.3225)    = +-1.636306...
  R = 10: x = 9.8,   y = +-sqrt(100 - 96.04)     = +-1.989975...
  R = 11: x = 10.85, y = +-sqrt(121 - 117.7225)  = +-1.810387...
y > 0 lies in quadrant 1 (index 0), y < 0 in quadrant 4 (index 3).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import TrackingParams
from services.tracking.rings import (Outlines, RingSensor, box_crossings, circle_crossings,
                                     outline_crossings, profile_crossings, quadrant,
                                     ring_radii, ring_rule, sensor_matrix)
from services.tracking.segmentation import cluster_points, detect, scan_points

from .synth import Circle, circle_detections, make_scan, cm_params

RADII = np.array([3.0, 9.0, 10.0, 11.0])
ORIGIN = np.zeros(2)


def test_default_radii_are_evenly_spaced_up_to_range_max():
    np.testing.assert_allclose(ring_radii(25.0), [5.0, 11.6666667, 18.3333333, 25.0])
    np.testing.assert_allclose(ring_radii(25.0, r1=2.0, r2=4.0, r3=8.0), [2, 4, 8, 25])
    with pytest.raises(ValueError):
        ring_radii(25.0, r1=10.0, r2=5.0)


def test_quadrants_follow_the_paper():
    deg = np.radians([0.0, 45.0, 89.9, 90.0, 135.0, 180.0, -180.0, -135.0, -90.01, -90.0,
                      -45.0, -0.01])
    assert quadrant(deg).tolist() == [0, 0, 0, 1, 1, 1, 1, 2, 2, 3, 3, 3]


def test_circle_crossings_match_the_hand_computed_points():
    k, ring, pts = circle_crossings(np.array([[10.0, 0.0]]), np.array([2.0]), ORIGIN, RADII)
    got = sorted((int(r), float(x), float(y)) for r, (x, y) in zip(ring, pts))
    want = [(1, 8.85, -1.636306), (1, 8.85, 1.636306), (2, 9.8, -1.989975),
            (2, 9.8, 1.989975), (3, 10.85, -1.810387), (3, 10.85, 1.810387)]
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1:] for g in got], [w[1:] for w in want], atol=1e-6)
    assert set(k.tolist()) == {0}
    assert sorted(quadrant(np.arctan2(pts[:, 1], pts[:, 0])).tolist()) == [0, 0, 0, 3, 3, 3]


def test_box_crossings_match_the_hand_computed_points():
    # square of side 4 at (0, 10): the sides x = +-2 meet R at y = sqrt(R^2 - 4); the near
    # side y = 8 would need |x| = sqrt(R^2 - 64) <= 2, i.e. R <= 8.246: not for these rings
    k, ring, pts = box_crossings(np.array([[0.0, 10.0]]), np.array([4.0]), np.array([4.0]),
                                 np.array([0.0]), ORIGIN, RADII)
    got = sorted((int(r), float(x), float(y)) for r, (x, y) in zip(ring, pts))
    want = [(1, -2.0, 8.774964), (1, 2.0, 8.774964), (2, -2.0, 9.797959),
            (2, 2.0, 9.797959), (3, -2.0, 10.816654), (3, 2.0, 10.816654)]
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1:] for g in got], [w[1:] for w in want], atol=1e-6)


def _scan_dets(shapes, pose=(0.0, 0.0, 0.0), beams=3600, range_max=11.0):
    p = cm_params()
    scan = make_scan(shapes, pose=pose, beams=beams, range_max=range_max)
    pts = scan_points(scan)
    cl = cluster_points(pts, p.seg_gap, math.radians(p.seg_lambda_deg), p.range_noise,
                        p.range_noise_abs, p.seg_noise_k, p.min_points)
    return detect(pts, cl, p.fit_params())


def test_sensor_matrix_and_counts_of_the_reference_circle():
    dets = _scan_dets([Circle(10, 0, 2)])
    assert dets.k == 1 and dets.is_circle[0]
    cr = outline_crossings(Outlines.of(dets), ORIGIN, RADII)
    matrix, counts = sensor_matrix(dets, cr, ORIGIN, RADII)
    # outline (fitted circle): two points on rings 2, 3, 4, one in Q1 and one in Q4 each
    assert counts.tolist() == [[0, 0, 0, 0], [1, 0, 0, 1], [1, 0, 0, 1], [1, 0, 0, 1]]
    # returns lie at ranges 8 .. sqrt(96) = 9.80: in the annuli [3, 9) and [9, 10);
    # ring 4 is marked by its intersection points
    assert matrix.tolist() == [[0, 0, 0, 0], [1, 0, 0, 1], [1, 0, 0, 1], [1, 0, 0, 1]]
    # from the fitted circle (exact scan): the hand-computed points
    np.testing.assert_allclose(sorted(map(tuple, cr.xy.tolist())),
                               [(8.85, -1.636), (8.85, 1.636), (9.8, -1.99), (9.8, 1.99),
                                (10.85, -1.81), (10.85, 1.81)], atol=0.02)


def test_profile_crossings_see_only_the_visible_side():
    dets = _scan_dets([Circle(10, 0, 2)])
    cr = profile_crossings(dets, ORIGIN, RADII)
    # the visible arc spans ranges 8 .. 9.80: it crosses only R = 9, at y = +-1.636
    assert cr.ring.tolist() == [1, 1]
    np.testing.assert_allclose(sorted(cr.xy[:, 1]), [-1.636306, 1.636306], atol=0.01)
    np.testing.assert_allclose(cr.xy[:, 0], [8.85, 8.85], atol=0.01)
    assert sorted(cr.quadrant.tolist()) == [0, 3]


def _rule(prev_centre, cur_centre, prev_origin=(0.0, 0.0), cur_origin=(0.0, 0.0), radius=2.0):
    sensor = RingSensor(period_scans=1, tolerance=0.2, match_gate=5.0,
                        r1=3.0, r2=9.0, r3=10.0)
    sensor.step(circle_detections([prev_centre], radius, origin=prev_origin), 11.0)
    res = sensor.step(circle_detections([cur_centre], radius, origin=cur_origin), 11.0)
    return res.verdicts[0], bool(res.approaching[0])


def test_ring_rule_static():
    assert _rule((10, 0), (10, 0)) == ("static", False)


def test_ring_rule_static_on_a_moving_robot_is_static_and_closing_in():
    # the robot moved 2 toward the obstacle: more rings cross it (relative approach), but
    # the outline seen before, intersected with the rings where the sensor is now, is
    # where it is now: static
    assert _rule((12, 0), (12, 0), prev_origin=(0, 0), cur_origin=(2, 0)) == ("static", True)


def test_ring_rule_approaching():
    # centre 12 -> 10: rings 10 (tangent) and 11 (2 points) = 3 points, then 6 points
    assert _rule((12, 0), (10, 0)) == ("approaching", True)


def test_ring_rule_receding():
    assert _rule((10, 0), (12, 0)) == ("receding", False)


def test_ring_rule_same_count_moving_sideways_is_moving():
    # moved across the rings at the same distance: same counts, points moved
    v, _ = _rule((10, 0), (0, 10))
    assert v != "static"


def test_ring_rule_needs_a_match_within_the_gate():
    sensor = RingSensor(period_scans=1, match_gate=1.0, r1=3.0, r2=9.0, r3=10.0)
    sensor.step(circle_detections([(10, 0)], 2.0), 11.0)
    res = sensor.step(circle_detections([(-10, 0)], 2.0), 11.0)
    assert res.verdicts == ["unknown"]


def test_ring_rule_uses_the_scan_period_back():
    # period 3: the verdict compares with three scans before, not the last one
    sensor = RingSensor(period_scans=3, tolerance=0.2, r1=3.0, r2=9.0, r3=10.0)
    centres = [(12.0, 0), (11.5, 0), (11.0, 0), (12.0, 0)]
    out = [sensor.step(circle_detections([c], 2.0), 11.0).verdicts[0] for c in centres]
    assert out[:3] == ["unknown"] * 3
    assert out[3] == "static"  # the same place as three scans before


def test_ring_rule_vectorised_counts():
    n_prev = np.array([[0, 2, 2, 2], [0, 0, 1, 2]], float)
    m = np.zeros((2, 4, 2))
    verdicts, appr = ring_rule(n_prev, m, n_prev, m, np.array([6, 3]), np.array([8, 10]),
                               np.array([8, 10]), 0.1)
    assert verdicts == ["static", "static"] and appr.tolist() == [False, False]
