"""``options.goa-mpc``: the settings of the goa-mpc planner, every length in robot radii,
every time in control periods, every speed a fraction of max_speed."""
from __future__ import annotations

from typing import Any

from pydantic import Field

from ..base import PlannerOptions
from ..base import options_of as _options_of

NAME = "goa-mpc"


class GoaMpcOptions(PlannerOptions):
    """``options.goa-mpc``: lengths in robot radii R (``*_radii``), times in control
    periods dt (``*_steps``), speeds as fractions of max_speed (``*_frac``): every length
    setting is relative to the robot by construction, multiplied out in the cycle."""

    horizon_radii: float = Field(8.0, gt=0.0, description="horizon T = this x R / max_speed "
                                 "(the time to cover this many radii at full speed: 2.4 s "
                                 "for the paper's robot and for a 0.3 m one at 1 m/s), s")
    horizon_steps: int | None = Field(None, ge=2, le=200, description="horizon J in control "
                                      "periods; None: T / dt from horizon_radii, at least 4 "
                                      "and at most horizon_max_steps")
    horizon_max_steps: int = Field(25, ge=4, le=200, description="most samples J of a derived "
                                   "horizon (bounds the cycle's work; a slow robot's horizon "
                                   "is then shorter than horizon_radii)")
    knots: int = Field(5, ge=2, le=12, description="control knots K over the horizon")
    swarm_size: int = Field(24, ge=4, le=1000, description="grasshoppers N")
    iterations: int = Field(4, ge=0, le=200, description="GOA updates per cycle")
    goa_variant: str = Field("paper", pattern="^(paper|reference)$", description="GOA variant")
    margin_radii: float = Field(1 / 3, ge=0.0, description="safety margin beyond R to "
                                "movers (their predictions err), radii")
    static_margin_radii: float = Field(0.1, ge=0.0, description="safety margin beyond R to "
                                       "static points and the geofence (seen where they are, "
                                       "their noise counted by static_k_sigma), radii")
    k_sigma: float = Field(2.0, ge=0.0, description="movers inflated by this many sigma")
    manoeuvre_frac: float = Field(0.1, ge=0.0, description="movers inflated by this "
                                  "fraction of speed x t (turns, bounces)")
    inflation_cap_radii: float = Field(1.0, ge=0.0, description="cap of a mover's inflation, radii")
    recovery_own_cone: str = Field("off", pattern="^(off|always|reach)$", description="while "
                                   "the heading looks aside (look_way), a cycle whose swarm "
                                   "found nothing that keeps the constraints under the blind "
                                   "sector of a laser facing the way is planned again under the "
                                   "laser's own blind sector (in recovery the robot may back along its way, "
                                   "which the laser turned aside sees): 'always'; 'reach': "
                                   "only within the horizon's reach (max_speed T) of where a "
                                   "run of such cycles began; 'off' (measured: it fixes the "
                                   "walkers turning at the corridor's end and loses as many "
                                   "elsewhere, arrival later; docs/planner-mpc.md)")
    exact_returns: bool = Field(True, description="never plan what the command guard "
                                "would refuse: no sample closer to the static returns as they "
                                "are (the newest scan's and those remembered where the sensor "
                                "does not look now: the guard's points) than the guard's "
                                "margin (guard.margin_radii, at its guard.samples_per_step "
                                "points of the first period) or than the robot is now; the one-point-per-cell memory can "
                                "miss a corner by up to a cell, and the guard then stops the "
                                "robot for good")
    guard_rank: bool = Field(True, description="a candidate whose next period the command "
                             "guard would slow or stop (its own scene: the returns it keeps, "
                             "the tracks at c + v t, the geofence) ranks below every candidate "
                             "it admits (stopping always is): the planner chooses among what "
                             "will be driven, not the guard after it")
    guard_scales: bool = Field(True, description="guard_rank follows the guard's whole "
                               "rule: the motion at each of its speed factors, and, when "
                               "none is admitted (standing still neither: a mover heads at "
                               "the robot), the factor with the largest clearance goes "
                               "through; false: a motion is refused whenever its full speed "
                               "is not admitted (standing then always ranked above it)")
    wall_turns: str = Field("off", pattern="^(off|turned|inflated)$", description="a mover "
                            "whose straight path meets the geofence within the horizon must "
                            "turn before it, and where is not known (the prediction reflects "
                            "it at the wall itself, the latest it can): 'turned': it is also "
                            "predicted turned off that wall now (its velocity's component "
                            "along the wall's normal negated; turns.py); 'inflated': its "
                            "manoeuvre allowance is its whole speed x t (capped as every "
                            "inflation); 'off': neither (measured: neither helped, "
                            "docs/planner-mpc.md)")
    recovery_lane: bool = Field(False, description="an infeasible candidate that ends its "
                                "horizon closing on a mover within the time to contact's "
                                "contact distance (R + margin + the mover's extent: in its "
                                "lane) counts the depth of that coming meeting (the contact "
                                "distance less the closest approach of the relative motion at "
                                "the horizon's end) as a deficit at the horizon's last sample, "
                                "per R: backing along a walker's lane more slowly than it "
                                "comes only postpones the contact (feasible candidates: "
                                "unchanged; measured: no gain, docs/planner-mpc.md)")
    static_k_sigma: float = Field(2.0, ge=0.0, description="static points inflated by this "
                                  "many static_sigma")
    soft_radii: float = Field(3.0, gt=0.0, description="clearance soft term range, radii")
    goal_fade_radii: float = Field(2.0, ge=0.0, description="margin and clearance cost fade "
                                   "to 0 within this distance of the target, radii")
    w_progress: float = Field(1.0, ge=0.0, description="weight of the distance to go")
    w_ttc: float = Field(0.5, ge=0.0, description="weight of the time-to-contact term")
    w_clear: float = Field(0.5, ge=0.0, description="weight of the clearance soft term")
    w_smooth: float = Field(0.2, ge=0.0, description="weight of knot changes")
    w_rear: float = Field(0.25, ge=0.0, description="weight of the rear term: with a sensor "
                          "that does not look all round and a mover lost in its blind sector, "
                          "the mean squared shortfall of the speed away from that sector below "
                          "the lost mover's speed (at most max_speed), / max_speed")
    smooth_goal_fade: bool = Field(True, description="a knot change counts the goal fade "
                                   "g (0 at the target, 1 from goal_fade_radii R on) at its "
                                   "knot's sample: stopping at the target is the task, not a "
                                   "jerk (without it the knot-change term outweighed arriving "
                                   "sooner once the target was within the horizon, and the "
                                   "robot crept in at distance / T)")
    w_terminal: float = Field(0.2, ge=0.0, description="weight of the terminal term")
    violation_time_radii: float = Field(3.0, gt=0.0, description="an infeasible "
                                        "candidate's clearance deficit at time t counts "
                                        "exp(-(t - dt) / tau), tau = this x R / max_speed "
                                        "(the time to cover this many radii; the first "
                                        "sample weighs 1): the soonest violation weighs most "
                                        "(later predictions err more), falling the same per "
                                        "second at any dt")
    static_violation_weight: float = Field(10.0, ge=1.0, description="an infeasible "
                                           "candidate's clearance deficit to static geometry "
                                           "and the geofence counts this many times one to a "
                                           "predicted mover (walls are certain, predictions "
                                           "are not): cornered, it keeps off the wall")
    evasive_directions: int = Field(8, ge=0, le=64, description="constant-velocity "
                                    "candidates in a fan around the route's direction (denser "
                                    "ahead), plus straight back, among the initial swarm")
    reverse_frac: float = Field(0.3, ge=0.0, le=1.0, description="unicycle: reverse speed, "
                                "fraction of max_speed")
    omega_per_radius: float = Field(1.0, gt=0.0, description="unicycle without max_omega: "
                                    "turn rate limit = this x max_speed / R, rad/s")
    route_cell_radii: float = Field(0.5, gt=0.0, description="route grid cell, radii")
    route_spread_radii: float = Field(2.0, ge=0.0, description="costly band beside walls, radii")
    route_weight: float = Field(4.0, ge=0.0, description="extra route cost next to walls")
    route_unknown_weight: float = Field(1.0, ge=0.0, description="a route cell no scan has "
                                        "seen free yet costs this much more (x its cost): "
                                        "the route prefers the way it has seen to one through "
                                        "what its sensor has not looked at (a 270 deg laser "
                                        "never sees behind)")
    route_refresh_steps: int = Field(10, ge=1, description="replan at most this often (dt) "
                                     "when the map changed off the route")
    route_max_cells: int = Field(25_000, ge=100, description="route grid size cap, cells")
    world_margin_radii: float = Field(40.0, ge=0.0, description="grid margin without geofence, radii")
    point_resolution_radii: float = Field(0.25, gt=0.0, description="static points kept one "
                                          "per cell of this size, radii")
    static_speed_frac: float = Field(0.1, ge=0.0, description="static tracks enter the route "
                                     "map only when slower than this fraction of max_speed")
    forget_range_frac: float = Field(0.8, gt=0.0, le=1.0, description="a remembered static "
                                     "track within this fraction of the sensor range that is "
                                     "not reported any more is forgotten")
    coast_steps: float = Field(10.0, ge=0.0, description="a moving track that vanishes is "
                               "still avoided (predicted, growing uncertainty) this long, dt")
    blind_tolerance_radii: float | None = Field(1 / 3, ge=0.0, description="a sample "
                                                "deeper than this (radii) in the sector the "
                                                "sensor does not see (the list's fov) counts as "
                                                "a clearance deficit: the robot does not back "
                                                "into what it cannot see; None: off")
    blind_coast_steps: float = Field(100.0, ge=0.0, description="a moving track lost "
                                     "where the sensor does not look (its prediction in the "
                                     "blind sector) is coasted while it stays there, at most "
                                     "this long, dt")
    look: bool = Field(True, description="a holonomic base that turns its heading "
                       "(odom.max_omega > 0) with a laser that does not look all round and "
                       "turns with it: the heading is chosen to leave unseen the least space a "
                       "mover could come from (look.py); false, or a laser all round: the "
                       "heading is kept")
    look_way: bool = Field(True, description="while the heading looks elsewhere, the "
                           "translation keeps out of the blind sector the laser would have "
                           "facing the route's way (it does not back away along its way; "
                           "false: out of the one it has)")
    look_reach_radii: float = Field(16.0, gt=0.0, description="the unseen space counts to "
                                    "this distance, radii (16: a mover twice as fast as the "
                                    "robot over the 8 R horizon)")
    look_margin_deg: float = Field(45.0, ge=0.0, le=180.0, description="the way the robot "
                                   "goes stays at least this far inside the field of view, deg")
    look_w_movers: float = Field(0.5, ge=0.0, description="weight of a mover the heading "
                                 "would lose from view, x (1 - distance / reach)")
    look_w_turn: float = Field(0.05, ge=0.0, description="weight of the turn, per half turn "
                               "(keeps a heading among equal ones)")
    stale_after_steps: float = Field(5.0, gt=0.0, description="obstacles older than this "
                                     "(control periods) stop the robot")
    use_unconfirmed: bool = Field(True, description="also avoid tentative tracks")
    velocity_hits: int = Field(3, ge=0, description="a moving track's velocity is followed "
                               "once it was detected in this many scans; before, it stays "
                               "where seen with its speed as velocity uncertainty (any "
                               "heading); 0: always followed")
    debug_swarm: bool = Field(True, description="send the candidates' end points in plan_debug")


def options_of(settings: Any) -> GoaMpcOptions:
    """``settings.options['goa-mpc']`` validated (base.options_of: OptionsError naming
    options.goa-mpc.<field>)."""
    return _options_of(settings or {}, NAME, GoaMpcOptions)
