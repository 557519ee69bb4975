"""Tracker parameters (one frozen dataclass, filled by ``core.TrackingParams``)."""
from __future__ import annotations

import math
from dataclasses import dataclass

@dataclass(frozen=True)
class TrackParams:
    """Tracker parameters (length unit = the scan's; s; see docs/tracking.md)."""

    accel_std: float               # process noise: white acceleration std, length unit/s^2
    init_speed_std: float          # initial velocity std of a new track, length unit/s
    gate_chi2: float               # Mahalanobis gate on the innovation (2 dof)
    gate_distance: float           # and Euclidean gate beyond the extents, length unit
    confirm_hits: int              # hits within the last confirm_window scans to confirm
    delete_misses: int             # consecutive misses to delete a confirmed track
    tentative_delete_misses: int   # ... a tentative one
    partial_k: float               # R inflation per unit of unseen extent (std/slack)
    large_extent: float            # boxes longer than this are large (walls), length unit
    extent_decay: float            # per scan, how fast a moving box's remembered size
    radius_alpha: float            # EMA weight of a new circle radius
    shape_votes: int               # |score| cap of the circle/box vote
    moving_chi2: float             # cv: v = 0 rejected (moving evidence) above this
    static_chi2: float             # cv: v = 0 accepted (static evidence) below this
    min_moving_speed: float        # moving evidence also needs this speed, length unit/s
    moving_scans: int              # consecutive moving evidence to switch to moving
    static_scans: int              # consecutive static evidence to switch back
    approach_deadband: float       # |radial rate| below this keeps the last verdict, length unit/s
    absorb_margin: float           # a spare detection within this of a large track is part of it
    thin_frac: float = 0.5         # a box axis seen below this fraction of its size: near face only
    face_frac: float = 0.7         # ... when the other axis is seen over this fraction (a whole face)
    depth_k: float = 0.1           # R std per unit of depth completed behind a near face
    theta_alpha: float = 0.3       # EMA weight of a new box orientation
    extent_alpha: float = 0.2      # EMA weight of a box side that grew without being revealed
    anchor_movers: bool = False    # a mover longer than remembered, one end where predicted:
    #                                centre from that end, the state moves with the growth
    large_angle_rad: float = 0.17  # a view of a wall within this angle of it can extend it
    size_ratio_gate: float = 2.0   # detections larger than this times the track (+ size_gate_abs)
    size_gate_abs: float = 0.0     #   are another object merged in, length unit
    rigid_min_extent: float = 0.0  # boxes smaller than this are not rigid: no extent memory
    max_obstacle_speed: float = math.inf  # no obstacle moves faster, length unit/s
    gate_modes: str = "off"        # off | gate | restart: the Mahalanobis gate of any IMM
    #                                mode, not only the mixture's; restart: such a pair's
    #                                velocity from the two-point difference
    occluded_max_scans: int = 30   # a hidden confirmed track coasts this long before misses count
    confirm_window: int = 4        # M-of-N confirmation: confirm_hits hits in this many scans
    continue_tracks: bool = False  # a newborn where a confirmed track lost its detection
    #                                continues it (its id, confirmed)
    reid_scans: int = 0            # a track confirmed within the gates of a confirmed one
    #                                deleted in the last this many scans takes its id
    #                                (reid.py; 0: off, the default: on the recordings
    #                                it handed ids across people)
    motion_model: str = "imm-ct"   # "imm-ct" (CV / coordinated turns left and right),
    #                                "imm" (CV / manoeuvre bank) or "cv" (one CV filter)
    turn_rate: float = 0.5         # imm-ct: turn rate of the coordinated-turn models, rad/s
    maneuver_accel_std: float = 4.0    # imm: the manoeuvre model's acceleration std, length unit/s^2
    p_switch: tuple = (0.05, 0.2)  # imm: per scan, CV -> manoeuvre, manoeuvre -> CV
    mu0: tuple = (0.9, 0.1)        # imm: model probabilities of a new track (CV, manoeuvre;
    #                                imm-ct: CV, the turns share the second)
    static_pos_std: float = 0.05   # lr: static filter's position drift, length unit/sqrt(s)
    motion_test: str = "lr"        # static/moving: "lr" (likelihood ratio of the motion
    #                                models against a static filter), "chi2" (v = 0 test)
    lr_moving: float = 1.0         # lr: moving evidence above this log-likelihood ratio
    lr_static: float = -2.0        # lr: static evidence below it
    lr_max: float = 8.0            # lr: |ratio| capped (how fast it can change its mind)
    lr_skip: int = 2               # lr: detections before the ratio sums (velocity unknown)
    merge_ratio: float = 0.0       # a detection this much larger than its track, also gated
    #                                by a track left free, is a merge: both coast (0: off)
    fs_window: int = 0             # moving needs free-space evidence within this many
    #                                scans (freespace.py; 0: off)
    fs_moving: bool = True         # ... and evidence this scan is moving evidence
    fs_llr: float = 0.0            #     where the lr is above this
    own_extent: bool = True        # a remembered extent holding another cluster's returns is
    #                                cut back to the track's own; a cluster holding another
    #                                track's outline grows no side (ownership.py)
    own_min_cut: float = 0.25      # ... only a cut by more than this fraction of a side (or
    #                                radius): what held another obstacle, not a trim
    own_k: float = 3.0             # ... deeper inside than this many noise sigmas of the cluster
    held_surface: bool = False     # a cluster holding a missed static track's surface is a merge
    max_pos_std: float = math.inf  # a track whose position std (sqrt of the largest
    #                                diagonal entry of P[:2, :2] or of a model's P_m) exceeds
    #                                this is deleted as diverged, length unit; so is one with
    #                                a non-finite state, covariance or extent, whatever this is

    # -- stop mode: a stationary model in the bank (filters.py) -----------------------
    stop_model: bool = True        # a zero-velocity mode mixed with the motion models: a
    #                                mover that stops is followed within a scan or two
    p_stop: float = 0.01           # per scan, probability that a motion stops
    p_start: float = 0.1           # per scan, probability that a stopped mover starts again

    @property
    def moving_models(self) -> int:
        """The motion models whose likelihood the lr test weighs against the static filter."""
        return {"imm": 2, "imm-ct": 3}.get(self.motion_model, 1)

    @property
    def models(self) -> int:
        """Modes of the bank: the motion models, then the stop mode (if on)."""
        return self.moving_models + (1 if self.stops else 0)

    @property
    def stops(self) -> bool:
        """The stop mode is in the bank (the IMM banks only: ``cv`` is one filter)."""
        return self.stop_model and self.moving_models > 1

