"""Every tracker setting (``TrackingParams``, pydantic: units, bounds, descriptions) and
how the unset ones are filled from the data (``resolved``: ``scale.py``)."""
from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from shared.units import RobotScale, from_metres

from .legs import LegParams
from .people import PeopleParams
from .scale import PRESETS, Basis, defaults, people_default
from .segmentation import FitParams
from .tracker import TrackParams


def _len(desc: str) -> Any:
    return Field(None, gt=0.0, description=desc + " (default from the data: scale.py)")


class TrackingParams(BaseModel):
    """Every tracker setting, with units (the scan's length unit). ``None`` settings are
    filled from the data (the scan's unit, the robot's radius and speed: ``scale.py``)
    when a stream starts; ``resolved(unit, robot)`` gives the filled copy."""

    model_config = ConfigDict(extra="forbid")

    preset: Literal["cm", "m"] | None = Field(
        None, description="deprecated: fill the unset length settings from a fixed table (cm: "
        "the paper's scenarios, m: real lasers) instead of from the data")
    robot_radius: float | None = Field(None, gt=0.0, description="robot radius, length unit: the "
                                       "length settings are multiples of it (default: from the "
                                       "robot's odometry if the tracker gets it, else physical sizes)")
    robot_max_speed: float | None = Field(None, gt=0.0, description="robot maximum speed, length "
                                          "unit/s (with robot_radius)")
    classifier: Literal["kalman", "rings"] = Field(
        "kalman", description="what sets motion/approaching: kalman (v = 0 test) or rings (paper)")
    publish_tentative: bool = Field(True, description="publish tentative tracks too (with "
                                    "confirmed false and their covariance): nothing seen is "
                                    "hidden from the planner")
    warmup_tentative: bool = Field(True, description="publish tentative tracks too during the "
                                   "first confirm_hits scans after a start or reset, so that a "
                                   "planner never gets an empty list only because no track is "
                                   "confirmed yet (it avoids unconfirmed tracks)")
    publish_rings: bool = Field(True, description="compute and publish the ring sensor state")
    people: bool | None = Field(None, description="publish the two legs of a walking person as one "
                                "track (default: on where the data is in metres, scale.py)")
    people_leg_max_m: float = Field(0.3, gt=0.0, description="people: largest leg-size track, m")
    people_pair_dist_m: float = Field(0.5, gt=0.0, description="people: legs of one person within "
                                      "this of each other, m")
    people_speed_tol_m: float = Field(1.5, gt=0.0, description="people: the legs' velocities "
                                      "differ by less than this, m/s")
    people_scans: int = Field(3, ge=1, description="people: consecutive scans moving alike "
                              "before two legs are one person")
    # -- legs (legs.py): a walking person's two legs one detection before association --
    legs: bool | None = Field(None, description="merge two leg-size detections (extent <= "
                              "people_leg_max_m) within people_pair_dist_m of each other, one "
                              "of which arrived (returns in an earlier scan's free space) or "
                              "both in a person track's gate, into one detection (default: as "
                              "people)")
    legs_min_points: int = Field(2, ge=1, description="legs: returns in an earlier scan's free "
                                 "space that make a detection arrived")
    legs_static_hits: int = Field(8, ge=1, description="legs: a detection on a confirmed static "
                                  "track with this many hits is no leg")
    legs_swing_m_s: float = Field(3.0, ge=0.0, description="legs: a leg's speed in its swing "
                                  "(about twice a brisk walk), m/s: legs are merged only in "
                                  "scans longer than people_pair_dist_m / legs_swing_m_s "
                                  "(0.17 s: at 4 Hz, not at 7.5-15 Hz, where leg tracks "
                                  "hold); 0: at any scan rate")
    # -- segmentation ------------------------------------------------------------
    seg_gap: float | None = _len("breakpoint distance added to the adaptive one, length unit")
    seg_lambda_deg: float = Field(10.0, gt=0.0, lt=90.0,
                                  description="smallest surface incidence taken as continuous, deg")
    range_noise: float = Field(0.01, ge=0.0, description="expected range noise std, fraction of range")
    range_noise_abs: float | None = Field(None, ge=0.0,
                                          description="expected additive range noise std, length unit")
    seg_noise_k: float = Field(3.0, ge=0.0, description="noise sigmas added to the breakpoint distance")
    grazing_deg: float = Field(20.0, ge=0.0, lt=90.0, description="a cluster end seen at less than this "
                               "incidence is taken as cut off (the surface may run on), deg")
    min_points: int = Field(3, ge=1, description="returns a cluster needs to be a detection")
    seg_max_beam_gap: int = Field(4, ge=1, description="returns more beams apart than this never "
                                  "connect (runs of missing beams split)")
    # -- fitting -------------------------------------------------------------------
    min_radius: float | None = _len("smallest circle radius, length unit")
    max_radius: float | None = _len("largest circle radius; larger arcs are boxes, length unit")
    circle_rms_ratio: float = Field(1.0, gt=0.0, description="circle kept when rms + margin <= ratio * box rms")
    circle_margin: float = Field(0.5, ge=0.0, description="that margin, in range-noise sigmas")
    fit_tol_abs: float | None = _len("circle fit rms tolerance, length unit")
    fit_tol_frac: float = Field(0.02, ge=0.0, description="circle fit rms tolerance, fraction of range")
    min_extent: float | None = _len("smallest reported box side / circle radius, length unit")
    meas_std_abs: float | None = _len("centre measurement std (R), length unit")
    meas_std_frac: float = Field(0.005, ge=0.0, description="centre measurement std, fraction of range")
    meas_rms_k: float = Field(1.0, ge=0.0, description="centre std grows by this times the fit rms residual")
    occluded_k: float = Field(0.5, ge=0.0, description="R std across the line of sight per unit of "
                              "visible span, when an end of the cluster is hidden (occluder, field of view)")
    large_extent: float | None = _len("boxes longer than this are large (walls), length unit")
    large_k: float = Field(0.3, ge=0.0, description="R std along a large box, fraction of its length")
    concave_k: float = Field(4.0, ge=0.0, description="split clusters at concave junctions deeper "
                             "than this many range-noise sigmas (objects side by side); 0: off")
    corner_dev_frac: float = Field(0.15, gt=0.0, description="clusters longer than large_extent that "
                                   "bend by more than this fraction of it are split at the bend (wall corners)")
    box_angles: int = Field(30, ge=4, le=360, description="orientations tried by the box fit (then refined)")
    # -- filter and tracks ----------------------------------------------------------
    accel_std: float | None = _len("process noise, white acceleration std, length unit/s^2")
    init_speed_std: float | None = _len("velocity std of a new track, length unit/s")
    max_obstacle_speed: float | None = _len("no obstacle moves faster: gates jumps, caps velocities, "
                                            "length unit/s")
    motion_model: Literal["imm-ct", "imm", "cv"] = Field(
        "imm-ct", description="imm-ct: an interacting multiple model bank of a constant-velocity "
        "model and two coordinated-turn models (turn_rate left and right, with the manoeuvre "
        "model's noise: orbits, turns, bounces); imm: constant velocity and a manoeuvre model; "
        "cv: one constant-velocity filter (the first design)")
    turn_rate: float = Field(0.5, gt=0.0, description="imm-ct: turn rate of the coordinated-turn "
                             "models, rad/s")
    maneuver_accel_std: float | None = _len("imm: acceleration std of the manoeuvre model, "
                                            "length unit/s^2")
    p_maneuver: float = Field(0.05, gt=0.0, lt=0.5, description="imm: per scan, probability "
                              "that a constant-velocity motion starts a manoeuvre")
    p_maneuver_end: float = Field(0.2, gt=0.0, lt=0.5, description="imm: per scan, "
                                  "probability that a manoeuvre ends")
    held_surface: bool = Field(False, description="merges (association.merges_of): a cluster holding "
                               "the surface of a missed static track, off its own track's outline, "
                               "is a merge whatever the sizes; off by default: on the demo "
                               "recording it made 2.6 % of the wall samples moving "
                               "(docs/tracking.md)")
    # -- stop mode (filters.py): movers that stop and start ----------------------------
    stop_model: bool = Field(True, description="a stationary mode in the motion bank (velocity "
                             "0, position noise of one scan of accel_std): a mover that stops "
                             "is followed within a scan or two; not part of the lr test's "
                             "motion likelihood; imm and imm-ct (cv stays one filter)")
    p_stop: float = Field(0.01, gt=0.0, lt=0.5, description="stop mode: per scan, probability "
                          "that a motion stops")
    p_start: float = Field(0.1, gt=0.0, lt=0.5, description="stop mode: per scan, probability "
                           "that a stopped mover starts again")
    merge_ratio: float = Field(1.2, ge=0.0, description="a detection more than this times "
                               "larger than its track, that another confirmed track left "
                               "without a detection also gates, is two obstacles merged (passing "
                               "through each other): both coast; 0: off")
    gate_chi2: float = Field(13.82, gt=0.0, description="Mahalanobis gate (2 dof; 13.82 = 99.9 %)")
    gate_distance: float | None = _len("Euclidean gate beyond the extents, length unit")
    gate_modes: Literal["off", "gate", "restart"] = Field(
        "off", description="imm: gate: a detection is in a track's Mahalanobis gate when it "
        "is in the gate of any mode's own prediction (the largest model-conditioned region), "
        "not only of the mixture's moments, for tracks and detections no longer than "
        "large_extent and alike in size: a standing person's first step is followed by its "
        "track; restart: as gate, and such a pair's velocity is the two-point difference "
        "since the track was last seen (a newborn's); off, the default "
        "(docs/tracking.md \"Standing people who walk off\")")
    rigid_min_extent: float | None = Field(None, ge=0.0, description="boxes smaller than this are "
                                           "not taken as rigid (people): no memory of hidden parts, "
                                           "length unit (default from preset)")
    size_ratio_gate: float = Field(2.0, gt=0.0, description="a detection larger than this times the "
                                   "track's extent (plus size_gate_abs) is not that track")
    size_gate_abs: float | None = _len("absolute slack of that size gate, length unit")
    # track life: M-of-N confirmation
    confirm_hits: int = Field(3, ge=1, description="hits to confirm a track (M of M-of-N): "
                              "within the last confirm_window scans")
    confirm_window: int = Field(4, ge=1, le=62, description="scans in which confirm_hits hits "
                                "confirm a track (N of M-of-N; N = confirm_hits: consecutive "
                                "hits): a leg hidden behind the other for single scans is "
                                "still confirmed by its 4th scan")
    continue_tracks: bool = Field(False, description="a track born within the gate of a "
                                  "confirmed track that just lost its detection (outside "
                                  "the Mahalanobis gate: a leg that started or turned) "
                                  "continues it: its id, confirmed at once (off by default: measured, it "
                                  "helps some walkers and hands ids across objects, "
                                  "docs/tracking.md)")
    reid_scans: int = Field(0, ge=0, description="re-identification: a track, at its "
                            "confirmation, that was born within the gates of the association "
                            "(Mahalanobis, distance, reach, size) of a confirmed track deleted "
                            "in the last this many scans and last seen before that birth takes "
                            "the deleted track's id (0: off, the default; 30 measured in docs/tracking.md: fewer simulated switches, lower IDF1 on the recordings)")
    delete_misses: int = Field(6, ge=1, description="consecutive misses to delete a confirmed track")
    tentative_delete_misses: int = Field(2, ge=1, description="misses to delete a tentative track")
    occluded_max_scans: int = Field(30, ge=0, description="a confirmed track hidden behind something "
                                    "nearer coasts this many scans before its misses count")
    partial_k: float = Field(0.3, ge=0.0, description="R std per unit of unseen extent")
    extent_decay: float = Field(0.05, ge=0.0, le=1.0,
                                description="per scan, how fast a remembered box side shrinks to what is seen")
    anchor_movers: bool = Field(False, description="a moving box seen longer than remembered along "
                                "an axis, one end where predicted and the other beyond it by more "
                                "than the noise (a part revealed, a neighbour merged in): its centre "
                                "is measured from the end that stays and the state moves with the "
                                "growth (false, the default: the visible centre, the growth read as "
                                "motion; on: movers' velocity RMSE 0.4-2.5 points lower in "
                                "simulation, dynamic45 17 of 20 goa successes instead of 19)")
    own_extent: bool = Field(True, description="a track's remembered extent holding returns of "
                             "another cluster or free space is cut back to its own, so a track "
                             "merged with a neighbour splits again when the two separate; a "
                             "cluster with returns inside another track grows no side of its "
                             "track's extent (false: the extent memory of the earlier versions)")
    radius_alpha: float = Field(0.2, gt=0.0, le=1.0, description="EMA weight of a new circle radius")
    shape_votes: int = Field(5, ge=1, description="cap of the circle/box vote")
    absorb_margin: float | None = _len("a spare detection within this of a large track is part of it, length unit")
    max_pos_std: float | None = _len("a track whose position std exceeds this has diverged and is "
                                     "deleted (counted as diverged; so is one with a non-finite "
                                     "state), length unit")
    max_dt_s: float = Field(2.0, gt=0.0, description="a gap between scans above this resets the tracks, s")
    reset_backjump_s: float = Field(1.0, gt=0.0,
                                    description="stamp going back by more than this resets (bag restarted), s")
    # -- Kalman classifier --------------------------------------------------------------
    motion_test: Literal["lr", "chi2"] | None = Field(
        None, description="kalman classifier's test: lr (log-likelihood ratio of the motion "
        "models against a static filter, summed over the detections and capped), chi2 (v = 0 "
        "test, the first design); default lr (the deprecated preset m: chi2)")
    static_pos_std: float | None = _len("lr: drift of a static obstacle's measured centre "
                                        "(partial views), length unit/sqrt(s)")
    lr_moving: float = Field(1.0, description="lr: moving evidence above this log-likelihood ratio")
    lr_static: float = Field(-2.0, description="lr: static evidence below this log-likelihood ratio")
    lr_max: float = Field(8.0, gt=0.0, description="lr: the summed ratio is capped at +-this "
                          "(how fast it can change its mind)")
    moving_chi2: float | None = Field(None, gt=0.0, description="v = 0 test: moving evidence above "
                                      "(2 dof; 5.99 = 95 %, 13.8 = 99.9 %; default from preset)")
    static_chi2: float | None = Field(None, gt=0.0, description="v = 0 test: static evidence below "
                                      "(2 dof; default from preset)")
    min_moving_speed: float | None = _len("moving evidence also needs this speed, length unit/s")
    moving_scans: int = Field(1, ge=1, description="consecutive moving evidence to switch to "
                              "moving (the lr test sums its evidence already)")
    static_scans: int = Field(8, ge=1, description="consecutive static evidence to switch back")
    fs_window: int = Field(30, ge=0, description="moving needs free-space evidence (a return "
                           "where an earlier scan saw free space, or an earlier return of the "
                           "track where this scan does) within this many scans; 0: off")
    fs_moving: bool = Field(True, description="free-space evidence this scan is moving "
                            "evidence by itself (with the speed) where the lr test's ratio is "
                            "above fs_llr (short of lr_moving)")
    fs_llr: float = Field(0.0, description="free-space test: the log-likelihood ratio above "
                          "which this scan's free-space evidence is moving evidence")
    fs_lags: tuple[int, ...] = Field((1, 2, 4, 8, 16), description="free-space test: the earlier "
                                     "scans compared, scans back")
    fs_k: float = Field(3.0, gt=0.0, description="free-space test: range noise sigmas a beam "
                        "must go beyond a return")
    fs_dropout_beams: int = Field(8, ge=0, description="free-space test: a run of up to this "
                                  "many beams without a return between two returns one surface "
                                  "joins is that surface (a dropout), not free space; 0: off")
    approach_deadband: float | None = _len("|radial rate| below this keeps the approach flag, length unit/s")
    # -- rings ------------------------------------------------------------------------
    ring_r1: float | None = Field(None, gt=0.0, description="R1 (minimum safe distance), length unit; "
                                  "default ring_r1_frac * range_max")
    ring_r2: float | None = Field(None, gt=0.0, description="R2, length unit; default evenly spaced")
    ring_r3: float | None = Field(None, gt=0.0, description="R3, length unit; default evenly spaced")
    ring_r1_frac: float = Field(0.2, gt=0.0, lt=1.0, description="R1 as a fraction of range_max")
    ring_points: Literal["outline", "profile"] = Field(
        "outline", description="intersections from the fitted outline or the range profile")
    ring_period_scans: int = Field(5, ge=1, description="sampling period T of the ring rule, scans")
    ring_tolerance: float | None = _len("ring points closer than this are unchanged, length unit")
    ring_match_gate: float | None = _len("obstacles T apart matched within this, length unit")
    ring_moving_scans: int = Field(2, ge=1, description="consecutive non-static verdicts to switch to moving")
    ring_static_scans: int = Field(5, ge=1, description="consecutive static verdicts to switch back")

    @model_validator(mode="after")
    def _fill_preset(self) -> "TrackingParams":
        if self.preset is not None:
            for name, value in PRESETS[self.preset].items():
                if getattr(self, name) is None:
                    setattr(self, name, value)
        if self.static_chi2 is not None and self.moving_chi2 is not None \
                and self.static_chi2 >= self.moving_chi2:
            raise ValueError("static_chi2 must be below moving_chi2 (hysteresis)")
        if self.lr_static >= self.lr_moving:
            raise ValueError("lr_static must be below lr_moving (hysteresis)")
        return self

    def robot_scale(self) -> RobotScale | None:
        """The robot given in the settings, if any."""
        if self.robot_radius is None or self.robot_max_speed is None:
            return None
        # in the scan's unit, whatever it is ("": see TrackingCore._robot_in)
        return RobotScale(radius=self.robot_radius, max_speed=self.robot_max_speed, dt=0.1,
                          unit="")

    def resolved(self, unit: str = "m", robot: RobotScale | None = None
                 ) -> tuple["TrackingParams", Basis]:
        """A copy with every unset setting filled for data in ``unit`` (robot-relative
        with ``robot``, else physical; ``preset`` wins), and what the defaults came from."""
        robot = robot if robot is not None else self.robot_scale()
        if robot is not None and robot.unit != unit:
            robot = RobotScale(robot.radius, robot.max_speed, robot.dt, unit)
        vals, basis = defaults(unit, robot, self.preset)
        d = self.tracking_params().model_dump()
        for name, value in vals.items():
            if d.get(name) is None:
                d[name] = value
        if d.get("people") is None:
            d["people"] = people_default(unit, robot)
        if d.get("legs") is None:
            d["legs"] = d["people"]
        return TrackingParams(**d), basis

    def people_params(self, unit: str) -> PeopleParams:
        """The people settings (physical sizes, m) in ``unit``."""
        return PeopleParams(leg_max=from_metres(self.people_leg_max_m, unit),
                            pair_dist=from_metres(self.people_pair_dist_m, unit),
                            speed_tol=from_metres(self.people_speed_tol_m, unit),
                            scans=self.people_scans)

    def legs_params(self, unit: str) -> LegParams:
        """The leg merge settings (physical sizes, m) in ``unit``."""
        return LegParams(leg_max=from_metres(self.people_leg_max_m, unit),
                         pair_dist=from_metres(self.people_pair_dist_m, unit),
                         min_points=self.legs_min_points, static_hits=self.legs_static_hits,
                         follow_chi2=self.gate_chi2,
                         swing=from_metres(self.legs_swing_m_s, unit))

    def fit_params(self) -> FitParams:
        return FitParams(min_radius=self.min_radius, max_radius=self.max_radius,
                         circle_rms_ratio=self.circle_rms_ratio, fit_tol_abs=self.fit_tol_abs,
                         fit_tol_frac=self.fit_tol_frac, min_extent=self.min_extent,
                         meas_std_abs=self.meas_std_abs, meas_std_frac=self.meas_std_frac,
                         large_extent=self.large_extent, large_k=self.large_k,
                         box_angles=self.box_angles, rms_k=self.meas_rms_k,
                         occluded_k=self.occluded_k, noise_frac=self.range_noise,
                         noise_abs=self.range_noise_abs, circle_margin=self.circle_margin,
                         grazing_rad=math.radians(self.grazing_deg))

    def track_params(self) -> TrackParams:
        return TrackParams(
            accel_std=self.accel_std, init_speed_std=self.init_speed_std,
            gate_chi2=self.gate_chi2, gate_distance=self.gate_distance,
            confirm_hits=self.confirm_hits, confirm_window=self.confirm_window,
            continue_tracks=self.continue_tracks, reid_scans=self.reid_scans,
            delete_misses=self.delete_misses,
            tentative_delete_misses=self.tentative_delete_misses, partial_k=self.partial_k,
            large_extent=self.large_extent, extent_decay=self.extent_decay,
            anchor_movers=self.anchor_movers,
            radius_alpha=self.radius_alpha, shape_votes=self.shape_votes,
            moving_chi2=self.moving_chi2, static_chi2=self.static_chi2,
            min_moving_speed=self.min_moving_speed, moving_scans=self.moving_scans,
            static_scans=self.static_scans, approach_deadband=self.approach_deadband,
            absorb_margin=self.absorb_margin, occluded_max_scans=self.occluded_max_scans,
            size_ratio_gate=self.size_ratio_gate, rigid_min_extent=self.rigid_min_extent,
            max_obstacle_speed=self.max_obstacle_speed, size_gate_abs=self.size_gate_abs,
            gate_modes=self.gate_modes,
            motion_model=self.motion_model, maneuver_accel_std=self.maneuver_accel_std,
            turn_rate=self.turn_rate, stop_model=self.stop_model, p_stop=self.p_stop,
            p_start=self.p_start,
            static_pos_std=self.static_pos_std, p_switch=(self.p_maneuver, self.p_maneuver_end),
            motion_test=self.motion_test, lr_moving=self.lr_moving, lr_static=self.lr_static,
            lr_max=self.lr_max, merge_ratio=self.merge_ratio, max_pos_std=self.max_pos_std,
            fs_window=self.fs_window, fs_moving=self.fs_moving, fs_llr=self.fs_llr,
            own_extent=self.own_extent, held_surface=self.held_surface)

    def tracking_params(self) -> "TrackingParams":
        """Only the tracker's fields (a Settings subclass carries more)."""
        return TrackingParams(**{k: getattr(self, k) for k in TrackingParams.model_fields})
