"""SensingCore.scan builds its LaserScan without re-validation (``shared.trusted``): the
message equals, field for field, in its set fields and in its encoded bytes, the one
pydantic validates, over scans of the paper's scenarios in cm and a scene in m; values the
schema would refuse still raise its error."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from services.sensing.core import SensingCore
from services.world.core import WorldCore
from shared import codec
from shared.messages import LaserScan, Pose2D
from shared.scenario import load_scenario
from shared.topics import SCAN

from ..conftest import SCENARIOS


@pytest.mark.parametrize("name", ["static30", "mixed20-15", "crowd-crossing"])
def test_trusted_scan_is_the_validated_scan(name):
    world = WorldCore(load_scenario(SCENARIOS / f"{name}.yaml"), seed=3)
    sensing = SensingCore(world.scenario.sensor, seed=3, heading=0.25)
    for _ in range(6):
        scan = sensing.scan(world.truth())
        given = {k: getattr(scan, k) for k in scan.model_fields_set}
        ref = LaserScan(**{**given, "pose": Pose2D(**scan.pose.model_dump())})
        assert set(given) == {"stamp", "seq", "frame_id", "angle_min", "angle_max", "angle_increment",
                              "time_increment", "scan_time", "range_min", "range_max", "ranges",
                              "pose", "unit"}                    # what the validated build gave
        assert type(scan.pose) is Pose2D and scan == ref and scan.model_dump() == ref.model_dump()
        assert scan.model_fields_set == ref.model_fields_set
        assert codec.encode(scan) == codec.encode(ref)
        assert codec.decode(SCAN, codec.encode(scan)) == ref
        assert np.isinf(scan.ranges).any() and min(scan.ranges) >= 0.0
        world.step(world.max_speed, -0.5 * world.max_speed)


def test_values_the_schema_refuses_take_the_validated_path():
    world = WorldCore(load_scenario(SCENARIOS / "static30.yaml"), seed=1)
    sensing = SensingCore(world.scenario.sensor, seed=1)
    truth = world.truth()
    truth.robot.x = float("nan")                      # an unvalidated object: not finite
    with pytest.raises(ValidationError):
        sensing.scan(truth)
