"""Association, Kalman filter behaviour, track management and classification."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.segmentation import Detections
from services.tracking.tracker import MultiTracker, associate, make_F, make_Q
from shared.seeding import stream_rng

from .synth import Box, circle_detections, make_scan, cm_params

P = cm_params()
TP = P.track_params()


def dets_at(centres, radius=1.0, std=0.05, origin=(0.0, 0.0)) -> Detections:
    return circle_detections(centres, radius, std, origin)


def run(mt: MultiTracker, frames, dt=0.1):
    for k, centres in enumerate(frames):
        mt.step(dets_at(centres), k * dt, dt if k else 0.0, np.zeros(2), np.zeros(2))


def test_F_and_Q_follow_dt():
    F = make_F(0.25)
    np.testing.assert_allclose(F @ [1, 2, 4, -8], [2, 0, 4, -8])
    Q = make_Q(0.5, 2.0)
    # sigma_a^2 [dt^4/4, dt^3/2; dt^3/2, dt^2] per axis
    assert Q[0, 0] == pytest.approx(4 * 0.5 ** 4 / 4)
    assert Q[0, 2] == pytest.approx(4 * 0.5 ** 3 / 2)
    assert Q[2, 2] == pytest.approx(4 * 0.25)
    assert Q[0, 1] == 0 and Q[0, 3] == 0


def test_constant_velocity_target_converges_to_its_velocity():
    rng = stream_rng(3, "test.cv")
    mt = MultiTracker(TP)
    v = np.array([2.0, -1.0])
    frames = [np.array([5.0, 5.0]) + v * 0.1 * k + 0.05 * rng.standard_normal(2)
              for k in range(60)]
    run(mt, frames)
    assert len(mt.tracks) == 1
    t = mt.tracks[0]
    assert t.confirmed and t.moving
    assert np.hypot(*(t.vel - v)) < 0.1 * np.hypot(*v)


def test_irregular_scan_times_use_the_actual_dt():
    rng = stream_rng(4, "test.dt")
    mt = MultiTracker(TP)
    v = np.array([1.5, 0.5])
    t_s = np.cumsum(rng.uniform(0.05, 0.3, 80))
    last = None
    for ts in t_s:
        z = np.array([0.0, 0.0]) + v * ts + 0.03 * rng.standard_normal(2)
        mt.step(dets_at([z]), float(ts), 0.0 if last is None else float(ts - last),
                np.zeros(2), np.zeros(2))
        last = ts
    assert np.hypot(*(mt.tracks[0].vel - v)) < 0.1 * np.hypot(*v)


def test_static_target_stays_static_under_noise():
    rng = stream_rng(5, "test.static")
    mt = MultiTracker(TP)
    flips = 0
    for k in range(300):
        z = np.array([10.0, -3.0]) + 0.1 * rng.standard_normal(2)
        mt.step(dets_at([z], std=0.1), k * 0.1, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
        flips += mt.tracks[0].moving
    assert len(mt.tracks) == 1 and mt.tracks[0].id == 0
    assert flips == 0


def test_missed_detection_keeps_the_track_and_predicts_it():
    mt = MultiTracker(TP)
    v = np.array([3.0, 0.0])
    frames = [v * 0.1 * k for k in range(30)]
    run(mt, frames)
    t = mt.tracks[0]
    before = t.pos.copy()
    hits = t.hits
    # two scans without detections
    for k in (30, 31):
        mt.step(dets_at(np.zeros((0, 2))), k * 0.1, 0.1, np.zeros(2), np.zeros(2))
    assert len(mt.tracks) == 1 and mt.tracks[0] is t
    assert t.misses == 2 and t.hits == hits
    np.testing.assert_allclose(t.pos, before + v * 0.2, atol=0.05)
    np.testing.assert_allclose(t.predict_position(1.0), t.pos + t.vel, atol=1e-12)
    # and it is found again where predicted
    mt.step(dets_at([v * 3.2]), 3.2, 0.1, np.zeros(2), np.zeros(2))
    assert [x.id for x in mt.tracks] == [t.id] and t.misses == 0


def test_tracks_are_confirmed_after_consecutive_hits_and_deleted_after_misses():
    mt = MultiTracker(TP)
    run(mt, [[(1.0, 1.0)]] * (TP.confirm_hits - 1))
    assert not mt.tracks[0].confirmed
    run(mt, [[(1.0, 1.0)]])
    # the last call restarted at k = 0 (dt 0): still the same track
    assert mt.tracks[0].confirmed and mt.tracks[0].hits == TP.confirm_hits
    for k in range(TP.delete_misses - 1):
        mt.step(dets_at(np.zeros((0, 2))), 10 + k * 0.1, 0.1, np.zeros(2), np.zeros(2))
    assert len(mt.tracks) == 1
    mt.step(dets_at(np.zeros((0, 2))), 20, 0.1, np.zeros(2), np.zeros(2))
    assert mt.tracks == []


def test_a_tentative_track_dies_quickly():
    mt = MultiTracker(TP)
    run(mt, [[(1.0, 1.0)]])
    for k in range(TP.tentative_delete_misses):
        mt.step(dets_at(np.zeros((0, 2))), 1 + k * 0.1, 0.1, np.zeros(2), np.zeros(2))
    assert mt.tracks == []


def test_crossing_targets_keep_their_ids():
    """Two targets on an X: b - a = (1, 9 - 2 t), they pass 1 length unit apart at t = 4.5."""
    rng = stream_rng(6, "test.cross")
    mt = MultiTracker(TP)
    va, vb = np.array([2.0, 1.0]), np.array([2.0, -1.0])
    a0, b0 = np.array([0.0, -5.0]), np.array([1.0, 4.0])
    ids_a = set()
    for k in range(90):
        ts = 0.1 * k
        a, b = a0 + va * ts, b0 + vb * ts
        a = a + 0.03 * rng.standard_normal(2)
        b = b + 0.03 * rng.standard_normal(2)
        mt.step(dets_at([a, b] if k % 2 else [b, a], radius=0.3), ts, 0.1 if k else 0.0,
                np.zeros(2), np.zeros(2))
        if k > 5:
            near_a = min(mt.tracks, key=lambda t: np.hypot(*(t.pos - a)))
            ids_a.add(near_a.id)
    assert len(mt.tracks) == 2
    assert len(ids_a) == 1


def test_gating_refuses_far_detections():
    x = np.array([[0.0, 0.0]])
    P2 = np.eye(2)[None] * 0.01
    res = associate(x, P2, np.array([1.0]), np.zeros((1, 2, 2)), np.array([[50.0, 0.0]]),
                    np.eye(2)[None] * 0.01, np.array([1.0]), 13.8, 5.0)
    assert res.pairs == [] and res.unassigned_tracks == [0] and res.unassigned_dets == [0]


def test_assignment_is_optimal_not_greedy():
    # greedy nearest-first would give track 0 detection 0 and leave track 1 unmatched
    x = np.array([[0.0, 0.0], [2.0, 0.0]])
    P2 = np.tile(np.eye(2), (2, 1, 1))
    z = np.array([[1.1, 0.0], [-1.0, 0.0]])
    R = np.tile(np.eye(2) * 0.01, (2, 1, 1))
    res = associate(x, P2, np.ones(2), np.zeros((2, 2, 2)), z, R, np.ones(2), 13.8, 5.0)
    assert sorted(res.pairs) == [(0, 1), (1, 0)]


def _one_track(params=TP, v=(0.0, 0.0), var=0.01, llr=None):
    """A tracker holding one track at the origin with velocity ``v``, velocity covariance
    var I and (lr test) log-likelihood ratio ``llr``."""
    mt = MultiTracker(params)
    mt.step(dets_at([(0.0, 0.0)]), 0.0, 0.0, np.zeros(2), np.zeros(2))
    set_state(mt, v, var, llr)
    return mt, mt.tracks[0]


def set_state(mt, v, var=0.01, llr=None):
    tab = mt.tab
    tab["x"][0, 2:] = v
    tab["P"][0, 2:, 2:] = np.eye(2) * var
    tab["hits"][0] = 10   # an established track (not its first two detections)
    if llr is not None:
        tab["llr"][0] = llr


CV = dataclasses.replace(TP, motion_model="cv", motion_test="chi2")


def test_the_chi2_classification_has_hysteresis():
    fast = (2.0, 0.0)
    mt, t = _one_track(CV, fast, 0.01)
    for k in range(CV.moving_scans - 1):
        mt.classify()
        assert not t.moving  # one scan of evidence is not enough
    mt.classify()
    assert t.moving
    # a single quiet scan in between does not flip it back
    set_state(mt, (0.0, 0.0))
    for k in range(CV.static_scans - 1):
        mt.classify()
    assert t.moving
    set_state(mt, fast)
    mt.classify()
    set_state(mt, (0.0, 0.0))
    for k in range(CV.static_scans - 1):
        mt.classify()
    assert t.moving  # the counter restarted
    mt.classify()
    assert not t.moving


def test_the_likelihood_ratio_classification_has_hysteresis():
    assert TP.motion_test == "lr"
    mt, t = _one_track(TP, (2.0, 0.0), 0.01, llr=TP.lr_moving + 1.0)
    for k in range(TP.moving_scans - 1):
        mt.classify()
        assert not t.moving
    mt.classify()
    assert t.moving and t.llr == pytest.approx(TP.lr_moving + 1.0)
    # between the thresholds: no evidence either way, it stays moving
    set_state(mt, (2.0, 0.0), llr=0.5 * (TP.lr_moving + TP.lr_static))
    for k in range(3 * TP.static_scans):
        mt.classify()
    assert t.moving
    set_state(mt, (2.0, 0.0), llr=TP.lr_static - 1.0)
    for k in range(TP.static_scans - 1):
        mt.classify()
    assert t.moving
    mt.classify()
    assert not t.moving


def test_the_likelihood_ratio_sums_the_evidence_of_the_detections():
    """A mover's ratio climbs to the cap, a still target's falls to minus the cap."""
    rng = stream_rng(9, "test.lr")
    mt = MultiTracker(TP)
    for k in range(40):
        z = [(0.5 * 0.1 * k, 0.0), (5.0, 5.0)] + 0.03 * rng.standard_normal((2, 2))
        mt.step(dets_at(z, std=0.03), 0.1 * k, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    mover, still = sorted(mt.tracks, key=lambda t: t.pos[1])
    assert mover.llr == pytest.approx(TP.lr_max) and mover.moving
    assert still.llr == pytest.approx(-TP.lr_max) and not still.moving


def test_uncertain_velocity_is_not_moving():
    mt, t = _one_track(CV, (2.0, 0.0), 4.0)  # speed 2 +- 2
    for _ in range(20):
        mt.classify()
    assert not t.moving and t.d2 == pytest.approx(1.0)
    # lr: a ratio in favour of the static filter is not moving evidence, whatever the speed
    mt, t = _one_track(TP, (2.0, 0.0), 0.01, llr=TP.lr_static)
    for _ in range(20):
        mt.classify()
    assert not t.moving


def test_approaching_and_receding():
    mt, t = _one_track(TP, (-1.0, 0.0), 0.01)
    mt.tab["x"][0, :2] = [10.0, 0.0]
    mt.approach(np.zeros(2), np.zeros(2))
    assert t.approaching and t.radial_rate == pytest.approx(-1.0)
    mt.tab["x"][0, 2:] = [1.0, 0.0]
    mt.approach(np.zeros(2), np.zeros(2))
    assert not t.approaching
    # a static obstacle and a robot driving at it: closing in
    mt.tab["x"][0, 2:] = [0.0, 0.0]
    mt.approach(np.zeros(2), np.array([2.0, 0.0]))
    assert t.approaching


def test_a_wall_seen_in_part_is_one_static_obstacle_that_grows():
    """The robot drives along a long wall: the visible part slides along it."""
    rng = stream_rng(7, "test.wall")
    core = TrackingCore(cm_params())
    wall = Box(0, 8, 200, 1)
    lengths, moving, ids = [], 0, set()
    for k in range(150):
        ts = 0.1 * k
        scan = make_scan([wall], pose=(-30 + 4.0 * ts, 0, 0), stamp=ts, seq=k, noise=0.01,
                         rng=rng)
        res = core.step(scan)
        for o in res.obstacles.obstacles:
            ids.add(o.id)
            moving += o.motion == "moving"
            lengths.append(o.length)
    assert len(ids) == 1
    assert moving == 0
    assert lengths[-1] > lengths[0] + 30   # 60 length units driven past it
    o = res.obstacles.obstacles[0]
    assert abs(o.y - 8) < 1 and abs(o.theta) < math.radians(3)
    assert math.hypot(o.vx, o.vy) < 0.5


def test_a_box_passed_by_keeps_still():
    """Driving past a box shows one face, then two, then the other: the visible centre
    moves by up to half the box, the track does not."""
    rng = stream_rng(8, "test.box")
    core = TrackingCore(cm_params())
    box = Box(0, 6, 8, 4, 0.0)
    speeds = []
    for k in range(120):
        ts = 0.1 * k
        scan = make_scan([box], pose=(-25 + 4.0 * ts, 0, 0), stamp=ts, seq=k, noise=0.01,
                         rng=rng)
        res = core.step(scan)
        for o in res.obstacles.obstacles:
            assert o.motion == "static" and o.vx == o.vy == 0.0
        for t in core.tracker.tracks:
            # the filter's own velocity (a static track publishes none), well seen: after
            # the birth transient, and not at the edge of the range where 1 % noise (0.25)
            # blurs a box corner into an arc
            if t.age >= 10 and math.hypot(t.pos[0] - scan.pose.x, t.pos[1] - scan.pose.y) < 20:
                speeds.append(float(np.hypot(*t.vel)))
    assert speeds and max(speeds) < 1.0 and np.median(speeds) < 0.3
    assert len({o.id for o in res.obstacles.obstacles}) == 1


def test_every_track_holds_its_state_in_a_filterpy_kalman_filter():
    from filterpy.kalman import KalmanFilter

    mt = MultiTracker(TP)
    run(mt, [[(1.0, 1.0), (5.0, 5.0)]] * 4 + [[(1.0, 1.0)]] * 8 + [[(1.0, 1.0), (9.0, 0.0)]] * 2)
    assert len(mt.tracks) == 2  # one deleted after its misses, one born
    for t in mt.tracks:
        assert isinstance(t.kf, KalmanFilter)
        np.testing.assert_array_equal(t.kf.x[:, 0], mt.tab["x"][t.row])
        np.testing.assert_array_equal(t.kf.P, mt.tab["P"][t.row])
        np.testing.assert_array_equal(t.pos, t.kf.x[:2, 0])
    # the views follow the batched updates
    before = mt.tracks[0].kf.x.copy()
    mt.step(dets_at([(1.2, 1.0), (9.0, 0.0)]), 2.0, 0.1, np.zeros(2), np.zeros(2))
    assert not np.array_equal(mt.tracks[0].kf.x, before)


def _reversal_error(params, seed=10):
    """Velocity error 0.5 s after a target moving at 3 along x reverses at t = 3 s."""
    rng = stream_rng(seed, "test.reversal")
    mt = MultiTracker(params)
    x = 0.0
    for k in range(36):
        ts = 0.1 * k
        x += (3.0 if ts <= 3.0 else -3.0) * 0.1
        z = np.array([x, 2.0]) + 0.05 * rng.standard_normal(2)
        mt.step(dets_at([z]), ts, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    return float(np.hypot(*(mt.tracks[0].vel - [-3.0, 0.0])))


def test_the_manoeuvre_model_follows_a_reversal_sooner_than_one_cv_filter():
    imm = np.mean([_reversal_error(TP, s) for s in range(5)])
    cv = np.mean([_reversal_error(dataclasses.replace(TP, motion_model="cv"), s) for s in range(5)])
    assert imm < 0.7 * cv


def test_two_obstacles_merged_into_one_cluster_both_coast():
    """Two targets cross; for three scans the scan shows one cluster, twice their size,
    between them: neither track takes its centre, both go on with their velocity."""
    p = dataclasses.replace(TP, merge_ratio=1.2)
    mt = MultiTracker(p)
    va, vb = np.array([2.0, 0.0]), np.array([-2.0, 0.0])
    a0, b0 = np.array([-4.0, 0.3]), np.array([4.0, -0.3])
    for k in range(25):
        ts = 0.1 * k
        a, b = a0 + va * ts, b0 + vb * ts
        if 19 <= k <= 21:
            merged = circle_detections([(a + b) / 2], radius=2.0, std=0.05)
            mt.step(merged, ts, 0.1, np.zeros(2), np.zeros(2))
            assert mt.stats["merged"] == k - 18
            assert all(t.last_detection == -1 for t in mt.tracks)
        else:
            mt.step(dets_at([a, b], radius=0.5), ts, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    assert len(mt.tracks) == 2 and {t.id for t in mt.tracks} == {0, 1}
    ta, tb = sorted(mt.tracks, key=lambda t: t.vel[0], reverse=True)
    np.testing.assert_allclose(ta.pos, a0 + va * 2.4, atol=0.1)
    np.testing.assert_allclose(tb.pos, b0 + vb * 2.4, atol=0.1)
    # without the merge test the larger cluster is taken as one of them
    mt = MultiTracker(dataclasses.replace(TP, merge_ratio=0.0))
    for k in range(22):
        ts = 0.1 * k
        a, b = a0 + va * ts, b0 + vb * ts
        d = circle_detections([(a + b) / 2], radius=2.0) if k >= 19 else dets_at([a, b], radius=0.5)
        mt.step(d, ts, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    assert any(t.last_detection == 0 for t in mt.tracks)


def test_three_obstacles_in_one_cluster_all_coast():
    """Two movers cross a static obstacle: for three scans the scan shows one cluster about
    it, 2.8 times its size. Only the static track gates it; the movers' centres are outside
    the gate of the cluster's centre but inside the cluster: a merge of three, all three
    coast, none counts a miss (before: the movers missed, deleted after six scans)."""
    p = dataclasses.replace(TP, merge_ratio=1.2)
    mt = MultiTracker(p)
    va, vb = np.array([2.0, 0.0]), np.array([-2.0, 0.0])
    a0, b0, c = np.array([-4.0, 1.2]), np.array([4.0, -1.2]), np.array([0.0, 0.0])
    for k in range(24):
        ts = 0.1 * k
        a, b = a0 + va * ts, b0 + vb * ts
        if 20 <= k <= 22:
            # the movers are 1.2-1.5 from the cluster's centre (their gate: ~0.6)
            d = circle_detections([c], radius=1.4, std=0.05)
            mt.step(d, ts, 0.1, np.zeros(2), np.zeros(2))
            assert mt.stats["merged"] == k - 19
            assert all(t.last_detection == -1 for t in mt.tracks)
            assert all(t.misses == 0 for t in mt.tracks)
        else:
            mt.step(dets_at([a, b, c], radius=0.5), ts, 0.1 if k else 0.0, np.zeros(2),
                    np.zeros(2))
    assert {t.id for t in mt.tracks} == {0, 1, 2}
    ta = max(mt.tracks, key=lambda t: t.vel[0])
    np.testing.assert_allclose(ta.pos, a0 + va * 2.3, atol=0.1)


def test_tracks_inside_a_merged_cluster_stay_with_it():
    """Two targets walk toward each other and stop side by side: for 20 scans the scan
    shows one cluster, twice their size, that does not move. Their tracks stay inside the
    cluster (updated with its centre, R widened by its extent) instead of coasting on
    their last velocity out of it (before: 4 length units away after 2 s)."""
    p = dataclasses.replace(TP, merge_ratio=1.2)
    mt = MultiTracker(p)
    va, vb = np.array([2.0, 0.0]), np.array([-2.0, 0.0])
    a0, b0 = np.array([-4.0, 0.3]), np.array([4.0, -0.3])
    for k in range(40):
        ts = 0.1 * k
        if k < 18:
            a, b = a0 + va * ts, b0 + vb * ts
            mt.step(dets_at([a, b], radius=0.5), ts, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
            centre = (a + b) / 2
        else:
            mt.step(circle_detections([centre], radius=2.0, std=0.05), ts, 0.1, np.zeros(2),
                    np.zeros(2))
    assert mt.stats["merged"] >= 20
    assert {t.id for t in mt.tracks} == {0, 1}
    for t in mt.tracks:
        assert np.hypot(*(t.pos - centre)) <= 2.0          # inside the cluster
        assert np.hypot(*t.vel) < 1.0                      # no longer walking on


def leg_params(unit: str, **kw):
    """The tracker's defaults for data in ``unit`` (physical: no robot), ``kw`` set."""
    return TrackingParams(**kw).resolved(unit)[0].track_params()


def walk_leg(mt: MultiTracker, seen, unit: str) -> list[bool]:
    """A leg (radius 0.05 m) walking at 1.2 m/s, 10 Hz, seen in the scans where ``seen`` is
    True (hidden behind the other leg otherwise); its track's confirmed flag per scan."""
    from shared.units import from_metres
    m = lambda v: from_metres(v, unit)  # noqa: E731
    out = []
    for k, s in enumerate(seen):
        z = np.array([[m(2.0) + m(1.2) * 0.1 * k, m(1.0)]])
        d = dets_at(z if s else np.zeros((0, 2)), radius=m(0.05), std=m(0.01))
        mt.step(d, 0.1 * k, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
        out.append(len(mt.tracks) == 1 and mt.tracks[0].confirmed)
    assert len(mt.tracks) == 1 and mt.tracks[0].id == 0     # one track all along
    return out


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_a_leg_hidden_for_single_scans_is_confirmed_by_its_4th_scan(unit):
    # M of N: 3 hits within the last 4 scans confirm; a single miss does not restart it
    for seen in ([True, False, True, True], [True, True, False, True]):
        assert walk_leg(MultiTracker(leg_params(unit)), seen, unit) == [False] * 3 + [True]
    # two single misses (the traced demo walker): the 3rd hit of the last 4 at scan 6
    seen = [True, False, True, False, True, True]
    assert walk_leg(MultiTracker(leg_params(unit)), seen, unit) == [False] * 5 + [True]
    # the consecutive rule (window = hits) restarts after each miss: 7th scan
    seen += [True]
    got = walk_leg(MultiTracker(leg_params(unit, confirm_window=3)), seen, unit)
    assert got == [False] * 6 + [True]
    # seen every other scan: never 3 of any 4, never confirmed
    seen = [True, False] * 5
    assert not any(walk_leg(MultiTracker(leg_params(unit)), seen, unit))


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_a_leg_that_starts_walking_keeps_its_confirmed_track(unit):
    """A leg standing still (a confirmed static track) that steps off at 2.5 m/s: its first
    step lands outside the static track's Mahalanobis gate, so a track is born there; it
    continues the lost one (same id, confirmed at once) instead of waiting 3 scans as a
    new tentative one. Off (``continue_tracks=False``): a new id, tentative."""
    from shared.units import from_metres
    m = lambda v: from_metres(v, unit)  # noqa: E731

    def run_leg(**kw):
        mt = MultiTracker(leg_params(unit, **kw))
        xs = [m(2.0)] * 10 + [m(2.0) + m(0.25) * i for i in range(1, 4)]
        for k, x in enumerate(xs):
            d = dets_at([[x, m(1.0)]], radius=m(0.05), std=m(0.01))
            mt.step(d, 0.1 * k, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
            if k == 10:
                after_step = [(t.id, t.confirmed) for t in mt.tracks]
        return after_step, mt
    got, mt = run_leg(continue_tracks=True)
    assert got == [(0, True)] and mt.stats["continued"] == 1
    assert [t.id for t in mt.tracks] == [0] and mt.tracks[0].confirmed
    got, mt = run_leg(continue_tracks=False)
    assert (0, True) in got and (1, False) in got and mt.stats["continued"] == 0


def test_a_track_born_far_from_a_lost_one_does_not_continue_it():
    """Beyond the gate distance (plus half the extents) of the lost track: a new track."""
    mt = MultiTracker(leg_params("m", continue_tracks=True))
    for k in range(10):
        mt.step(dets_at([[2.0, 1.0]], radius=0.05, std=0.01), 0.1 * k, 0.1 if k else 0.0,
                np.zeros(2), np.zeros(2))
    mt.step(dets_at([[2.0 + 0.5 + 0.05 + 0.1, 1.0]], radius=0.05, std=0.01), 1.0, 0.1,
            np.zeros(2), np.zeros(2))
    assert sorted((t.id, t.confirmed) for t in mt.tracks) == [(0, True), (1, False)]


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_a_leg_born_beside_a_lost_wall_does_not_continue_it(unit):
    """A wall piece (a 2 m box) that loses its detection and a leg (6 cm) born within the
    gate of its outline are two objects: the leg is a new tentative track."""
    from shared.units import from_metres
    m = lambda v: from_metres(v, unit)  # noqa: E731
    mt = MultiTracker(leg_params(unit, continue_tracks=True))
    wall = dets_at([[m(0.5), m(-1.0)]], radius=m(1.0), std=m(0.01))
    wall = dataclasses.replace(wall, is_circle=np.zeros(1, bool), length=np.array([m(2.0)]),
                               width=np.array([m(0.1)]))
    for k in range(10):
        mt.step(wall, 0.1 * k, 0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    assert [(t.id, t.confirmed, t.is_circle) for t in mt.tracks] == [(0, True, False)]
    mt.step(dets_at([[m(-0.3), m(-0.6)]], radius=m(0.03), std=m(0.01)), 1.0, 0.1,
            np.zeros(2), np.zeros(2))
    assert sorted((t.id, t.confirmed) for t in mt.tracks) == [(0, True), (1, False)]
    assert mt.stats["continued"] == 0
