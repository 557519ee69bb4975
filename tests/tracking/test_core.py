"""TrackingCore: scan bookkeeping, the published message, both classifiers, presets."""
from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from services.tracking.core import PRESETS, TrackingCore, TrackingParams
from shared.seeding import stream_rng

from .synth import Box, Circle, make_scan, cm_params


def run(core, shapes, n, pose=(0.0, 0.0, 0.0), dt=0.1, noise=0.01, seed=0, t0=0.0, seq0=0):
    rng = stream_rng(seed, "test.core")
    out = []
    for k in range(n):
        ts = t0 + k * dt
        scan = make_scan([s.at(ts) for s in shapes], pose=pose, stamp=ts, seq=seq0 + k,
                         noise=noise, rng=rng)
        out.append(core.step(scan))
    return out


def test_obstacle_list_carries_the_scan_bookkeeping():
    core = TrackingCore(cm_params())
    res = run(core, [Circle(8, 3, 2)], 5, pose=(1.0, -1.0, 0.5))[-1]
    ol = res.obstacles
    assert (ol.stamp, ol.seq, ol.range_max, ol.classifier) == (pytest.approx(0.4), 4, 25.0, "kalman")
    assert (ol.sensor_pose.x, ol.sensor_pose.y, ol.sensor_pose.theta) == (1.0, -1.0, 0.5)
    assert len(ol.obstacles) == 1
    o = ol.obstacles[0]
    assert o.confirmed and o.shape == "circle" and o.hits == 5 and o.age == 4
    assert math.hypot(o.x - 8, o.y - 3) < 0.3 and abs(o.radius - 2) < 0.3
    assert o.pos_cov[0] > 0 and o.vel_cov[3] > 0 and o.pos_cov[1] == pytest.approx(o.pos_cov[2])
    assert res.rings is not None and res.rings.radii[-1] == 25.0


def test_tentative_tracks_are_published_unless_turned_off():
    core = TrackingCore(cm_params(warmup_tentative=False, publish_tentative=False))
    first = run(core, [Circle(8, 3, 2)], 1)[0]
    assert first.obstacles.obstacles == []
    core = TrackingCore(cm_params(warmup_tentative=False))   # nothing seen is hidden
    first = run(core, [Circle(8, 3, 2)], 1)[0]
    assert [o.confirmed for o in first.obstacles.obstacles] == [False]


def test_warm_up_publishes_tentative_tracks_so_a_fresh_list_is_never_empty_by_lag():
    core = TrackingCore(cm_params(publish_tentative=False))   # warmup_tentative on by default
    hits = core.params.confirm_hits
    res = run(core, [Circle(8, 3, 2)], hits + 2)
    assert [o.confirmed for o in res[0].obstacles.obstacles] == [False]   # scan 1: tentative
    assert all(len(r.obstacles.obstacles) == 1 for r in res)
    # after the warm-up a newly appearing obstacle is published only once confirmed
    later = run(core, [Circle(8, 3, 2), Circle(-8, -3, 1.5)], 1, t0=(hits + 2) * 0.1,
                seq0=hits + 2)[0]
    assert len(later.obstacles.obstacles) == 1
    # a long gap resets the tracker: the warm-up starts again
    t_gap = (hits + 3) * 0.1 + core.params.max_dt_s + 1.0
    after = run(core, [Circle(8, 3, 2)], 1, t0=t_gap, seq0=100)[0]
    assert core.stats.resets == 1
    assert [o.confirmed for o in after.obstacles.obstacles] == [False]


def test_scans_not_newer_are_ignored_and_counted():
    core = TrackingCore(cm_params())
    run(core, [Circle(8, 3, 2)], 3)
    dup = make_scan([Circle(8, 3, 2)], stamp=0.2, seq=2)
    assert core.step(dup) is None
    older_seq = make_scan([Circle(8, 3, 2)], stamp=0.5, seq=1)
    assert core.step(older_seq) is None
    older_stamp = make_scan([Circle(8, 3, 2)], stamp=0.1, seq=9)
    assert core.step(older_stamp) is None
    assert core.stats.stale == 3 and core.stats.scans == 3 and core.stats.resets == 0
    assert core.step(make_scan([Circle(8, 3, 2)], stamp=0.3, seq=3)) is not None


def test_time_going_back_a_lot_resets_the_tracks():
    core = TrackingCore(cm_params())
    run(core, [Circle(8, 3, 2)], 30, t0=10.0, seq0=100)
    assert core.tracker.tracks and core.tracker.next_id == 1
    res = core.step(make_scan([Circle(-8, 3, 2)], stamp=0.0, seq=0))  # the bag restarted
    assert res is not None and core.stats.resets == 1
    assert [t.id for t in core.tracker.tracks] == [1]  # the old track is gone, ids go on


def test_a_long_gap_resets_the_tracks():
    core = TrackingCore(cm_params(max_dt_s=1.0))
    run(core, [Circle(8, 3, 2)], 5)
    core.step(make_scan([Circle(8, 3, 2)], stamp=5.0, seq=50))
    assert core.stats.resets == 1 and len(core.tracker.tracks) == 1


@pytest.mark.parametrize("classifier", ["kalman", "rings"])
def test_both_classifiers_tell_moving_from_static(classifier):
    core = TrackingCore(cm_params(classifier=classifier))
    shapes = [Circle(8, 3, 2, vx=-3.0, vy=0.0), Box(-6, -6, 5, 3, 0.4), Circle(-4, 9, 1.5)]
    outs = run(core, shapes, 40)
    ol = outs[-1].obstacles
    assert ol.classifier == classifier
    assert len(ol.obstacles) == 3
    mover = min(ol.obstacles, key=lambda o: math.hypot(o.x - (8 - 3 * 3.9), o.y - 3))
    others = [o for o in ol.obstacles if o is not mover]
    assert mover.motion == "moving" and mover.approaching is False  # it passes by the sensor
    assert all(o.motion == "static" for o in others)
    # velocities come from the Kalman filter with either classifier
    assert math.hypot(mover.vx + 3.0, mover.vy) < 0.3


def test_approaching_is_reported_for_an_obstacle_driving_at_the_sensor():
    core = TrackingCore(cm_params())
    o = run(core, [Circle(20, 0, 2, vx=-3.0)], 30)[-1].obstacles.obstacles[0]
    assert o.motion == "moving" and o.approaching
    core = TrackingCore(cm_params())
    o = run(core, [Circle(6, 0, 2, vx=3.0)], 30)[-1].obstacles.obstacles[0]
    assert o.motion == "moving" and not o.approaching


def test_defaults_come_from_the_data():
    # robot-relative: multiples of the robot's radius and speed, whatever the unit
    cm = cm_params()
    in_m = TrackingParams(robot_radius=0.015, robot_max_speed=0.05).resolved("m")[0]
    assert cm.gate_distance == PRESETS["cm"]["gate_distance"]
    assert in_m.gate_distance == pytest.approx(0.01 * cm.gate_distance)
    assert in_m.max_obstacle_speed == pytest.approx(0.01 * cm.max_obstacle_speed)
    # no robot known: physical sizes in metres, converted into the scan's unit
    phys_m, phys_cm = TrackingParams().resolved("m")[0], TrackingParams().resolved("cm")[0]
    assert phys_m.gate_distance == PRESETS["m"]["gate_distance"]
    assert phys_cm.gate_distance == pytest.approx(100.0 * phys_m.gate_distance)
    assert (phys_m.motion_test, cm.motion_test) == ("lr", "lr")
    assert phys_m.rigid_min_extent == PRESETS["m"]["rigid_min_extent"]
    # the deprecated preset still wins
    m = TrackingParams(preset="m")
    assert m.gate_distance == PRESETS["m"]["gate_distance"] < cm.gate_distance
    # an explicit setting wins over the preset
    assert TrackingParams(preset="m", gate_distance=2.0).gate_distance == 2.0
    # real lasers: the chi-square test (robust to non-gaussian errors); scenarios: lr
    assert (cm.motion_test, m.motion_test) == ("lr", "chi2")
    assert TrackingParams(preset="m", motion_test="lr").motion_test == "lr"


def test_bad_settings_are_refused():
    with pytest.raises(ValidationError):
        TrackingParams(classifier="magic")
    with pytest.raises(ValidationError):
        TrackingParams(static_chi2=20.0, moving_chi2=10.0)
    with pytest.raises(ValidationError):
        TrackingParams(no_such_setting=1)
    with pytest.raises(ValidationError):
        TrackingParams(lr_static=2.0, lr_moving=1.0)
    with pytest.raises(ValidationError):
        TrackingParams(motion_model="kalman")


def test_metre_scale_people_and_walls():
    """A scene in metres without a robot (physical defaults): a walker moves, a wall
    stays static."""
    core = TrackingCore(TrackingParams())
    shapes = [Circle(2.0, 1.0, 0.12, vx=0.0, vy=-1.0), Box(4.0, 0.0, 0.1, 8.0)]
    rng = stream_rng(1, "test.m")
    for k in range(30):
        ts = 0.1 * k
        scan = make_scan([s.at(ts) for s in shapes], stamp=ts, seq=k, range_max=5.6,
                         beams=512, fov_deg=180.0, noise=0.005, rng=rng)
        res = core.step(scan)
    obs = res.obstacles.obstacles
    person = min(obs, key=lambda o: o.radius)
    wall = max(obs, key=lambda o: o.length)
    assert person.motion == "moving" and abs(person.vy + 1.0) < 0.2
    assert wall.motion == "static" and wall.shape == "box" and wall.length > 5.0


def test_a_scene_in_cm_and_the_same_in_metres_give_the_same_tracks():
    """No preset: the defaults follow the robot (radius 1.5 cm = 0.015 m) and the unit."""
    shapes = [Circle(8, 3, 2, vx=-1.0), Box(-6, 5, 6, 3, 0.4), Circle(3, -9, 1.5, vy=2.0)]
    out = {}
    for unit, k in (("cm", 1.0), ("m", 0.01)):
        core = TrackingCore(TrackingParams(robot_radius=1.5 * k, robot_max_speed=5.0 * k))
        rng = stream_rng(3, "test.units")
        for i in range(25):
            scan = make_scan([s.at(0.1 * i) for s in shapes], stamp=0.1 * i, seq=i, noise=0.01,
                             rng=rng)
            scan = scan.model_copy(update={"unit": unit, "range_min": scan.range_min * k,
                                           "range_max": scan.range_max * k,
                                           "ranges": [r * k for r in scan.ranges]})
            res = core.step(scan)
        assert res.obstacles.unit == unit and core.basis.regime == "robot"
        out[unit] = sorted((o.id, o.x / k, o.y / k, o.vx / k, o.vy / k, o.motion)
                           for o in res.obstacles.obstacles)
    assert len(out["cm"]) == 3
    for a, b in zip(out["cm"], out["m"], strict=True):
        assert a[0] == b[0] and a[5] == b[5]
        assert a[1:5] == pytest.approx(b[1:5], abs=1e-6)


def test_the_obstacle_list_says_which_field_of_view_its_scan_covered():
    scan = make_scan([Circle(5.0, 0.0, 1.0)], fov_deg=270.0, beams=271)
    ol = TrackingCore(TrackingParams()).step(scan).obstacles
    assert ol.fov == [scan.angle_min, scan.angle_max]
    assert ol.fov[1] - ol.fov[0] == pytest.approx(math.radians(270.0))
