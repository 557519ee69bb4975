"""Walkers and walls: the wall gate of the association, the blobs of the walker check,
and the check on the real demo recording (people walking past a stationary laser)."""
from __future__ import annotations

from itertools import islice

import numpy as np
import pytest

from services.tracking.association import associate, on_walls
from services.tracking.replay import iter_bag_scans
from services.tracking.tracks import track_dtype
from services.tracking.walkers import blobs, check_walkers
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
    # 360 scans (36 s) with 27 walkers and walls in view; measured 22 of 27 walkers moving
    # within 0.5 s (before the merged clusters' update and the wall gate: 16), 98 % of the
    # wall samples static. With the own extents (default since) 17 of 27 and 100 %: three
    # of the window's 27 are static blobs whose path a passer-by continues, so its count
    # moves by 2-5 with small changes (docs/tracking.md, "The late demo walkers"); on the
    # whole recording 52 of 66 either way, walls 95.6 -> 99.5 % static
    r = check_walkers(islice(iter_bag_scans(bag, "/scan"), 640, 1000))
    assert r["scans"] == 360 and r["walkers"] >= 20
    assert r["wall_samples"] > 300 and r["wall_static_fraction"] >= 0.97
    assert r["moving_within_share"] >= 0.6
    for w in r["per_walker"]:
        assert w["time_to_moving_s"] is None or 0.0 <= w["time_to_moving_s"] <= 0.5 + 1e-6
