"""Scan -> points -> clusters -> circle / box fits."""
from __future__ import annotations

import math

import numpy as np

from services.tracking.core import TrackingParams
from services.tracking.segmentation import (cluster_points, detect, fit_boxes, fit_circles,
                                            scan_points, valid_mask)
from shared.messages import LaserScan, Pose2D
from shared.seeding import stream_rng

from .synth import Box, Circle, make_scan, cm_params

P = cm_params()


def clusters_of(scan, p=P):
    pts = scan_points(scan)
    cl = cluster_points(pts, p.seg_gap, math.radians(p.seg_lambda_deg), p.range_noise,
                        p.range_noise_abs, p.seg_noise_k, p.min_points)
    return pts, cl


def test_invalid_readings_are_no_return():
    r = np.array([1.0, np.inf, np.nan, 0.0, 0.05, 30.0, 25.0, 2.0])
    assert valid_mask(r, 0.1, 25.0).tolist() == [True, False, False, False, False, False,
                                                 False, True]


def test_points_are_in_the_world_frame():
    # beam 0 at angle_min = 0 (sensor frame), sensor at (1, 2) facing +y
    scan = LaserScan(stamp=0.0, angle_min=0.0, angle_max=math.pi / 2,
                     angle_increment=math.pi / 2, range_min=0.1, range_max=10.0,
                     ranges=[2.0, math.nan], pose=Pose2D(x=1.0, y=2.0, theta=math.pi / 2))
    pts = scan_points(scan)
    assert pts.beam.tolist() == [0]
    np.testing.assert_allclose(pts.xy, [[1.0, 4.0]], atol=1e-12)
    assert not pts.full_circle


def test_two_separated_objects_give_two_clusters():
    scan = make_scan([Circle(10, 0, 2), Circle(0, 10, 2)])
    _, cl = clusters_of(scan)
    assert cl.k == 2


def test_a_range_jump_splits_an_object_in_front_of_a_wall():
    # a circle in front of a wall behind it: the beams are neighbours, the ranges jump
    scan = make_scan([Circle(6, 0, 1), Box(15, 0, 1, 30)], beams=720)
    pts, cl = clusters_of(scan)
    assert cl.k == 3  # wall left of the circle, the circle, wall right of it
    # the circle's cluster holds only points near the circle
    near = [np.all(np.abs(np.hypot(*(pts.xy[cl.order[s:s + c]] - [6, 0]).T) - 1) < 0.05)
            for s, c in zip(cl.starts, cl.counts)]
    assert sum(near) == 1


def test_missing_beams_inside_a_surface_do_not_split_it():
    scan = make_scan([Box(10, 0, 1, 8)])
    ranges = list(scan.ranges)
    hits = [i for i, r in enumerate(ranges) if math.isfinite(r)]
    ranges[hits[len(hits) // 2]] = math.inf  # one dropout in the middle
    scan = scan.model_copy(update={"ranges": ranges})
    _, cl = clusters_of(scan)
    assert cl.k == 1


def test_a_360_scan_joins_the_object_across_the_seam():
    # beams start at -pi: an object straddling the -x axis is cut by the beam order
    scan = make_scan([Circle(-10, 0, 2)])
    pts, cl = clusters_of(scan)
    assert pts.full_circle
    assert cl.k == 1
    assert cl.counts[0] == pts.r.size


def test_circle_fit_on_a_noisy_partial_arc():
    rng = stream_rng(1, "test.circle")
    scan = make_scan([Circle(12, 3, 2.5)], beams=720, noise=0.01, rng=rng)
    pts, cl = clusters_of(scan)
    c, r, rms = fit_circles(pts.xy[cl.order], cl)
    assert cl.k == 1
    assert np.hypot(*(c[0] - [12, 3])) < 0.3
    assert abs(r[0] - 2.5) < 0.3
    d = detect(pts, cl, P.fit_params())
    assert d.is_circle.tolist() == [True]


def test_box_fit_of_an_l_shape():
    # a rotated box seen corner-first: two faces visible
    box = Box(10, 5, 6, 3, math.radians(60))
    scan = make_scan([box], beams=1440)
    pts, cl = clusters_of(scan)
    c, length, width, theta, rms = fit_boxes(pts.xy[cl.order], cl)
    assert cl.k == 1
    assert abs(theta[0] - math.radians(60)) < math.radians(2)
    assert abs(length[0] - 6) < 0.15 and abs(width[0] - 3) < 0.15
    assert np.hypot(*(c[0] - [10, 5])) < 0.15
    d = detect(pts, cl, P.fit_params())
    assert d.is_circle.tolist() == [False]


def test_a_straight_wall_is_a_box_not_a_circle():
    scan = make_scan([Box(0, 10, 40, 0.5)], beams=720, noise=0.01, rng=stream_rng(2, "t"))
    pts, cl = clusters_of(scan)
    d = detect(pts, cl, P.fit_params())
    assert d.k == 1 and not d.is_circle[0]
    assert abs(d.theta[0]) < math.radians(2)
    assert d.length[0] > P.large_extent
    # R is inflated along the wall (large), not across it
    assert d.R[0, 0, 0] > 100 * d.R[0, 1, 1]


def test_small_clusters_become_small_circles_behind_the_points():
    p = cm_params(min_points=2)
    scan = make_scan([Circle(20, 0, 0.25)], beams=720)
    pts, cl = clusters_of(scan, p)
    assert 2 <= pts.r.size <= 3
    d = detect(pts, cl, p.fit_params())
    assert d.k == 1 and d.is_circle[0]
    assert d.centre[0, 0] > float(pts.r.min())  # behind the nearest return


def test_empty_scan_gives_no_detection():
    scan = make_scan([])
    pts, cl = clusters_of(scan)
    d = detect(pts, cl, P.fit_params())
    assert d.k == 0 and cl.k == 0
