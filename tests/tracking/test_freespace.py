"""Free-space evidence of motion: a static surface is never hit where an earlier beam went
through, so a static obstacle seen from a moving robot (parallax, partial views, clumps
whose visible centre slides) never becomes moving, while a mover does."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.freespace import fill_dropouts, in_free_space
from services.tracking.segmentation import ScanView
from shared.seeding import stream_rng

from .synth import Box, Circle, make_scan, ray_cast


def wall_view(scale: float) -> ScanView:
    """A 360-beam view from the origin: a wall at range 5 scale on every bearing."""
    return ScanView(np.zeros(2), -math.pi, 2 * math.pi / 360, np.full(360, 5.0 * scale),
                    25.0 * scale, True)


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_a_point_is_in_free_space_only_where_the_beams_went_beyond_it(scale):
    v = wall_view(scale)
    pts = scale * np.array([[3.0, 0.0],     # in front of the wall: the beam went through
                            [5.0, 0.0],     # on the wall
                            [6.0, 0.0],     # behind it (hidden)
                            [0.0, 4.9]])    # within the noise of the wall
    free = in_free_space(v, pts, 3.0, 0.01, 0.0)
    assert free.tolist() == [True, False, False, False]


def test_no_return_is_free_up_to_range_max_or_unknown_and_outside_the_view_unknown():
    r = np.full(181, np.inf)             # nothing seen, 180 degrees in front
    r[100:] = 8.0                        # ... but for a wall at 8 on the left
    v = ScanView(np.zeros(2), -math.pi / 2, math.pi / 180, r, 10.0, False)
    pts = np.array([[5.0, 0.0],          # ahead, where no beam returned
                    [9.95, 0.0],         # at range_max
                    [-5.0, 0.0],         # behind the sensor (outside the view)
                    [1.0, 5.0]])         # in front of the wall
    assert in_free_space(v, pts, 3.0, 0.01, 0.0).tolist() == [True, False, False, True]
    unknown = in_free_space(v, pts, 3.0, 0.01, 0.0, no_return_free=False)
    assert unknown.tolist() == [False, False, False, True]


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_a_dropout_is_the_surface_around_it_and_a_gap_stays_free(scale):
    inc = 0.006
    ang = (np.arange(60) - 30) * inc
    wall = ray_cast(0.0, 0.0, ang, [Box(5.0 * scale, 0.0, 0.05 * scale, 2.0 * scale)])
    r = wall.copy()
    r[20:25] = np.inf                     # five beams of the wall without a return
    r[0:3] = np.inf                       # the first three (the view's end)
    r[40:50] = np.inf                     # ten (more than 8)
    v = ScanView(np.zeros(2), float(ang[0]), inc, r, 5.6 * scale, False)
    f = fill_dropouts(v, 8, 3.0, 0.01, 0.01 * scale).ranges
    assert np.allclose(f[20:25], max(r[19], r[25]))
    assert np.isinf(f[0:3]).all() and np.isinf(f[40:50]).all()
    keep = np.r_[0:20, 25:60]
    assert np.array_equal(f[keep], r[keep])
    # a point on the wall at the dropout: free in the raw view, not once filled; a point
    # in front of it: free either way
    pts = scale * 5.0 * np.array([[1.0, math.tan(ang[22])], [0.6, 0.6 * math.tan(ang[22])]])
    assert in_free_space(v, pts, 3.0, 0.01, 0.01 * scale).tolist() == [True, True]
    filled = ScanView(v.origin, v.angle0, v.inc, f, v.range_max, False)
    assert in_free_space(filled, pts, 3.0, 0.01, 0.01 * scale).tolist() == [False, True]
    assert fill_dropouts(v, 0, 3.0, 0.01, 0.01 * scale) is v        # 0: off
    # the gap between two objects at different ranges (a post 3 m away beside a box 4 m
    # away, nothing behind): no return
    posts = ray_cast(0.0, 0.0, ang, [Circle(3.0 * scale, -0.06 * scale, 0.08 * scale),
                                     Box(4.0 * scale, 0.3 * scale, 0.05 * scale, 0.4 * scale)])
    seen = np.flatnonzero(np.isfinite(posts))
    between = ~np.isfinite(posts[seen[0]:seen[-1]])
    assert 1 <= between.sum() <= 8 and seen.size >= 8
    pv = ScanView(np.zeros(2), float(ang[0]), inc, posts, 5.6 * scale, False)
    assert fill_dropouts(pv, 8, 3.0, 0.01, 0.01 * scale) is pv


@pytest.mark.parametrize("scale,unit", [(1.0, "m"), (100.0, "cm")])
def test_a_box_near_the_end_of_the_range_with_dropouts_gets_no_free_space_evidence(scale, unit):
    # a 0.6 m box 5 m away (range_max 5.6 m), 5 beams of its middle without a return in
    # every third scan (a dark surface): read as free space, its returns of the next scan
    # were evidence of motion
    box = Box(5.0 * scale, 0.0, 0.1 * scale, 0.6 * scale)

    def fs_ages(**settings):
        core = TrackingCore(TrackingParams(**settings))
        ages = []
        for k in range(40):
            sc = make_scan([box], stamp=0.1 * k, seq=k, beams=512, fov_deg=180.0,
                           range_max=5.6 * scale)
            r = np.asarray(sc.ranges)
            if k % 3 == 1:
                r[253:258] = np.inf
            sc = sc.model_copy(update={"unit": unit, "ranges": r.tolist()})
            core.step(sc)
            tab = core.tracker.tab
            ages += tab["fs_age"][tab["confirmed"]].tolist()
        return np.array(ages)

    filled = fs_ages()
    assert filled.size > 30 and (filled > 0).all()
    raw = fs_ages(fs_dropout_beams=0)
    assert (raw == 0).any()


def run_scenes(shapes_at, poses, scale: float, unit: str, noise: float = 0.01, **settings):
    """Track ray-cast scans of ``shapes_at(t)`` seen from ``poses`` (one per scan)."""
    core = TrackingCore(TrackingParams(**settings))
    rng = stream_rng(5, "test.freespace")
    out = []
    for k, pose in enumerate(poses):
        t = 0.1 * k
        scan = make_scan(shapes_at(t), pose=pose, stamp=t, seq=k, beams=720,
                         range_max=10.0 * scale, range_min=0.05 * scale, noise=noise, rng=rng)
        scan = scan.model_copy(update={"unit": unit})
        out.append(core.step(scan).obstacles)
    return out


@pytest.mark.parametrize("scale,unit", [(1.0, "m"), (100.0, "cm")])
def test_a_clump_of_touching_cylinders_passed_by_never_moves(scale, unit):
    # a clump of cylinders (r 0.075 m on a 0.15 m grid, neighbours touch) passed at 0.5 m/s
    # 1-2 m away: its visible outline and centre change with the view
    cells = [(0, 0), (1, 0), (1, 1), (2, 1), (0, 2), (3, 0), (3, 2)]
    clump = [Circle(scale * (2.0 + 0.15 * i), scale * (1.2 + 0.15 * j), scale * 0.075)
             for i, j in cells]
    poses = [(scale * 0.05 * k, 0.0, 0.0) for k in range(60)]
    lists = run_scenes(lambda t: clump, poses, scale, unit)
    seen = [o for ol in lists for o in ol.obstacles if o.confirmed]
    assert len(seen) > 50
    assert all(o.motion == "static" and o.vx == 0.0 and o.vy == 0.0 for o in seen)


@pytest.mark.parametrize("scale,unit", [(1.0, "m"), (100.0, "cm")])
def test_a_mover_crossing_in_front_of_a_moving_robot_is_moving(scale, unit):
    person = Circle(scale * 3.0, scale * -1.5, scale * 0.2, 0.0, scale * 1.0)
    poses = [(scale * 0.05 * k, 0.0, 0.0) for k in range(30)]
    lists = run_scenes(lambda t: [person.at(t)], poses, scale, unit)
    last = [o for o in lists[-1].obstacles if o.confirmed]
    assert len(last) == 1 and last[0].motion == "moving"
    assert math.hypot(last[0].vx, last[0].vy - scale * 1.0) < 0.2 * scale
    # moving within 0.5 s of first sight (5 scans at 10 Hz)
    first = next(k for k, ol in enumerate(lists) if ol.obstacles)
    assert any(o.motion == "moving" for ol in lists[first:first + 6] for o in ol.obstacles)


@pytest.mark.parametrize("scale,unit", [(1.0, "m"), (100.0, "cm")])
def test_a_person_passing_close_by_a_pillar_leaves_the_pillar_static(scale, unit):
    # a person (a body disc, larger than a leg) passes 5 cm from the pillar (their returns
    # can join one cluster): the free-space evidence goes to the outline the returns
    # belong to (checked with the evidence moving evidence whatever the lr test says)
    pillar = Circle(scale * 3.0, scale * 0.3, scale * 0.1)
    person = Circle(scale * 3.35, scale * -2.0, scale * 0.2, 0.0, scale * 1.0)
    poses = [(scale * 0.02 * k, 0.0, 0.0) for k in range(50)]
    lists = run_scenes(lambda t: [pillar, person.at(t)], poses, scale, unit, fs_llr=-1e9)
    pid = min(lists[5].obstacles, key=lambda o: math.hypot(o.x - pillar.x, o.y - pillar.y)).id
    own = [[o for o in ol.obstacles if o.id == pid] for ol in lists[5:]]
    assert all(len(n) == 1 for n in own)                  # published in every scan
    assert all(o.motion == "static" and o.vx == 0.0 and o.vy == 0.0 for n in own for o in n)
    mover = [o for o in lists[-1].obstacles if o.confirmed and o.motion == "moving"]
    assert len(mover) == 1 and abs(mover[0].y - person.at(4.9).y) < 0.1 * scale
