"""The one registry of goanav topics: key expression, message model, schema version and
publication settings. Nothing outside this module spells a key string.

    from shared.topics import TOPICS, SCAN
    SCAN.key("r1")   # -> "goanav/r1/scan"
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel

from . import messages as m

DEFAULT_ROBOT = "r1"
PREFIX = "goanav"

Reliability = Literal["block", "drop"]


@dataclass(frozen=True)
class Topic:
    """One topic. ``template`` may contain ``{robot}``."""

    name: str
    template: str
    model: type[BaseModel]
    congestion: Reliability = "drop"  # "block": never dropped under load (commands, events)
    priority: Literal["real_time", "interactive_high", "data", "background"] = "data"
    express: bool = False
    doc: str = ""
    schema_version: int = m.SCHEMA_VERSION

    def key(self, robot: str = DEFAULT_ROBOT) -> str:
        if "/" in robot or "*" in robot or not robot:
            raise ValueError(f"robot id {robot!r} must be a non-empty key chunk")
        return self.template.format(robot=robot)

    def wildcard(self) -> str:
        """Key expression matching this topic for every robot."""
        return self.template.format(robot="*")


CLOCK = Topic("clock", f"{PREFIX}/clock", m.Clock, doc="simulation time, one per world step")
TRUTH = Topic("truth", f"{PREFIX}/world/truth", m.WorldTruth,
              doc="full world state: sensing, viewers and metrics only")
ODOM = Topic("odom", f"{PREFIX}/{{robot}}/odom", m.Odometry, doc="robot state from its base")
SCAN = Topic("scan", f"{PREFIX}/{{robot}}/scan", m.LaserScan, doc="2D laser scan + sensor pose")
TARGET = Topic("target", f"{PREFIX}/{{robot}}/target", m.Target, doc="goal position")
OBSTACLES = Topic("obstacles", f"{PREFIX}/{{robot}}/obstacles", m.ObstacleList,
                  doc="tracked obstacles, one message per scan")
RINGS = Topic("rings", f"{PREFIX}/{{robot}}/rings", m.RingSensorState,
              doc="the paper's four-ring sensor matrix, for viewing")
CMD = Topic("cmd", f"{PREFIX}/{{robot}}/cmd", m.VelocityCommand, congestion="block",
            priority="real_time", express=True, doc="velocity command for one step")
EVENTS = Topic("events", f"{PREFIX}/{{robot}}/events", m.Event, congestion="block",
               priority="interactive_high", doc="episode outcome and notable happenings")
PLAN_DEBUG = Topic("plan_debug", f"{PREFIX}/{{robot}}/plan_debug", m.PlanDebug,
                   priority="background", doc="planner swarm and choice, for viewing")

TOPICS: dict[str, Topic] = {
    t.name: t for t in (CLOCK, TRUTH, ODOM, SCAN, TARGET, OBSTACLES, RINGS, CMD, EVENTS, PLAN_DEBUG)
}
