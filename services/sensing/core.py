"""The simulated 2D laser: pure, vectorised ray casting and the scan model.

No I/O, no clock, no Zenoh: a :class:`shared.messages.WorldTruth` comes in, a
:class:`shared.messages.LaserScan` (or ``None``) goes out. Every random draw comes from
``stream_rng(seed, "sensing.noise")``.

Lengths are in the scenario's length unit (cm in the paper's scenarios), angles in rad,
times in simulation seconds.

Conventions
-----------
* Beam angles follow ROS ``sensor_msgs/LaserScan``: beam ``i`` points at
  ``angle_min + i * angle_increment`` in the sensor frame; ``angle_max = angle_min +
  (n - 1) * angle_increment``. A 360 degree field of view has ``angle_min = -pi`` and
  ``angle_increment = 2 pi / n`` (the first beam is not repeated at +pi); a smaller field
  of view spans ``[-fov/2, +fov/2]`` with both ends included (``fov / (n - 1)`` apart).
  A single beam points straight ahead.
* The sensor sits at the robot centre. Its frame is rotated by a fixed ``heading`` (rad,
  world frame, default 0: sensor frame = world frame); with ``sensor.mount: robot`` it is
  on the robot, turned by the robot truth's heading ``theta`` too (``heading`` is then
  its yaw on the robot).
* The origin inside (or on the boundary of) a shape gives range 0 for every beam in
  :func:`cast_rays`; the scan then reports those beams as no return when ``range_min > 0``
  (a real laser is blind inside an obstacle), or 0 (= invalid in the scan contract).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import get_args

import numpy as np

from shared.messages import LaserScan, LengthUnit, Pose2D, WorldTruth
from shared.scenario import SensorSpec
from shared.seeding import stream_rng
from shared.sequence import NOT_NEWER, RESTART, SeqGate
from shared.trusted import trusted
from shared.trusted_rows import floats

NOISE_STREAM = "sensing.noise"
STAMP_EPS_S = 1e-9  # tolerance on sim-time comparisons (stamps are sums of float steps)

Circles = tuple[np.ndarray, np.ndarray]                 # centres (C, 2), radii (C,)
Boxes = tuple[np.ndarray, np.ndarray, np.ndarray]       # centres (K, 2), half (K, 2), theta (K,)


# --------------------------------------------------------------------------- ray casting
def ray_circle_distances(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                         radii: np.ndarray) -> np.ndarray:
    """Distance (C, B) along each unit ray ``origin + t * dirs[b]`` to its first crossing
    of each circle; +inf for a miss, 0 when the origin is inside or on the circle.

    origin (2,), dirs (B, 2) unit vectors, centres (C, 2), radii (C,): length unit.
    Shapes x beams layout, so that the nearest hit is a fast reduction over axis 0.
    """
    f = origin[None, :] - centres                          # f = o - c            (C, 2)
    b = f @ dirs.T                                         # b = d . f            (C, B)
    c = np.einsum("ij,ij->i", f, f) - radii * radii        # c = |f|^2 - r^2      (C,)
    disc = b * b - c[:, None]                              # t^2 + 2 b t + c = 0: disc = b^2 - c
    t_near = -b - np.sqrt(np.maximum(disc, 0.0))           # t = -b - sqrt(disc)
    hit = (disc >= 0.0) & (t_near >= 0.0)                  # outside: both roots share a sign
    t = np.where(hit, t_near, np.inf)
    return np.where(c[:, None] <= 0.0, 0.0, t)             # origin inside / on the circle


def _slab(o: np.ndarray, d: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters (K, B) of the slab |o + t d| <= h along one box axis.

    o (K,) origin coordinate in each box frame, d (K, B) direction coordinate, h (K,) half
    extent. A ray parallel to the slab (d = 0) gets (-inf, +inf) inside it and an empty
    interval outside (1/0 = inf does it); a parallel ray exactly on the slab's edge gets
    NaN, i.e. a ray running along a box face is a miss.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-h - o)[:, None] * inv                       # t1 = (-h - o) / d
        t2 = (h - o)[:, None] * inv                        # t2 = ( h - o) / d
    return np.minimum(t1, t2), np.maximum(t1, t2)


def ray_box_distances(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                      half: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Distance (K, B) along each unit ray to its first crossing of each rotated box
    (slab method in each box's frame); +inf for a miss, 0 when the origin is inside or on
    the box.

    origin (2,), dirs (B, 2) unit, centres (K, 2), half (K, 2) half extents along the
    box's own axes (length unit), theta (K,) box rotation (rad, counter-clockwise).
    """
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]      # (K, 1)
    rel = origin[None, :] - centres                        # o - c                (K, 2)
    ox = cos[:, 0] * rel[:, 0] + sin[:, 0] * rel[:, 1]     # o' = R(-theta) (o - c)
    oy = -sin[:, 0] * rel[:, 0] + cos[:, 0] * rel[:, 1]
    ux, uy = dirs[:, 0][None, :], dirs[:, 1][None, :]      # (1, B)
    dx = cos * ux + sin * uy                               # d' = R(-theta) d     (K, B)
    dy = -sin * ux + cos * uy
    tx_in, tx_out = _slab(ox, dx, half[:, 0])
    ty_in, ty_out = _slab(oy, dy, half[:, 1])
    t_enter = np.maximum(tx_in, ty_in)                     # t_enter = max of slab entries
    t_exit = np.minimum(tx_out, ty_out)                    # t_exit = min of slab exits
    hit = (t_enter <= t_exit) & (t_enter >= 0.0)
    t = np.where(hit, t_enter, np.inf)
    inside = (np.abs(ox) <= half[:, 0]) & (np.abs(oy) <= half[:, 1])
    return np.where(inside[:, None], 0.0, t)


def nearest_box_hits(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                     half: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``ray_box_distances(...).min(axis=0)``: the nearest box hit of each beam (B,) over
    K >= 1 boxes, compiled (``raycast_kernel.nearest_box_hits``, the same bits)."""
    from . import raycast_kernel

    f = lambda a: np.ascontiguousarray(a, dtype=float)            # noqa: E731
    return raycast_kernel.nearest_box_hits(f(origin), f(dirs), f(centres), f(half),
                                           f(np.cos(theta)), f(np.sin(theta)))


def nearest_circle_hits(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                        radii: np.ndarray) -> np.ndarray:
    """``ray_circle_distances(...).min(axis=0)``: the nearest circle hit of each beam (B,)
    over C >= 1 circles, compiled where that is numpy's bits (``raycast_kernel``: two or
    more circles and beams, and this process's BLAS checked once), else numpy."""
    if len(radii) >= 2 and dirs.shape[0] >= 2 and _circles_compiled():
        from . import raycast_kernel

        f = lambda a: np.ascontiguousarray(a, dtype=float)        # noqa: E731
        return raycast_kernel.nearest_circle_hits(f(origin), f(dirs), f(centres), f(radii))
    return ray_circle_distances(origin, dirs, centres, radii).min(axis=0)


@functools.lru_cache(maxsize=1)
def _circles_compiled() -> bool:
    """Whether the compiled circle casting gives numpy's bits here (checked once, on
    random scenes: ``raycast_kernel.circles_match_numpy``)."""
    from . import raycast_kernel
    return raycast_kernel.circles_match_numpy(ray_circle_distances)


def cast_rays(origin: np.ndarray, angles: np.ndarray, circles: Circles | None,
              boxes: Boxes | None, range_max: float) -> np.ndarray:
    """Exact range (B,) of the nearest hit of each beam, +inf where nothing is hit within
    ``range_max``.

    origin (2,) world frame, length unit; angles (B,) world-frame beam directions, rad;
    circles = (centres (C, 2), radii (C,)); boxes = (centres (K, 2), half extents (K, 2),
    theta (K,) rad); either may be None or empty. A beam starting inside (or on) a shape
    has range 0. Shapes wholly beyond ``range_max`` are culled before casting.
    """
    a = np.asarray(angles, float).reshape(-1)
    return cast_unit_rays(origin, np.stack([np.cos(a), np.sin(a)], axis=1), circles, boxes,
                          range_max)                       # d = (cos a, sin a)


def cast_unit_rays(origin: np.ndarray, dirs: np.ndarray, circles: Circles | None,
                   boxes: Boxes | None, range_max: float) -> np.ndarray:
    """:func:`cast_rays` with the beam directions given as unit vectors dirs (B, 2)."""
    o = np.asarray(origin, float).reshape(2)
    best = np.full(dirs.shape[0], np.inf)
    if circles is not None and len(circles[1]):
        c, r = np.asarray(circles[0], float).reshape(-1, 2), np.asarray(circles[1], float).reshape(-1)
        near = np.hypot(*(c - o).T) - r <= range_max          # cull: |c - o| - r > range_max
        if near.any():
            best = np.minimum(best, nearest_circle_hits(o, dirs, c[near], r[near]))
    if boxes is not None and len(boxes[2]):
        c = np.asarray(boxes[0], float).reshape(-1, 2)
        h = np.asarray(boxes[1], float).reshape(-1, 2)
        th = np.asarray(boxes[2], float).reshape(-1)
        near = np.hypot(*(c - o).T) - np.hypot(*h.T) <= range_max   # circumcircle beyond range
        if near.any():
            best = np.minimum(best, nearest_box_hits(o, dirs, c[near], h[near], th[near]))
    return np.where(best <= range_max, best, np.inf)


# --------------------------------------------------------------------------- beam layout
@dataclass(frozen=True)
class BeamLayout:
    """Beam angles of a scan in the sensor frame (ROS LaserScan convention), rad."""

    angle_min: float
    angle_increment: float
    n: int

    @property
    def angle_max(self) -> float:
        return self.angle_min + (self.n - 1) * self.angle_increment  # ROS: last beam's angle

    def angles(self) -> np.ndarray:
        """(n,) beam angles in the sensor frame, rad."""
        return self.angle_min + np.arange(self.n) * self.angle_increment


def beam_layout(beams: int, fov_deg: float) -> BeamLayout:
    """Beam angles for ``beams`` beams over ``fov_deg`` degrees centred on the heading."""
    fov = math.radians(fov_deg)
    if beams == 1:
        return BeamLayout(0.0, fov, 1)                     # one beam, straight ahead
    if fov_deg >= 360.0:
        return BeamLayout(-math.pi, 2.0 * math.pi / beams, beams)   # no duplicate at +pi
    return BeamLayout(-fov / 2.0, fov / (beams - 1), beams)         # both ends included


def truth_shapes(truth: WorldTruth) -> tuple[Circles, Boxes]:
    """Geometry of the obstacles at ``truth.stamp`` (ids and velocities are not used)."""
    circ = [(o.x, o.y, o.radius) for o in truth.obstacles if o.shape == "circle"]
    rect = [(o.x, o.y, o.width / 2.0, o.height / 2.0, o.theta)
            for o in truth.obstacles if o.shape == "rect"]
    ca = np.asarray(circ, float).reshape(-1, 3)
    ra = np.asarray(rect, float).reshape(-1, 5)
    return (ca[:, :2], ca[:, 2]), (ra[:, :2], ra[:, 2:4], ra[:, 4])


# --------------------------------------------------------------------------- scan model
@dataclass
class SensingCounts:
    truths: int = 0          # truth messages handed to scan()
    scans: int = 0           # scans returned
    duplicates: int = 0      # truths ignored: seq not newer than the last handled
    decimated: int = 0       # truths skipped by rate_hz
    restarts: int = 0        # seq went back to 0 (or far back): a new episode

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class SensingCore:
    """Turns world truth into laser scans.

    ``spec``: the sensor (beams, fov_deg, range_min, range_max, noise_std, noise_std_abs,
    dropout, rate_hz); ``seed``: run seed for the ``sensing.noise`` stream; ``heading``:
    fixed sensor heading in the world frame, rad; ``gate``: the seq rule of
    :mod:`shared.sequence` (a seq back to 0, or more than ``gate.gap`` steps back, is a
    new episode).
    """

    spec: SensorSpec
    seed: int = 0
    heading: float = 0.0
    counts: SensingCounts = field(default_factory=SensingCounts)
    gate: SeqGate = field(default_factory=SeqGate)

    def __post_init__(self) -> None:
        if self.spec.range_min is not None and self.spec.range_min >= self.spec.range_max:
            raise ValueError(f"range_min {self.spec.range_min} must be below range_max "
                             f"{self.spec.range_max}")
        self.layout = beam_layout(self.spec.beams, self.spec.fov_deg)
        self._facing = math.nan
        self._dirs = self.directions(self.heading)
        self.reset()

    def directions(self, facing: float) -> np.ndarray:
        """Unit beam directions (B, 2), world frame, of the laser facing ``facing`` rad;
        kept for the last facing (a laser that does not turn has one)."""
        if facing != self._facing:
            a = facing + self.layout.angles()                     # world-frame beam angles
            self._dirs = np.stack([np.cos(a), np.sin(a)], axis=1)
            self._facing = facing
        return self._dirs

    def facing(self, truth: WorldTruth) -> float:
        """The laser's heading in the world frame, rad: ``heading``, plus the robot's own
        with ``mount: robot``."""
        if self.spec.mount == "robot":
            return float(self.heading + truth.robot.theta)
        return self.heading

    def reset(self) -> None:
        """Forget the last truth and restart the noise stream (a new episode)."""
        self.rng = stream_rng(self.seed, NOISE_STREAM)
        self.gate.reset()
        self.last_seq: int | None = None
        self.last_truth_stamp: float | None = None
        self.last_scan_stamp: float | None = None

    # -- decisions ------------------------------------------------------------------
    def _is_duplicate(self, truth: WorldTruth) -> bool:
        """seq not newer than the last handled (by stamp when seq is -1), and not a
        restart (:class:`shared.sequence.SeqGate`)."""
        return self.gate.check(truth.seq, truth.stamp) == NOT_NEWER

    def _due(self, stamp: float) -> bool:
        """Rate decimation: a scan when sim time advanced by >= 1/rate_hz since the last."""
        if self.spec.rate_hz is None or self.last_scan_stamp is None:
            return True
        return stamp - self.last_scan_stamp >= 1.0 / self.spec.rate_hz - STAMP_EPS_S

    # -- the model ------------------------------------------------------------------
    def measure(self, true_ranges: np.ndarray, range_min: float | None = None) -> np.ndarray:
        """Noisy readings (B,) from exact ranges (B,): gaussian noise, dropout, range_min
        (default: the spec's, 0 if it has none).

        Draws exactly 2 B numbers per call whatever the geometry, so that the stream stays
        aligned from scan to scan.
        """
        s = self.spec
        if range_min is None:
            range_min = s.range_min or 0.0
        z = self.rng.standard_normal(true_ranges.shape[0])
        u = self.rng.random(true_ranges.shape[0])
        hit = np.isfinite(true_ranges) & (true_ranges > 0.0)      # no noise on inf / inside
        r = np.where(hit, true_ranges, 0.0)
        sigma = s.noise_std * r + s.noise_std_abs                 # sigma = k * r + sigma_abs
        out = np.where(hit, r + sigma * z, true_ranges)           # z ~ N(0, 1)
        out = np.where(u < s.dropout, np.inf, out)                # dropout: no return
        return np.where(out < range_min, np.inf, out)             # too close: no return

    def scan(self, truth: WorldTruth, shapes: tuple[Circles, Boxes] | None = None
             ) -> LaserScan | None:
        """The scan for ``truth`` (same stamp and seq), or None for a duplicate or a truth
        skipped by rate decimation. ``shapes``: the obstacles' geometry when the caller has
        it as :func:`truth_shapes` would read it (in process: ``WorldCore.shapes``; the
        truth's own obstacle list is then not read)."""
        self.counts.truths += 1
        verdict = self.gate.admit(truth.seq, truth.stamp)   # resets the gate on a restart
        if verdict == RESTART:                              # a new episode (or a bogus seq)
            self.counts.restarts += 1
            self.reset()
            self.gate.accept(truth.seq, truth.stamp)
        elif verdict == NOT_NEWER:
            self.counts.duplicates += 1
            return None
        self.last_seq, self.last_truth_stamp = truth.seq, truth.stamp
        if not self._due(truth.stamp):
            self.counts.decimated += 1
            return None
        circles, boxes = truth_shapes(truth) if shapes is None else shapes
        facing = self.facing(truth)
        exact = cast_unit_rays((truth.robot.x, truth.robot.y), self.directions(facing), circles,
                               boxes, self.spec.range_max)
        range_min = min(self.spec.min_range(truth.robot.radius),  # default: R / 3
                        0.999 * self.spec.range_max)              # (below range_max)
        ranges = self.measure(exact, range_min)
        scan_time = 0.0 if self.last_scan_stamp is None else max(0.0, truth.stamp - self.last_scan_stamp)
        self.last_scan_stamp = truth.stamp
        self.counts.scans += 1
        lay = self.layout
        pose = dict(x=truth.robot.x, y=truth.robot.y, theta=facing)
        given = dict(stamp=truth.stamp, seq=truth.seq, frame_id="laser",
                     angle_min=lay.angle_min, angle_max=lay.angle_max,
                     angle_increment=lay.angle_increment, time_increment=0.0,
                     scan_time=scan_time, range_min=range_min, range_max=self.spec.range_max,
                     ranges=floats(ranges), pose=pose, unit=truth.unit)
        if not _trusted_scan(given, ranges):                # what could break the schema:
            given["pose"] = Pose2D(**pose)                  # validated, its error raised
            return LaserScan(**given)
        given["pose"] = trusted(Pose2D, pose)
        return trusted(LaserScan, given)


def _trusted_scan(given: dict, ranges: np.ndarray) -> bool:
    """Whether the scan's values are what LaserScan validates (shared.trusted): plain
    finite floats, a plain int seq, ranges not negative (NaN and inf are allowed), 0 <=
    range_min < range_max, and the beam layout's angles (checked when the core was made)."""
    p = given["pose"]
    floats = (given["stamp"], given["scan_time"], given["range_min"], given["range_max"],
              given["angle_min"], given["angle_max"], given["angle_increment"],
              p["x"], p["y"], p["theta"])
    return (all(type(v) is float and math.isfinite(v) for v in floats)
            and type(given["seq"]) is int and given["unit"] in get_args(LengthUnit)
            and given["scan_time"] >= 0.0 and 0.0 <= given["range_min"] < given["range_max"]
            and len(given["ranges"]) > 0 and given["angle_increment"] != 0.0
            and not bool((ranges < 0.0).any()))
