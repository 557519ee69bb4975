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
