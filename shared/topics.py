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


# ------------------------------------------------------------------ per-service keys
# Not message topics (not in TOPICS): each service's liveliness token and health queryable.
@dataclass(frozen=True)
class ServiceKey:
    """A key of one service of one robot. ``template`` contains ``{robot}`` and ``{service}``.

        ALIVE.key("r1", "planner")   # -> "goanav/r1/alive/planner"
        ALIVE.every("r1")            # -> "goanav/r1/alive/**"
    """

    name: str
    template: str
    model: type[BaseModel] | None = None  # what a query on it answers (None: no payload)
    doc: str = ""

    def __post_init__(self) -> None:
        if not self.template.endswith("/{service}") or "{robot}" not in self.template:
            raise ValueError(f"{self.name}: template must contain {{robot}} and end in /{{service}}")

    def key(self, robot: str = DEFAULT_ROBOT, service: str = "service") -> str:
        for what, chunk in (("robot id", robot), ("service name", service)):
            if not chunk or set(chunk) & set("/*$?#"):
                raise ValueError(f"{what} {chunk!r} must be a non-empty key chunk")
        return self.template.format(robot=robot, service=service)

    def every(self, robot: str = DEFAULT_ROBOT) -> str:
        """Key expression matching this key of every service of ``robot``."""
        return self.key(robot, "x")[: -len("x")] + "**"

    def service_of(self, key: str, robot: str = DEFAULT_ROBOT) -> str:
        """The service name in ``key`` (a key made by :meth:`key`), or ValueError."""
        head = self.key(robot, "x")[: -len("x")]
        name = str(key)
        if not name.startswith(head) or "/" in name[len(head):] or not name[len(head):]:
            raise ValueError(f"{key!r} is not a {self.name} key of robot {robot!r}")
        return name[len(head):]


ALIVE = ServiceKey("alive", f"{PREFIX}/{{robot}}/alive/{{service}}",
                   doc="liveliness token of a running service, declared once it is ready")
HEALTH = ServiceKey("health", f"{PREFIX}/{{robot}}/health/{{service}}", model=m.Health,
                    doc="queryable: answers a msgpack Health map (counters, pid, uptime)")
SERVICE_KEYS: dict[str, ServiceKey] = {k.name: k for k in (ALIVE, HEALTH)}
EVERYTHING = f"{PREFIX}/**"
"""Key expression matching every goanav key (access-control rules)."""
