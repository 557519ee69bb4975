"""Tracking controller: a holonomic planner's command made followable by a unicycle base.

Every planner of goanav chooses a world-frame velocity (vx, vy), i.e. a next position
p + (vx, vy) dt, as for a holonomic disc. When the odometry says the base is a
differential drive (``odom.drive == "unicycle"``), :func:`to_base` turns that choice into
a body-frame command (forward speed v, turn rate omega) by pure pursuit
(:func:`services.world.drive.pursue`) of the point the chosen velocity reaches in
``LOOKAHEAD`` = 2 control periods, p + (vx, vy) 2 dt: the circular arc tangent to the
heading through that point has heading change 2e (e = its bearing off the heading), and
the base drives the first period of it, so its heading turns by e and ends the period
along the planner's direction. (Pursuing the point one period ahead turns it by 2e: a
constant command's bearing comes back as -e every period, the heading swings +-e for
ever, and every period asks twice the turn rate, which the turn-rate limit pays for in
speed.) The base ends the period within L tan(e/2) of the planner's point (L = |v| dt,
e at most 45 degrees; further off, the base turns on the spot first). Both speeds are
scaled down together (the same arc, travelled partly) to respect the limits. With an
acceleration limit (``odom.max_accel``) the forward speed is capped at what the base can
reach this step and the turn rate then points the heading at the chosen point. When the
odometry gives a geofence and the arc would bring the disc over it where the chosen point
does not (the arc bulges outwards of the straight step), the base turns on the spot
towards the point instead: the controller's deviation never takes the robot out of its
operating area.

A command already in the body frame and any command to a holonomic base pass unchanged.
What the base does while it turns on the spot and a mover comes is the command guard's
(:meth:`services.planner.guard.CommandGuard.evade`).
Pure: no I/O, no clock. Lengths in the odometry's unit, angles in rad, times in s.
"""
from __future__ import annotations

import math

import numpy as np

from shared.linspace import linspace
from shared.messages import Odometry, VelocityCommand
from services.world.drive import TURN_IN_PLACE, arc_poses, pursue, wrap

ARC_SAMPLES = 8   # points along one step's arc checked against the geofence
LOOKAHEAD = 2.0   # control periods: the pursued point is p + (vx, vy) LOOKAHEAD dt


def fence_gap(odom: Odometry, pts: np.ndarray) -> float:
    """Smallest gap (length unit) between the disc at pts (P, 2) and the geofence (inf:
    none); negative: over it."""
    g = odom.geofence
    if g is None or len(pts) == 0:
        return math.inf
    return float(np.min(np.minimum.reduce([pts[:, 0] - g.xmin, g.xmax - pts[:, 0],
                                           pts[:, 1] - g.ymin, g.ymax - pts[:, 1]])) - odom.radius)


def _turn_towards(vx: float, vy: float, odom: Odometry) -> tuple[float, float]:
    w = wrap(math.atan2(vy, vx) - odom.theta) / odom.dt
    if odom.max_omega > 0.0:
        w = max(-odom.max_omega, min(odom.max_omega, w))
    return 0.0, w


def track(vx: float, vy: float, odom: Odometry,
          turn_in_place: float = TURN_IN_PLACE) -> tuple[float, float]:
    """(forward speed, length unit/s; turn rate, rad/s) following the world velocity
    (vx, vy) for one control period ``odom.dt`` on the base ``odom`` describes."""
    dt = odom.dt
    if not (math.isfinite(vx) and math.isfinite(vy) and math.hypot(vx, vy) > 0.0 and dt > 0.0):
        return 0.0, 0.0
    if abs(wrap(math.atan2(vy, vx) - odom.theta)) > turn_in_place:
        v, w = _turn_towards(vx, vy, odom)                 # turn on the spot first
    else:
        T = LOOKAHEAD * dt                                 # pursue the point 2 periods ahead
        v, w = pursue(vx * T, vy * T, odom.theta, T, odom.max_speed, odom.max_omega, turn_in_place)
    if odom.max_accel > 0.0:
        v_reach = abs(odom.forward) + odom.max_accel * dt   # fastest forward speed this step
        if v > v_reach:
            v = v_reach
            w = _turn_towards(vx, vy, odom)[1]               # head at the chosen point
    if v != 0.0 and odom.geofence is not None:
        t = linspace(0.0, dt, ARC_SAMPLES + 1)[1:]
        arc, _ = arc_poses(odom.x, odom.y, odom.theta, v, w, t)
        chosen = np.array([[odom.x + vx * dt, odom.y + vy * dt]])
        if fence_gap(odom, arc) < 0.0 <= fence_gap(odom, chosen):
            return _turn_towards(vx, vy, odom)
    return v, w


def to_base(cmd: VelocityCommand, odom: Odometry) -> VelocityCommand:
    """``cmd`` as the base of ``odom`` can follow it: a world-frame command to a unicycle
    becomes a body-frame one (vx, vy kept as the planner's intent); else unchanged."""
    if odom.drive != "unicycle" or cmd.frame == "body":
        return cmd
    v, w = track(cmd.vx, cmd.vy, odom)
    return cmd.model_copy(update={"frame": "body", "forward": v, "omega": w})
