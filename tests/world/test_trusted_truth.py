"""WorldCore.truth builds its obstacles without re-validation (``shared.trusted``): the
message equals, field for field and in its encoded bytes, the one pydantic validates; a
world whose fields the schema would refuse still raises the schema's error."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from services.world.core import WorldCore
from shared import codec
from shared.messages import ObstacleTruth, WorldTruth
from shared.scenario import load_scenario
from shared.topics import TRUTH

from ..conftest import SCENARIOS


def validated(truth: WorldTruth) -> WorldTruth:
    return WorldTruth.model_validate(truth.model_dump())


@pytest.mark.parametrize("name", ["dynamic45", "mixed20-15", "crowd-crossing"])
def test_trusted_truth_is_the_validated_truth(name):
    core = WorldCore(load_scenario(SCENARIOS / f"{name}.yaml"), seed=2)
    assert core._static_valid
    for _ in range(5):
        t = core.truth()
        ref = validated(t)
        assert t == ref and t.model_dump() == ref.model_dump()
        assert codec.encode(t) == codec.encode(ref)
        assert codec.decode(TRUTH, codec.encode(t)) == ref
        assert all(type(o) is ObstacleTruth and o.model_fields_set == ref.obstacles[0].model_fields_set
                   for o in t.obstacles)
        core.step(0.0, 0.0)


def test_non_finite_or_invalid_obstacles_take_the_validated_path():
    core = WorldCore(load_scenario(SCENARIOS / "dynamic45.yaml"), seed=1)
    core.obs_p = core.obs_p.copy()
    core.obs_p[0, 0] = math.nan
    with pytest.raises(ValidationError):
        core.truth()
    core.reset()
    core._obs_static[0]["radius"] = -1.0                               # a schema violation
    core._static_valid = False
    with pytest.raises(ValidationError):
        core.truth()
    assert np.isfinite(core.obs_p).all()


def _same_as_validated(msg, given_keys=None):
    """msg equals the message pydantic validates from its own set fields (parts too)."""
    cls = type(msg)
    given = {k: getattr(msg, k) for k in msg.model_fields_set}
    given = {k: (type(v).model_validate(v.model_dump()) if hasattr(v, "model_dump") else v)
             for k, v in given.items()}
    ref = cls(**given)
    assert msg == ref and msg.model_dump() == ref.model_dump()
    assert msg.model_fields_set == ref.model_fields_set
    assert codec.encode(msg) == codec.encode(ref)
    if given_keys is not None:
        assert set(given) == given_keys


@pytest.mark.parametrize("name", ["dynamic45", "dynamic-target", "tiny-unicycle"])
def test_every_world_message_is_the_validated_one(name):
    """Truth (with its robot and target parts), odometry, target and clock: built trusted
    (holonomic) or validated (unicycle odometry), equal to pydantic's in fields, set
    fields and bytes, over a driven episode."""
    if name == "tiny-unicycle":
        sc = load_scenario(SCENARIOS / "dynamic45.yaml")
        sc = sc.model_copy(update={"robot": sc.robot.model_copy(update={"drive": "unicycle"})})
    else:
        sc = load_scenario(SCENARIOS / f"{name}.yaml")
    core = WorldCore(sc, seed=5)
    assert core._plain
    for k in range(8):
        t = core.truth()
        _same_as_validated(t, {"stamp", "seq", "unit", "bounds", "robot", "target", "obstacles",
                               "status"})
        _same_as_validated(t.robot)
        _same_as_validated(t.target)
        _same_as_validated(core.odom())
        _same_as_validated(core.target(), {"stamp", "seq", "x", "y", "vx", "vy", "tolerance"})
        _same_as_validated(core.clock("lockstep"), {"stamp", "seq", "dt", "mode"})
        core.step(0.7 * core.max_speed, -0.4 * core.max_speed)


def test_a_non_finite_robot_state_takes_the_validated_path():
    core = WorldCore(load_scenario(SCENARIOS / "dynamic45.yaml"), seed=1)
    core.p = np.array([math.nan, 1.0])
    for make in (core.truth, core.odom):
        with pytest.raises(ValidationError):
            make()
    core.reset()
    core.tgt_p = np.array([math.inf, 1.0])
    with pytest.raises(ValidationError):
        core.target()
