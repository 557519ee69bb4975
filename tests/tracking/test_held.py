"""An obstacle seen inside the cluster of another keeps its own track (association.
merges_of): a moving box that brushes past a static circle (one cluster for about a
second) and parts from it; each is its own track throughout, and nothing is covered by
another's wrong shape. Also: a static track hidden for a while is not dragged into a
merged cluster far from where it stands."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import TrackingCore
from shared.seeding import stream_rng

from .synth import Box, Circle, cm_params, make_scan

# the same scene in the paper's cm (robot radius 1.5) and in metres (a 0.3 m robot: every
# length x 0.2)
SCALES = {"cm": 1.0, "m": 0.2}
CIRCLE = (12.0, 2.5, 2.0)          # static circle: x, y, r
BOX_V = (-2.0, 0.0)                # the box's velocity, per s


def _box_at(t: float) -> tuple[float, float]:
    """The moving box's centre at time t (5 x 2.5, axis-aligned, 0.05 below the circle):
    it drives under the circle toward the sensor; its near face (the only side seen) and
    the circle's lower arc are one cluster while the face passes under the circle."""
    return 24.0 + BOX_V[0] * t, -0.8 + BOX_V[1] * t


def _run(scale: float, steps: int = 75):
    """Per scan (10 Hz, sensor at (0, 0), 360 beams, 1 % range noise): the box's true
    centre and the published obstacles as (id, x, y, vx, vy, radius, motion, confirmed),
    lengths in the scene's unit / scale."""
    s = scale
    rng = stream_rng(7, "test.held")
    core = TrackingCore(cm_params(robot_radius=1.5 * s, robot_max_speed=5.0 * s))
    out = []
    for k in range(steps):
        t = 0.1 * k
        bx, by = _box_at(t)
        shapes = [Circle(CIRCLE[0] * s, CIRCLE[1] * s, CIRCLE[2] * s),
                  Box(bx * s, by * s, 5.0 * s, 2.5 * s)]
        scan = make_scan(shapes, pose=(0.0, 0.0, 0.0), stamp=t, seq=k,
                         range_max=25.0 * s, noise=0.01, rng=rng)
        res = core.step(scan)
        out.append(((bx, by), [(o.id, o.x / s, o.y / s, o.vx / s, o.vy / s, o.radius / s,
                                o.motion, o.confirmed) for o in res.obstacles.obstacles]))
    return out


def _off_box(x: float, y: float, bx: float, by: float) -> float:
    """Distance of (x, y) from the 5 x 2.5 box at (bx, by) (0 inside)."""
    return math.hypot(max(abs(x - bx) - 2.5, 0.0), max(abs(y - by) - 1.25, 0.0))


@pytest.mark.parametrize("unit", SCALES)
def test_a_box_brushing_past_a_static_circle_leaves_each_its_own_track(unit):
    """From 1 s on (both confirmed) to the end (2 s after they parted): the circle has
    one confirmed track, always the same id, static, within 0.5 of its centre and not
    larger than it (radius within 30 %); the box has one confirmed track, always the same
    other id, within 1 of the box (its near face is all that is seen) and no larger than
    it; 1.2 s after the parting it moves with the box's velocity (within 0.5 per s; it
    coasted through the merge, 2.4 s). Before, the circle's track was pulled into the cluster
    and took the box's place and id, the box's track went on with the circle's returns,
    and the circle got a new track (the traced comparison seed 44 collision: an obstacle
    inside its neighbour's track)."""
    runs = _run(SCALES[unit])
    cx, cy, cr = CIRCLE
    ids_c, ids_b = set(), set()
    for k in range(10, len(runs)):
        (bx, by), obs = runs[k]
        conf = [o for o in obs if o[7]]
        circle = [o for o in conf if math.hypot(o[1] - cx, o[2] - cy) < 0.5]
        assert len(circle) == 1, (k, obs)
        (cid, _, _, vx, vy, radius, motion, _), = circle
        assert motion == "static" and radius < 1.3 * cr and vx == vy == 0.0, (k, circle)
        ids_c.add(cid)
        box = [o for o in conf if o[0] != cid and _off_box(o[1], o[2], bx, by) < 1.0]
        assert len(box) == 1, (k, obs)
        assert box[0][5] < 1.3 * math.hypot(2.5, 1.25), (k, box)
        ids_b.add(box[0][0])
        if k >= 67:                     # 1.2 s after the parting (one cluster to 5.4 s)
            assert abs(box[0][3] - BOX_V[0]) < 0.5 and abs(box[0][4] - BOX_V[1]) < 0.5, (k, box)
    assert len(ids_c) == 1 and len(ids_b) == 1 and ids_c != ids_b


def _merge_scene(scale: float):
    """Three confirmed tracks: two moving circles (r 1, at (0, 0) and (1.5, 0)) whose
    returns are one cluster (paired with the first; the second gates it) and a static box
    (3 x 3 at (10, 0)) hidden for a while: its position std grown to 4, but where it was
    last seen is known to 0.1. The cluster's returns face a sensor at (-10, 0)."""
    from services.tracking.segmentation import Clusters, Detections
    from services.tracking.tracks import track_dtype
    s = scale
    tab = np.zeros(3, track_dtype(3))
    tab["id"] = [0, 1, 2]
    tab["confirmed"] = True
    tab["moving"] = [True, True, False]
    tab["score"] = [5.0, 5.0, -5.0]
    tab["radius"] = [s, s, math.hypot(1.5, 1.5) * s]
    tab["size"] = [[2 * s, 2 * s], [2 * s, 2 * s], [3 * s, 3 * s]]
    centres = np.array([[0.0, 0.0], [1.5, 0.0], [10.0, 0.0]]) * s
    tab["x"][:, :2] = centres
    tab["x_seen"] = centres
    tab["P"] = np.eye(4) * (0.1 * s) ** 2
    tab["P"][2, :2, :2] = np.eye(2) * (4.0 * s) ** 2
    tab["R_seen"] = np.eye(2) * (0.1 * s) ** 2
    a = np.linspace(2.2, 4.1, 12)                      # the near sides of both circles
    xy = np.concatenate([np.stack([np.cos(a), np.sin(a)], 1),
                         np.stack([1.5 + np.cos(a), np.sin(a)], 1)]) * s
    n = xy.shape[0]
    cl = Clusters(np.arange(n), np.array([0]), np.array([n]), np.zeros(n, np.intp))
    z = np.zeros(1)
    dets = Detections(np.array([[0.75 * s, 0.0]]), np.array([False]), np.array([1.8 * s]),
                      np.array([3.5 * s]), np.array([2.0 * s]), z, z, np.array([n]),
                      np.array([10.0 * s]), np.array([9.0 * s]), np.eye(2)[None] * (0.1 * s) ** 2,
                      cl, xy, np.array([-10.0 * s, 0.0]))
    ext_t = np.array([2.0, 2.0, 3.0]) * s
    return tab, dets, ext_t, np.array([3.5 * s]), centres


@pytest.mark.parametrize("unit", SCALES)
def test_a_static_track_is_a_cluster_member_only_where_it_stands(unit):
    """The merged cluster takes the second circle in (it gates it) but not the hidden
    static box 8 away: tested where it was last seen, its outline holds none of the
    cluster's returns, and its grown std does not make it gate. Without the rule (the
    coverage test at its prediction with its grown std, ``find_merges`` alone) the box is a
    member, and the group update pulled it to the cluster at the circles' speed (the
    traced comparison seed 44: a static track hidden for 2 s, dragged 16 robot radii, took
    another mover's detection later)."""
    from services.tracking.association import find_merges, merges_of
    tab, dets, ext_t, ext_d, x_pred = _merge_scene(SCALES[unit])
    gated = np.ones((3, 1), bool)
    rows, js = np.array([0]), np.array([0])
    mg, members, owner = merges_of(tab, gated, rows, js, dets, ext_t, ext_d, x_pred, 1.2)
    assert mg.tolist() == [True] and members.tolist() == [False, True, False]
    assert owner.tolist() == [-1, 0, -1]
    _, members_all, _ = find_merges(tab, gated, rows, js, dets, ext_t, ext_d, x_pred, 1.2)
    assert members_all.tolist() == [False, True, True]


@pytest.mark.parametrize("unit", SCALES)
def test_a_cluster_holding_a_static_tracks_surface_is_a_merge_whatever_the_sizes(unit):
    """A moving box's track (5 x 2.5 at (0, 0)) is paired with a cluster of its left face
    and the arc of a static circle (r 2 at (4.7, 3.3), its track left without a
    detection), 5.5 long: not larger than the box's track by ``merge_ratio`` (1.2), so
    ``find_merges`` alone sees no merge, the box's track grows over both and the circle's
    counts misses. ``merges_of``: the circle's returns lie on its outline and off the
    box's, so the cluster is a merge holding both (the traced comparison seed 44: a static
    circle inside a passing box's track for 12 scans, deleted after 5). A cluster whose
    returns all lie on its own track's outline is no merge, nor one holding a moving free
    track's surface (where a mover is, is a prediction: the kernel's gate decides)."""
    from services.tracking.association import find_merges, merges_of
    from services.tracking.segmentation import Clusters, Detections
    from services.tracking.tracks import track_dtype
    s = SCALES[unit]
    tab = np.zeros(2, track_dtype(3))
    tab["id"] = [0, 1]
    tab["confirmed"] = True
    tab["moving"] = [True, False]
    tab["score"] = [-5.0, 5.0]
    tab["radius"] = [math.hypot(2.5, 1.25) * s, 2.0 * s]
    tab["size"] = [[5.0 * s, 2.5 * s], [4.0 * s, 4.0 * s]]
    centres = np.array([[0.0, 0.0], [4.7, 3.3]]) * s
    tab["x"][:, :2] = centres
    tab["x_seen"] = centres
    tab["P"] = np.eye(4) * (0.1 * s) ** 2
    tab["R_seen"] = np.eye(2) * (0.1 * s) ** 2
    face = np.stack([np.full(12, -2.5), np.linspace(-1.2, 1.2, 12)], 1)
    a = np.linspace(2.6, 3.9, 8)                          # the circle's left, lower arc
    arc = np.stack([4.7 + 2.0 * np.cos(a), 3.3 + 2.0 * np.sin(a)], 1)

    def dets_of(xy):
        n = xy.shape[0]
        cl = Clusters(np.arange(n), np.array([0]), np.array([n]), np.zeros(n, np.intp))
        z = np.zeros(1)
        return Detections(xy.mean(axis=0, keepdims=True), np.array([False]),
                          np.array([3.0 * s]), np.array([5.5 * s]), np.array([5.0 * s]), z, z,
                          np.array([n]), np.array([10.0 * s]), np.array([8.0 * s]),
                          np.eye(2)[None] * (0.1 * s) ** 2, cl, xy, np.array([-10.0 * s, 0.0]))

    dets = dets_of(np.concatenate([face, arc]) * s)
    ext_t, ext_d = np.array([5.0, 4.0]) * s, np.array([5.5 * s])
    gated = np.array([[True], [False]])
    rows, js = np.array([0]), np.array([0])
    mg, _, _ = find_merges(tab, gated, rows, js, dets, ext_t, ext_d, centres, 1.2)
    assert mg.tolist() == [False]
    mg, members, owner = merges_of(tab, gated, rows, js, dets, ext_t, ext_d, centres, 1.2)
    assert mg.tolist() == [True] and members.tolist() == [False, True]
    assert owner.tolist() == [-1, 0]
    mg, members, _ = merges_of(tab, gated, rows, js, dets_of(face * s), ext_t, ext_d,
                               centres, 1.2)
    assert mg.tolist() == [False] and not members.any()
    tab["moving"][1] = True                   # a moving free track: only where it gates
    mg, members, _ = merges_of(tab, gated, rows, js, dets, ext_t, ext_d, centres, 1.2)
    assert mg.tolist() == [False] and not members.any()
