"""A track's remembered extent holds only its own obstacle (ownership.py): grown while two
obstacles were one cluster, it is cut back after the split; a cluster that holds another
track does not grow it."""
from __future__ import annotations

import numpy as np
import pytest

from services.tracking.core import TrackingCore
from services.tracking.ownership import crowded
from tests.tracking.reference_ownership import free_in_view, inside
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


def _convoy(scale: float, own: bool, steps: int = 36):
    """Box A (3 x 2.7) and box B (4 x 2.8) side by side, 0.3 apart, drive toward the
    sensor at 1.5 per s (their front faces one cluster); after 2 s B veers away at 2 per s
    across. Returns (A's x, B's x, the confirmed tracks (x, length, vx)) of the last scan,
    lengths in the scene's unit / scale; the tracker's defaults but ``own_extent`` and
    the stop mode (off: A's flat front face is fitted as a large circle in some scans, box
    in others, and the circles feed a second track inside A; with the stop mode that track
    holds still at A's centre instead of drifting off it, and A has two tracks: the
    circle fits, not the extents, docs/tracking.md "Movers that stop")."""
    s = scale
    rng = stream_rng(5, "test.ownership.convoy")
    core = TrackingCore(cm_params(own_extent=own, robot_radius=1.5 * s, robot_max_speed=5.0 * s,
                                  stop_model=False))
    for k in range(steps):
        t = 0.1 * k
        y = -6.0 + 1.5 * t
        bx = 3.8 + 2.0 * max(0.0, t - 2.0)
        shapes = [Box(0.0, y * s, 3 * s, 2.7 * s), Box(bx * s, y * s, 4 * s, 2.8 * s)]
        scan = make_scan(shapes, pose=(1.9 * s, 12 * s, -np.pi / 2), stamp=t, seq=k,
                         beams=540, fov_deg=270, noise=0.01, rng=rng)
        res = core.step(scan)
    return 0.0, bx, [(o.x / s, o.length / s, o.vx / s) for o in res.obstacles.obstacles
                     if o.confirmed]


def _each_its_own(ax: float, bx: float, tracks) -> bool:
    """Exactly one confirmed track across at each box (within 0.5), of its own length
    (within 30 %), B's moving away (vx > 1)."""
    for x, length, vx_min in ((ax, 3.0, -np.inf), (bx, 4.0, 1.0)):
        near = [t for t in tracks if abs(t[0] - x) < 0.5]
        if len(near) != 1 or near[0][1] >= 1.3 * length or near[0][2] <= vx_min:
            return False
    return True


@pytest.mark.parametrize("unit", SCALES)
def test_two_movers_close_then_apart_give_two_tracks_again(unit):
    """Two boxes driving side by side are one cluster for 2 s; 1.5 s after they part, each
    has its own confirmed track: at its own place across, of its own length, B's moving
    away. Before (``own_extent`` off, the earlier default) the track of both went on with
    one of them, 5.8 long, or A had no track (the traced dynamic45 seed 20 collision: a
    box inside its neighbour's track)."""
    assert _each_its_own(*_convoy(SCALES[unit], True))
    assert not _each_its_own(*_convoy(SCALES[unit], False))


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


def _near_face_pair(scale: float, moving: bool):
    """A box track (5.6 x 2.8 along x, centre (12, 2)) seen from the origin: its near face
    (x = 9.2) whole across and half of a long side, the far end hidden (the detection's
    hidden-end R along x). The prediction lags 0.5 behind along x (the box reversed).
    Returns the measured centre and R (``extent_kernel.boxes``), in the scene's unit /
    scale."""
    from services.tracking import extent_kernel as ek
    s = scale
    p = cm_params(robot_radius=1.5 * s, robot_max_speed=5.0 * s).track_params()
    face = np.stack([np.full(8, 9.2), np.linspace(0.6, 3.4, 8)], 1)
    side = np.stack([np.linspace(9.6, 12.0, 5), np.full(5, 0.6)], 1)
    xy = np.concatenate([face, side]) * s
    zc = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    R_occ = np.diag([2.8 ** 2, 0.0])[None] * s * s
    z, R, *_ = ek.boxes(
        np.zeros(1), np.array([[5.6, 2.8]]) * s, np.zeros(1, bool), np.zeros(1),
        np.array([2.8 * s]), np.array([2.8 * s]), zc[None], np.array([[11.5, 2.0]]) * s,
        np.array([[11.5, 2.0]]) * s, np.zeros(2), xy, np.zeros(1, np.intp),
        np.array([xy.shape[0]]), np.array([0.05 * s]), np.ones(1, bool),
        np.array([moving]), R_occ, p.large_extent, p.large_angle_rad, p.theta_alpha,
        p.extent_alpha, p.thin_frac, p.face_frac, p.partial_k, p.depth_k, p.extent_decay,
        p.anchor_movers)
    return z[0] / s, R[0] / (s * s)


@pytest.mark.parametrize("unit", SCALES)
def test_a_mover_seen_by_its_near_face_is_placed_by_it(unit):
    """A moving box seen by its whole near face, its far end hidden: the centre along its
    length is the face plus half the remembered length, with no hidden-end R along it
    (before: the point nearest the prediction within the slack, R std 2.8 along it, so a
    box reversing toward the robot kept its old velocity: mixed20-15 seed 49). A static
    one keeps the prediction (its motion cannot be lost)."""
    z, R = _near_face_pair(SCALES[unit], True)
    assert abs(z[0] - 12.0) < 0.1 and np.sqrt(R[0, 0]) < 0.5
    z, R = _near_face_pair(SCALES[unit], False)
    assert abs(z[0] - 11.5) < 0.1 and np.sqrt(R[0, 0]) > 2.0


def _grown_pair(scale: float, moving: bool, anchor: bool) -> tuple[np.ndarray, np.ndarray]:
    """A 5.6 x 2.8 box track predicted at (11.5, 2.0) (its near end at x = 8.7, seen from
    the origin) whose cluster runs 3 beyond its far end along its length (a neighbour
    merged in, or a part of it revealed): its near face, its near end's face and the
    neighbour's face on the same line. Returns the measured centre and the state shift
    (``extent_kernel.boxes``), in the scene's unit / scale."""
    from services.tracking import extent_kernel as ek
    s = scale
    p = cm_params(robot_radius=1.5 * s, robot_max_speed=5.0 * s).track_params()
    face = np.stack([np.linspace(8.7, 17.3, 30), np.full(30, 0.6)], 1)
    end = np.stack([np.full(8, 8.7), np.linspace(0.9, 3.4, 8)], 1)
    xy = np.concatenate([face, end]) * s
    zc = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    z, _R, shift, *_ = ek.boxes(
        np.zeros(1), np.array([[5.6, 2.8]]) * s, np.zeros(1, bool), np.zeros(1),
        np.array([8.6 * s]), np.array([2.8 * s]), zc[None], np.array([[11.5, 2.0]]) * s,
        np.array([[11.5, 2.0]]) * s, np.zeros(2), xy, np.zeros(1, np.intp),
        np.array([xy.shape[0]]), np.array([0.05 * s]), np.zeros(1, bool),
        np.array([moving]), np.zeros((1, 2, 2)), p.large_extent, p.large_angle_rad,
        p.theta_alpha, p.extent_alpha, p.thin_frac, p.face_frac, p.partial_k, p.depth_k,
        p.extent_decay, anchor)
    return z[0] / s, shift[0] / s


@pytest.mark.parametrize("unit", SCALES)
def test_a_mover_whose_cluster_runs_beyond_one_end_is_measured_from_the_other(unit):
    """A moving box whose cluster extends 3 beyond its predicted far end, the near end
    where predicted: its centre along the length is the near end plus half the side,
    which grows by extent_alpha of the excess (0.6) while the state moves with it (0.3):
    nothing of the excess is read as motion (``anchor_movers``). Before (off): the
    visible centre, 1.5 ahead of the prediction, the filter's innovation. A static track
    takes the union (a hidden part revealed), as before."""
    z, shift = _grown_pair(SCALES[unit], True, True)
    assert shift[0] == pytest.approx(0.3, abs=0.02) and abs(shift[1]) < 1e-9
    assert z[0] - (11.5 + shift[0]) == pytest.approx(0.0, abs=0.05)
    z, shift = _grown_pair(SCALES[unit], True, False)
    assert z[0] == pytest.approx(13.0, abs=0.05) and abs(shift[0]) < 1e-9
    z, shift = _grown_pair(SCALES[unit], False, True)
    assert shift[0] == pytest.approx(1.5, abs=0.05) and z[0] == pytest.approx(13.0, abs=0.05)


def test_near_pairs_are_every_return_within_reach():
    """``near_pairs`` (the ownership tests' pairs of returns and outlines, tested per
    detection first) finds exactly the (return, disc) pairs a test of every return
    against every disc finds."""
    from tests.tracking.reference_ownership import near_pairs
    rng = stream_rng(11, "test.ownership.pairs")
    k, n = 12, 40
    starts = np.arange(k) * n
    counts = np.full(k, n)
    centres = rng.uniform(-20, 20, (k, 2))
    xy = (centres[:, None, :] + rng.normal(0, 1.5, (k, n, 2))).reshape(-1, 2)
    e = np.zeros(0, np.intp)
    dets = Detections(centre=centres, is_circle=np.ones(k, bool), radius=np.ones(k),
                      length=np.ones(k), width=np.ones(k), theta=np.zeros(k),
                      rms=np.zeros(k), n=counts, range=np.ones(k), nearest=np.ones(k),
                      R=np.tile(np.eye(2), (k, 1, 1)), clusters=Clusters(e, starts, counts, e),
                      xy=xy, origin=np.zeros(2))
    disc = rng.uniform(-20, 20, (7, 2))
    reach = rng.uniform(1.0, 6.0, 7)
    pn, pk = near_pairs(dets, disc, reach)
    d2 = ((xy[:, None, :] - disc[None]) ** 2).sum(-1)
    brute = set(zip(*np.nonzero(d2 <= reach[None] ** 2)))
    assert set(zip(pn.tolist(), pk.tolist())) == {(int(a), int(b)) for a, b in brute}
    assert len(brute) > 20
