"""The compiled detection kernels give the numpy versions' bits (tests/tracking/
reference_numpy.py): numpy's summation order, the detection of whole scans (cm and m,
full circle and a limited field of view), empty scans, single returns and ties."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shared.npsum import array_sum, pairwise_sum, segment_sum
from services.tracking.segmentation import (Clusters, ScanPoints, ScanView, cluster_points, detect,
                                            scan_points, split_concave)
from shared.seeding import stream_rng
from tests.tracking import reference_numpy as ref
from tests.tracking.synth import Box, Circle, cm_params, make_scan


def same(a, b) -> bool:
    return np.array_equal(a, b, equal_nan=True) and np.asarray(a).dtype == np.asarray(b).dtype \
        and np.signbit(np.asarray(a, float)).tolist() == np.signbit(np.asarray(b, float)).tolist()


def same_detections(a, b) -> bool:
    fields = ("centre", "is_circle", "radius", "length", "width", "theta", "rms", "n", "range",
              "nearest", "R", "xy", "sigma", "occluded", "R_occ")
    bad = [f for f in fields if not same(getattr(a, f), getattr(b, f))]
    assert not bad, bad
    return True


def wide_values(rng, n):
    """Values of many magnitudes and both signs (summation order shows in the last bits)."""
    return rng.normal(size=n) * 10.0 ** rng.integers(-4, 6, size=n)


# ----------------------------------------------------------------------- summation order
def test_segment_sums_are_numpys_reduceat():
    rng = np.random.default_rng(1)
    for m in (1, 2, 7, 8, 9, 16, 17, 127, 128, 129, 130, 255, 256, 257, 700, 1500):
        v = wide_values(rng, m)
        for k in (1, 3, 11):
            st = np.unique(np.concatenate(([0], rng.integers(0, m, size=k - 1))))
            want = np.add.reduceat(v, st)
            cnt = np.diff(np.append(st, m))
            got = np.array([segment_sum(v, int(s), int(c)) for s, c in zip(st, cnt)])
            assert same(got, want), (m, k)


def test_strided_sums_are_numpys_reduceat_along_axis_0():
    rng = np.random.default_rng(2)
    for m in (5, 9, 140, 300):
        v = wide_values(rng, m * 3).reshape(m, 3)
        st = np.array([0, m // 3, m // 2])
        want = np.add.reduceat(v, st, axis=0)
        cnt = np.diff(np.append(st, m))
        flat = v.ravel()
        got = np.array([[flat[s * 3 + a] + pairwise_sum(flat, (s + 1) * 3 + a, c - 1, 3)
                         for a in range(3)] for s, c in zip(st, cnt)])
        assert same(got, want)


def test_array_sum_is_np_sum_including_signed_zeros():
    rng = np.random.default_rng(3)
    for m in (0, 1, 5, 8, 100, 128, 129, 1000, 4099):
        v = wide_values(rng, m)
        assert same(array_sum(v, m), np.sum(v))
    z = np.array([-0.0, -0.0])
    assert same(array_sum(z, 2), np.sum(z))
    assert same(segment_sum(z, 0, 2), np.add.reduceat(z, [0])[0])


# ----------------------------------------------------------------------- detection
def scene_scan(seed: int, scale: float, fov_deg: float = 360.0, beams: int = 720):
    """Circles, boxes (some touching) and a long wall, 1 % range noise."""
    rng = stream_rng(seed, "test.kernels")
    shapes = [Box(0.0, 9.0 * scale, 18.0 * scale, 0.2 * scale, 0.05)]
    for i in range(14):
        a = 2 * math.pi * i / 14 + 0.1
        d = float(rng.uniform(1.5, 8.0)) * scale
        x, y = d * math.cos(a), d * math.sin(a)
        if i % 2:
            shapes.append(Circle(x, y, float(rng.uniform(0.03, 0.9)) * scale))
        else:
            shapes.append(Box(x, y, float(rng.uniform(0.2, 2.5)) * scale,
                              float(rng.uniform(0.1, 1.0)) * scale, float(rng.uniform(0, 3))))
    return make_scan(shapes, pose=(0.3 * scale, -0.2 * scale, 0.4), beams=beams,
                     fov_deg=fov_deg, range_min=0.01 * scale, range_max=10.0 * scale,
                     noise=0.01, rng=stream_rng(seed, "test.kernels.noise"))


def clusters_of(scan, scale: float, min_points: int = 2):
    pts = scan_points(scan)
    cl = cluster_points(pts, 0.1 * scale, math.radians(10.0), 0.01, 0.0, 3.0, min_points, 4)
    return pts, split_concave(pts, cl, 0.01, 0.0, 4.0, min_points)


def fit_params(scale: float, **kw):
    fp = cm_params().fit_params()
    lengths = ("min_radius", "max_radius", "fit_tol_abs", "min_extent", "meas_std_abs",
               "large_extent", "noise_abs")
    fp = dataclasses.replace(fp, **{f: getattr(fp, f) * scale / 100.0 for f in lengths})
    return dataclasses.replace(fp, **kw)


@pytest.mark.parametrize("seed,scale,fov", [(1, 1.0, 360.0), (2, 100.0, 360.0),
                                            (3, 1.0, 270.0), (4, 100.0, 200.0)])
def test_detect_equals_numpy(seed, scale, fov):
    scan = scene_scan(seed, scale, fov)
    pts, cl = clusters_of(scan, scale)
    assert cl.k >= 10
    fp = fit_params(scale)
    assert same_detections(detect(pts, cl, fp), ref.detect(pts, cl, fp))
    # other settings: no grazing test, every box large, fewer angles and iterations
    fp2 = dataclasses.replace(fp, grazing_rad=0.0, large_extent=0.0, box_angles=7,
                              circle_iterations=1)
    assert same_detections(detect(pts, cl, fp2), ref.detect(pts, cl, fp2))


def test_detect_single_returns_and_empty():
    scan = scene_scan(5, 1.0, 300.0, beams=200)
    pts, cl = clusters_of(scan, 1.0, min_points=1)
    assert (cl.counts == 1).any()
    fp = fit_params(1.0)
    with np.errstate(all="ignore"):
        assert same_detections(detect(pts, cl, fp), ref.detect(pts, cl, fp))
    e = np.zeros(0, np.intp)
    empty = Clusters(e, e, e, e)
    assert detect(pts, empty, fp).k == 0


def test_detect_ties_and_degenerate_clusters():
    """Repeated points, collinear points, a point on the mean, two points: the fallbacks
    and the ties of the box search agree."""
    xy = np.array([[1.0, 1.0], [2.0, 1.0],                      # two points
                   [0.0, 3.0], [1.0, 3.0], [2.0, 3.0],          # collinear
                   [5.0, 5.0], [5.0, 5.0], [5.0, 5.0],          # one point three times
                   [4.0, 0.0], [5.0, 0.0], [5.0, 1.0], [4.0, 1.0], [4.5, 0.5]])  # square
    d = np.hypot(xy[:, 0], xy[:, 1])
    pts = ScanPoints(xy=xy, r=d, a=np.arctan2(xy[:, 1], xy[:, 0]), beam=np.arange(13) * 2,
                     origin=np.zeros(2), increment=0.01, full_circle=False, n_beams=40,
                     range_max=5.5)
    cl = Clusters(order=np.arange(13), starts=np.array([0, 2, 5, 8]),
                  counts=np.array([2, 3, 3, 5]), label=np.repeat(np.arange(4), [2, 3, 3, 5]))
    fp = fit_params(100.0)
    with np.errstate(all="ignore"):
        assert same_detections(detect(pts, cl, fp), ref.detect(pts, cl, fp))


# ----------------------------------------------------------------------- free space
def random_view(rng, n, full, inc_sign, scale, holes=0.2):
    r = rng.uniform(0.5, 9.0, n) * scale
    r[rng.random(n) < holes] = np.inf
    inc = inc_sign * (2 * math.pi / n if full else math.radians(270.0) / n)
    return ScanView(rng.normal(size=2) * scale, float(rng.uniform(-math.pi, math.pi)), inc, r,
                    10.0 * scale, full)


@pytest.mark.parametrize("full,inc_sign,scale", [(True, 1, 1.0), (False, 1, 100.0),
                                                 (False, -1, 1.0), (True, -1, 0.01)])
def test_in_free_space_equals_numpy(full, inc_sign, scale):
    from services.tracking.freespace import in_free_space
    rng = np.random.default_rng(7)
    view = random_view(rng, 360, full, inc_sign, scale)
    xy = view.origin + rng.uniform(-10.0, 10.0, (3000, 2)) * scale
    xy[:5] = view.origin          # on the sensor
    for nrf in (True, False):
        got = in_free_space(view, xy, 3.0, 0.01, 0.002 * scale, nrf)
        want = ref.in_free_space(view, xy, 3.0, 0.01, 0.002 * scale, nrf)
        assert got.dtype == bool and np.array_equal(got, want)
        assert 0 < got.sum() < got.size
    assert in_free_space(view, np.zeros((0, 2)), 3.0, 0.01, 0.0).shape == (0,)


def track_table(rng, T, scale):
    tab = np.zeros(T, dtype=[("x", float, (4,)), ("score", float), ("radius", float),
                             ("size", float, (2,)), ("theta", float)])
    tab["x"][:, :2] = rng.uniform(-5, 5, (T, 2)) * scale
    tab["score"] = rng.choice([-1.0, 1.0], T)
    tab["radius"] = rng.uniform(0.1, 1.0, T) * scale
    tab["size"] = rng.uniform(0.2, 2.0, (T, 2)) * scale
    tab["theta"] = rng.uniform(-3, 3, T)
    return tab


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_nearest_outline_and_attribute_equal_numpy(scale):
    from services.tracking.freespace import attribute, nearest, outline_distance
    rng = np.random.default_rng(11)
    for T in (1, 2, 30):
        tab = track_table(rng, T, scale)
        if T > 1:   # a twin: ties go to the first of the two, as np.argmin
            tab[1] = tab[0]
        pts = rng.uniform(-6, 6, (800, 2)) * scale
        pts[:3] = tab["x"][0, :2]                     # at a centre
        c = tab["x"][:, :2]
        d = outline_distance(pts, tab, c)
        best = np.argmin(np.abs(d), axis=1)
        got_best, got_d = nearest(pts, tab, c)
        assert np.array_equal(got_best, best) and same(got_d, d[np.arange(pts.shape[0]), best])
        tol = 0.03 * scale * np.ones(pts.shape[0])
        for gate in (0.1 * scale, 1.0 * scale):
            want = ref.attribute(pts, tol, tab, c, gate, 2)
            assert np.array_equal(attribute(pts, tol, tab, c, gate, 2), want)


# ----------------------------------------------------------------------- ring sensor
def random_outlines(rng, K, scale):
    from services.tracking.rings import Outlines
    ang = rng.uniform(-math.pi, math.pi, K)
    ang[:4] = [0.0, math.pi, -math.pi / 2, math.pi / 2]     # on the quadrant borders
    d = rng.uniform(0.0, 12.0, K) * scale
    d[4] = 0.0                                              # on the sensor
    c = np.stack([d * np.cos(ang), d * np.sin(ang)], 1)
    circ = rng.random(K) < 0.5
    r = rng.uniform(0.05, 3.0, K) * scale
    length, width = rng.uniform(0.1, 6.0, K) * scale, rng.uniform(0.05, 2.0, K) * scale
    return Outlines(c, circ, np.where(circ, r, 0.5 * np.hypot(length, width)),
                    np.where(circ, 2 * r, length), np.where(circ, 2 * r, width),
                    np.where(circ, 0.0, rng.uniform(-1.6, 1.6, K)))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_ring_geometry_equals_numpy(scale):
    from services.tracking import rings
    rng = np.random.default_rng(5)
    radii = rings.ring_radii(10.0 * scale)
    for K in (0, 1, 40):
        ol = random_outlines(rng, max(K, 5), scale)
        if K < 5:
            ol = rings.Outlines(*(getattr(ol, f)[:K] for f in
                                  ("centre", "is_circle", "radius", "length", "width", "theta")))
        o = np.zeros(2) if K == 1 else rng.normal(size=2) * scale
        got, want = rings.outline_crossings(ol, o, radii), ref.outline_crossings(ol, o, radii)
        for f in ("obstacle", "ring", "xy", "bearing"):
            assert same(getattr(got, f), getattr(want, f)), f
        if K == 40:
            assert got.ring.size > 20 and len(set(got.ring.tolist())) == 4
        assert all(same(a, b) for a, b in zip(rings.ring_features(got, ol.k),
                                              ref.ring_features(want, ol.k)))
        assert same(rings.nearest_distance(ol, o), ref.nearest_distance(ol, o))
        scan = scene_scan(K + 1, scale)
        pts, cl = clusters_of(scan, scale)
        dets = detect(pts, cl, fit_params(scale))
        from services.tracking.freespace_kernel import polar
        for a, b, c in zip(rings.sensor_matrix(dets, got, o, radii),
                           ref.sensor_matrix(dets, want, o, radii),
                           rings.sensor_matrix(dets, got, o, radii, polar(dets.xy, o))):
            assert same(a, b) and same(c, b)     # the returns' polar given: the same


# ----------------------------------------------------------------------- clustering
def same_clusters(a, b) -> bool:
    return all(same(getattr(a, f), getattr(b, f)) for f in ("order", "starts", "counts", "label"))


@pytest.mark.parametrize("seed,scale,fov", [(1, 1.0, 360.0), (2, 100.0, 360.0),
                                            (3, 1.0, 270.0), (6, 0.01, 360.0)])
def test_clustering_equals_numpy(seed, scale, fov):
    from services.tracking.segmentation import neighbour_gaps
    scan = scene_scan(seed, scale, fov)
    pts = scan_points(scan)
    seg = (0.1 * scale, math.radians(10.0), 0.01, 0.001 * scale, 3.0)
    g, gr = neighbour_gaps(pts, *seg), ref.neighbour_gaps(pts, *seg)
    assert all(same(getattr(g, f), getattr(gr, f)) for f in ("step", "dbeam", "thr", "rmin",
                                                             "sigma"))
    # returns dropped at random: the beams apart change from pair to pair (the kernel
    # takes the threshold's sines again only where they change), up to past lambda
    rng = np.random.default_rng(seed)
    keep = np.flatnonzero(rng.random(pts.r.size) < 0.6)
    sub = ScanPoints(pts.xy[keep], pts.r[keep], pts.a[keep], pts.beam[keep], pts.origin,
                     pts.increment, pts.full_circle, pts.n_beams, pts.range_max)
    h, hr = neighbour_gaps(sub, *seg), ref.neighbour_gaps(sub, *seg)
    assert np.count_nonzero(np.diff(h.dbeam)) > 20 and (h.thr == -np.inf).any()
    assert all(same(getattr(h, f), getattr(hr, f)) for f in ("step", "dbeam", "thr", "rmin",
                                                             "sigma"))
    for min_points in (1, 2, 3):
        for gap in (g, None):
            cl = cluster_points(pts, *seg, min_points, 4, gap)
            want = ref.cluster_points(pts, *seg, min_points, 4)
            assert same_clusters(cl, want)
        assert cl.k >= 5
        for k in (4.0, 1.0):
            assert same_clusters(split_concave(pts, cl, 0.01, 0.0, k, min_points),
                                 ref.split_concave(pts, cl, 0.01, 0.0, k, min_points))


def test_clustering_wraps_a_full_circle_and_takes_empty_and_single_returns():
    from services.tracking.segmentation import neighbour_gaps
    seg = (0.3, math.radians(10.0), 0.01, 0.0, 3.0)
    # a wall across the seam of a 360-degree scan (beams from -pi): one cluster
    scan = make_scan([Box(-5.0, 0.0, 0.2, 6.0)], beams=360, range_max=20.0)
    pts = scan_points(scan)
    cl = cluster_points(pts, *seg, 2, 4)
    assert same_clusters(cl, ref.cluster_points(pts, *seg, 2, 4))
    assert cl.k == 1 and cl.order[0] != 0
    for n in (0, 1, 2):
        sub = ScanPoints(pts.xy[:n], pts.r[:n], pts.a[:n], pts.beam[:n], pts.origin,
                         pts.increment, True, pts.n_beams, pts.range_max)
        assert same_clusters(cluster_points(sub, *seg, 1, 4), ref.cluster_points(sub, *seg, 1, 4))
        g = neighbour_gaps(sub, *seg)
        assert g.step.shape == ref.neighbour_gaps(sub, *seg).step.shape


@pytest.mark.parametrize("seed,scale,fov", [(1, 1.0, 360.0), (2, 100.0, 360.0),
                                            (3, 1.0, 270.0)])
def test_static_geometry_equals_numpy(seed, scale, fov):
    from services.tracking.static import static_geometry
    scan = scene_scan(seed, scale, fov)
    pts, cl = clusters_of(scan, scale)
    seg = dict(gap_abs=0.1 * scale, lambda_rad=math.radians(10.0), noise_frac=0.01,
               noise_abs=0.001 * scale, noise_k=3.0)
    rng = np.random.default_rng(seed)
    for moving in (np.zeros(cl.k, bool), rng.random(cl.k) < 0.4, np.zeros(0, bool)):
        got = static_geometry(pts, cl, moving, **seg)
        want = ref.static_geometry(pts, cl, moving, **seg)
        assert same(got.points, want.points) and same(got.segments, want.segments)
        assert got.sigma == want.sigma and got.segments.shape[0] > 10
    one = ScanPoints(pts.xy[:1], pts.r[:1], pts.a[:1], pts.beam[:1], pts.origin, pts.increment,
                     pts.full_circle, pts.n_beams, pts.range_max)
    e = np.zeros(0, np.intp)
    got = static_geometry(one, Clusters(e, e, e, e), np.zeros(0, bool), **seg)
    want = ref.static_geometry(one, Clusters(e, e, e, e), np.zeros(0, bool), **seg)
    assert same(got.points, want.points) and same(got.segments, want.segments)


@pytest.mark.parametrize("tolerance,gate", [(0.5, 5.0), (0.0, 1.0), (3.0, 50.0)])
def test_ring_rule_equals_numpy(tolerance, gate):
    """Detections of a moving robot five scans apart: the matching and the four-ring rule."""
    from services.tracking import rings
    from services.tracking.rings_kernel import match_arrays, rule_arrays
    from tests.tracking.test_fast_paths import scans as moving_scans
    data = moving_scans(3, 12)
    radii = rings.ring_radii(25.0)
    verdicts_seen = set()
    for a, b in ((0, 5), (3, 8), (6, 11)):
        d_p, d_c = (detect(*clusters_of(data[i], 1.0), fit_params(100.0)) for i in (a, b))
        ol_p, ol = rings.Outlines.of(d_p), rings.Outlines.of(d_c)
        n_p, m_p = rings.ring_features(rings.outline_crossings(ol_p, d_p.origin, radii), ol_p.k)
        prev = rings.RingFrame(d_p, ol_p, d_p.origin, n_p.sum(axis=1),
                               rings.nearest_distance(ol_p, d_p.origin), radii, n_p, m_p)
        n_c, m_c = rings.ring_features(rings.outline_crossings(ol, d_c.origin, radii), ol.k)
        n_pe, m_pe = rings.ring_features(rings.outline_crossings(ol_p, d_c.origin, radii),
                                         ol_p.k)
        near = rings.nearest_distance(ol, d_c.origin)
        jprev = match_arrays(ol.centre, ol_p.centre, gate)
        code, appr = rule_arrays(jprev, n_pe, m_pe, n_c, m_c, prev.total, prev.near, near,
                                 tolerance)
        want_v, want_a = ref.ring_verdicts(ol, prev, n_c, m_c, near, d_c.origin, radii, gate,
                                           tolerance, n_pe, m_pe)
        assert [rings._VERDICTS[c] for c in code.tolist()] == want_v
        assert np.array_equal(appr, want_a)
        verdicts_seen |= set(want_v)
    assert len(verdicts_seen) >= 2


def test_remembered_returns_equal_numpy():
    """The returns the free-space test keeps of each tracked detection, scan by scan of a
    moving robot (tracks merge, split and cross)."""
    from services.tracking.core import TrackingCore
    from tests.tracking.test_fast_paths import scans as moving_scans
    from services.tracking.freespace import Frames
    core = TrackingCore(cm_params())
    kept = framed = 0
    for scan in moving_scans(4, 25):
        res = core.step(scan)
        fs = core.freespace
        got = fs.past[-1]
        xy, ids = ref.remember_returns(res.detections, got.view, core.tracker.tab, fs.k,
                                       fs.noise_frac, fs.noise_abs)
        assert same(got.xy, xy)
        assert np.array_equal(got.ids[got.inv], ids)
        # the kept returns' distances and beams in this view: those measured of them anew
        if got.ids.size:
            assert got.frame[0] == got.key
            d, b = Frames(got.xy).of(got.view)
            assert same(got.frame[1], d) and same(got.frame[2], b)
            framed += 1
        kept += xy.shape[0]
    assert kept > 100 and framed > 10


@pytest.mark.parametrize("seed,scale,fov", [(1, 1.0, 360.0), (2, 100.0, 270.0)])
def test_scan_points_equal_numpy(seed, scale, fov):
    scan = scene_scan(seed, scale, fov)
    r = np.asarray(scan.ranges, float)
    r[::17] = np.inf
    r[5::23] = np.nan
    r[7::29] = 0.0
    r[9::31] = scan.range_max
    r[11::37] = 0.5 * scan.range_min
    for inc in (scan.angle_increment, -scan.angle_increment):
        s = scan.model_copy(update={"ranges": r.tolist(), "angle_increment": inc})
        got, want = scan_points(s), ref.scan_points(s)
        for f in ("xy", "r", "a", "beam", "origin"):
            assert same(getattr(got, f), getattr(want, f)), f
        assert (got.increment, got.full_circle, got.n_beams, got.range_max) == \
            (want.increment, want.full_circle, want.n_beams, want.range_max)
        assert got.r.size > 100


def _own_returns_numpy(xy, starts, counts, tab, origin, k, noise_frac, noise_abs):
    """The returns ``own_returns`` keeps, in numpy: (index into xy, the owning track's id)
    of each, track by track (the nearest outline over every track, ``np.argmin``)."""
    from services.tracking.freespace import outline_distance
    idx, ids = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for t in np.flatnonzero(tab["last_detection"] >= 0):
        j = tab["last_detection"][t]
        i = np.arange(starts[j], starts[j] + counts[j])
        d = outline_distance(xy[i], tab, tab["x"][:, :2])
        best = np.argmin(np.abs(d), axis=1)
        tol = k * (noise_frac * np.hypot(*(xy[i] - origin).T) + noise_abs)
        own = (best == t) & (d[np.arange(i.size), best] >= -tol)
        idx.append(i[own])
        ids.append(np.full(int(own.sum()), tab["id"][t]))
    return np.concatenate(idx), np.concatenate(ids)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_own_returns_is_the_nearest_outline_over_every_track(scale):
    """The kernel's own returns (the tracks near each detection tested, ``_candidates``)
    are those of the nearest outline over all tracks: random tables of 1-30 circles and
    boxes, crowded and spread, each holding a cluster of points on and around its
    outline (some inside, some on a neighbour), with and without the distances given, and
    points that are not finite."""
    from services.tracking.freespace import _outline_args
    from services.tracking.freespace_kernel import own_returns, polar
    from services.tracking.tracks import track_dtype
    rng = np.random.default_rng(7)
    kept = 0
    for trial in range(60):
        T = int(rng.integers(1, 31))
        spread = scale * (2.0 if trial % 2 else 15.0)
        tab = np.zeros(T, track_dtype(3))
        tab["id"] = rng.permutation(1000)[:T]
        tab["x"][:, :2] = rng.uniform(-spread, spread, (T, 2))
        tab["score"] = np.where(rng.random(T) < 0.5, 1.0, -1.0)
        tab["radius"] = scale * rng.uniform(0.1, 1.5, T)
        tab["size"] = scale * rng.uniform(0.2, 3.0, (T, 2))
        tab["theta"] = rng.uniform(-np.pi, np.pi, T)
        counts = rng.integers(1, 25, T)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        pts = []
        for t in range(T):
            ang = rng.uniform(0, 2 * np.pi, counts[t])
            r = tab["radius"][t] * rng.uniform(0.5, 1.6, counts[t])
            pts.append(tab["x"][t, :2] + np.stack([r * np.cos(ang), r * np.sin(ang)], 1))
        xy = np.concatenate(pts)
        if trial % 10 == 9:
            xy[rng.integers(0, xy.shape[0])] = (np.nan, np.inf)[trial % 20 // 10]
        tab["last_detection"] = np.where(rng.random(T) < 0.8, rng.permutation(T), -1)
        origin = rng.uniform(-spread, spread, 2)
        want_i, want_id = _own_returns_numpy(xy, starts, counts, tab, origin, 3.0, 0.01,
                                             0.02 * scale)
        c = np.ascontiguousarray
        args = (xy, starts, counts, c(tab["last_detection"]), c(tab["id"]),
                *_outline_args(tab, tab["x"][:, :2]), origin)
        for dist in (polar(xy, origin)[0], np.zeros(0)):
            idx, ids, inv, cnt = own_returns(*args, dist, 3.0, 0.01, 0.02 * scale)
            assert np.array_equal(idx, want_i) and np.array_equal(ids[inv], want_id)
            assert np.array_equal(ids, np.unique(want_id))
            assert np.array_equal(cnt, np.bincount(inv, minlength=ids.size))
        kept += idx.size
    assert kept > 300
