"""The command guard: a collision monitor that every planner's command passes on its way to
the base (as Nav2's collision_monitor sits between the controller and the base).

The command is followed as the base would drive it, for one control period and then, for
a base with an acceleration limit, braking to rest along the same arc: holonomic
``p + v t``; unicycle the arc of (forward, omega), the forward speed within what the base
can reach this period (``odom.max_accel``). Along it, ``samples_per_step`` points per
period are checked against what the robot knows, never the truth:

- the static returns of the obstacle lists (the scan's outline as points and segments),
  remembered where the sensor does not look now (:class:`SeenMap`: a 270-degree laser
  does not see what the robot backs into);
- every track not called static, at its predicted position ``c + v t``;
- static tracks only when the list carries no static returns (fitted shapes of touching
  obstacles can cover free space, so they do not stop the robot where it is free);
- the geofence.

A command is **admitted** when its least clearance over the check (robot surface to the
nearest of those, length unit) stays >= ``margin_radii`` x radius, or does not fall below
the clearance the robot has now (moving away from a contact is always allowed).
Otherwise its speed is scaled by the first admitted factor of :data:`SCALES` (direction
and turn rate kept); when none is admitted (a mover comes whatever the robot does), the
factor with the largest least clearance is sent. The robot's own motion never brings it
into contact with what it has seen.

Before that check, a unicycle that the tracking controller turns on the spot (the
planner's direction more than 45 degrees off its heading) is checked over the whole turn
(:func:`turn_time`): when a tracked mover would come within the margin of it standing
there, it drives, still turning, the forward speed of :data:`EVADE_SPEEDS` whose path
keeps the largest least clearance (:meth:`CommandGuard.evade`, ``guard.evade``). A
holonomic robot steps aside at once; a unicycle turning on the spot cannot, and a mover
meets it at rest.

Pure: no I/O, no clock. Lengths in the odometry's unit, times in s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from shared.linspace import linspace
from shared.messages import Event, ObstacleList, Odometry, VelocityCommand
from services.world.drive import TURN_IN_PLACE, arc_poses, wrap

from .drive import to_base
from .obstacles import Movers, SeenMap, static_returns

SCALES = (1.0, 0.75, 0.5, 0.25, 0.1, 0.0)   # speed factors tried, in order
EVADE_SPEEDS = (0.0, 1.0, 0.5, -0.5, -1.0)  # forward speeds tried while turning, x max speed


class GuardOptions(BaseModel):
    """The command guard's settings (planner service: ``guard.*``)."""

    model_config = ConfigDict(extra="forbid")
    enabled: bool = Field(True, description="check every command against what the robot "
                          "has seen before it is sent, and slow or stop it short of contact")
    margin_radii: float = Field(0.05, ge=0.0, le=2.0, description="least clearance a "
                                "command may leave, robot radii (0.05: 5 % of the radius)")
    samples_per_step: int = Field(4, ge=1, le=64, description="points checked per control "
                                  "period along the path the base would drive")
    evade: bool = Field(True, description="unicycle: while the tracking controller turns "
                        "the base towards the planner's direction, check the turn against the "
                        "tracked movers; when one would come within the margin before the turn "
                        "ends, drive the forward speed (0, +-0.5 or +-1 x max speed) that keeps "
                        "the largest clearance over the turn")


@dataclass
class Scene:
    """What the guard checks against, at the odometry time: static points (P, 2), the
    tracks that count (as Movers), the geofence."""

    points: np.ndarray
    movers: Movers
    fence: object | None
    _args: tuple | None = None    # the kernel's arrays of the scene (made on first use)

    @classmethod
    def of(cls, odom: Odometry, obstacles: ObstacleList | None, points: np.ndarray,
           reach: float) -> "Scene":
        """``points``: the static points known (P, 2); those within ``reach`` count."""
        if len(points):
            p = np.array([odom.x, odom.y])
            points = points[np.hypot(*(points - p[None]).T) <= reach]
        if obstacles is None:
            return cls(points=points, movers=Movers.empty(), fence=odom.geofence)
        returns = bool(len(points) or obstacles.static_points or obstacles.static_segments)
        movers = Movers.from_message(obstacles, odom.stamp, moving_only=returns)
        return cls(points=points, movers=movers, fence=odom.geofence)

    def clearance(self, Q: np.ndarray, t: np.ndarray, radius: float) -> np.ndarray:
        """Least clearance (N,) of the robot disc at Q (N, S, 2) at times t (S,): to the
        static points, the movers at c + v t and the geofence (one compiled pass,
        ``guard_kernel.clearance_at``; the numpy form: tests/planner/guard_reference.py)."""
        from . import guard_kernel

        if self._args is None:                                        # once per scene
            mv, f = self.movers, self.fence
            self._args = (_f64(self.points), _f64(mv.c), _f64(mv.v), _f64(mv.h),
                          _f64(np.cos(mv.theta)), _f64(np.sin(mv.theta)), _f64(mv.r),
                          _NO_FENCE if f is None else np.array([f.xmin, f.xmax, f.ymin, f.ymax], float))
        pts, c, v, h, cos, sin, r, fence = self._args
        return guard_kernel.clearance_at(_f64(Q), pts, c, v, _f64(t), h, cos, sin, r, fence,
                                         float(radius))


_NO_FENCE = np.zeros(0)


def _f64(a: np.ndarray) -> np.ndarray:
    """C-contiguous float64 (the compiled kernel's one signature)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def _paths(cmd: VelocityCommand, odom: Odometry, scales: np.ndarray,
           samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, S, 2) at times t (S,) of the robot following ``cmd`` scaled by each of
    ``scales`` (N,) for one period, then braking to rest (acceleration limit only)."""
    dt, p0 = odom.dt, np.array([odom.x, odom.y], float)
    t1 = linspace(0.0, dt, samples + 1)[1:]
    if cmd.frame != "body":                                          # holonomic (or intent)
        v = np.array([cmd.vx, cmd.vy], float)
        Q = p0[None, None] + scales[:, None, None] * t1[None, :, None] * v[None, None]
        return Q, t1
    a = odom.max_accel
    rows, T = [], t1
    brake = 0.0
    for s in scales:                                                 # loop over 6 factors
        v = s * cmd.forward
        if a > 0.0:
            v = max(odom.forward - a * dt, min(odom.forward + a * dt, v))
            brake = max(brake, abs(v) / a)
        rows.append(v)
    if brake > 0.0:                                                  # then braking at a
        nb = max(1, math.ceil(brake / dt * samples))
        T = np.concatenate([t1, dt + linspace(0.0, brake, nb + 1)[1:]])
    out = np.empty((len(scales), len(T), 2))
    for i, v in enumerate(rows):
        xy, th = arc_poses(odom.x, odom.y, odom.theta, v, cmd.omega, t1)
        out[i, :samples] = xy
        if len(T) > samples:
            tb = T[samples:] - dt
            tb_stop = np.minimum(tb, abs(v) / a)                       # travelled time
            s_b = v * tb_stop - np.sign(v) * 0.5 * a * tb_stop ** 2  # distance while braking
            out[i, samples:, 0] = xy[-1, 0] + s_b * math.cos(th[-1])
            out[i, samples:, 1] = xy[-1, 1] + s_b * math.sin(th[-1])
    return out, T


def for_base(cmd: VelocityCommand, odom: Odometry, obstacles: ObstacleList | None,
             guard: "CommandGuard") -> tuple[VelocityCommand, list[Event]]:
    """The planner's command as it leaves for the base: made followable by a unicycle
    (:func:`services.planner.drive.to_base`), moved while it turns when a mover comes
    (:meth:`CommandGuard.evade`), then checked by the guard."""
    base, events = to_base(cmd, odom), []
    if base is not cmd:                                 # a world-frame choice, a unicycle
        moved = guard.evade(cmd, base, odom, obstacles)
        if moved is not base and not guard.evading:
            events.append(Event(stamp=odom.stamp, seq=odom.seq, kind="guard", source="planner",
                                detail=f"turning on the spot with a mover coming: drives "
                                       f"forward {moved.forward:.3g} while it turns",
                                data={"forward": moved.forward, "omega": moved.omega}))
        guard.evading, base = moved is not base, moved
    out, more = guard.check(base, odom, obstacles)
    return out, events + more


def turn_time(cmd: VelocityCommand, odom: Odometry) -> float:
    """Time (s) the base needs to turn its heading to the world-frame direction of ``cmd``
    at its largest turn rate (0: aligned, no limit or no direction)."""
    if odom.max_omega <= 0.0 or not (cmd.vx or cmd.vy):
        return 0.0
    e = wrap(math.atan2(cmd.vy, cmd.vx) - odom.theta)
    return abs(e) / odom.max_omega


def held_paths(odom: Odometry, speeds: np.ndarray, omega: float,
               t: np.ndarray) -> np.ndarray:
    """Positions (N, S, 2) of the base holding each forward speed of ``speeds`` (N,) with
    turn rate ``omega`` at the times ``t`` (S,)."""
    return np.stack([arc_poses(odom.x, odom.y, odom.theta, float(v), omega, t)[0]
                     for v in speeds])


@dataclass
class CommandGuard:
    """One per planner: :meth:`check` admits, slows or stops each command; says so with
    an event when it starts to intervene, and counts the interventions."""

    options: GuardOptions = field(default_factory=GuardOptions)
    interventions: int = 0
    active: bool = False
    evading: bool = False         # the last command drove out of a mover's way (evade)
    evasions: int = 0
    seen: SeenMap = field(default_factory=SeenMap)
    _last_list: tuple | None = None

    def reset(self) -> None:
        self.seen, self._last_list, self.active, self.evading = SeenMap(), None, False, False

    def _static(self, odom: Odometry, obstacles: ObstacleList | None) -> np.ndarray:
        """The static points known now: the remembered ones, updated once per list."""
        key = None if obstacles is None else (obstacles.run, obstacles.seq, obstacles.stamp)
        if key is not None and key != self._last_list:
            self._last_list = key
            self.seen.update(obstacles, static_returns(obstacles, 0.1 * odom.radius))
        return self.seen.points

    def evade(self, intent: VelocityCommand, cmd: VelocityCommand, odom: Odometry,
              obstacles: ObstacleList | None) -> VelocityCommand:
        """``cmd``, the tracking controller's (forward, omega) for the world-frame
        ``intent``, or, while it turns (further off the heading than TURN_IN_PLACE), the
        forward speed of EVADE_SPEEDS x max speed (same turn rate) whose path keeps the
        largest least clearance to what the robot knows over the turn (:func:`turn_time`)
        when the turn's own path would come within the margin (speeds within what the base
        reaches in one period under an acceleration limit, then held). A
        holonomic robot steps aside; a unicycle that turns on the spot stands, and a mover
        that comes meanwhile meets it at rest."""
        o = self.options
        if not (o.enabled and o.evade) or odom.dt <= 0.0 or obstacles is None:
            return cmd
        H = turn_time(intent, odom)
        if H * odom.max_omega <= TURN_IN_PLACE:             # |e|; 0 without a turn rate
            return cmd                                  # following, not turning on the spot
        points = self._static(odom, obstacles)
        R, vmax = odom.radius, odom.max_speed
        scene = Scene.of(odom, obstacles, points, R * (2.0 + o.margin_radii) + vmax * H)
        if not len(scene.movers):
            return cmd
        n = max(1, math.ceil(H / odom.dt * o.samples_per_step))
        t = linspace(0.0, H, n + 1)[1:]
        speeds = np.array([cmd.forward, *(f * vmax for f in EVADE_SPEEDS)])
        if odom.max_accel > 0.0:
            dv = odom.max_accel * odom.dt
            speeds = np.clip(speeds, odom.forward - dv, odom.forward + dv)
        clear = scene.clearance(held_paths(odom, speeds, cmd.omega, t), t, R)
        if clear[0] >= o.margin_radii * R:
            return cmd
        i = int(np.argmax(clear))
        if clear[i] <= clear[0]:
            return cmd
        self.evasions += 1
        return cmd.model_copy(update={"forward": float(speeds[i])})

    def check(self, cmd: VelocityCommand, odom: Odometry,
              obstacles: ObstacleList | None) -> tuple[VelocityCommand, list[Event]]:
        o = self.options
        moving = (cmd.forward != 0.0) if cmd.frame == "body" else (cmd.vx != 0.0 or cmd.vy != 0.0)
        if not o.enabled or odom.dt <= 0.0:
            self.active = False
            return cmd, []
        points = self._static(odom, obstacles)
        if not moving:
            self.active = False
            return cmd, []
        a = odom.max_accel if cmd.frame == "body" else 0.0
        v = abs(cmd.forward) if cmd.frame == "body" else math.hypot(cmd.vx, cmd.vy)
        reach = odom.radius * (2.0 + o.margin_radii) + v * odom.dt + (
            (v + a * odom.dt) ** 2 / (2.0 * a) if a > 0.0 else 0.0)
        scene = Scene.of(odom, obstacles, points, reach)
        if not (len(scene.points) or len(scene.movers) or scene.fence is not None):
            self.active = False
            return cmd, []
        R = odom.radius
        scales = np.array(SCALES)
        Q, t = _paths(cmd, odom, scales, o.samples_per_step)
        now = scene.clearance(np.array([[[odom.x, odom.y]]]), np.zeros(1), R)[0]
        clear = scene.clearance(Q, t, R)                                # (N,)
        ok = clear >= min(o.margin_radii * R, now)
        i = int(np.argmax(ok)) if ok.any() else int(np.argmax(clear))
        if i == 0 and ok[0]:
            self.active = False
            return cmd, []
        s = float(scales[i])
        self.interventions += 1
        if cmd.frame == "body":
            out = cmd.model_copy(update={"forward": s * cmd.forward, "vx": s * cmd.vx,
                                         "vy": s * cmd.vy})
        else:
            out = cmd.model_copy(update={"vx": s * cmd.vx, "vy": s * cmd.vy})
        events = []
        if not self.active:
            events.append(Event(stamp=odom.stamp, seq=odom.seq, kind="guard", source="planner",
                                detail=f"command slowed to {s:g} x its speed: the robot would "
                                       f"come within {max(float(clear[0]), 0.0):.3g} of what it "
                                       f"has seen (margin {o.margin_radii * R:.3g})",
                                data={"scale": s, "clearance": float(clear[0]),
                                      "clearance_now": float(now)}))
        self.active = True
        return out, events
