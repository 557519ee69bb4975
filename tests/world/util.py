"""Helpers for the world tests: small scenarios built in code, a free-space check."""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage

from shared.geometry import box_sdf
from shared.scenario import ResolvedWorld, Scenario, scenario_from_dict

BASE: dict[str, Any] = {
    "name": "t",
    "bounds": {"xmin": 0, "xmax": 100, "ymin": 0, "ymax": 100},
    "dt": 0.1,
    "time_limit": 60.0,
    "goal_tolerance": 2.0,
    "robot": {"start": [10.0, 50.0], "radius": 1.0, "max_speed": 5.0},
    "target": {"at": [90.0, 50.0]},
}


def scenario_dict(**over: Any) -> dict[str, Any]:
    d = copy.deepcopy(BASE)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


def make_scenario(**over: Any) -> Scenario:
    return scenario_from_dict(scenario_dict(**over), "test.yaml")


def write_scenario(path: Path, **over: Any) -> Path:
    path.write_text(yaml.safe_dump(scenario_dict(**over), sort_keys=False))
    return path


def _circle_gap(P: np.ndarray, c: np.ndarray, rad: np.ndarray, r: float) -> np.ndarray:
    """Distance (P,) from points to the nearest circle surface where it is below ``r``
    (else ``r``): only circles whose centre is within r + max radius can be that close."""
    from scipy.spatial import cKDTree

    out = np.full(len(P), float(r))
    pairs = cKDTree(P).sparse_distance_matrix(cKDTree(c), r + float(rad.max()),
                                              output_type="ndarray")
    if len(pairs):
        np.minimum.at(out, pairs["i"], pairs["v"] - rad[pairs["j"]])
    return out


def static_free_space_connects(world: ResolvedWorld, h: float = 0.5) -> bool:
    """Grid check (cells of h length units): is the robot's start connected to the
    target's start through cells where the robot disc touches no static obstacle nor wall?"""
    sc = world.scenario
    b, r = sc.bounds, sc.robot.radius
    xs = np.arange(b.xmin + h / 2, b.xmax, h)
    ys = np.arange(b.ymin + h / 2, b.ymax, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    P = np.c_[X.ravel(), Y.ravel()]
    d = np.minimum.reduce([P[:, 0] - b.xmin, b.xmax - P[:, 0], P[:, 1] - b.ymin, b.ymax - P[:, 1]])
    st = [o for o in world.obstacles if not o.moving]
    circ = [o for o in st if o.shape == "circle"]
    rect = [o for o in st if o.shape == "rect"]
    if circ:
        d = np.minimum(d, _circle_gap(P, np.array([o.start for o in circ]),
                                      np.array([o.radius for o in circ]), r))
    if rect:
        d = np.minimum(d, box_sdf(P, [o.start for o in rect],
                                  [(o.width / 2, o.height / 2) for o in rect],
                                  [o.theta for o in rect]).min(1))
    free = (d >= r).reshape(X.shape)
    labels, _ = ndimage.label(free)

    def cell(p):
        return int((p[0] - b.xmin) / h), int((p[1] - b.ymin) / h)

    a, z = labels[cell(sc.robot.start)], labels[cell(world.target.start)]
    return bool(a != 0 and a == z)
