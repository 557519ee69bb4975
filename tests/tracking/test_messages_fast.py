"""The tracker's messages built the fast way (trusted, slots set directly) against the
validated ones, and the free-space test's early exits against numpy's minimum."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import (TrackingCore, obstacle_list, obstacle_messages,
                                    validated_obstacle_messages)
from services.tracking.freespace import Frames, _unique, in_free_space
from services.tracking.segmentation import ScanView, cluster_points, scan_points
from services.tracking.static import StaticGeometry, moving_clusters, static_geometry
from shared import codec
from shared.messages import ObstacleList
from shared.topics import OBSTACLES
from tests.tracking import reference_numpy as ref
from tests.tracking.test_fast_paths import SEG, scans
from tests.tracking.test_kernels import random_view
from tests.tracking.synth import cm_params


def run(n: int = 10):
    core = TrackingCore(cm_params(people=False))
    return core, [core.step(s) for s in scans(4, n)]


def test_track_messages_are_the_validated_ones_field_by_field_and_in_bytes():
    core, _ = run()
    tab = core.tracker.tab
    assert tab.size > 5 and tab["moving"].any() and (~tab["moving"]).any()
    for rings in (False, True):
        fast, slow = obstacle_messages(tab, rings), validated_obstacle_messages(tab, rings)
        assert fast == slow
        for f, s in zip(fast, slow):
            assert list(f.__dict__) == list(s.__dict__)          # declaration order
            assert f.model_fields_set == s.model_fields_set
            assert f.__pydantic_extra__ is None and f.__pydantic_private__ is None
            assert codec.encode(f) == codec.encode(s)
        # each message owns its containers: changing one changes no other
        fast[0].pos_cov[0] += 1.0
        fast[0].model_fields_set.discard("x")
        assert fast[1:] == slow[1:] and fast[0] != slow[0]
        assert obstacle_messages(tab, rings)[0] == slow[0]


def test_published_lists_decode_to_themselves():
    """Every published list of a run (tracks, static points and segments) is the bytes of
    the message a validating decoder makes of them, and equal to it."""
    _, out = run()
    for res in out:
        msg = res.obstacles
        payload = codec.encode(msg)
        back = codec.decode(OBSTACLES, payload)
        assert back == msg and codec.encode(back) == payload
        again = ObstacleList(**{k: getattr(msg, k) for k in msg.model_fields_set})
        assert codec.encode(again) == payload


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_static_geometry_of_huge_or_non_finite_values():
    """The finiteness test by a sum: values whose sum overflows are still published (the
    validated build), NaN or inf in any place fails the schema as before."""
    scan = scans(4, 1)[0]
    pts = scan_points(scan)
    cl = cluster_points(pts, **SEG)
    geo = static_geometry(pts, cl, moving_clusters(cl.k, np.zeros(0, np.intp),
                                                    np.zeros(0, bool)), **SEG)
    assert geo.points.shape[0] > 2 and geo.segments.shape[0] > 2
    big = StaticGeometry(geo.points.copy(), geo.sigma, geo.segments.copy())
    big.points[:2] = 1e308                                # the sum overflows to inf
    msg = obstacle_list(scan, "kalman", [], big)
    assert msg.static_points[:2] == [[1e308, 1e308]] * 2
    assert msg == obstacle_list(scan, "kalman", [], StaticGeometry(*_copy(big)))
    for where in ("points", "segments"):
        for bad in (np.nan, np.inf, -np.inf):
            g = StaticGeometry(*_copy(geo))
            getattr(g, where)[1, 1] = bad
            with pytest.raises(ValueError):
                obstacle_list(scan, "kalman", [], g)


def _copy(g: StaticGeometry):
    return g.points.copy(), g.sigma, g.segments.copy()


@pytest.mark.parametrize("full,inc_sign", [(True, 1), (False, 1), (False, -1), (True, -1)])
def test_free_or_is_the_or_of_the_free_masks(full, inc_sign):
    """free_or (the beams tested one by one, points already free skipped) gives, lag
    after lag, the OR of numpy's free-space masks (the minimum of the four beams)."""
    from services.tracking.freespace import _fk
    rng = np.random.default_rng(5)
    views = [random_view(rng, 360, full, inc_sign, 1.0) for _ in range(4)]
    v0 = views[0]
    xy = v0.origin + rng.uniform(-10.0, 10.0, (2000, 2))
    d, i0 = Frames(xy).of(v0)
    fwd, want = np.zeros(xy.shape[0], bool), np.zeros(xy.shape[0], bool)
    for v in views:   # one frame for all (a still laser), each view's own readings
        v2 = ScanView(v0.origin, v0.angle0, v0.inc, v.ranges, v.range_max, full)
        _fk.free_or(fwd, d, i0, v2.ranges, float(v2.range_max), full, 3.0, 0.01, 0.002)
        want |= ref.in_free_space(v2, xy, 3.0, 0.01, 0.002, True)
        assert np.array_equal(fwd, want)
        assert np.array_equal(in_free_space(v2, xy, 3.0, 0.01, 0.002),
                              ref.in_free_space(v2, xy, 3.0, 0.01, 0.002, True))
    assert 0 < fwd.sum() < fwd.size


def test_free_space_on_the_seam_and_at_the_edges():
    """Bearings just before and after beam 0 of a full circle (the four beams wrap) and at
    the ends of a part circle (outside: never free), one beam without a return."""
    n = 8
    for full, inc in ((True, 2 * math.pi / n), (False, math.radians(270.0) / n)):
        r = np.full(n, 5.0)
        r[n - 1] = np.inf
        view = ScanView(np.zeros(2), 0.0, inc, r, 6.0, full)
        a = np.linspace(-math.pi, math.pi, 721)
        for dist in (1.0, 4.9, 5.0, 5.5):
            xy = dist * np.column_stack([np.cos(a), np.sin(a)])
            for nrf in (True, False):
                got = in_free_space(view, xy, 3.0, 0.01, 0.0, nrf)
                assert np.array_equal(got, ref.in_free_space(view, xy, 3.0, 0.01, 0.0, nrf))


def test_unique_ids_are_numpys():
    rng = np.random.default_rng(2)
    for _ in range(50):
        ids = [rng.integers(0, 40, int(rng.integers(0, 12))) for _ in range(int(rng.integers(1, 6)))]
        got, want = _unique(ids), np.unique(np.concatenate(ids))
        assert got.dtype == want.dtype and np.array_equal(got, want)
    assert _unique([]).dtype == np.int64 and _unique([]).size == 0


@pytest.mark.parametrize("still", [False, True])
def test_remembered_scans_are_numpys(still):
    """Each remembered scan (the kernel's sorted ids, inverse and counts; the distances
    and beams taken from the evidence's) is what np.unique, np.bincount and measuring the
    returns again give, scan by scan (a driving and a still laser)."""
    core = TrackingCore(cm_params())
    data = scans(6, 16)
    if still:
        data = [s.model_copy(update={"pose": data[0].pose}) for s in data]
    seen = 0
    for scan in data:
        core.step(scan)
        got = core.freespace.past[-1]
        ids = got.ids[got.inv]
        u, inv = np.unique(ids, return_inverse=True)
        need = np.maximum(core.freespace.min_points,
                          core.freespace.min_frac * np.bincount(inv, minlength=u.size))
        assert np.array_equal(got.ids, u) and got.ids.dtype == u.dtype
        assert np.array_equal(got.inv, inv) and got.inv.dtype == inv.dtype
        assert got.need.tobytes() == need.tobytes() and got.need.dtype == need.dtype
        if u.size:
            d, b = Frames(np.ascontiguousarray(got.xy)).of(got.view)
            assert got.frame[1].tobytes() == d.tobytes()
            assert np.array_equal(got.frame[2], b) and got.frame[2].dtype == b.dtype
            seen += u.size
        else:
            assert got.frame is None
    assert seen > 20
