"""SensingCore: beam layout, noise, dropout, range limits, decimation, duplicates."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.sensing.core import SensingCore, beam_layout, cast_rays, truth_shapes
from shared import codec, messages as m
from shared.scenario import SensorSpec
from shared.topics import SCAN

BOUNDS = m.Bounds(xmin=-100, xmax=100, ymin=-100, ymax=100)


def truth(seq=0, stamp=None, robot=(0.0, 0.0), obstacles=()):
    return m.WorldTruth(stamp=0.1 * seq if stamp is None else stamp, seq=seq, bounds=BOUNDS,
                        robot=m.RobotTruth(x=robot[0], y=robot[1], radius=1.0),
                        target=m.TargetTruth(x=50, y=50, tolerance=1.0),
                        obstacles=list(obstacles))


def circle(x, y, r, i=0, **kw):
    return m.ObstacleTruth(id=i, shape="circle", x=x, y=y, radius=r, **kw)


def rect(x, y, w, h, theta=0.0, i=0, **kw):
    return m.ObstacleTruth(id=i, shape="rect", x=x, y=y, width=w, height=h, theta=theta, **kw)


# a closed room of four walls at 10 from the origin: every beam returns 10..~14
ROOM = [rect(11, 0, 2, 24, i=0), rect(-11, 0, 2, 24, i=1), rect(0, 11, 24, 2, i=2),
        rect(0, -11, 24, 2, i=3)]


def spec(**kw):
    base = dict(beams=360, fov_deg=360.0, range_min=0.5, range_max=25.0)
    return SensorSpec(**{**base, **kw})


def angles_of(scan: m.LaserScan) -> np.ndarray:
    return scan.angle_min + np.arange(len(scan.ranges)) * scan.angle_increment


# --------------------------------------------------------------------------- layout
def test_360_layout_follows_ros_and_does_not_repeat_the_first_beam():
    lay = beam_layout(360, 360.0)
    assert lay.angle_min == pytest.approx(-math.pi)
    assert lay.angle_increment == pytest.approx(2 * math.pi / 360)
    assert lay.angle_max == pytest.approx(math.pi - 2 * math.pi / 360)
    a = lay.angles()
    assert len(a) == 360 and a[-1] == pytest.approx(lay.angle_max)
    wrapped = np.round(np.mod(a, 2 * math.pi), 9)
    assert len(np.unique(wrapped)) == 360
    assert a[180] == pytest.approx(0.0, abs=1e-12)  # a beam straight ahead


def test_180_layout_includes_both_ends():
    lay = beam_layout(181, 180.0)
    assert lay.angle_min == pytest.approx(-math.pi / 2)
    assert lay.angle_max == pytest.approx(math.pi / 2)
    assert lay.angle_increment == pytest.approx(math.radians(1.0))
    assert lay.angles()[90] == pytest.approx(0.0, abs=1e-12)


def test_single_beam_points_ahead():
    lay = beam_layout(1, 90.0)
    assert lay.angles().tolist() == [0.0] and lay.angle_max == 0.0


@pytest.mark.parametrize("beams,fov", [(360, 360.0), (181, 180.0), (7, 270.0), (1, 360.0)])
def test_scan_message_layout_is_valid_and_round_trips(beams, fov):
    core = SensingCore(spec(beams=beams, fov_deg=fov), seed=0)
    scan = core.scan(truth(obstacles=[circle(10, 0, 2)]))
    assert len(scan.ranges) == beams
    back = codec.decode(SCAN, codec.encode(scan))
    assert back.angle_min == scan.angle_min and back.ranges == scan.ranges


def test_scan_ranges_match_the_geometry_and_carry_stamp_seq_pose():
    core = SensingCore(spec(), seed=0)
    t = truth(seq=7, stamp=0.7, robot=(3.0, -2.0), obstacles=[circle(13, -2, 2), rect(3, 8, 4, 2)])
    scan = core.scan(t)
    assert (scan.stamp, scan.seq) == (0.7, 7)
    assert (scan.pose.x, scan.pose.y, scan.pose.theta) == (3.0, -2.0, 0.0)
    r = np.array(scan.ranges)
    assert r[180] == pytest.approx(8.0)          # angle 0: circle at 10, radius 2
    assert r[270] == pytest.approx(9.0)          # angle +90 deg: box face at y = 7
    assert math.isinf(r[0]) and math.isinf(r[90])  # behind and -90 deg: nothing


def test_heading_turns_the_sensor_frame():
    behind = [circle(-10, 0, 2)]
    ahead = SensingCore(spec(beams=181, fov_deg=180.0), seed=0).scan(truth(obstacles=behind))
    assert np.all(np.isinf(ahead.ranges))
    turned = SensingCore(spec(beams=181, fov_deg=180.0), seed=0, heading=math.pi)
    scan = turned.scan(truth(obstacles=behind))
    assert scan.pose.theta == pytest.approx(math.pi)
    assert scan.ranges[90] == pytest.approx(8.0)   # the centre beam now looks along -x


def test_scan_uses_only_geometry_not_ids_or_velocities():
    a = SensingCore(spec(noise_std=0.02, dropout=0.1), seed=5)
    b = SensingCore(spec(noise_std=0.02, dropout=0.1), seed=5)
    sa = a.scan(truth(obstacles=[circle(10, 0, 2, i=0), rect(0, 10, 3, 1, 0.4, i=1)]))
    sb = b.scan(truth(obstacles=[circle(10, 0, 2, i=9, vx=3.0, vy=-1.0, moving=True),
                                 rect(0, 10, 3, 1, 0.4, i=4, vx=-2.0, moving=True)]))
    assert codec.encode(sa) == codec.encode(sb)


# --------------------------------------------------------------------------- range limits
def test_below_range_min_is_no_return_and_origin_inside_is_blind():
    core = SensingCore(spec(range_min=0.5), seed=0)
    scan = core.scan(truth(obstacles=[circle(1.3, 0, 1.0)]))   # at 0.3 < range_min
    assert math.isinf(scan.ranges[180])
    inside = core.scan(truth(seq=1, obstacles=[circle(0.2, 0, 1.0)]))
    assert np.all(np.isinf(inside.ranges))


def test_origin_inside_with_range_min_zero_reads_zero_without_noise():
    core = SensingCore(spec(range_min=0.0, noise_std_abs=1.0), seed=0)
    scan = core.scan(truth(obstacles=[circle(0.2, 0, 1.0)]))
    assert scan.ranges == [0.0] * 360


def test_big_noise_never_gives_negative_ranges():
    core = SensingCore(spec(range_min=0.0, noise_std_abs=5.0), seed=1)
    scan = core.scan(truth(obstacles=ROOM))
    r = np.array(scan.ranges)
    assert np.all(r >= 0.0) and np.isinf(r).any()   # negative draws became no return
    codec.decode(SCAN, codec.encode(scan))


# --------------------------------------------------------------------------- noise
def exact_room_ranges(core):
    c, b = truth_shapes(truth(obstacles=ROOM))
    return cast_rays((0.0, 0.0), core.layout.angles(), c, b, core.spec.range_max)


def test_noise_is_seeded():
    s = spec(noise_std=0.01, noise_std_abs=0.05, dropout=0.05)
    runs = {}
    for seed in (1, 1, 2):
        core = SensingCore(s, seed=seed)
        runs.setdefault(seed, []).append([core.scan(truth(seq=k, obstacles=ROOM)).ranges
                                          for k in range(3)])
    assert runs[1][0] == runs[1][1]
    assert runs[1][0] != runs[2][0]
    assert runs[1][0][0] != runs[1][0][1]     # a fresh draw every scan


@pytest.mark.parametrize("rel,abs_", [(0.0, 0.2), (0.02, 0.0), (0.01, 0.1)])
def test_noise_std_matches_the_setting(rel, abs_):
    core = SensingCore(spec(noise_std=rel, noise_std_abs=abs_), seed=3)
    exact = exact_room_ranges(core)
    assert np.all(np.isfinite(exact))
    z = []
    for k in range(20):
        r = np.array(core.scan(truth(seq=k, obstacles=ROOM)).ranges)
        z.append((r - exact) / (rel * exact + abs_))   # standardised residuals
    z = np.concatenate(z)
    assert abs(z.mean()) < 0.05
    assert z.std() == pytest.approx(1.0, rel=0.05)


def test_no_noise_gives_exact_ranges():
    core = SensingCore(spec(), seed=0)
    np.testing.assert_array_equal(core.scan(truth(obstacles=ROOM)).ranges, exact_room_ranges(core))


def test_dropout_fraction():
    core = SensingCore(spec(dropout=0.3), seed=4)
    r = np.concatenate([core.scan(truth(seq=k, obstacles=ROOM)).ranges for k in range(20)])
    assert np.isinf(r).mean() == pytest.approx(0.3, abs=0.02)
    none = SensingCore(spec(dropout=0.0), seed=4).scan(truth(obstacles=ROOM))
    assert np.all(np.isfinite(none.ranges))


# --------------------------------------------------------------------------- timing
def test_every_truth_gives_a_scan_without_rate():
    core = SensingCore(spec(), seed=0)
    assert all(core.scan(truth(seq=k)) is not None for k in range(10))
    assert core.counts.scans == 10


def test_rate_decimation_uses_sim_time():
    core = SensingCore(spec(rate_hz=5.0), seed=0)
    stamp, out = 0.0, []
    for k in range(21):              # truths every 0.1 s, stamps summed like a world does
        scan = core.scan(truth(seq=k, stamp=stamp))
        if scan is not None:
            out.append((scan.seq, scan.scan_time))
        stamp += 0.1
    assert [s for s, _ in out] == list(range(0, 21, 2))
    assert all(dt == pytest.approx(0.2) for _, dt in out[1:])
    assert core.counts.decimated == 10


def test_duplicates_and_old_seqs_are_ignored_and_counted():
    core = SensingCore(spec(), seed=0)
    got = [core.scan(truth(seq=s)) for s in (3, 3, 2, 4, 4, 5)]
    assert [g.seq if g else None for g in got] == [3, None, None, 4, None, 5]
    assert core.counts.duplicates == 3 and core.counts.scans == 3


def test_seq_back_to_zero_is_a_new_episode_with_the_same_noise():
    core = SensingCore(spec(noise_std_abs=0.1), seed=2)
    first = [core.scan(truth(seq=k, obstacles=ROOM)).ranges for k in range(3)]
    again = [core.scan(truth(seq=k, obstacles=ROOM)).ranges for k in range(3)]
    assert again == first and core.counts.restarts == 1
    # step 0 re-published before the first command is a duplicate, not a restart
    core2 = SensingCore(spec(), seed=0)
    assert core2.scan(truth(seq=0)) is not None and core2.scan(truth(seq=0)) is None
    assert core2.counts.restarts == 0 and core2.counts.duplicates == 1


def test_unstepped_truth_uses_the_stamp():
    core = SensingCore(spec(), seed=0)
    assert core.scan(truth(seq=-1, stamp=1.0)) is not None
    assert core.scan(truth(seq=-1, stamp=1.0)) is None
    assert core.scan(truth(seq=-1, stamp=1.5)) is not None


def test_bad_range_limits_are_refused():
    with pytest.raises(ValueError, match="range_min"):
        SensingCore(spec(range_min=30.0, range_max=25.0))


def _truth_facing(theta, obstacles):
    t = truth(obstacles=obstacles)
    return t.model_copy(update={"robot": t.robot.model_copy(update={"theta": theta})})


def test_a_laser_on_the_robot_turns_with_its_heading_and_a_world_one_does_not():
    behind = [circle(-10, 0, 2)]
    lay = dict(beams=181, fov_deg=180.0)
    on_robot = SensingCore(spec(mount="robot", **lay), seed=0)
    scan = on_robot.scan(_truth_facing(math.pi, behind))
    assert scan.pose.theta == pytest.approx(math.pi)
    assert scan.ranges[90] == pytest.approx(8.0)          # the centre beam looks along -x
    fixed = SensingCore(spec(**lay), seed=0).scan(_truth_facing(math.pi, behind))
    assert fixed.pose.theta == 0.0 and np.all(np.isinf(fixed.ranges))
    yawed = SensingCore(spec(mount="robot", **lay), seed=0, heading=math.pi / 2)
    s2 = yawed.scan(_truth_facing(math.pi / 2, behind))   # mount yaw + heading = pi
    assert s2.pose.theta == pytest.approx(math.pi) and s2.ranges[90] == pytest.approx(8.0)


def test_a_laser_on_a_robot_that_keeps_its_heading_scans_as_a_fixed_one():
    a = SensingCore(spec(beams=90, fov_deg=270.0), seed=3).scan(truth(obstacles=ROOM))
    b = SensingCore(spec(beams=90, fov_deg=270.0, mount="robot"), seed=3).scan(truth(obstacles=ROOM))
    assert a.ranges == b.ranges and a.pose == b.pose
