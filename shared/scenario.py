"""Scenario files: the world a run takes place in (YAML, validated by pydantic).

Lengths in the scenario's unit (the paper's scenarios: cm), times in s, angles in degrees
where the field name says ``_deg``, else radians.
"""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SensorSpec(Strict):
    """The simulated 2D laser (also the default for the tracker's expectations)."""

    beams: int = Field(360, ge=1, le=100_000, description="beams per scan")
    fov_deg: float = Field(360.0, gt=0.0, le=360.0, description="field of view, degrees, centred on the heading")
    range_min: float = Field(0.5, ge=0.0, description="minimum range, length unit")
    range_max: float = Field(25.0, gt=0.0, description="maximum range, length unit")
    noise_std: float = Field(0.0, ge=0.0, description="range noise std as a fraction of the range (0.01 = 1 %)")
    noise_std_abs: float = Field(0.0, ge=0.0, description="additive range noise std, length unit")
    dropout: float = Field(0.0, ge=0.0, le=1.0, description="probability a beam returns nothing")
    rate_hz: float | None = Field(None, gt=0.0, description="scans per second; None = one per world step")

# The world helper extends this module with the Scenario model (bounds, robot, target,
# obstacles, motion models, populations, sensor: SensorSpec) and load_scenario().
