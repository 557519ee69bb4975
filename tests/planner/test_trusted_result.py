"""The GOA planner's command and plan_debug are built without re-validation
(``shared.trusted``): equal, field for field and in their encoded bytes, to the validated
messages, in every mode; a value the schema refuses still raises its error."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from services.planner.base import PlannerParams
from services.planner.core import GOAPlanner
from shared import codec
from shared.messages import PlanDebug, VelocityCommand
from shared.topics import CMD, PLAN_DEBUG

from . import sim


def same_message(msg, cls, topic) -> bool:
    ref = cls.model_validate(msg.model_dump())
    return (msg == ref and type(msg) is cls and codec.encode(msg) == codec.encode(ref)
            and codec.decode(topic, codec.encode(msg)) == ref)


def test_every_mode_of_an_episode_gives_the_validated_messages():
    obs, start, goal = sim.trap("u")
    pl = GOAPlanner(PlannerParams())
    modes = set()
    seen = []
    real = pl._result

    def check(*a, **kw):
        res = real(*a, **kw)
        seen.append(res)
        return res

    pl._result = check
    sim.run(pl, obs, start, goal, steps=60)
    for res in seen:
        assert same_message(res.cmd, VelocityCommand, CMD)
        assert same_message(res.debug, PlanDebug, PLAN_DEBUG)
        modes.add(res.debug.mode)
    assert {"straight", "optimised"} & modes and len(seen) == 60


def test_inf_fitness_is_kept_and_a_bad_value_raises_the_schema_error():
    pl = GOAPlanner(PlannerParams())
    od = sim.odom((1.0, 2.0), 4, 0.4)
    res = pl._result(0.4, od, "optimised", np.array([1.0, 0.0]), swarm=np.zeros((3, 2)),
                     fitness=np.array([1.0, np.inf, 2.0]), chosen=np.array([1.1, 2.0]), best=1.0)
    assert same_message(res.debug, PlanDebug, PLAN_DEBUG) and math.isinf(res.debug.fitness[1])
    with pytest.raises(ValidationError):
        pl._result(0.4, od, "optimised", np.array([math.nan, 0.0]))
