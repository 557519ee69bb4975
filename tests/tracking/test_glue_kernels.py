"""The glue of a tracking step compiled: each new kernel against the numpy code it
replaced (``reference_tracks.py``, ``reference_numpy.py``), bit for bit, on random tables
and scans (0, 1, 2, 5 and 30 tracks; empty, unknown and repeated verdicts)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.rings import _VERDICTS
from services.tracking.segmentation import ScanView
from services.tracking.tracks import track_dtype
from tests.tracking.reference_tracks import apply_rings
from tests.bench.bench_tracking import ROBOT, scans
from tests.tracking.test_track_kernels import same_tab

from services.tracking import track_kernel as tk


def ring_table(rng, T: int, K: int) -> np.ndarray:
    tab = np.zeros(T, track_dtype(2))
    if T:
        tab["last_detection"] = rng.integers(-1, max(K, 1), T) if K else -1
        tab["ring_verdict"] = rng.integers(0, 4, T)
        tab["ring_approaching"] = rng.random(T) < 0.5
        tab["ring_st"] = rng.integers(0, 6, T)
        tab["ring_mv"] = rng.integers(0, 6, T)
        tab["ring_moving"] = rng.random(T) < 0.5
    return tab


@pytest.mark.parametrize("T", [0, 1, 2, 5, 30])
def test_ring_rows_is_apply_rings(T):
    rng = np.random.default_rng(T)
    for K in (0, 1, 3, 30):
        for trial in range(20):
            tab = ring_table(rng, T, K)
            # all unknown in some trials (nothing changes), mixed in the others
            codes = (np.zeros(K, np.int64) if trial % 5 == 0
                     else rng.integers(0, 4, K).astype(np.int64))
            verdicts = [_VERDICTS[c] for c in codes.tolist()]
            appr = rng.random(K) < 0.5
            ref = tab.copy()
            apply_rings(ref, verdicts, appr, 3, 2)
            if T and K:
                tk.ring_rows(tab["last_detection"], codes, appr, tab["ring_verdict"],
                             tab["ring_approaching"], tab["ring_st"], tab["ring_mv"],
                             tab["ring_moving"], 3, 2)
            assert same_tab(tab, ref)


def test_apply_rings_of_a_core_takes_the_codes_or_the_verdicts():
    """The core's ring step gives numpy's table, from the codes as from the verdicts'
    names (a RingResult made elsewhere may carry only the names)."""
    core = TrackingCore(TrackingParams(classifier="rings", **ROBOT))
    for s in scans(30):
        res = core.step(s)
    rres = res.ring_result
    assert rres is not None and rres.codes is not None and (rres.codes > 0).any()
    a = core.tracker.tab.copy()
    core._apply_rings(rres)
    by_codes = core.tracker.tab.copy()
    core.tracker.tab = a.copy()
    core._apply_rings(dataclasses.replace(rres, codes=None))
    assert same_tab(core.tracker.tab, by_codes)
    ref = a.copy()
    p = core.params
    apply_rings(ref, rres.verdicts, rres.approaching, p.ring_static_scans, p.ring_moving_scans)
    assert same_tab(by_codes, ref)


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return (a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            and np.signbit(a).tolist() == np.signbit(b).tolist())


def driving_scans(scale: float, still: bool):
    """A laser driving (or standing) among boxes and circles, some moving."""
    from shared.seeding import stream_rng
    from tests.tracking.synth import Box, Circle, make_scan
    s = scale
    rng = stream_rng(5, "test.glue")
    shapes = [Box(4 * s, 1 * s, 1.2 * s, 0.6 * s, 0.4), Circle(3 * s, -1.5 * s, 0.3 * s, vy=0.8 * s),
              Box(-3 * s, 2 * s, 0.5 * s, 0.5 * s, vx=0.5 * s), Circle(-2 * s, -2 * s, 0.2 * s),
              Circle(-2 * s, -1.6 * s, 0.2 * s, vx=0.1 * s), Circle(0.0, 3 * s, 0.25 * s, vx=-0.6 * s)]
    return [make_scan([sh.at(k * 0.1) for sh in shapes],
                      pose=(0.0, 0.0, 0.0) if still else (0.05 * s * k, -0.0 if k % 2 else 0.0,
                                                          0.02 * k),
                      stamp=k * 0.1, seq=k, beams=360, range_min=0.01 * s, range_max=10 * s,
                      noise=0.01, rng=rng) for k in range(25)]


@pytest.mark.parametrize("scale,still", [(1.0, True), (1.0, False), (100.0, True),
                                         (100.0, False)])
def test_evidence_is_the_per_lag_loop(monkeypatch, scale, still):
    """Every scan of a tracking run: the compiled evidence (the points' polar coordinates
    taken once per origin) gives the per-lag loop's points, tolerances and ids."""
    from services.tracking.freespace import FreeSpace
    from tests.tracking.reference_glue import evidence
    calls = []
    fn = FreeSpace.evidence

    def both(self, dets, view):
        got = fn(self, dets, view)
        want = evidence(self, dets, view)
        calls.append(len(got[0]) + len(got[2]))
        for g, w in zip(got, want):
            assert same(g, w)
        return got

    monkeypatch.setattr(FreeSpace, "evidence", both)
    core = TrackingCore(TrackingParams(robot_radius=0.3 * scale, robot_max_speed=1.0 * scale))
    for s in driving_scans(scale, still):
        core.step(s)
    assert len(calls) == 25 and sum(calls) > 0     # evidence was found, not only none


def same_clusters(a, b) -> bool:
    return all(same(getattr(a, f), getattr(b, f)) for f in ("order", "starts", "counts", "label"))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_split_corners_is_numpys(scale):
    """Rooms and large boxes seen from inside and outside (corners to cut, one and two
    rounds), small objects (nothing to cut), repeated points and an empty scan."""
    import math
    from services.tracking.segmentation import cluster_points, scan_points, split_corners
    from tests.tracking.reference_glue import split_corners as ref_split
    from tests.tracking.synth import Box, Circle, make_scan
    rng = np.random.default_rng(11)
    s = scale
    cut = 0
    for trial in range(30):
        shapes = [Box(float(rng.uniform(-6, 6)) * s, float(rng.uniform(-6, 6)) * s,
                      float(rng.uniform(0.3, 6)) * s, float(rng.uniform(0.3, 4)) * s,
                      float(rng.uniform(0, math.pi))) for _ in range(int(rng.integers(0, 6)))]
        shapes += [Circle(float(rng.uniform(-5, 5)) * s, float(rng.uniform(-5, 5)) * s, 0.3 * s)]
        scan = make_scan(shapes if trial else [], beams=int(rng.choice([360, 720])),
                         fov_deg=float(rng.choice([360.0, 270.0])), range_min=0.01 * s,
                         range_max=12 * s, noise=0.01 * (trial % 3), rng=rng)
        pts = scan_points(scan)
        cl = cluster_points(pts, 0.1 * s, math.radians(10.0), 0.01, 0.0)
        for span, dev, rounds in ((1.0 * s, 0.1 * s, 2), (0.5 * s, 0.02 * s, 1),
                                  (2.0 * s, 0.3 * s, 3), (1e9, 0.1, 2)):
            got = split_corners(pts, cl, span, dev, rounds)
            want = ref_split(pts, cl, span, dev, rounds)
            assert same_clusters(got, want)
            assert (got is cl) == (want is cl)
            cut += got is not cl
    assert cut > 10                     # corners were cut, not only left alone


def test_scan_points_of_kept_beams_are_the_kernels():
    """The points from the kept beam angles (``segmentation.beams``) and the view made in
    the same pass: ``reference_glue.points_arrays``' bits and ``ScanView``'s ranges, for a
    turning and a still laser, both signs of the increment, NaN, inf, 0 and range_max."""
    from services.tracking.segmentation import ScanView, beams, scan_points
    from tests.tracking.reference_glue import points_arrays
    from shared.messages import LaserScan, Pose2D
    rng = np.random.default_rng(4)
    for k in range(40):
        n = int(rng.choice([1, 7, 360, 720]))
        inc = float(rng.choice([1.0, -1.0]) * 2 * np.pi / n)
        r = rng.uniform(0.0, 12.0, n)
        r[rng.random(n) < 0.1] = np.nan
        r[rng.random(n) < 0.1] = np.inf
        r[rng.random(n) < 0.05] = 10.0
        theta = 0.0 if k % 3 else float(rng.uniform(-3, 3))    # still, then turning
        if k % 7 == 0:
            theta = -0.0
        scan = LaserScan(stamp=float(k), seq=k, angle_min=-np.pi, angle_max=-np.pi + inc * (n - 1),
                         angle_increment=inc, range_min=0.05, range_max=10.0,
                         ranges=r.tolist(), pose=Pose2D(x=float(rng.normal()), y=1.5, theta=theta))
        for _ in range(2):                     # computed, then kept
            pts = scan_points(scan)
            want = points_arrays(r, 0.05, 10.0, -np.pi, inc, theta, scan.pose.x, 1.5)
            for g, w in zip((pts.xy, pts.r, pts.a, pts.beam), want):
                assert same(g, w)
            ref_view = np.full(n, np.inf)
            ref_view[pts.beam] = pts.r
            assert same(ScanView.of_points(pts, scan).ranges, ref_view)
            assert same(ScanView.of_points(pts, scan).ranges, ScanView.of(scan).ranges)
        assert beams(n, -np.pi, inc, theta) is beams(n, -np.pi, inc, theta)


@pytest.mark.parametrize("scale,still", [(1.0, True), (1.0, False), (100.0, False)])
def test_missed_is_numpys_in_a_tracking_run(monkeypatch, scale, still):
    """Every miss of a tracking run (still and driving laser, m and cm), the compiled
    ``_missed`` against the numpy one on a copy of the table, then again without a view
    and for every track at once (occluded or not, confirmed or not)."""
    from services.tracking.tracker import MultiTracker
    from tests.tracking.reference_glue import missed
    fn = MultiTracker._missed
    seen = []

    def both(self, ut, x_pred, ext_t, view):
        for u, v in ((ut, view), (ut, None), (np.arange(self.tab.size), view)):
            tab = self.tab.copy()
            fn(self, u, x_pred, ext_t, v)
            got, self.tab = self.tab, tab.copy()
            missed(self, u, x_pred, ext_t, v)
            assert same_tab(got, self.tab)
            self.tab = tab
        fn(self, ut, x_pred, ext_t, view)
        seen.append((self.tab["occluded_scans"] > 0).sum())

    monkeypatch.setattr(MultiTracker, "_missed", both)
    core = TrackingCore(TrackingParams(robot_radius=0.3 * scale, robot_max_speed=1.0 * scale))
    for s in driving_scans(scale, still):
        core.step(s)
    assert seen                     # tracks were missed


def dropout_views(rng, scale: float, n: int = 40):
    """Views of straight walls at random ranges and angles with their range noise from
    well under to well over the line test's sigma (fills and refusals near the bound), runs
    of 1-10 beams without a return (NaN or +inf) inside and at the ends, steps between
    pieces at other ranges."""
    views = []
    for _ in range(n):
        beams = int(rng.integers(40, 200))
        inc = float(rng.uniform(0.002, 0.02))
        phi = np.arange(beams) * inc
        d = scale * rng.uniform(1.0, 20.0)
        tilt = rng.uniform(-1.2, 1.2)
        r = d / np.cos(phi - phi.mean() - tilt)                 # a wall, d away
        r *= 1.0 + rng.choice([0.0, 0.002, 0.01, 0.03, 0.1], beams) * rng.standard_normal(beams)
        r[rng.random(beams) < 0.05] *= rng.uniform(0.5, 1.5)    # outliers, other pieces
        for _ in range(int(rng.integers(0, 12))):
            s = int(rng.integers(0, beams))
            r[s:s + int(rng.integers(1, 11))] = rng.choice([np.inf, np.nan])
        views.append(ScanView(np.zeros(2), float(rng.uniform(-3, 3)), inc, np.abs(r),
                              scale * 30.0, False))
    return views


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_fill_dropouts_is_numpys(scale):
    """Random walls with dropouts and the bench's scans: the compiled fill gives numpy's
    ranges, bit for bit, and the same view object when nothing is filled."""
    from services.tracking.freespace import fill_dropouts
    from services.tracking.segmentation import scan_points
    from tests.tracking.reference_glue import fill_dropouts as ref_fill
    rng = np.random.default_rng(7)
    views = dropout_views(rng, scale)
    views += [ScanView.of_points(scan_points(s), s) for s in scans(30)]
    filled = kept = 0
    for v in views:
        for beams, side in ((8, 3), (3, 3), (8, 2), (0, 3)):
            got = fill_dropouts(v, beams, 3.0, 0.01, 0.01 * scale, side)
            want = ref_fill(v, beams, 3.0, 0.01, 0.01 * scale, side)
            assert (got is v) == (want is v)
            assert same(got.ranges, want.ranges)
            filled += got is not v
            kept += got is v and bool((~np.isfinite(v.ranges)).any())
    assert filled > 20 and kept > 20          # both fills and refusals were tested


@pytest.mark.parametrize("side", [1, 2, 3])
def test_side_line_is_numpys(side):
    """The line test of every run of missing beams in random walls: the kernel's smaller
    eigenvalue is the numpy version's (``reference_glue.side_lines``, which its fill uses: the
    means of rows of fewer than 8 terms, summed in order), bit for bit; NaN where a side
    return is missing."""
    from services.tracking.freespace_kernel import side_line
    from tests.tracking.reference_glue import side_lines
    rng = np.random.default_rng(11)
    got, want = [], []
    for v in dropout_views(rng, 1.0) + dropout_views(rng, 100.0):
        r, n = v.ranges, v.ranges.size
        bad = ~np.isfinite(r)
        d = np.diff(np.concatenate([[0], bad.view(np.int8), [0]]))
        s, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        ok = (s >= side) & (e + side <= n)
        s, e = s[ok], e[ok]
        if not s.size:
            continue
        fin, lam = side_lines(r, s, e, side, v.inc)
        want.extend(np.where(fin, lam, np.nan).tolist())
        bx, by = np.empty(2 * side), np.empty(2 * side)
        got.extend(side_line(r, int(a), int(b), side, float(v.inc), bx, by)
                   for a, b in zip(s, e))
    assert same(np.array(got), np.array(want))
    # (with one return a side, the two around a run: always there)
    assert np.isfinite(want).sum() > 100 and (side == 1 or np.isnan(want).sum() > 10)
