"""Robot base models: how a velocity command moves the robot for one step. Pure.

* holonomic (the default): the world-frame (vx, vy) command, clamped to max_speed, moves
  the disc along a straight segment (:class:`services.world.core.WorldCore` does this).
* unicycle (differential drive, :class:`UnicycleBase`): the state is position, heading
  ``theta`` (rad) and forward speed ``v``; a body-frame command (forward speed v, turn
  rate omega) is held for one step dt and integrated exactly along a circular arc:

      theta(t) = theta0 + omega t
      x(t) = x0 + v / omega (sin theta(t) - sin theta0)
      y(t) = y0 - v / omega (cos theta(t) - cos theta0)      (omega -> 0: a straight line)

  with |v| <= max_speed, |omega| <= max_omega and |v - v_prev| <= max_accel dt.
  A world-frame command (vx, vy) is followed as a unicycle would follow it: by
  :func:`pursue`, towards the point (vx, vy) dt ahead.

Lengths in the scenario's unit, angles in rad, times in s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TURN_IN_PLACE = math.pi / 4   # rad: a point further off the heading is turned to on the spot
_EPS_OMEGA = 1e-9             # rad/s: below this a step is a straight line


def wrap(a):
    """Angle(s) into [-pi, pi), rad (a float, or an array element by element)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def pursue(dx: float, dy: float, theta: float, dt: float, max_speed: float,
           max_omega: float = 0.0, turn_in_place: float = TURN_IN_PLACE) -> tuple[float, float]:
    """Body command (forward speed, length unit/s; turn rate, rad/s) taking a unicycle at
    heading ``theta`` to the point (dx, dy) (world frame, relative to the robot) in ``dt``.

    Pure pursuit: the circular arc tangent to the heading through the point has heading
    change 2 e (e = bearing of the point off the heading) and length L e / sin e (L = the
    distance), so v = L e / (sin e dt), omega = 2 e / dt; both are scaled down together
    (the same arc, travelled partly) to respect ``max_speed`` and ``max_omega`` (0: no
    limit). A point more than ``turn_in_place`` rad off the heading: v = 0, the robot
    turns towards it at up to max_omega.
    """
    L = math.hypot(dx, dy)
    if not (L > 0.0 and dt > 0.0 and math.isfinite(L) and math.isfinite(theta)):
        return 0.0, 0.0
    e = wrap(math.atan2(dy, dx) - theta)
    if abs(e) > turn_in_place:
        w = e / dt
        if max_omega > 0.0:
            w = max(-max_omega, min(max_omega, w))
        return 0.0, w
    arc = L if abs(e) < 1e-9 else L * e / math.sin(e)
    v, w = arc / dt, 2.0 * e / dt
    lam = min(1.0, max_speed / v)
    if max_omega > 0.0 and abs(w) > max_omega:
        lam = min(lam, max_omega / abs(w))
    return v * lam, w * lam


def arc_poses(x0: float, y0: float, theta0: float, v: float, omega: float,
              t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (T, 2) and headings (T,) at times ``t`` (T,) s of a unicycle holding
    (v, omega) from (x0, y0, theta0)."""
    t = np.asarray(t, float)
    th = theta0 + omega * t
    if abs(omega) > _EPS_OMEGA:
        r = v / omega
        x = x0 + r * (np.sin(th) - math.sin(theta0))
        y = y0 - r * (np.cos(th) - math.cos(theta0))
    else:
        x = x0 + v * t * math.cos(theta0)
        y = y0 + v * t * math.sin(theta0)
    return np.stack([x, y], -1), th


@dataclass
class UnicycleBase:
    """A differential-drive base: limits on the command and the exact arc of one step.

    ``max_omega`` rad/s; ``max_accel`` length unit/s^2 (0: no limit); state ``theta``
    (rad), ``v`` (length unit/s), ``omega`` (rad/s)."""

    max_speed: float
    max_omega: float
    max_accel: float = 0.0
    theta0: float = 0.0

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.theta, self.v, self.omega = float(self.theta0), 0.0, 0.0

    def limit(self, v: float, omega: float, dt: float) -> tuple[float, float] | None:
        """The body command the base can apply this step (None: not finite)."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            return None
        v = max(-self.max_speed, min(self.max_speed, v))
        if self.max_accel > 0.0:
            dv = self.max_accel * dt
            v = max(self.v - dv, min(self.v + dv, v))
        omega = max(-self.max_omega, min(self.max_omega, omega))
        return v, omega

    def body_command(self, frame: str, vx: float, vy: float, forward: float, omega: float,
                     dt: float) -> tuple[float, float] | None:
        """(v, omega) to apply for a command of ``frame`` "body" (forward, omega) or
        "world" (vx, vy: followed by :func:`pursue`); None when not finite."""
        if frame == "world":
            if not (math.isfinite(vx) and math.isfinite(vy)):
                return None
            forward, omega = pursue(vx * dt, vy * dt, self.theta, dt, self.max_speed, self.max_omega)
        return self.limit(forward, omega, dt)

    def path(self, p0: np.ndarray, v: float, omega: float, frac: np.ndarray,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n+1, 2) and headings (n+1,) at the step fractions ``frac``."""
        return arc_poses(float(p0[0]), float(p0[1]), self.theta, v, omega, np.asarray(frac) * dt)

    def commit(self, theta: float, v: float, omega: float) -> None:
        """The state after the step (heading reached, speeds applied)."""
        self.theta, self.v, self.omega = float(wrap(theta)), float(v), float(omega)

    def stop(self) -> None:
        self.v = self.omega = 0.0


def make_base(robot) -> UnicycleBase | None:
    """The base model of a scenario's robot spec (None: holonomic)."""
    if getattr(robot, "drive", "holonomic") != "unicycle":
        return None
    max_omega = robot.max_omega if robot.max_omega is not None else robot.max_speed / robot.radius
    return UnicycleBase(max_speed=float(robot.max_speed), max_omega=float(max_omega),
                        max_accel=float(robot.max_accel or 0.0),
                        theta0=math.radians(robot.start_heading_deg))


def body_of(cmd) -> tuple[float, float] | None:
    """(forward, omega) of a body-frame VelocityCommand, None for a world-frame one."""
    return (cmd.forward, cmd.omega) if getattr(cmd, "frame", "world") == "body" else None


def turn_of(cmd) -> float:
    """The heading's turn rate (rad/s) a world-frame VelocityCommand asks of a holonomic
    base (its ``omega``; 0 for a body-frame one, whose omega is the unicycle's)."""
    return float(getattr(cmd, "omega", 0.0)) if getattr(cmd, "frame", "world") == "world" else 0.0


def turn_limit(robot) -> float:
    """A robot spec's turn-rate limit, rad/s: ``max_omega``, default max_speed / radius."""
    return float(robot.max_omega) if robot.max_omega is not None else robot.max_speed / robot.radius
