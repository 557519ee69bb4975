"""Where goa-mpc points a laser that does not look all round: active sensing.

A holonomic base that can turn its heading (``odom.max_omega > 0``) carrying a laser with a
blind sector (the obstacle list's ``fov``) has a choice the translation does not make:
which way the blind sector faces. A person walking faster than the robot catches it up
from there unseen. The heading is chosen every cycle, apart from the knots (the
translation is the same problem as before, with the blind sector where the heading puts
it), to leave unseen as little of the space a mover could come from as it can:

    E(s) = sum over bearing bins b inside the blind sector of a laser facing s of
           min(r_b, L)^2 / (alpha L^2)                 the unseen area within reach L
         + w_movers sum over movers m inside it of (1 - d_m / L)+   who would be lost
         + w_turn |wrap(s - s_now)| / pi                 (no dithering)

r_b: the free range along bin b (the nearest static return the planner knows, the
newest scan's and those remembered where it does not look now, or the geofence), L =
``look_reach_radii`` R (the reach of a mover faster than the robot over twice the
horizon), alpha the sector's half-angle (E's first term is 1 for a sector open to L).
In a corridor the sector so faces the nearer wall (a wall 1.5 m away leaves a sliver
unseen; the corridor behind the robot, to L, is what a laser facing the way leaves). The way
the robot goes (its previous trajectory; the route's direction when it stands) is kept
at least ``look_margin_deg`` inside the field of view (the translation may not enter the
blind sector). The command's ``omega`` turns the heading there at up to max_omega.

Nothing changes with a laser that looks all round (or a blind sector narrower than the
robot at the horizon's reach, ``problem.rear_speed``'s bound), a unicycle (its heading is
the drive's), a base that reports no turn rate, or a laser that does not turn with the
robot (learnt: the sensor pose's heading stayed while the odometry's turned). Pure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.messages import Bounds, ObstacleList, Odometry
from services.world.drive import wrap

BINS = 72                   # bearing bins of the free range (5 deg)


def least_half_angle(R: float, max_speed: float, T: float) -> float:
    """The narrowest blind sector that counts, half-angle rad: asin(R / (max_speed T)), the
    robot's radius seen from a mover at the horizon's reach (narrower: a laser all round
    with a gap between beams)."""
    return math.asin(min(1.0, R / max(max_speed * T, 1e-12)))


def route_way(path: np.ndarray | None, p: np.ndarray, near: float) -> np.ndarray | None:
    """The direction (2,) from p to the route's first point farther than ``near``, or None."""
    P = np.zeros((0, 2)) if path is None else np.asarray(path, float).reshape(-1, 2)
    ahead = P[np.hypot(P[:, 0] - p[0], P[:, 1] - p[1]) > near] if len(P) else P
    return ahead[0] - p if len(ahead) else None


def free_range(p: np.ndarray, points: np.ndarray, fence: Bounds | None, reach: float,
               bins: int = BINS) -> np.ndarray:
    """(bins,) the free range from p along each bearing bin (centres -pi + (b + 1/2) 2 pi /
    bins): the nearest of ``points`` (P, 2) in the bin, the geofence along the bin's
    centre, at most ``reach`` (length unit)."""
    w = 2.0 * math.pi / bins
    r = np.full(bins, float(reach))
    if fence is not None:
        c = -math.pi + (np.arange(bins) + 0.5) * w
        dx, dy = np.cos(c), np.sin(c)
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(dx > 0, (fence.xmax - p[0]) / dx, np.where(dx < 0, (fence.xmin - p[0]) / dx, np.inf))
            ty = np.where(dy > 0, (fence.ymax - p[1]) / dy, np.where(dy < 0, (fence.ymin - p[1]) / dy, np.inf))
        r = np.minimum(r, np.maximum(np.minimum(tx, ty), 0.0))
    P = np.asarray(points, float).reshape(-1, 2)
    if len(P):
        d = P - p[None]
        n = np.hypot(d[:, 0], d[:, 1])
        near = n < reach
        if near.any():
            a = np.arctan2(d[near, 1], d[near, 0])
            b = np.floor((a + math.pi) / w).astype(np.int64) % bins
            np.minimum.at(r, b, n[near])
    return r


def exposure(facings: np.ndarray, r: np.ndarray, alpha: float, reach: float) -> np.ndarray:
    """(S,) the unseen area within reach of a laser facing each of ``facings`` (S,) (rad,
    world frame; its blind sector about facing + pi, half-angle alpha), over alpha reach^2
    (1: a sector open to the reach), from the free range ``r`` (bins,)."""
    bins = len(r)
    w = 2.0 * math.pi / bins
    c = -math.pi + (np.arange(bins) + 0.5) * w
    inside = np.abs(wrap(c[None] - (facings[:, None] + math.pi))) < alpha   # (S, bins)
    return (inside * (r * r)[None]).sum(axis=1) * (0.5 * w) / max(alpha * reach * reach, 1e-300)


def unseen_movers(facings: np.ndarray, p: np.ndarray, c: np.ndarray, alpha: float,
                  reach: float) -> np.ndarray:
    """(S,) sum of (1 - d / reach)+ over the movers at c (M, 2) inside the blind sector of
    a laser at p facing each of ``facings``: whom that heading would lose from view."""
    if len(c) == 0:
        return np.zeros(len(facings))
    d = c - p[None]
    n = np.hypot(d[:, 0], d[:, 1])
    a = np.arctan2(d[:, 1], d[:, 0])
    inside = np.abs(wrap(a[None] - (facings[:, None] + math.pi))) < alpha    # (S, M)
    return (inside * np.clip(1.0 - n / reach, 0.0, None)[None]).sum(axis=1)


@dataclass
class Look:
    """Per planner: the heading's turn rate each cycle (:meth:`omega`), and whether the
    laser turns with the robot (learnt from the lists' sensor poses)."""

    ref: tuple | None = None         # (odometry heading, sensor heading) at the first list
    turns: bool | None = None        # the laser turns with the robot (None: not known yet)
    offset: float = 0.0              # sensor axis minus the robot heading, rad

    def learn(self, odom: Odometry, obstacles: ObstacleList) -> None:
        """The laser's mount, from a list of the odometry's own time."""
        sp = obstacles.sensor_pose
        if sp is None or obstacles.stamp != odom.stamp or len(obstacles.fov) != 2:
            return
        axis = sp.theta + 0.5 * (obstacles.fov[0] + obstacles.fov[1])
        if self.ref is None:
            self.ref = (odom.theta, axis)
        turned = float(wrap(odom.theta - self.ref[0]))
        if self.turns is None and abs(turned) > 1e-3:
            self.turns = abs(float(wrap(axis - self.ref[1])) - turned) < 1e-6 * (1.0 + abs(turned))
        self.offset = float(wrap(axis - odom.theta))

    def steers(self, odom: Odometry, cone: tuple | None, least: float) -> bool:
        """Whether the heading is this planner's to choose: a blind sector of at least
        ``least`` half-angle, a holonomic base with a turn rate, a laser not known to stay."""
        return (cone is not None and cone[1] >= least and odom.drive != "unicycle"
                and odom.max_omega > 0.0 and odom.dt > 0.0 and self.turns is not False)

    def omega(self, odom: Odometry, obstacles: ObstacleList, cone: tuple | None, least: float,
              points: np.ndarray, movers: np.ndarray, travel: np.ndarray | None,
              reach: float, margin: float, w_movers: float, w_turn: float) -> float:
        """The heading's turn rate, rad/s (0: leave it). ``cone``: the blind sector (axis,
        half-angle) now; ``least``: the least half-angle that counts; ``points`` (P, 2) the
        static returns known; ``movers`` (M, 2) the movers' centres; ``travel``: the
        direction (2,) the robot goes, or None; ``reach``, ``margin`` (rad): see the module."""
        self.learn(odom, obstacles)
        if not self.steers(odom, cone, least):
            return 0.0
        alpha = float(cone[1])
        now = float(odom.theta + self.offset)                       # the laser's axis now
        S = np.concatenate([[now], -math.pi + (np.arange(BINS) + 0.5) * 2.0 * math.pi / BINS])
        p = np.array([odom.x, odom.y], float)
        r = free_range(p, points, odom.geofence, reach)
        J = exposure(S, r, alpha, reach) + w_movers * unseen_movers(S, p, movers, alpha, reach)
        J = J + w_turn * np.abs(wrap(S - now)) / math.pi
        if travel is not None and float(np.hypot(*travel)) > 0.0:
            off = np.abs(wrap(math.atan2(travel[1], travel[0]) - S))
            J = np.where(off <= max(math.pi - alpha - margin, 0.0), J, np.inf)
        if not np.isfinite(J).any():
            return 0.0
        turn = float(wrap(S[int(np.argmin(J))] - now))
        w = max(-odom.max_omega, min(odom.max_omega, turn / odom.dt))
        return w * (1.0 - 1e-9)


def way_cone(cone: tuple, path: np.ndarray, p: np.ndarray, near: float) -> tuple:
    """The blind sector (axis, half-angle) of the laser had it faced the route's way (its
    first point farther than ``near`` from p): what the translation keeps out of while the
    heading looks elsewhere (the robot does not back away along its way); ``cone`` when
    the route says no way."""
    d = route_way(path, p, near)
    if d is None:
        return cone
    return (math.atan2(d[1], d[0]) + math.pi, cone[1])
