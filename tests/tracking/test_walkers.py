"""Walkers and walls: the wall gate of the association, the blobs of the walker check,
and the check on the real demo recording (people walking past a stationary laser)."""
from __future__ import annotations

from itertools import islice

import numpy as np
import pytest

from services.tracking.association import associate, on_walls
from services.tracking.replay import iter_bag_scans
from services.tracking.tracks import track_dtype
from services.tracking.walkers import blobs, check_walkers, link_gate, onset
from tests.conftest import data_path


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
    # 360 scans (36 s), walls in view. The check's walkers (links no faster than a person
    # walks, first sight = the start of walking): 19; measured 16 of 19 a confirmed moving
    # track within 0.5 s (M-of-N confirmation, the default; with continued tracks 19 of
    # 19, consecutive hits 15 of 19), 99-100 % of the wall samples static.
    # docs/tracking.md, "Figures of this version: M-of-N confirmation"
    r = check_walkers(islice(iter_bag_scans(bag, "/scan"), 640, 1000))
    assert r["scans"] == 360 and r["walkers"] >= 15
    assert r["wall_samples"] > 300 and r["wall_static_fraction"] >= 0.97
    assert r["moving_within_share"] >= 0.8
    for w in r["per_walker"]:
        assert w["time_to_moving_s"] is None or 0.0 <= w["time_to_moving_s"] <= 0.5 + 1e-6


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
