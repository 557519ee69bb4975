"""A track's remembered extent holds only its own obstacle (ownership.py): grown while two
obstacles were one cluster, it is cut back after the split; a cluster that holds another
track does not grow it."""
from __future__ import annotations

import numpy as np
import pytest

from services.tracking.core import TrackingCore
from services.tracking.ownership import crowded, free_in_view, inside
from services.tracking.segmentation import Clusters, Detections, ScanView
from shared.seeding import stream_rng

from .synth import Box, cm_params, make_scan

# the same scene in the paper's cm (robot radius 1.5) and in metres (a 0.3 m robot: every
# length x 0.2)
SCALES = {"cm": 1.0, "m": 0.2}


def _scene(scale: float, own: bool, b_at, steps: int = 35, sx: float = -8.0):
    """Box A (4 x 3, static) and box B beside it, 0.3 apart (one cluster), seen from
    (-8, 0); ``b_at(k)``: B's centre at scan k. Returns per scan the confirmed tracks
    (x, y, length, moving), lengths in the scene's unit / scale."""
    s = scale
    rng = stream_rng(3, "test.ownership")
    core = TrackingCore(cm_params(own_extent=own, robot_radius=1.5 * s, robot_max_speed=5.0 * s))
    out = []
    for k in range(steps):
        bx, by = b_at(k)
        shapes = [Box(0, 15 * s, 4 * s, 3 * s), Box(bx * s, by * s, 4 * s, 3 * s)]
        scan = make_scan(shapes, pose=(sx * s, 0, 0), stamp=0.1 * k, seq=k, noise=0.01, rng=rng)
        res = core.step(scan)
        out.append([(o.x / s, o.y / s, o.length / s, o.motion == "moving")
                    for o in res.obstacles.obstacles if o.confirmed])
    return out


@pytest.mark.parametrize("unit", SCALES)
def test_an_extent_grown_over_two_obstacles_is_cut_back_when_one_leaves(unit):
    """B sits beside A for 2 s (one cluster: one track 8 long), then is gone: the beams
    go through where it was, and the track is A's size again at once (before: 8 long for
    another 13 scans, shrinking 5 % of the difference a scan)."""
    gone = lambda k: (4.3, 15) if k < 20 else (4.3, 200)   # noqa: E731
    before = _scene(SCALES[unit], True, gone)
    assert len(before[18]) == 1 and before[18][0][2] > 7.5        # the merged cluster's size
    for tracks in before[20:]:
        (x, y, length, moving), = tracks
        assert length < 1.3 * 4 and abs(x) < 0.5 and not moving
    off = _scene(SCALES[unit], False, gone, steps=24)
    assert off[23][0][2] > 7.5                                     # without it: still both


@pytest.mark.parametrize("unit", SCALES)
def test_after_the_split_each_track_has_its_own_size(unit):
    """B leaves A at 3 per s after 2 s: the track of both (8 long) goes on with one of
    them, cut to its size; the other gets its own track (before: the static box's new track
    took the remembered 8 and kept it)."""
    moves = lambda k: (4.3 + max(0.0, 0.1 * k - 2.0) * 3.0, 15)   # noqa: E731
    tracks = _scene(SCALES[unit], True, moves)[-1]
    assert len(tracks) == 2
    a = min(tracks, key=lambda t: abs(t[0]))
    b = max(tracks, key=lambda t: t[0])
    assert abs(a[0]) < 0.5 and a[2] < 1.3 * 4 and not a[3]
    assert abs(b[0] - (4.3 + 1.4 * 3.0)) < 1.5 and b[2] < 1.3 * 4 and b[3]
    off = _scene(SCALES[unit], False, moves)[-1]
    assert max(t[2] for t in off) > 1.5 * 4


def test_inside_and_free_space():
    q = np.array([[[0.0, 0.0], [0.0, 0.0]], [[1.9, 0.0], [1.9, 0.0]], [[2.2, 0.0], [2.2, 0.0]]])
    is_c = np.array([True, False])
    r = np.array([2.0, 0.0])
    size = np.array([[0.0, 0.0], [4.0, 1.0]])
    got = inside(q, is_c, r, size, np.array([0.05, 0.05]))
    np.testing.assert_array_equal(got, [[True, True], [True, True], [False, False]])
    # on the outline within the margin counts with a negative margin
    assert inside(q, is_c, r, size, np.array([-0.3, -0.3]))[2].all()
    # a beam that went to 10 passes 5 (free), not 12 (behind the return)
    view = ScanView(np.zeros(2), -np.pi, 2 * np.pi / 360, np.full(360, 10.0), 25.0, True)
    xy = np.array([[5.0, 0.0], [12.0, 0.0], [0.0, 9.99]])
    np.testing.assert_array_equal(free_in_view(view, xy, np.full(3, 0.1)), [True, False, False])


def _dets(points_per_cluster):
    """Box detections of the given returns (one cluster each)."""
    xy = np.concatenate(points_per_cluster)
    cnt = np.array([len(p) for p in points_per_cluster])
    st = np.cumsum(cnt) - cnt
    k = cnt.size
    c = np.array([p.mean(axis=0) for p in points_per_cluster])
    return Detections(centre=c, is_circle=np.zeros(k, bool), radius=np.ones(k),
                      length=np.full(k, 2.0), width=np.full(k, 0.1), theta=np.zeros(k),
                      rms=np.zeros(k), n=cnt, range=np.hypot(*c.T), nearest=np.hypot(*c.T),
                      R=np.tile(np.eye(2) * 0.01, (k, 1, 1)),
                      clusters=Clusters(np.arange(xy.shape[0]), st, cnt,
                                        np.repeat(np.arange(k), cnt)),
                      xy=xy, origin=np.zeros(2))


def test_a_cluster_with_returns_inside_another_track_is_crowded():
    """Track 0 at x = 0 and track 1 at x = 3 (boxes 2 x 1); one cluster holds track 0's
    face and returns inside track 1 (an obstacle passing through it), the other only track
    0's face; returns on track 1's face only are not inside it."""
    from services.tracking.tracks import track_dtype

    tab = np.zeros(2, track_dtype(1))
    tab["score"] = -1.0
    tab["size"] = [[2.0, 1.0], [2.0, 1.0]]
    tab["radius"] = 0.5 * np.hypot(2.0, 1.0)
    xp = np.array([[0.0, 10.0], [3.0, 10.0]])
    face = np.stack([np.linspace(-1, 1, 9), np.full(9, 9.5)], 1)
    through = np.concatenate([face, np.stack([np.linspace(2.5, 3.5, 5), np.full(5, 10.0)], 1)])
    along = np.concatenate([face, np.stack([np.linspace(2.5, 3.5, 5), np.full(5, 9.5)], 1)])
    dets = _dets([through, face, along])
    m = np.full(1, 0.05)
    assert crowded(tab, np.array([0]), np.array([0]), dets, xp, m).tolist() == [True]
    assert crowded(tab, np.array([0]), np.array([1]), dets, xp, m).tolist() == [False]
    assert crowded(tab, np.array([0]), np.array([2]), dets, xp, m).tolist() == [False]
    # its own outline does not count
    assert crowded(tab, np.array([1]), np.array([0]), dets, xp, m).tolist() == [False]
