"""Walkers and walls: the wall gate of the association, the blobs of the walker check,
its static structure (a wall cut by a passer-by's shadow), and the check on the real demo
recording (people walking past a stationary laser)."""
from __future__ import annotations

import numpy as np
import pytest

from services.tracking.association import associate, on_walls
from services.tracking.replay import iter_bag_scans
from services.tracking.tracks import track_dtype
from services.tracking.segmentation import ScanView, scan_points
from services.tracking.walkers import (Background, WalkerCheck, blobs, cell_keys, check_walkers,
                                       key_centres, link_gate, onset, structure)
from tests.conftest import data_path
from tests.tracking.synth import Box, Circle, make_scan


def wall_table(length=3.0, thick=0.1, theta=0.0) -> np.ndarray:
    tab = np.zeros(2, track_dtype(3))
    tab["score"] = [-1.0, 1.0]            # a box (the wall) and a circle
    tab["size"] = [[length, thick], [0.2, 0.2]]
    tab["radius"] = [0.5 * np.hypot(length, thick), 0.1]
    tab["theta"] = [theta, 0.0]
    tab["x"][0, :2] = [0.0, 0.0]
    tab["x"][1, :2] = [0.5, 0.3]
    return tab


def test_a_wall_takes_only_detections_on_it():
    tab = wall_table(theta=np.pi / 2)     # along y
    z = np.array([[0.02, 0.8], [0.13, 0.8]])  # on the wall; a leg 0.13 m in front of it
    R = np.repeat((0.02 ** 2 * np.eye(2))[None], 2, axis=0)
    ok = on_walls(tab, z, R, large_extent=1.0)
    assert ok[0].tolist() == [True, False]
    assert ok[1].all()                    # the small circle is no wall: no restriction
    # the association then leaves the person to another track (or a new one)
    P = np.repeat((0.05 ** 2 * np.eye(2))[None], 1, axis=0)
    ext = np.array([3.0])
    res = associate(tab["x"][:1, :2] + [[0.0, 0.8]], P, ext, np.zeros((1, 2, 2)), z[1:], R[1:],
                    np.array([0.2]), 13.82, 0.5, allowed=ok[:1, 1:])
    assert res.pairs == [] and res.unassigned_dets == [0]
    res = associate(tab["x"][:1, :2] + [[0.0, 0.8]], P, ext, np.zeros((1, 2, 2)), z[1:], R[1:],
                    np.array([0.2]), 13.82, 0.5)
    assert res.pairs == [(0, 0)]          # without the gate the wall took the person


def test_a_thick_box_is_not_a_wall():
    tab = wall_table(length=1.5, thick=1.0)
    z = np.array([[0.0, 0.45]])
    assert on_walls(tab, z, (0.02 ** 2 * np.eye(2))[None], large_extent=1.0).all()


def test_blobs_join_the_two_legs_of_a_person():
    c = np.array([[0.0, 0.0], [0.3, 0.0], [2.0, 0.0], [5.0, 5.0]])
    ext = np.array([0.1, 0.1, 0.1, 2.0])    # the last one is a wall
    b = blobs(c, ext, person=0.6, pair=0.5)
    assert sorted(map(tuple, np.round(b, 3))) == [(0.15, 0.0), (2.0, 0.0)]


def test_walkers_of_the_demo_recording_are_moving_and_walls_static():
    bag = data_path("leg_tracker_demo", "demo_stationary_simple_environment.bag")
    # the whole recording (1265 scans, 126 s). The check's walkers (no static structure,
    # links no faster than a person walks, first sight = the start of walking): 42;
    # measured 41 of 42 a confirmed moving track within 0.5 s (the late one is a walker
    # coming straight at the laser whose visible leg stands 0.5 s: docs/tracking.md, "The
    # demo's late walkers"), every wall sample static, 93 % of the samples of tracks on
    # static structure (pieces of the furniture) static (92 % with fs_dropout_beams=0).
    # The check before (every detection a possible person): 47 of 51, 3 of the 4 late
    # ones pieces of furniture.
    r = check_walkers(iter_bag_scans(bag, "/scan"))
    assert r["scans"] == 1265 and r["walkers"] >= 38
    assert r["wall_samples"] > 2000 and r["wall_static_fraction"] >= 0.99
    assert r["structure_samples"] > 5000 and r["structure_static_fraction"] >= 0.9
    assert r["moving_within"] >= r["walkers"] - 2
    for w in r["per_walker"]:
        assert w["time_to_moving_s"] is None or 0.0 <= w["time_to_moving_s"] <= 0.5 + 1e-6
        assert w["first_moving_s"] is None or w["first_moving_s"] >= 0.0


def passer_by_scans(scale: float = 1.0, unit: str = "m", scans: int = 60):
    """A stationary laser (180 degrees, 512 beams, 10 Hz, range 5.6 m) and a wall 2 m long
    at x = 4.5 m; a person (a disc of radius 0.12 m) walks across at x = 2 m at 1 m/s, its
    shadow sliding along the wall at 2.25 m/s and cutting it in two."""
    wall = Box(4.5 * scale, 0.0, 0.05 * scale, 2.0 * scale)
    out = []
    for k in range(scans):
        t = 0.1 * k
        person = Circle(2.0 * scale, (-3.0 + 1.0 * t) * scale, 0.12 * scale)
        sc = make_scan([wall, person], stamp=t, seq=k, beams=512, fov_deg=180.0,
                       range_max=5.6 * scale)
        out.append(sc.model_copy(update={"unit": unit}))
    return out


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_a_wall_behind_a_passer_by_is_structure_and_the_passer_by_is_not(scale, unit):
    scans = passer_by_scans(scale, unit)
    bg = Background(0.1 * scale)
    for sc in scans:
        pts = scan_points(sc)
        bg.add(pts.xy, ScanView.of_points(pts, sc))
    cells, share = bg.shares()
    c = key_centres(cells, 0.1 * scale)
    on_wall = np.abs(c[:, 0] - 4.5 * scale) < 0.2 * scale
    # every wall cell was hit whenever the laser saw it (its shadow is not seen, not free)
    assert on_wall.sum() >= 15 and share[on_wall].min() >= 0.9
    # the person's cells: hit in a few of the scans that saw them
    assert (~on_wall).sum() >= 20 and share[~on_wall].max() <= 0.2
    # a scan with the shadow on the wall: the wall's two pieces are structure, the person not
    sc = scans[30]
    pts = scan_points(sc)
    wall_side = pts.xy[:, 0] > 3.0 * scale
    lab = wall_side.astype(np.intp)
    st = structure(cell_keys(pts.xy, 0.1 * scale), lab, 2, cells, share, 0.25)
    assert st.tolist() == [False, True]
    gap = np.diff(np.sort(pts.xy[wall_side, 1]))
    assert gap.max() > 0.3 * scale          # the shadow cut the wall
    # a long recording: every 4th scan of the 60 kept (16 at most), the same verdicts
    few = Background(0.1 * scale, max_views=16)
    for sc in scans:
        pts = scan_points(sc)
        few.add(pts.xy, ScanView.of_points(pts, sc))
    assert few.stride == 4 and len(few._views) <= 16
    cells4, share4 = few.shares()
    wall4 = np.abs(key_centres(cells4, 0.1 * scale)[:, 0] - 4.5 * scale) < 0.2 * scale
    assert share4[wall4].min() >= 0.9 and share4[~wall4].max() <= 0.25


@pytest.mark.parametrize("scale, unit", [(1.0, "m"), (100.0, "cm")])
def test_the_walker_check_finds_the_passer_by_and_no_piece_of_the_wall(scale, unit):
    r = check_walkers(passer_by_scans(scale, unit))
    assert r["walkers"] == 1
    w = r["per_walker"][0]
    assert abs(w["x"] - 2.0 * scale) < 0.2 * scale
    assert r["structure_samples"] > 0 and r["structure_static_fraction"] == 1.0
    # nothing is structure with background_share above 1 (the check before)
    r0 = check_walkers(passer_by_scans(scale, unit), chk=WalkerCheck(background_share=np.inf))
    assert r0["structure_samples"] == 0 and r0["walkers"] >= 1


def test_a_walker_starts_when_it_starts_walking():
    # stands 1 s at the origin (centre jitter 2 cm), then walks at 1.2 m/s along x
    t = np.round(np.arange(0.0, 2.5, 0.1), 3)
    x = np.where(t < 1.0, 0.02 * (-1.0) ** np.arange(t.size), 1.2 * (t - 1.0))
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    i = onset(t, xy, within_s=0.5, dist=0.25)
    # the first blob from which it gets farther than 0.25 m within 0.5 s: t = 0.7 (at
    # -0.02 m; at 1.2 s it is 0.24 m on), within 0.5 s before it starts
    assert t[i] == pytest.approx(0.7)
    assert onset(t[:10], xy[:10], within_s=0.5, dist=0.25) is None   # never walks
    # the same in centimetres
    assert onset(t, 100.0 * xy, within_s=0.5, dist=25.0) == i


def test_a_path_does_not_jump_to_a_passer_by_after_a_gap():
    last = np.array([[0.0, 0.0], [0.0, 0.0]])
    gap, since = np.array([1.0, 6.0]), np.array([0.1, 0.6])
    b = np.array([[0.45, 0.0], [2.0, 0.0]])
    for s in (1.0, 100.0):   # m and cm
        d, ok = link_gate(s * last, gap, since, s * b, 0.5 * s, 0.25 * s, 2.5 * s)
        # one scan on: 0.45 m is a step (limit 0.5); 0.6 s on: 2 m is no walk (limit 1.75)
        assert ok.tolist() == [[True, False], [True, False]]
        # the gate before (0.5 m per scan unseen) let the path jump the 2 m
        assert (d <= 0.5 * s * gap[:, None]).tolist() == [[True, False], [True, True]]
