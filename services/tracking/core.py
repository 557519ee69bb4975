"""Obstacle tracking core (pure: no I/O, no clock, no Zenoh).

``TrackingCore.step(scan)`` takes one ``LaserScan`` and returns the ``ObstacleList`` to
publish (and the ``RingSensorState`` when rings are on), or ``None`` for a scan that is
ignored (not newer than the last one: counted). Pipeline per scan:

1. scan -> world-frame points of the valid returns (segmentation.scan_points),
2. adaptive-breakpoint clustering and circle / oriented-box fits (segmentation),
3. gated optimal assignment; per track a filterpy KalmanFilter holding the state of an
   IMM bank (constant velocity + manoeuvre), the arithmetic batched over all tracks
   (tracker),
4. static / moving classification: ``kalman`` (the likelihood-ratio test of the motion
   models against a static filter, or the chi-square test of v = 0, with hysteresis;
   moving only with free-space evidence, freespace.py) or
   ``rings`` (the paper's four-ring rule, rings.py; velocities still from the filter),
5. the messages.

Lengths are in the scan's length unit (``scan.unit``). The unset length-valued settings
are filled from the data when a stream starts (``scale.py``): multiples of the robot's
radius and speed when the tracker knows its robot (``set_robot(odom)``), else physical
sizes in metres converted into the unit. Settings: ``settings.TrackingParams``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel

from shared.messages import (LaserScan, ObstacleList, Pose2D, RingSensorState,
                             TrackedObstacle)
from shared.sequence import NOT_NEWER, RESTART, SeqGate
from shared.trusted import trusted
from shared.trusted_rows import rows
from shared.units import RobotScale, metres_per

from .arrays import LazyModule
from .freespace import FreeSpace
from .legs import Legs
from .people import People, person_messages
from .rings import RingResult, RingSensor
from .static import StaticGeometry, moving_clusters, static_geometry
from .scale import PRESETS  # noqa: F401 (re-exported)
from .segmentation import (Detections, ScanView, cluster_points, detect, neighbour_gaps,
                           scan_points, split_concave, split_corners)
from .settings import TrackingParams  # noqa: F401 (the settings live in settings.py)
from .tracker import RING_CODES, MultiTracker, Track
from .preload import warm_kernels



@dataclass
class StepResult:
    obstacles: ObstacleList
    rings: RingSensorState | None
    detections: Detections
    ring_result: RingResult | None = None


@dataclass
class CoreStats:
    scans: int = 0            # scans handled
    stale: int = 0            # ignored: seq / stamp not newer than the last
    resets: int = 0           # tracker resets (time went back, or a long gap)
    seq_restarts: int = 0     # seq far back or back to 0 (shared.sequence): a new seq base
    detections: int = 0       # detections over all scans

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class TrackingCore:
    """One sensor's obstacle tracker. Not thread-safe (the Bus never calls concurrently)."""

    def __init__(self, params: TrackingParams | None = None):
        self.settings = params.tracking_params() if params is not None else TrackingParams()
        self.robot: RobotScale | None = self.settings.robot_scale()   # set_robot() overrides
        self.stats = CoreStats()
        self.last_stamp: float | None = None
        self.last_seq: int | None = None
        self.seq_gate = SeqGate(unsequenced="accept")   # seq -1: ordered by stamp below
        self.scans_since_reset = 0   # scans handled since the start or the last reset
        self.last_origin: np.ndarray | None = None
        self.robot_vel = np.zeros(2)
        self.tracker: MultiTracker | None = None
        self._rescale = False   # set_robot() got another robot: rescale at the next scan
        self._configure("m")
        warm_kernels()   # once per process: no real scan loads a kernel (preload.py)

    def _configure(self, unit: str) -> None:
        """Fill the unset settings for a stream in ``unit`` (``scale.py``) and build the
        pieces; the track ids go on."""
        robot = self._robot_in(unit)
        self.params, self.basis = self.settings.resolved(unit, robot)
        self._key = (unit, robot)
        p = self.params
        self.fit = p.fit_params()
        next_id = self.tracker.next_id if self.tracker is not None else 0
        stats = self.tracker.stats if self.tracker is not None else None
        self.tracker = MultiTracker(p.track_params())
        self.tracker.next_id = next_id
        if stats is not None:
            self.tracker.stats = stats
        self.rings = RingSensor(period_scans=p.ring_period_scans, tolerance=p.ring_tolerance,
                                match_gate=p.ring_match_gate, method=p.ring_points,
                                r1=p.ring_r1, r2=p.ring_r2, r3=p.ring_r3, r1_frac=p.ring_r1_frac)
        self.use_rings = p.publish_rings or p.classifier == "rings"
        self.people = People(p.people_params(unit)) if p.people else None
        self.legs = Legs(p.legs_params(unit)) if p.legs else None   # legs.py
        self.freespace = (FreeSpace(p.fs_lags, p.fs_k, p.range_noise, p.range_noise_abs,
                                    dropout_beams=p.fs_dropout_beams)
                          if p.fs_window > 0 else None)

    def _robot_in(self, unit: str) -> RobotScale | None:
        """The known robot's scales in ``unit``."""
        robot = self.robot
        if robot is None or robot.unit in (unit, ""):
            return None if robot is None else RobotScale(robot.radius, robot.max_speed,
                                                         robot.dt, unit)
        k = metres_per(robot.unit) / metres_per(unit)
        return RobotScale(robot.radius * k, robot.max_speed * k, robot.dt, unit)

    def set_robot(self, odom: object) -> None:
        """The robot's own scales from its odometry (radius, max_speed, dt, unit): the
        unset length settings become multiples of them from the next scan (a robot that
        becomes known, or changes, after the stream started resets the tracks once).
        Settings robot_radius/max_speed win."""
        if self.settings.robot_scale() is not None:
            return
        try:
            robot = RobotScale.of(odom)
        except (AttributeError, TypeError, ValueError):
            return
        if robot != self.robot:
            self.robot = robot
            self._rescale = True

    # ------------------------------------------------------------------ time
    def reset(self) -> None:
        """Forget every track (a new episode, a replayed bag restarted)."""
        self.tracker.reset()
        self.rings.reset()
        if self.freespace is not None:
            self.freespace.reset()
        if self.people is not None:
            self.people.reset()
        if self.legs is not None:
            self.legs.reset()
        self.last_stamp = None
        self.last_seq = None
        self.seq_gate.reset()
        self.last_origin = None
        self.robot_vel = np.zeros(2)
        self.scans_since_reset = 0

    def _accept(self, scan: LaserScan) -> float | None:
        """dt since the last scan (0.0 for the first), or None to ignore the scan.

        Time back by more than ``reset_backjump_s``: a new stream, the tracks are reset.
        Otherwise the stamp must advance and the seq be newer (:class:`shared.sequence.
        SeqGate`); a seq far back or back to 0 (a restarted publisher, or the scan after
        a bogus huge seq) is taken as a new seq base, and the tracks go on (the stamp
        says the time went on)."""
        p = self.params
        if self.last_stamp is None:
            return 0.0
        back = self.last_stamp - scan.stamp
        if back > p.reset_backjump_s:
            self.stats.resets += 1
            self.reset()
            return 0.0
        verdict = self.seq_gate.check(scan.seq, scan.stamp)
        if scan.stamp <= self.last_stamp or verdict == NOT_NEWER:
            self.stats.stale += 1
            return None
        if verdict == RESTART:
            self.stats.seq_restarts += 1
            self.seq_gate.reset()                        # step() records this scan's seq
        dt = scan.stamp - self.last_stamp
        if dt > p.max_dt_s:
            self.stats.resets += 1
            self.reset()
            return 0.0
        return dt

    # ------------------------------------------------------------------ step
    def step(self, scan: LaserScan) -> StepResult | None:
        """Process one scan. Returns None when the scan is ignored (counted in stats)."""
        dt = self._accept(scan)
        if dt is None:
            return None
        unit = scan.unit
        if self.scans_since_reset == 0 or self._rescale:
            self._rescale = False
            if (unit, self._robot_in(unit)) != self._key:
                if self.scans_since_reset:
                    # the robot became known (or changed) after the stream started: the
                    # tracks were made with other lengths, start again (counted)
                    self.stats.resets += 1
                    self.reset()
                self._configure(unit)
        elif unit != self._key[0]:
            # the unit changed within a stream: a new stream
            self.stats.resets += 1
            self.reset()
            self._configure(unit)
        p = self.params
        pts = scan_points(scan)
        lam = math.radians(p.seg_lambda_deg)
        gaps = neighbour_gaps(pts, p.seg_gap, lam, p.range_noise, p.range_noise_abs,
                              p.seg_noise_k)
        cl = cluster_points(pts, p.seg_gap, lam, p.range_noise, p.range_noise_abs,
                            p.seg_noise_k, p.min_points, p.seg_max_beam_gap, gaps)
        if p.concave_k > 0:
            cl = split_concave(pts, cl, p.range_noise, p.range_noise_abs, p.concave_k,
                               p.min_points)
        cl = split_corners(pts, cl, p.large_extent, p.corner_dev_frac * p.large_extent)
        dets = detect(pts, cl, self.fit)
        origin = pts.origin
        if self.last_origin is not None and dt > 0.0:
            # robot velocity from consecutive sensor positions: v_r = (o_k - o_k-1) / dt
            self.robot_vel = (origin - self.last_origin) / dt
        view = ScanView.of_points(pts, scan)
        # the free-space tests' view: dropouts filled (freespace.fill_dropouts)
        fview = self.freespace.seen(view) if self.freespace is not None else None
        free = self.freespace.evidence(dets, fview) if self.freespace is not None else None
        # legs.py: a walking person's two legs one detection (src: old -> new index)
        src = None
        if self.legs is not None:
            dets, src = self.legs.step(dets, free, self.tracker.tab, dt)
        self.tracker.step(dets, scan.stamp, dt, origin, self.robot_vel, view, free)
        if self.freespace is not None:
            self.freespace.remember(dets, fview, self.tracker.tab)
        # the returns' distances and bearings the free-space evidence took (same origin)
        polar = (self.freespace.polar_of(dets.xy, fview)
                 if self.freespace is not None and fview.origin is dets.origin else None)
        rres = self.rings.step(dets, scan.range_max, polar) if self.use_rings else None
        if rres is not None:
            self._apply_rings(rres)
        self.last_stamp = scan.stamp
        self.last_seq = scan.seq if scan.seq >= 0 else self.last_seq
        self.seq_gate.accept(scan.seq, scan.stamp)
        self.last_origin = origin
        self.stats.scans += 1
        self.scans_since_reset += 1
        self.stats.detections += dets.k
        tab = self.tracker.tab
        mc = moving_clusters(dets.k, tab["last_detection"], tab["moving"],
                             self.tracker.moving_merged)
        if src is not None:
            mc = mc[src]   # legs.py: per segmentation cluster
        geo = static_geometry(pts, cl, mc, p.seg_gap, lam, p.range_noise, p.range_noise_abs,
                              p.seg_noise_k, gaps=gaps)
        obstacles = self._obstacle_list(scan, geo)
        rings_msg = None
        if rres is not None and p.publish_rings:
            fields = {"stamp": scan.stamp, "seq": scan.seq, "radii": rres.radii.tolist(),
                      "matrix": rres.matrix.tolist(), "counts": rres.counts.tolist(),
                      "verdicts": list(rres.verdicts)}
            # the radii come from the scan's range_max (validated where it came in)
            rings_msg = (trusted(RingSensorState, fields) if np.isfinite(rres.radii).all()
                         else RingSensorState(**fields))
        return StepResult(obstacles, rings_msg, dets, rres)

    def _apply_rings(self, rres: RingResult) -> None:
        """Ring verdicts to tracks: each track takes the verdict of the detection it was
        associated with this scan (association is by position), with hysteresis
        (``track_kernel.ring_rows``; the numpy version: ``tests/tracking/
        reference_tracks.apply_rings``)."""
        p = self.params
        tab = self.tracker.tab
        if tab.size == 0 or not len(rres.verdicts):
            return
        codes = rres.codes if rres.codes is not None else np.array(
            [RING_CODES[v] for v in rres.verdicts], np.int64)
        _tk.ring_rows(tab["last_detection"], codes, np.asarray(rres.approaching, bool),
                      tab["ring_verdict"], tab["ring_approaching"], tab["ring_st"],
                      tab["ring_mv"], tab["ring_moving"], int(p.ring_static_scans),
                      int(p.ring_moving_scans))

    # ------------------------------------------------------------------ output
    def _publish_tentative(self) -> bool:
        """Tentative tracks are published when asked for, and during the warm-up after a
        start or reset (scans 1 .. confirm_hits)."""
        p = self.params
        return p.publish_tentative or (p.warmup_tentative
                                       and self.scans_since_reset <= p.confirm_hits)

    def published_tracks(self) -> list[Track]:
        pub_tent = self._publish_tentative()
        return [t for t in self.tracker.tracks if t.confirmed or pub_tent]

    def _obstacle_list(self, scan: LaserScan, geo: StaticGeometry | None = None) -> ObstacleList:
        rings = self.params.classifier == "rings"
        tab = self.tracker.tab
        conf = tab["confirmed"]
        # the published rows (read only below: the table itself when all are published)
        sel = tab if self._publish_tentative() or conf.all() else tab[conf]
        obstacles = []
        if self.people is not None:
            # two legs moving alike: one person track in place of both
            pairs = self.people.step(sel)
            if pairs:
                moving = sel["ring_moving"] if rings else sel["moving"]
                p = self.params
                obstacles = person_messages(sel, pairs, moving, p.moving_chi2, p.min_moving_speed)
                keep = np.ones(sel.size, bool)
                keep[[i for pr in pairs for i in pr]] = False
                sel = sel[keep]
        obstacles = obstacle_messages(sel, rings) + obstacles
        return obstacle_list(scan, self.params.classifier, obstacles, geo)


def obstacle_list(scan: LaserScan, classifier: str, obstacles: list[TrackedObstacle],
                  geo: StaticGeometry | None) -> ObstacleList:
    """The ObstacleList of one scan: its stamp, seq, run, unit and sensor pose (the scan
    was validated where it came in), the track messages and the static geometry. Built
    trusted when the static geometry is finite, else validated (the schema's error)."""
    fields = {"stamp": scan.stamp, "seq": scan.seq, "run": scan.run, "unit": scan.unit,
              "classifier": classifier,
              "sensor_pose": trusted(Pose2D, {"x": scan.pose.x, "y": scan.pose.y,
                                              "theta": scan.pose.theta}),
              "range_max": scan.range_max, "fov": [scan.angle_min, scan.angle_max],
              "obstacles": obstacles}
    if geo is not None:
        # a sum is finite only when every term is (an overflow: validated, as NaN would be)
        ok = (math.isfinite(geo.points.sum() + geo.segments.sum())
              and math.isfinite(geo.sigma) and geo.sigma >= 0.0)
        fields.update(static_fields(geo))
        if not ok:
            fields["sensor_pose"] = Pose2D(x=scan.pose.x, y=scan.pose.y, theta=scan.pose.theta)
            return ObstacleList(**fields)
    return trusted(ObstacleList, fields)


def static_fields(geo: StaticGeometry | None) -> dict:
    """The ObstacleList fields of the static geometry (the rows keep their arrays: the
    codec packs them from those, ``shared.trusted_rows``)."""
    if geo is None:
        return {}
    return {"static_points": rows(geo.points), "static_sigma": geo.sigma,
            "static_segments": rows(geo.segments)}


_set = object.__setattr__
_mk = LazyModule(f"{__package__}.message_kernel")   # compiled (numba), on first use
_tk = LazyModule(f"{__package__}.track_kernel")


def obstacle_messages(rows: np.ndarray, rings: bool = False) -> list[TrackedObstacle]:
    """TrackedObstacle messages of track-table rows (motion from the ring rule when
    ``rings``). Built trusted (``trusted``) when every number is finite and every
    extent, id, age and hit count non-negative, as the schema asks; else validated
    (``validated_obstacle_messages``: the schema's error is raised, as before). The
    numbers of all rows in one compiled pass (``message_kernel.obstacle_numbers``)."""
    if rows.size == 0:
        return []
    moving = rows["ring_moving"] if rings else rows["moving"]
    appr = rows["ring_approaching"] if rings else rows["approaching"]
    # one row of numbers per track: x y vx vy pos_cov(4) vel_cov(4) radius length width
    # theta; a static track has no velocity (its filter's small residual is not published);
    # one row of integers: id age hits and the flags moving, circle, approaching, confirmed
    num, ints, ok = _mk.obstacle_numbers(rows["x"], rows["P"], rows["radius"], rows["size"],
                                         rows["theta"], rows["score"], moving, rows["id"],
                                         rows["age"], rows["hits"], appr, rows["confirmed"])
    if not ok:
        return validated_obstacle_messages(rows, rings)
    new, fields, blank = TrackedObstacle.__new__, _TRACK_FIELDS, _TRACK_BLANK
    shapes, motions, flag = _SHAPES, _MOTIONS, _BOOL
    out = []
    for v, (tid, age, hits, mo, ci, ap, co) in zip(num.tolist(), ints.tolist()):
        # ``trusted`` with every field given, inlined (30 messages a scan): the fields in
        # declaration order (a copy of the blank's keys), the instance's slots set directly
        d = blank.copy()
        d["id"] = tid
        d["x"], d["y"], d["vx"], d["vy"] = v[0], v[1], v[2], v[3]
        d["pos_cov"], d["vel_cov"], d["shape"] = v[4:8], v[8:12], shapes[ci]
        d["radius"], d["length"], d["width"], d["theta"] = v[12], v[13], v[14], v[15]
        d["motion"], d["approaching"] = motions[mo], flag[ap]
        d["age"], d["hits"], d["confirmed"] = age, hits, flag[co]
        m = new(TrackedObstacle)
        _set_dict(m, d)
        _set_fields(m, fields.copy())
        _set_extra(m, None)
        _set_private(m, None)
        out.append(m)
    return out


_SHAPES, _MOTIONS, _BOOL = ("box", "circle"), ("static", "moving"), (False, True)
_TRACK_FIELDS = set(TrackedObstacle.model_fields)
_TRACK_BLANK = dict.fromkeys(TrackedObstacle.model_fields)   # every field, in order
# a pydantic model's own slots, set as ``object.__setattr__`` sets them
_set_dict = object.__getattribute__(BaseModel, "__dict__")["__dict__"].__set__
_set_fields = BaseModel.__pydantic_fields_set__.__set__
_set_extra = BaseModel.__pydantic_extra__.__set__
_set_private = BaseModel.__pydantic_private__.__set__


def validated_obstacle_messages(rows: np.ndarray, rings: bool = False
                                ) -> list[TrackedObstacle]:
    """``obstacle_messages`` through the schema's validation (one model at a time)."""
    if rows.size == 0:
        return []
    x = rows["x"].tolist()
    P = rows["P"]
    pos_cov = P[:, :2, :2].reshape(-1, 4).tolist()
    vel_cov = P[:, 2:, 2:].reshape(-1, 4).tolist()
    circle = (rows["score"] > 0).tolist()
    size = rows["size"].tolist()
    moving = (rows["ring_moving"] if rings else rows["moving"]).tolist()
    appr = (rows["ring_approaching"] if rings else rows["approaching"]).tolist()
    out = []
    for i, (tid, rad, th, age, hits, conf) in enumerate(zip(
            rows["id"].tolist(), rows["radius"].tolist(), rows["theta"].tolist(),
            rows["age"].tolist(), rows["hits"].tolist(), rows["confirmed"].tolist())):
        xi, c = x[i], circle[i]
        vx, vy = (xi[2], xi[3]) if moving[i] else (0.0, 0.0)
        out.append(TrackedObstacle(
            id=tid, x=xi[0], y=xi[1], vx=vx, vy=vy, pos_cov=pos_cov[i], vel_cov=vel_cov[i],
            shape="circle" if c else "box", radius=rad,
            length=0.0 if c else size[i][0], width=0.0 if c else size[i][1],
            theta=0.0 if c else th, motion="moving" if moving[i] else "static",
            approaching=appr[i], age=age, hits=hits, confirmed=conf))
    return out


def track_message(t: Track, rings: bool = False) -> TrackedObstacle:
    """The TrackedObstacle of a track (motion from the ring rule when ``rings``)."""
    return obstacle_messages(t._mt.tab[t.row:t.row + 1], rings)[0]
