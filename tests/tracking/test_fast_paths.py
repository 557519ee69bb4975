"""The tracker's fast paths give the same results as the first versions
(tests/tracking/reference.py) and as the validated messages, on synthetic scans."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from services.tracking import rings
from services.tracking.core import (TrackingCore, obstacle_list, obstacle_messages,
                                    validated_obstacle_messages)
from services.tracking.segmentation import (ScanView, cluster_points, detect, neighbour_gaps,
                                            scan_points, split_concave)
from services.tracking.static import moving_clusters, static_geometry
from shared.messages import ObstacleList, Pose2D
from shared.seeding import stream_rng
from tests.tracking import reference
from tests.tracking.synth import Box, Circle, cm_params, make_scan

SEG = dict(gap_abs=0.3, lambda_rad=math.radians(10.0), noise_frac=0.01, noise_abs=0.0,
           noise_k=3.0)


def scans(seed: int, n: int, fov_deg: float = 360.0):
    """A moving robot among circles (some moving), boxes and a wall, 1 % range noise."""
    rng = stream_rng(seed, "test.fast")
    shapes = [Box(0.0, 12.0, 30.0, 0.5)]
    for i in range(14):
        a = 2 * math.pi * i / 14
        d = float(rng.uniform(3.0, 10.0))
        v = float(rng.uniform(0.5, 2.0)) if i % 3 == 0 else 0.0
        x, y, h = d * math.cos(a), d * math.sin(a), a + math.pi / 2
        if i % 2:
            shapes.append(Circle(x, y, float(rng.uniform(0.2, 1.0)), v * math.cos(h),
                                 v * math.sin(h)))
        else:
            shapes.append(Box(x, y, float(rng.uniform(0.5, 2.5)), float(rng.uniform(0.3, 1.2)),
                              float(rng.uniform(0, 3)), v * math.cos(h), v * math.sin(h)))
    noise = stream_rng(seed, "test.fast.noise")
    return [make_scan([s.at(0.1 * k) for s in shapes], pose=(0.1 * k, 0.05 * k, 0.02 * k),
                      stamp=0.1 * k, seq=k, beams=720, fov_deg=fov_deg, range_max=20.0,
                      noise=0.01, rng=noise) for k in range(n)]


def same(a, b) -> bool:
    return np.asarray(a).dtype == np.asarray(b).dtype and \
        np.asarray(a).tobytes() == np.asarray(b).tobytes()


@pytest.mark.parametrize("fov", [360.0, 270.0])
def test_segmentation_and_static_equal_reference(fov):
    for scan in scans(5, 4, fov):
        pts = scan_points(scan)
        gaps = neighbour_gaps(pts, **SEG)
        cl = cluster_points(pts, **SEG, gaps=gaps)
        cl2 = cluster_points(pts, **SEG)
        assert all(same(getattr(cl, f), getattr(cl2, f)) for f in ("order", "starts", "counts"))
        new = split_concave(pts, cl, 0.01, 0.0, 4.0, 2)
        old = reference.split_concave(pts, cl, 0.01, 0.0, 4.0, 2)
        assert all(same(getattr(new, f), getattr(old, f)) for f in ("order", "starts", "counts"))
        moving = np.arange(cl.k) % 3 == 0
        g_new = static_geometry(pts, cl, moving, **SEG, gaps=gaps)
        g_old = reference.static_geometry(pts, cl, moving, **SEG)
        assert same(g_new.points, g_old.points) and same(g_new.segments, g_old.segments)
        assert g_new.sigma == g_old.sigma and g_new.segments.shape[0] > 10
        # the scan view from the points is the one from the scan
        v1, v2 = ScanView.of_points(pts, scan), ScanView.of(scan)
        assert same(v1.ranges, v2.ranges) and same(v1.origin, v2.origin)
        assert (v1.angle0, v1.inc, v1.range_max, v1.full_circle) == \
            (v2.angle0, v2.inc, v2.range_max, v2.full_circle)


def test_ring_pieces_equal_reference():
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-math.pi, math.pi, 200), [math.pi, -math.pi, 0.0, -0.0,
                                                               0.5 * math.pi, -0.5 * math.pi,
                                                               4.0, -4.0]])
    assert same(rings.quadrant(a), reference.quadrant(a))
    centre = rng.uniform(-15, 15, (40, 2))
    centre[0] = 0.0                                     # at the sensor: no crossing
    radius = rng.uniform(0.1, 4.0, 40)
    radii = rings.ring_radii(20.0)
    origin = np.zeros(2)
    for x, y in zip(rings.circle_crossings(centre, radius, origin, radii),
                    reference.circle_crossings(centre, radius, origin, radii)):
        assert same(x, y)
    k, r, xy = rings.circle_crossings(centre, radius, origin, radii)
    cr = rings.Crossings(k, r, xy, np.arctan2(xy[:, 1], xy[:, 0]))
    for x, y in zip(rings.ring_features(cr, 40), reference.ring_features(cr, 40)):
        assert np.array_equal(x, y, equal_nan=True)


def run_core(n: int = 12):
    core = TrackingCore(cm_params(people=False))
    out = [core.step(s) for s in scans(9, n)]
    return core, out


def test_trusted_messages_equal_validated():
    core, out = run_core()
    tab = core.tracker.tab
    assert tab.size > 5 and tab["moving"].any() and (~tab["moving"]).any()
    for rings_rule in (False, True):
        fast = obstacle_messages(tab, rings_rule)
        slow = validated_obstacle_messages(tab, rings_rule)
        assert fast == slow
        assert [m.model_dump() for m in fast] == [m.model_dump() for m in slow]
        assert [m.model_fields_set for m in fast] == [m.model_fields_set for m in slow]
    res = out[-1]
    msg = res.obstacles
    again = ObstacleList(**{k: getattr(msg, k) for k in msg.model_fields_set})
    assert msg == again and msg.model_dump() == again.model_dump()
    assert res.rings is not None and res.rings == type(res.rings)(**res.rings.model_dump())


def test_non_finite_values_still_fail_validation():
    """A track with a NaN (or a negative extent) is not published trusted: the schema's
    error is raised, as by the validated build."""
    core, out = run_core(6)
    tab = core.tracker.tab.copy()
    tab["x"][0, 0] = np.nan
    with pytest.raises(ValidationError):
        obstacle_messages(tab)
    tab = core.tracker.tab.copy()
    tab["radius"][0] = -1.0
    with pytest.raises(ValidationError):
        obstacle_messages(tab)
    scan = scans(9, 1)[0]
    pts = scan_points(scan)
    cl = cluster_points(pts, **SEG)
    geo = static_geometry(pts, cl, moving_clusters(cl.k, np.zeros(0, np.intp),
                                                    np.zeros(0, bool)), **SEG)
    geo.points[0, 0] = np.inf
    with pytest.raises(ValidationError):
        obstacle_list(scan, "kalman", [], geo)
    geo.points[0, 0] = 0.0
    msg = obstacle_list(scan, "kalman", [], geo)
    assert msg.sensor_pose == Pose2D(x=scan.pose.x, y=scan.pose.y, theta=scan.pose.theta)


@pytest.mark.parametrize("method", ["outline", "profile"])
def test_still_sensor_reuses_ring_features(monkeypatch, method):
    """A sensor that has not moved reuses the earlier scan's ring features: the same
    verdicts, matrices and crossings as computing them again."""
    data = [make_scan([s.at(0.1 * k) for s in (Circle(6.0, 0.0, 1.0, 0.0, 1.5),
                                                  Circle(0.0, 7.0, 0.8),
                                                  Box(-6.0, -3.0, 2.0, 1.0, 0.3, 1.0, 0.0))],
                      stamp=0.1 * k, seq=k, beams=720, range_max=20.0) for k in range(12)]

    def run():
        sensor = rings.RingSensor(period_scans=3, method=method)
        out = []
        for scan in data:
            pts = scan_points(scan)
            cl = cluster_points(pts, **SEG)
            res = sensor.step(detect(pts, cl, cm_params().fit_params()), scan.range_max)
            out.append((res.verdicts, res.approaching.tolist(), res.matrix.tolist(),
                        res.counts.tolist(), res.crossings.xy.tobytes()))
        return out

    fast = run()
    monkeypatch.setattr(rings.RingFrame, "seen_from", lambda self, origin, radii: False)
    slow = run()
    assert fast == slow
    assert any(v != rings.UNKNOWN for verdicts, *_ in fast for v in verdicts)
