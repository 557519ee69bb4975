"""The world's obstacle geometry for the laser in process (``WorldCore.shapes``) is what
sensing reads from the truth message (``truth_shapes``): the same values in arrays of the
same layout, and the same scans, bit for bit."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.sensing.core import SensingCore, truth_shapes
from services.world.core import WorldCore
from shared import codec
from shared.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "deploy" / "scenarios"


def _same_arrays(a: np.ndarray, b: np.ndarray) -> bool:
    return (a.shape == b.shape and a.dtype == b.dtype and a.strides == b.strides
            and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b)))


@pytest.mark.parametrize("name", ["mixed20-15", "dynamic45", "static30"])
def test_shapes_and_scans_equal_those_of_the_truth(name):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    world = WorldCore(sc, 4)
    full = SensingCore(sc.sensor, seed=4)
    lean = SensingCore(sc.sensor, seed=4)
    kinds = set()
    for k in range(12):
        truth = world.truth()
        shapes = world.shapes()
        (c, r), (bc, bh, bt) = truth_shapes(truth)
        (c2, r2), (bc2, bh2, bt2) = shapes
        pairs = ((c, c2), (r, r2), (bc, bc2), (bh, bh2), (bt, bt2))
        assert all(_same_arrays(x, y) for x, y in pairs)
        kinds |= {"circle"} if len(r) else set()
        kinds |= {"rect"} if len(bt) else set()
        empty = world.truth(obstacles=False)
        assert empty.obstacles == [] and empty.robot == truth.robot and empty.seq == truth.seq
        a, b = full.scan(truth), lean.scan(empty, shapes)
        assert a is not None and codec.encode(a) == codec.encode(b)
        world.step(0.3 * sc.robot.max_speed, 0.1 * sc.robot.max_speed)
    assert kinds == {"circle", "rect"}


def test_no_shapes_where_the_truth_would_validate_its_obstacles():
    world = WorldCore(load_scenario(SCENARIOS / "dynamic45.yaml"), 1)
    world.obs_p = world.obs_p.copy()
    world.obs_p[0, 0] = np.nan
    assert world.shapes() is None
