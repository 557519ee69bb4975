"""The own-extent tests compiled (``ownership_kernel.py``) against the numpy code they
replaced (``reference_ownership.py``), bit for bit: every call of tracking runs in m and
cm, a still and a driving laser, boxes and circles crossing and touching, the bench's
scans; and outlines placed at random on those scans (every kind of cut, crowded or not).
In the runs, every measurement (``extent.measure``: the cut, the crowding and the pairs in
one compiled call) is also the one its steps called one by one give (``measure_steps``)."""
from __future__ import annotations

import copy

import numpy as np
import pytest

import services.tracking.extent as extent
import services.tracking.tracker as tracker
from services.tracking import ownership
from services.tracking.core import TrackingCore, TrackingParams
from shared.seeding import stream_rng
from tests.tracking import reference_extent as ref_extent
from tests.tracking import reference_ownership as ref
from tests.tracking.synth import Box, Circle, make_scan


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return (a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            and np.signbit(a).tolist() == np.signbit(b).tolist())


def same_tab(a, b) -> bool:
    return all(same(a[f], b[f]) for f in ("radius", "size", "theta"))


class Both:
    """``clip_to_own`` and ``crowded`` of ``extent`` checked against numpy at every call;
    counts the calls, the cuts and the crowded pairs. ``measure``: the tracker's
    measurement checked against its steps (which call the two)."""

    def __init__(self):
        self.calls = self.cuts = self.crowds = self.measures = 0

    def measure(self, tab, rows, js, dets, xp, p, view=None):
        want_tab = tab.copy()
        want = ref_extent.measure_steps(want_tab, rows, js, dets, np.array(xp), p, view)
        got = extent.measure(tab, rows, js, dets, xp, p, view)
        for f in ("z", "R", "shift", "reanchor", "zs"):
            assert same(getattr(got, f), getattr(want, f)), f
        for f in tab.dtype.names:
            assert np.array_equal(tab[f], want_tab[f], equal_nan=tab[f].dtype.kind == "f"), f
            if tab[f].dtype.kind == "f":
                assert np.signbit(tab[f]).tolist() == np.signbit(want_tab[f]).tolist(), f
        self.measures += 1
        return got

    def clip(self, tab, rows, js, dets, xp, margin, *args):
        want_tab = tab.copy()
        want = ref.clip_to_own(want_tab, rows, js, dets, xp.copy(), margin.copy(), *args)
        got = ownership.clip_to_own(tab, rows, js, dets, xp, margin, *args)
        assert same(got, want) and same_tab(tab, want_tab)
        self.calls += 1
        self.cuts += int(got.sum())
        return got

    def crowded(self, tab, rows, js, dets, xp_all, margin):
        want = ref.crowded(tab, rows, js, dets, xp_all, margin)
        got = ownership.crowded(tab, rows, js, dets, xp_all, margin)
        assert same(got, want)
        self.crowds += int(got.sum())
        return got


def run(monkeypatch, params: TrackingParams, data) -> Both:
    both = Both()
    monkeypatch.setattr(ref_extent, "clip_to_own", both.clip)
    monkeypatch.setattr(ref_extent, "crowded", both.crowded)
    monkeypatch.setattr(tracker, "measure", both.measure)
    core = TrackingCore(params)
    for s in data:
        core.step(s)
    return both


def crossing_scans(s: float, still: bool, fov: float = 360.0, n: int = 40):
    """Boxes and circles that cross and touch one another (one cluster, then two), before
    a wall, a laser still or driving; lengths x ``s`` (1: m, 100: cm)."""
    rng = stream_rng(7, "test.ownership.kernel")
    shapes = [Box(3 * s, -1.5 * s, 1.0 * s, 0.5 * s, 0.3, vy=1.0 * s),     # crosses ...
              Box(3 * s, 1.5 * s, 1.2 * s, 0.6 * s, -0.2, vy=-1.0 * s),    # ... this one
              Circle(-2 * s, 1 * s, 0.3 * s), Circle(-2 * s, 0.2 * s, 0.3 * s, vy=0.2 * s),
              Box(-2 * s, -2 * s, 0.8 * s, 0.8 * s, vx=0.6 * s),          # touches ...
              Box(-0.8 * s, -2 * s, 0.8 * s, 0.8 * s),                     # ... this one
              Circle(0.0, 2.5 * s, 0.25 * s, vx=0.5 * s), Box(0.0, 4.5 * s, 6 * s, 0.2 * s)]
    return [make_scan([sh.at(0.1 * k) for sh in shapes],
                      pose=(0.0, 0.0, 0.0) if still else (0.04 * s * k, 0.02 * s * k, 0.03 * k),
                      stamp=0.1 * k, seq=k, beams=360, fov_deg=fov, range_min=0.01 * s,
                      range_max=10 * s, noise=0.01, rng=rng) for k in range(n)]


@pytest.mark.parametrize("unit,s", [("m", 1.0), ("cm", 100.0)])
@pytest.mark.parametrize("still", [True, False])
def test_every_call_of_a_run_is_numpys(monkeypatch, unit, s, still):
    p = TrackingParams(robot_radius=0.3 * s, robot_max_speed=1.0 * s)
    data = [x.model_copy(update={"unit": unit}) for x in crossing_scans(s, still)]
    if not still:
        data += [x.model_copy(update={"unit": unit}) for x in crossing_scans(s, False, 270.0, 20)]
    both = run(monkeypatch, p, data)
    assert both.calls >= len(data) - 2 and both.cuts > 0 and both.crowds > 0
    assert both.measures == both.calls


def test_the_bench_scans_are_numpys(monkeypatch):
    from tests.bench.bench_tracking import ROBOT, scans
    both = run(monkeypatch, TrackingParams(**ROBOT), scans(40))
    assert both.calls > 30


def test_random_outlines_on_real_scans_are_numpys(monkeypatch):
    """Outlines of random size, angle and shape put near the clusters of real scans (too
    large, too small, cut on every side, circles, walls, people), with and without a view,
    margins 0 included: the same cut, table and crowding as numpy."""
    from services.tracking.segmentation import ScanView
    from services.tracking.tracks import track_dtype
    rng = np.random.default_rng(5)
    got_dets = []
    monkeypatch.setattr(tracker, "measure", lambda tab, rows, js, dets, xp, p, view=None:
                        got_dets.append((dets, view)) or extent.measure(tab, rows, js, dets,
                                                                        xp, p, view))
    core = TrackingCore(TrackingParams(robot_radius=0.3, robot_max_speed=1.0))
    for x in crossing_scans(1.0, False, n=12):
        core.step(x)
    assert got_dets
    kinds = {"cut": 0, "crowded": 0}
    for trial in range(300):
        dets, view = got_dets[trial % len(got_dets)]
        K = dets.k
        S = int(rng.integers(1, K + 1))
        T = S + int(rng.integers(0, 3))
        tab = np.zeros(T, track_dtype(2))
        tab["score"] = rng.choice([-1.0, 1.0], T)
        tab["radius"] = rng.uniform(0.05, 1.5, T)
        tab["size"] = rng.uniform(0.05, 3.0, (T, 2))
        tab["theta"] = rng.uniform(-np.pi, np.pi, T)
        rows = rng.permutation(T)[:S]
        js = rng.permutation(K)[:S]
        xp = dets.centre[js] + rng.normal(0.0, 0.2, (S, 2))
        tab["x"][rows, :2] = xp
        margin = np.where(rng.random(S) < 0.1, 0.0, rng.uniform(0.0, 0.1, S))
        v = None if trial % 4 == 0 else view
        if trial % 7 == 0 and v is not None:
            v = ScanView(v.origin, v.angle0, -v.inc, v.ranges[::-1].copy(), v.range_max,
                         not v.full_circle)
        args = (float(rng.choice([2.0, 100.0])), v, float(rng.choice([0.0, 0.5])),
                float(rng.choice([0.0, 0.2])), 0.5)
        want_tab = tab.copy()
        want = ref.clip_to_own(want_tab, rows, js, dets, xp, margin, *args)
        got = ownership.clip_to_own(tab, rows, js, dets, xp, margin, *args)
        assert same(got, want) and same_tab(tab, want_tab), trial
        kinds["cut"] += int(got.sum())
        want_c = ref.crowded(tab, rows, js, dets, tab["x"][:, :2], margin)
        got_c = ownership.crowded(tab, rows, js, dets, tab["x"][:, :2], margin)
        assert same(got_c, want_c), trial
        kinds["crowded"] += int(got_c.sum())
    assert kinds["cut"] > 20 and kinds["crowded"] > 20


def test_nothing_to_test_gives_no_cut():
    """No pairs, no returns: nothing cut, nothing crowded, the table untouched."""
    from services.tracking.tracks import track_dtype
    tab = np.zeros(3, track_dtype(2))
    tab["radius"] = 1.0
    before = copy.deepcopy(tab)
    e = np.zeros(0, np.intp)
    assert ownership.clip_to_own(tab, e, e, None, np.zeros((0, 2)), np.zeros(0), 2.0).size == 0
    assert same_tab(tab, before)


def test_near_takes_the_hypot_where_the_squares_cannot_tell():
    """``_near``'s squared-distance shortcut gives the hypot test's answer: points within a
    few ulps to 1e-10 of the limit on either side, at scales from 1e-160 to 1e150, and NaN
    and infinite offsets."""
    import math
    from services.tracking.ownership_kernel import GROW, _near
    rng = np.random.default_rng(3)
    seen = {True: 0, False: 0}
    for scale in (1e-160, 1e-3, 1.0, 1e3, 1e150):
        for _ in range(400):
            reach, rd = rng.uniform(0.1, 2.0) * scale, rng.uniform(0.0, 1.0) * scale
            lim = (reach + rd) * GROW
            d = lim * (1.0 + rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-16.5, -10.0))
            a = rng.uniform(-math.pi, math.pi)
            cx, cy = rng.normal(size=2) * scale
            dc = np.array([cx + d * math.cos(a), cy + d * math.sin(a)])
            want = math.hypot(dc[0] - cx, dc[1] - cy) <= lim
            assert _near(dc, rd, cx, cy, reach) == want
            seen[want] += 1
    for dc in ([np.nan, 0.0], [np.inf, 0.0], [1e300, 1e300]):
        dc = np.array(dc)
        assert _near(dc, 1.0, 0.0, 0.0, 1.0) == (math.hypot(dc[0], dc[1]) <= 2.0 * GROW)
    assert _near(np.array([0.0, 0.0]), 1.0, 0.0, 0.0, np.inf)
    assert min(seen.values()) > 500
