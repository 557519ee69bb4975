"""The fast cluster fits (services/tracking/fits.py) give bit for bit the results of the
first versions (tests/tracking/reference.py) on synthetic scans."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.fits import centred, fit_boxes, fit_circles
from services.tracking.segmentation import Clusters, cluster_points, scan_points
from shared.seeding import stream_rng
from tests.tracking import reference
from tests.tracking.synth import Box, Circle, make_scan


def scene_clusters(seed: int, unit_scale: float):
    """Points and clusters of a noisy scan of circles, boxes and a long wall."""
    rng = stream_rng(seed, "test.fits")
    shapes = [Box(0.0, 9.0 * unit_scale, 18.0 * unit_scale, 0.2 * unit_scale)]
    for i in range(12):
        a = 2 * math.pi * i / 12 + 0.1
        d = float(rng.uniform(2.0, 7.0)) * unit_scale
        x, y = d * math.cos(a), d * math.sin(a)
        if i % 2:
            shapes.append(Circle(x, y, float(rng.uniform(0.05, 0.8)) * unit_scale))
        else:
            shapes.append(Box(x, y, float(rng.uniform(0.3, 2.0)) * unit_scale,
                              float(rng.uniform(0.2, 1.0)) * unit_scale, float(rng.uniform(0, 3))))
    scan = make_scan(shapes, beams=720, range_min=0.01 * unit_scale, range_max=12.0 * unit_scale,
                     noise=0.01, rng=stream_rng(seed, "test.fits.noise"))
    pts = scan_points(scan)
    cl = cluster_points(pts, 0.1 * unit_scale, math.radians(10.0), 0.01, 0.0, 3.0, 2, 4)
    return pts.xy[cl.order], cl


def same(a, b) -> bool:
    return all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


@pytest.mark.parametrize("seed,scale", [(1, 1.0), (2, 100.0), (3, 0.5)])
def test_fits_equal_reference(seed, scale):
    xy, cl = scene_clusters(seed, scale)
    assert cl.k >= 8
    assert same(fit_circles(xy, cl, 3), reference.fit_circles(xy, cl, 3))
    assert same(fit_boxes(xy, cl, 30, 1e-3), reference.fit_boxes(xy, cl, 30, 1e-3))
    # with the centred points given, as detect() does
    mu = centred(xy, cl)
    assert same(fit_circles(xy, cl, 3, mu), reference.fit_circles(xy, cl, 3))
    assert same(fit_boxes(xy, cl, 12, 1e-3, mu), reference.fit_boxes(xy, cl, 12, 1e-3))


def test_degenerate_clusters_equal_reference():
    """Two points, collinear points and a repeated point: the fallbacks agree too."""
    xy = np.array([[1.0, 1.0], [2.0, 1.0],                      # two points
                   [0.0, 3.0], [1.0, 3.0], [2.0, 3.0],          # collinear
                   [5.0, 5.0], [5.0, 5.0], [5.0, 5.0]])         # one point three times
    cl = Clusters(order=np.arange(8), starts=np.array([0, 2, 5]), counts=np.array([2, 3, 3]),
                  label=np.repeat(np.arange(3), [2, 3, 3]))
    with np.errstate(all="ignore"):
        assert same(fit_circles(xy, cl, 3), reference.fit_circles(xy, cl, 3))
        assert same(fit_boxes(xy, cl, 30, 1e-3), reference.fit_boxes(xy, cl, 30, 1e-3))
