"""Where the tracker's length-valued defaults come from: the data, never a preset.

The tracker works in the scan's length unit (``LaserScan.unit``: the simulated sensor says
its scenario's unit, a ROS laser is metres). Every setting left unset (``None``) is filled
once per stream (the first scan after a start or a reset) by :func:`defaults`:

* **robot-relative**, when the tracker knows its robot (``robot_radius`` and
  ``robot_max_speed`` set, or the robot's odometry, :meth:`TrackingCore.set_robot`):
  lengths are multiples of the robot radius R, speeds of its maximum speed V,
  accelerations of V per second. The same scene in cm and in m (x 0.01) then gives the
  same tracks (up to rounding). The multiples are those of the paper's scenarios (robot
  R = 1.5 cm, V = 5 cm/s: e.g. the Euclidean gate is 10/3 R = 5 cm).
* **physical**, when it does not (a recorded bag, an external laser without odometry):
  physical sizes in metres (a leg, a person, walls, walking speeds) converted into the
  scan's unit with :func:`shared.units.from_metres`.

Settings that are not lengths but depend on the regime: ``motion_test`` (``lr`` in both;
the deprecated preset ``m`` keeps ``chi2``) and ``rigid_min_extent`` (physical: boxes
smaller than a person, 0.6 m, are not rigid). ``people`` (legs grouped into persons) is on
where the data is in metres and the robot, if known, is at least a leg's size (0.1 m):
a robot smaller than a leg never meets people's legs.

The deprecated ``preset`` (``cm``/``m``) still fills the unset settings from the two
former tables (``PRESETS``) and then wins over both mechanisms.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from shared.units import RobotScale, from_metres

# the former preset tables (deprecated override; cm = the paper's robot below)
PRESETS: dict[str, dict[str, Any]] = {
    "cm": {
        "seg_gap": 0.3, "range_noise_abs": 0.02,
        "min_radius": 0.2, "max_radius": 15.0, "fit_tol_abs": 0.3, "min_extent": 0.3,
        "meas_std_abs": 0.05, "large_extent": 30.0,
        "accel_std": 1.0, "init_speed_std": 2.5, "gate_distance": 5.0,
        "min_moving_speed": 0.4, "approach_deadband": 0.1, "absorb_margin": 0.5,
        "ring_tolerance": 0.5, "ring_match_gate": 5.0, "rigid_min_extent": 0.0,
        "max_obstacle_speed": 10.0, "size_gate_abs": 2.0, "maneuver_accel_std": 3.0,
        "static_pos_std": 0.05, "moving_chi2": 6.0, "static_chi2": 2.0, "motion_test": "lr",
        "max_pos_std": 50.0,
    },
    "m": {
        "seg_gap": 0.03, "range_noise_abs": 0.01,
        "min_radius": 0.02, "max_radius": 0.6, "fit_tol_abs": 0.03, "min_extent": 0.03,
        "meas_std_abs": 0.02, "large_extent": 1.0,
        "accel_std": 1.5, "init_speed_std": 1.0, "gate_distance": 0.5,
        "min_moving_speed": 0.15, "approach_deadband": 0.05, "absorb_margin": 0.05,
        "ring_tolerance": 0.05, "ring_match_gate": 0.5, "rigid_min_extent": 0.6,
        "max_obstacle_speed": 3.0, "size_gate_abs": 0.3, "maneuver_accel_std": 3.0,
        "static_pos_std": 0.01, "moving_chi2": 13.82, "static_chi2": 4.61, "motion_test": "chi2",
        "max_pos_std": 10.0,
    },
}

# the paper's robot, to which the robot-relative multiples refer: radius 1.5, 5 per s
_REF_RADIUS, _REF_SPEED = 1.5, 5.0
# what each setting scales with in the robot-relative regime
KIND: dict[str, str] = {
    "accel_std": "accel", "maneuver_accel_std": "accel",
    "init_speed_std": "speed", "min_moving_speed": "speed", "approach_deadband": "speed",
    "max_obstacle_speed": "speed",
    "static_pos_std": "length",   # length/sqrt(s): the length part scales
    "moving_chi2": "none", "static_chi2": "none", "motion_test": "none",
}
LEG_M = 0.1       # a leg's size, m (legs are 0.05-0.1 m)


@dataclass(frozen=True)
class Basis:
    """What the defaults were derived from (reported in the stats and docs)."""

    regime: str          # "robot" or "physical" (or "preset:cm", "preset:m")
    unit: str
    robot: RobotScale | None = None


def robot_relative(robot: RobotScale) -> dict[str, Any]:
    """Defaults as multiples of the robot's radius and maximum speed."""
    kl = robot.radius / _REF_RADIUS
    kv = robot.max_speed / _REF_SPEED
    out: dict[str, Any] = {}
    for name, value in PRESETS["cm"].items():
        kind = KIND.get(name, "length")
        if kind == "none":
            out[name] = value
        elif kind == "speed" or kind == "accel":
            out[name] = value * kv        # speeds: x V; accelerations: x V per second
        else:
            out[name] = value * kl
    return out


def physical(unit: str) -> dict[str, Any]:
    """Physical defaults (metres: real lasers, people, walls) in ``unit``."""
    out: dict[str, Any] = {}
    for name, value in PRESETS["m"].items():
        kind = KIND.get(name, "length")
        out[name] = value if kind == "none" else from_metres(value, unit)
    # the likelihood-ratio test: with evidence from the third detection on it keeps the
    # walls of the real recordings static (95-100 %) and finds the walkers (0.90 of the
    # labelled walking people of leg_tracker_training, against 0.70 with chi2)
    out["motion_test"] = "lr"
    return out


def people_default(unit: str, robot: RobotScale | None) -> bool:
    """Legs grouped into persons: data in metres, and a robot (if known) not smaller
    than a leg."""
    return unit == "m" and (robot is None or robot.radius >= LEG_M)


def defaults(unit: str, robot: RobotScale | None, preset: str | None = None
             ) -> tuple[dict[str, Any], Basis]:
    """The values of the unset settings for a stream in ``unit`` with ``robot`` (or
    none known), and what they came from."""
    if preset is not None:
        return dict(PRESETS[preset]), Basis(f"preset:{preset}", unit, robot)
    if robot is not None:
        return robot_relative(robot), Basis("robot", unit, robot)
    return physical(unit), Basis("physical", unit, None)
