"""The compiled track-side stages give the numpy versions' bits (``reference_filters.py``,
``reference_extent.py``): random track tables of 0, 1, 2, 5 and 30 tracks for every
motion model, in cm and m, with ties, NaN and infinite entries."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from services.tracking.filters import FilterBank
from services.tracking.tracks import track_dtype
from tests.tracking.reference_filters import NumpyFilterBank
from tests.tracking.synth import cm_params

MODELS = ("cv", "imm", "imm-ct")
SIZES = (0, 1, 2, 5, 30)


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return (a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
            and np.signbit(a.astype(float)).tolist() == np.signbit(b.astype(float)).tolist())


def same_tab(a, b, nan_sign: bool = True) -> bool:
    """Every field equal bit for bit (``nan_sign`` False: a NaN's sign bit, which carries
    no value, may differ: the diverged rows of the filter stages)."""
    def strip(v):
        v = np.asarray(v)
        return np.where(np.isnan(v), np.nan, v) if v.dtype.kind == "f" else v
    bad = [f for f in a.dtype.names if not (same(a[f], b[f]) if nan_sign
                                            else same(strip(a[f]), strip(b[f])))]
    assert not bad, bad
    return True


def params(model: str, scale: float, stop: bool = True):
    p = cm_params(motion_model=model, stop_model=stop).track_params()
    return dataclasses.replace(p, max_obstacle_speed=4.0 * scale)


def random_tab(rng, T: int, M: int, scale: float, special: bool = False) -> np.ndarray:
    """A track table of T rows: positions and velocities of ``scale``, SPD covariances
    of many magnitudes, model probabilities summing to 1."""
    tab = np.zeros(T, track_dtype(M))
    if T == 0:
        return tab
    tab["xm"] = scale * rng.normal(size=(T, M + 1, 4)) * 10.0 ** rng.integers(-2, 2, (T, M + 1, 1))
    A = rng.normal(size=(T, M + 1, 4, 4)) * scale * 10.0 ** rng.integers(-3, 1, (T, M + 1, 1, 1))
    tab["Pm"] = A @ A.transpose(0, 1, 3, 2) + 1e-6 * scale ** 2 * np.eye(4)
    mu = rng.random((T, M)) + 1e-3
    tab["mu"] = mu / mu.sum(axis=1, keepdims=True)
    tab["x_seen"] = scale * rng.normal(size=(T, 2))
    B = rng.normal(size=(T, 2, 2)) * 0.1 * scale
    tab["R_seen"] = B @ B.transpose(0, 2, 1)
    tab["hits"] = rng.integers(0, 4, T)
    tab["llr"] = rng.normal(size=T) * 5.0
    if special and T > 1:
        tab["xm"][1] = tab["xm"][0]               # twin tracks (ties)
        tab["Pm"][1] = tab["Pm"][0]
        tab["xm"][-1, 0, 2] = np.nan             # a diverged row
        tab["Pm"][-1, -1, 0, 0] = np.inf
        tab["xm"][0, :, 2:] = 50.0 * scale       # over the speed cap
    return tab


def measurements(rng, S: int, scale: float):
    z = scale * rng.normal(size=(S, 2))
    B = rng.normal(size=(S, 2, 2)) * 0.05 * scale
    R = B @ B.transpose(0, 2, 1) + 1e-4 * scale ** 2 * np.eye(2)
    if S > 2:
        R[2] = np.array([[1.0, 1.0], [1.0, 1.0]]) * scale ** 2   # a singular S possible
    return z, R


CASES = [(m, T, scale, special) for m in MODELS for T in SIZES for scale in (1.0, 100.0)
         for special in (False, True)]


@pytest.mark.parametrize("stop", (True, False))
@pytest.mark.parametrize("model", MODELS)
def test_filter_stages_are_numpys(model, stop):
    rng = np.random.default_rng(7)
    for T in SIZES:
        for scale in (1.0, 100.0):
            for special in (False, True):
                p = params(model, scale, stop)
                new, old = FilterBank(p), NumpyFilterBank(p)
                for dt in (0.1, 0.25, 0.0):
                    tab = random_tab(rng, T, new.M, scale, special)
                    a, b = tab.copy(), tab.copy()
                    new.predict(a, dt)
                    old.predict(b, dt)
                    assert same_tab(a, b, nan_sign=False), (model, T, scale, special, dt)
                    new.mix(a)
                    old.mix(b)
                    assert same_tab(a, b, nan_sign=False)
                    # updates of a subset of rows, in a shuffled order
                    rows = rng.permutation(T)[: max(T - 1, 1 if T else 0)]
                    z, R = measurements(rng, rows.size, scale)
                    zs = z + 0.01 * scale * rng.normal(size=z.shape)
                    new.update(a, rows, z, R, zs)
                    old.update(b, rows, z, R, zs)
                    assert same_tab(a, b, nan_sign=False), (model, T, scale, special, dt)
                    new.update(a, rows, z, R)
                    old.update(b, rows, z, R)
                    assert same_tab(a, b, nan_sign=False)
                    dts = rng.random(rows.size) * 0.3
                    if rows.size:
                        dts[0] = 0.0                     # the 1e-6 floor
                    new.two_point(a, rows, z, R, dts)
                    old.two_point(b, rows, z, R, dts)
                    assert same_tab(a, b, nan_sign=False)
                    new.reanchor(a, rows, z, R)
                    old.reanchor(b, rows, z, R)
                    assert same_tab(a, b, nan_sign=False)
                    new.mix(a, rows[:1])
                    old.mix(b, rows[:1])
                    assert same_tab(a, b, nan_sign=False)


# ----------------------------------------------------------------------- extent
def random_pairs(rng, B: int, scale: float, p, special: bool = False):
    """B (track, detection) pairs of rigid-box tracks and their detections' returns (0 to
    9 per cluster), as ``measure_boxes`` takes them; a table of the B tracks (rows 0..B-1)."""
    from types import SimpleNamespace
    counts = rng.integers(0, 10, B)
    starts = np.cumsum(counts) - counts
    N = int(counts.sum())
    big = rng.random(B) < 0.3
    size = np.abs(rng.normal(size=(B, 2))) * scale
    size[big, 0] = p.large_extent * (1.0 + 5.0 * rng.random(big.sum()))
    theta = rng.uniform(-np.pi, np.pi, B)
    xp = scale * rng.normal(size=(B, 2))
    thd = theta + rng.normal(size=B) * rng.choice([0.01, 0.5, 2.0], B)
    centre = xp + 0.1 * scale * rng.normal(size=(B, 2))
    # returns along the detected box's long side, a few sigma of noise
    lab = np.repeat(np.arange(B), counts)
    u = rng.uniform(-0.5, 0.5, N)
    xy = centre[lab] + (u * size[lab, 0])[:, None] * np.stack(
        [np.cos(thd[lab]), np.sin(thd[lab])], 1) + 0.01 * scale * rng.normal(size=(N, 2))
    if special and N > 3:
        xy[1] = xy[0]                               # repeated returns (ties)
        xy[-1, 0] = np.nan                          # a NaN reading
        thd[0] = theta[0] + 0.25 * np.pi            # exactly between two box axes
    C = rng.normal(size=(B, 2, 2)) * 0.01 * scale
    dets = SimpleNamespace(
        theta=thd, length=np.abs(rng.normal(size=B)) * scale * 2,
        width=np.abs(rng.normal(size=B)) * scale * 0.3, centre=centre,
        origin=scale * rng.normal(size=2), xy=xy,
        clusters=SimpleNamespace(starts=starts, counts=counts),
        sigma=0.01 * scale * rng.random(B), occluded=rng.random(B) < 0.3,
        R_occ=C @ C.transpose(0, 2, 1))
    tab = np.zeros(B, track_dtype(p.models))
    tab["x_last"] = xp + 0.05 * scale * rng.normal(size=(B, 2))
    tab["moving"] = rng.random(B) < 0.3
    rows = np.arange(B)
    return tab, rows, rows.copy(), dets, xp, theta, size, rng.random(B) < 0.2


@pytest.mark.parametrize("scale, anchor", [(1.0, False), (100.0, False), (1.0, True),
                                           (100.0, True)])
def test_measure_boxes_is_numpys(scale, anchor):
    from services.tracking.extent import measure_boxes
    from tests.tracking import reference_extent as ref
    rng = np.random.default_rng(3)
    p = cm_params().track_params()
    p = dataclasses.replace(p, large_extent=p.large_extent * scale / 100.0,
                            anchor_movers=anchor)
    for B in (0, 1, 2, 5, 30, 30):
        for special in (False, True):
            args = random_pairs(rng, B, scale, p, special)
            new = measure_boxes(*args, p)
            old = ref.measure_boxes(*args, p)
            for a, b in zip(new, old):
                assert same(a, b), (B, special)


def grown_pairs(rng, B: int, scale: float, p):
    """B moving rigid-box tracks whose detections run beyond one predicted end along the
    long side (a neighbour merged in, a part revealed): the returns of the near face from
    the end that stays to 0.5-3 beyond the other, either end; as ``random_pairs``."""
    from types import SimpleNamespace
    n = 12
    size = np.stack([rng.uniform(2.0, 6.0, B), rng.uniform(0.5, 2.0, B)], 1) * scale
    theta = rng.uniform(-np.pi, np.pi, B)
    xp = scale * rng.normal(size=(B, 2)) * 10.0
    excess = rng.uniform(0.5, 3.0, B) * scale
    side = np.where(rng.random(B) < 0.5, 1.0, -1.0)
    # along the axis, from the end that stays to the far end plus the excess
    lo = np.where(side > 0, -0.5 * size[:, 0], -0.5 * size[:, 0] - excess)
    hi = np.where(side > 0, 0.5 * size[:, 0] + excess, 0.5 * size[:, 0])
    u = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, n)[None]
    c, sn = np.cos(theta)[:, None], np.sin(theta)[:, None]
    w = -0.5 * size[:, 1, None]
    xy = np.stack([xp[:, :1] + c * u - sn * w, xp[:, 1:] + sn * u + c * w], -1).reshape(-1, 2)
    xy += 0.001 * scale * rng.normal(size=xy.shape)
    centre = xp + (0.5 * (lo + hi))[:, None] * np.concatenate([c, sn], 1)
    dets = SimpleNamespace(
        theta=theta.copy(), length=hi - lo, width=np.full(B, 0.1 * scale), centre=centre,
        origin=xp.mean(axis=0) - 30.0 * scale, xy=xy,
        clusters=SimpleNamespace(starts=np.arange(B) * n, counts=np.full(B, n)),
        sigma=np.full(B, 0.01 * scale), occluded=np.zeros(B, bool),
        R_occ=np.zeros((B, 2, 2)))
    tab = np.zeros(B, track_dtype(p.models))
    tab["x_last"] = xp
    tab["moving"] = True
    rows = np.arange(B)
    return tab, rows, rows.copy(), dets, xp, theta, size, np.zeros(B, bool)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_measure_boxes_of_anchored_movers_is_numpys(scale):
    """``anchor_movers``: the kernel against the numpy version on movers whose cluster
    runs beyond one end (most of them take the rule: a shift along the side)."""
    from services.tracking.extent import measure_boxes
    from tests.tracking import reference_extent as ref
    rng = np.random.default_rng(5)
    p = cm_params().track_params()
    p = dataclasses.replace(p, large_extent=p.large_extent * scale, anchor_movers=True)
    args = grown_pairs(rng, 40, scale, p)
    new = measure_boxes(*args, p)
    old = ref.measure_boxes(*args, p)
    for a, b in zip(new, old):
        assert same(a, b)
    assert (np.hypot(*new[2].T) > 0.1 * scale).sum() >= 30


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_centres_known_radius_is_numpys(scale):
    from services.tracking.extent import centres_known_radius
    from tests.tracking import reference_extent as ref
    rng = np.random.default_rng(4)
    for K in (1, 2, 5, 30):
        counts = rng.integers(3, 200, K)
        starts = np.cumsum(counts) - counts
        lab = np.repeat(np.arange(K), counts)
        c = scale * rng.normal(size=(K, 2)) * 5
        r = scale * rng.random(K)
        ang = rng.uniform(0, np.pi, lab.size)
        pts = c[lab] + r[lab, None] * np.stack([np.cos(ang), np.sin(ang)], 1) \
            + 0.01 * scale * rng.normal(size=(lab.size, 2))
        pts[1] = pts[0]                           # repeated returns
        c0 = c + 0.1 * scale * rng.normal(size=(K, 2))
        origin = scale * rng.normal(size=2)
        for it in (0, 1, 4):
            assert same(centres_known_radius(pts, lab, starts, counts, r, c0, origin, it),
                        ref.centres_known_radius(pts, lab, starts, counts, r, c0, origin, it))


# ----------------------------------------------------------------------- association, life
def same_assignment(a, b) -> bool:
    assert a.pairs == b.pairs and a.unassigned_tracks == b.unassigned_tracks
    assert a.unassigned_dets == b.unassigned_dets and same(a.gated, b.gated)
    return True


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_associate_is_numpys(scale):
    from services.tracking.association import associate
    from tests.tracking import reference_tracks as ref
    rng = np.random.default_rng(5)
    for T in SIZES:
        for D in SIZES:
            x = scale * rng.normal(size=(T, 2)) * 3
            A = rng.normal(size=(T, 2, 2)) * 0.1 * scale
            P = A @ A.transpose(0, 2, 1)
            C = np.zeros((T, 2, 2)) + 0.01 * scale ** 2 * np.eye(2) * rng.random((T, 1, 1))
            z = np.concatenate([x[: D // 2] + 0.05 * scale * rng.normal(size=(min(D // 2, T), 2)),
                                scale * rng.normal(size=(D - min(D // 2, T), 2)) * 3])
            if D > 1:
                z[-1] = z[0]                                   # twin detections (ties)
            B = rng.normal(size=(D, 2, 2)) * 0.05 * scale
            R = B @ B.transpose(0, 2, 1)
            if D > 2:
                R[2] = 0.0                                     # a singular S possible
            et, ed = scale * rng.random(T), scale * rng.random(D)
            reach = scale * rng.random(T)
            x_last = x + 0.1 * scale * rng.normal(size=(T, 2))
            allowed = rng.random((T, D)) < 0.8
            # three modes' own predictions, one of them wide (a start from standing)
            xm = np.repeat(x[:, None], 4, axis=1) + 0.2 * scale * rng.normal(size=(T, 4, 2))
            xm = np.concatenate([xm, np.zeros((T, 4, 2))], axis=2)
            Am = rng.normal(size=(T, 4, 4, 4)) * 0.3 * scale
            Pm = Am @ Am.transpose(0, 1, 3, 2)
            for kw in ({}, dict(x_last=x_last, reach=reach, size_abs=0.1 * scale,
                                size_ratio=3.0, allowed=allowed),
                       dict(modes=(xm, Pm, 3, np.ones(T, bool), np.ones(D, bool))),
                       dict(modes=(xm, Pm, 3, rng.random(T) < 0.5, rng.random(D) < 0.7),
                            size_ratio=1.5),
                       dict(modes=(xm, Pm, 0, np.ones(T, bool), np.ones(D, bool)),
                            allowed=allowed)):
                args = (x, P, et, C, z, R, ed, 9.21, 0.5 * scale)
                assert same_assignment(associate(*args, **kw), ref.associate(*args, **kw))


@pytest.mark.parametrize("model", MODELS)
def test_classify_approach_diverged_are_numpys(model):
    from services.tracking import tracks
    from tests.tracking import reference_tracks as ref
    rng = np.random.default_rng(6)
    for T in SIZES:
        for test, fs_window, fs_moving in (("lr", 0, True), ("chi2", 0, True), ("lr", 3, True),
                                           ("lr", 3, False), ("chi2", 3, True)):
            p = dataclasses.replace(params(model, 1.0), motion_test=test, fs_window=fs_window,
                                    fs_moving=fs_moving, min_moving_speed=0.3,
                                    max_pos_std=1.5)
            tab = random_tab(rng, T, p.models, 1.0, special=True)
            tab["x"] = tab["xm"][:, 0]
            tab["P"] = tab["Pm"][:, 0]
            tab["x"][:, 2:] *= rng.choice([0.1, 1.0, 3.0], (T, 1))
            if T > 2:
                tab["P"][2, 2:, 2:] = 0.0                       # det 0
                tab["x"][3 % T, :2] = 0.0                       # at the robot
            tab["fs_age"] = rng.integers(0, 5, T)
            tab["moving"] = rng.random(T) < 0.5
            tab["approaching"] = rng.random(T) < 0.5
            tab["mv_count"] = rng.integers(0, 4, T)
            tab["st_count"] = rng.integers(0, 4, T)
            a, b = tab.copy(), tab.copy()
            for _ in range(3):
                tracks.classify(a, p)
                ref.classify(b, p)
                assert same_tab(a, b)
            tracks.approach(a, np.zeros(2), np.array([0.2, -0.1]), 0.05)
            ref.approach(b, np.zeros(2), np.array([0.2, -0.1]), 0.05)
            assert same_tab(a, b)
            assert same(tracks.diverged(a, p.max_pos_std), ref.diverged(b, p.max_pos_std))
            assert same(tracks.diverged(a, np.inf), ref.diverged(b, np.inf))


@pytest.mark.parametrize("robot, own, anchor", [(1.5, False, False), (1.5, True, False),
                                               (0.15, True, False), (1.5, True, True)])
def test_measure_is_numpys_in_a_tracking_run(monkeypatch, robot, own, anchor):
    """``measure`` (kernel) against the numpy version on every (track, detection) pair of
    a run: a moving robot among circles, boxes and a wall, each call on copies of the
    track table, outputs and table compared bit for bit."""
    from services.tracking import tracker as tracker_mod
    from services.tracking.core import TrackingCore, TrackingParams
    from tests.tracking import reference_extent as ref
    from tests.tracking.test_fast_paths import scans
    calls = []
    live = tracker_mod.measure

    def both(tab, rows, js, dets, xp, p, view=None):
        t_ref = tab.copy()
        old = ref.measure(t_ref, rows, js, dets, xp, p, view)
        new = live(tab, rows, js, dets, xp, p, view)
        for f in ("z", "R", "shift", "reanchor", "zs"):
            assert same(getattr(new, f), getattr(old, f)), f
        assert same_tab(tab, t_ref)
        calls.append(rows.size)
        return new

    monkeypatch.setattr(tracker_mod, "measure", both)
    core = TrackingCore(TrackingParams(robot_radius=robot, robot_max_speed=5.0 * robot / 1.5,
                                       own_extent=own, anchor_movers=anchor))
    for scan in scans(3, 30, 270.0):
        core.step(scan)
    assert sum(calls) > 200


def test_gate_inputs_and_commit_are_numpys():
    """The tracks' side of the gates (extent, extent covariance, reach) and the track life
    of the updated rows against the numpy expressions they replace."""
    from services.tracking.arrays import LazyModule
    from tests.tracking import reference_tracks as ref
    tk = LazyModule("services.tracking.track_kernel")
    rng = np.random.default_rng(8)
    for T in SIZES:
        for scale in (1.0, 100.0):
            tab = random_tab(rng, T, 3, scale, special=True)
            tab["x"] = tab["xm"][:, 0]
            tab["score"] = rng.choice([-1.0, 0.5], T)
            tab["radius"] = scale * rng.random(T)
            tab["size"] = scale * rng.random((T, 2))
            tab["theta"] = rng.uniform(-4, 4, T)
            tab["t_seen"] = rng.choice([1.0, 1.1, 1.25], T)
            tab["hit_streak"] = rng.integers(0, 4, T)
            tab["confirmed"] = rng.random(T) < 0.5
            for vmax in (2.0 * scale, np.inf):
                ext, xp, C, reach = tk.gate_inputs(tab["score"], tab["radius"], tab["size"],
                                                   tab["theta"], tab["x"], tab["t_seen"], 0.3,
                                                   vmax, 0.5 * scale, 1.25)
                is_c = tab["score"] > 0
                assert same(ext, np.where(is_c, 2.0 * tab["radius"], tab["size"][:, 0]))
                assert same(xp, tab["x"][:, :2].copy())
                assert same(C, ref.extent_cov(is_c, tab["size"], tab["theta"], 0.3))
                assert same(reach, vmax * (1.25 - tab["t_seen"]) + 0.5 * scale)
            rows = rng.permutation(T)[: T // 2 + 1] if T else np.zeros(0, np.intp)
            _, R = measurements(rng, rows.size, scale)
            up = rng.random(rows.size) < 0.7
            # numpy: the two-point selection
            dtv = np.maximum(1.25 - tab["t_seen"][rows], 1e-6)
            var_v = (np.trace(R, axis1=1, axis2=2) + np.trace(tab["R_seen"][rows], axis1=1,
                                                              axis2=2)) / dtv ** 2
            lim = 2.0 * (0.3 * scale) ** 2
            want = up & (tab["hits"][rows] == 1) & (var_v < lim)
            assert same(tk.second_rows(up, tab["hits"], tab["t_seen"], tab["R_seen"], rows, R,
                                       1.25, lim), want)
            tab["hit_hist"] = rng.integers(0, 16, T)
            a, b = tab.copy(), tab.copy()
            n = tk.commit_rows(a["R_seen"], a["x"], a["x_last"], a["x_seen"], a["t_seen"],
                               a["hits"], a["hit_streak"], a["hit_hist"], a["misses"],
                               a["occluded_scans"], a["confirmed"], rows, R, 1.25, 3, 4)
            b["R_seen"][rows] = R
            pos = b["x"][rows, :2]
            b["x_last"][rows] = pos
            b["x_seen"][rows] = pos
            b["t_seen"][rows] = 1.25
            b["hits"][rows] += 1
            b["hit_streak"][rows] += 1
            b["hit_hist"][rows] = ((b["hit_hist"][rows] << 1) | 1) & 15
            b["misses"][rows] = 0
            b["occluded_scans"][rows] = 0
            bits = np.array([bin(int(v)).count("1") for v in b["hit_hist"][rows]], int)
            newly = ~b["confirmed"][rows] & (bits >= 3)
            b["confirmed"][rows[newly]] = True
            assert n == int(newly.sum()) and same_tab(a, b)
            ids = tab["id"] + rng.integers(0, 3, T)
            given = rng.integers(0, 5, rng.integers(0, 6))
            assert same(tk.in_ids(ids, given), np.isin(ids, given))


@pytest.mark.parametrize("rings", [False, True])
def test_obstacle_messages_are_numpys(rings):
    """The track messages (kernel numbers) equal the numpy version's, field for field and
    as msgpack bytes; a row with a NaN or a negative extent goes through validation (the
    schema's error) in both."""
    from pydantic import ValidationError
    from services.tracking.core import obstacle_messages
    from shared.codec import encode
    from tests.tracking import reference_tracks as ref
    rng = np.random.default_rng(9)
    for T in SIZES:
        tab = random_tab(rng, T, 3, 100.0)
        tab["x"] = tab["xm"][:, 0]
        tab["P"] = tab["Pm"][:, 0]
        tab["id"] = np.arange(T) + 5
        tab["age"] = rng.integers(0, 50, T)
        tab["score"] = rng.choice([-1.0, 0.5], T)
        tab["radius"] = rng.random(T)
        tab["size"] = rng.random((T, 2))
        tab["theta"] = rng.uniform(-3, 3, T)
        for f in ("moving", "ring_moving", "approaching", "ring_approaching", "confirmed"):
            tab[f] = rng.random(T) < 0.5
        new, old = obstacle_messages(tab, rings), ref.obstacle_messages(tab, rings)
        assert new == old
        assert [encode(m) for m in new] == [encode(m) for m in old]
        if T:
            for bad in ("nan", "neg"):
                t2 = tab.copy()
                if bad == "nan":
                    t2["x"][-1, 0] = np.nan
                else:
                    t2["size"][-1, 0], t2["score"][-1] = -1.0, -1.0
                with pytest.raises(ValidationError):
                    obstacle_messages(t2, rings)
                with pytest.raises(ValidationError):
                    ref.obstacle_messages(t2, rings)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_find_merges_is_numpys(scale):
    from types import SimpleNamespace
    from services.tracking.association import find_merges
    from tests.tracking import reference_tracks as ref
    rng = np.random.default_rng(10)
    for T in SIZES:
        for D in (0, 1, 3, 12):
            for with_pts in (True, False):
                tab = random_tab(rng, T, 3, scale, special=True)
                tab["x"] = tab["xm"][:, 0]
                tab["P"] = tab["Pm"][:, 0]
                tab["confirmed"] = rng.random(T) < 0.7
                tab["radius"] = scale * rng.random(T)
                counts = rng.integers(0, 6, D) if with_pts else np.zeros(D, np.intp)
                starts = np.cumsum(counts) - counts
                centre = scale * rng.normal(size=(D, 2))
                lab = np.repeat(np.arange(D), counts)
                xy = (centre[lab] + 0.5 * scale * rng.normal(size=(lab.size, 2))
                      if with_pts else np.zeros((0, 2)))
                if xy.shape[0] > 2:
                    xy[1] = np.nan                          # a NaN return
                dets = SimpleNamespace(xy=xy, centre=centre, radius=scale * rng.random(D),
                                       k=D, clusters=SimpleNamespace(starts=starts,
                                                                     counts=counts))
                n = min(T, D)
                rows, js = rng.permutation(T)[:n], rng.permutation(D)[:n]
                gated = rng.random((T, D)) < 0.3
                ext_t, ext_d = scale * rng.random(T), scale * rng.random(D) * 4
                x_pred = tab["x"][:, :2] + 0.3 * scale * rng.normal(size=(T, 2))
                new = find_merges(tab, gated, rows, js, dets, ext_t, ext_d, x_pred, 2.0)
                old = ref.find_merges(tab, gated, rows, js, dets, ext_t, ext_d, x_pred, 2.0)
                for a, b in zip(new, old):
                    assert np.array_equal(a, b), (T, D, with_pts)


def test_filters_warm_compiles_the_mixture_of_a_few_rows():
    """``goanav warm`` compiles the mixture of some rows with the tracker's types (row
    indices contiguous, the table's fields as views): what its episodes may not reach."""
    from services.tracking import filter_kernel, filters
    filters.warm()
    sigs = [str(s) for s in filter_kernel.mix_rows.signatures]
    assert any("Array(int64, 1, 'C'" in s and "Array(float64, 4, 'A'" in s for s in sigs)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_on_walls_is_numpys(scale):
    """Walls (long thin boxes), thick boxes and circles at random angles; detections on,
    near and off them (centres within a few R std of the bound), R of many sizes, and
    a tracking run of the bench's scans: the compiled gate gives numpy's booleans."""
    from services.tracking.association import on_walls
    from tests.tracking.reference_tracks import on_walls as ref_on_walls
    rng = np.random.default_rng(3)
    seen = np.zeros(2, int)
    for T, D in ((0, 3), (3, 0), (1, 1), (5, 8), (30, 28)):
        tab = random_tab(rng, T, 2, scale)
        tab["score"] = np.where(rng.random(T) < 0.2, 1.0, -1.0)
        length = scale * rng.uniform(0.5, 6.0, T)
        tab["size"] = np.stack([length, length * rng.choice([0.05, 0.3, 0.31, 0.8], T)], 1)
        tab["theta"] = rng.uniform(-math.pi, math.pi, T)
        # detections placed across the walls' axes, 0-2 half thicknesses plus R std away
        t = rng.integers(0, max(T, 1), D)
        sd = scale * 0.05 * 10.0 ** rng.uniform(-2, 0.5, D)
        B = rng.normal(size=(D, 2, 2)) * sd[:, None, None]
        R = B @ B.transpose(0, 2, 1)
        z = scale * rng.normal(size=(D, 2)) * 3.0
        if T:
            n = np.stack([-np.sin(tab["theta"][t]), np.cos(tab["theta"][t])], 1)
            along = np.stack([np.cos(tab["theta"][t]), np.sin(tab["theta"][t])], 1)
            across = rng.uniform(-2, 2, D) * (0.5 * tab["size"][t, 1] + 3 * sd)
            z = (tab["x"][t, :2] + along * rng.uniform(-0.5, 0.5, (D, 1)) * length[t, None]
                 + n * across[:, None])
        got = on_walls(tab, z, R, large_extent=scale * 2.0)
        want = ref_on_walls(tab, z, R, large_extent=scale * 2.0)
        assert got.dtype == want.dtype and np.array_equal(got, want)
        seen += [int((~got).sum()), int(got.sum())]
    assert seen.min() > 20                                    # both verdicts were tested


def test_on_walls_is_numpys_in_a_tracking_run(monkeypatch):
    """Every scan of the kernels' warm-up scene in m and cm (circles standing, moving and
    touching, a wall of touching cylinders, a walker's legs): the compiled wall gate gives
    numpy's booleans, the wall refusing detections off it."""
    from services.tracking import tracker as tracker_mod
    from services.tracking.core import TrackingCore, TrackingParams
    from tests.tracking.reference_tracks import on_walls as ref_on_walls
    from services.tracking.preload import synthetic_scans
    fn, off = tracker_mod.on_walls, []

    def both(tab, z, R, large_extent, k=3.0):
        got = fn(tab, z, R, large_extent, k)
        assert np.array_equal(got, ref_on_walls(tab, z, R, large_extent, k))
        off.append(int((~got).sum()))
        return got

    cores = {unit: TrackingCore(TrackingParams()) for unit in ("m", "cm")}
    monkeypatch.setattr(tracker_mod, "on_walls", both)
    for unit, core in cores.items():
        for scan in synthetic_scans(unit):
            core.step(scan)
    assert len(off) >= 70 and sum(off) > 0        # walls that refused detections
