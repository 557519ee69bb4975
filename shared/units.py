"""Length units and robot-relative settings: one mechanism for every service.

Every message with lengths says its ``unit`` ("m", "cm" or "mm"; default metres as in
ROS, REP 103). Settings are never absolute lengths: they are expressed relative to the
robot (its radius, its maximum speed, its control period) or as physical sizes in metres
converted into the data's unit, so that one set of defaults serves a scenario in cm and
the same scenario in m.

    metres_per("cm")            # 0.01
    from_metres(0.1, "cm")      # 10.0: a 0.1 m leg in a cm scene
    RobotScale(radius=1.5, max_speed=4.0, dt=0.1).length(2.0)   # 3.0: two radii
"""
from __future__ import annotations

from dataclasses import dataclass

METRES_PER: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def metres_per(unit: str) -> float:
    """Metres in one ``unit``; ValueError naming the unit if unknown."""
    try:
        return METRES_PER[unit]
    except KeyError:
        raise ValueError(f"unknown length unit {unit!r} (expected one of {sorted(METRES_PER)})") from None


def from_metres(value_m: float, unit: str) -> float:
    """A physical length in metres expressed in ``unit``."""
    return float(value_m) / metres_per(unit)


def to_metres(value: float, unit: str) -> float:
    """A length in ``unit`` expressed in metres."""
    return float(value) * metres_per(unit)


@dataclass(frozen=True)
class RobotScale:
    """The robot's own scales, from its odometry: settings are multiples of these.

    radius: length unit; max_speed: length unit/s; dt: control period, s.
    """

    radius: float
    max_speed: float
    dt: float
    unit: str = "m"

    @classmethod
    def of(cls, odom: object) -> "RobotScale":
        """From an :class:`shared.messages.Odometry` (or anything with those fields)."""
        return cls(radius=float(odom.radius), max_speed=float(odom.max_speed),   # type: ignore[attr-defined]
                   dt=float(odom.dt), unit=str(getattr(odom, "unit", "m")))

    @property
    def step(self) -> float:
        """Distance covered in one control period at full speed, length unit."""
        return self.max_speed * self.dt

    def length(self, radii: float) -> float:
        """``radii`` robot radii, length unit."""
        return radii * self.radius

    def steps(self, n: float) -> float:
        """``n`` full-speed control steps, length unit."""
        return n * self.step

    def speed(self, fraction: float) -> float:
        """``fraction`` of the maximum speed, length unit/s."""
        return fraction * self.max_speed

    def physical(self, value_m: float) -> float:
        """A physical size given in metres (a person's leg), in this robot's unit."""
        return from_metres(value_m, self.unit)
