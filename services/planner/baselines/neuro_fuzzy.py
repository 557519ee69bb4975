"""Neuro-fuzzy baseline after Mohanty & Parhi (2014), pure.

Structure of the paper's controller (an adaptive neuro-fuzzy inference system, ANFIS, of
the Takagi-Sugeno type): four inputs, the front, left and right obstacle distances (FOD,
LOD, ROD) and the heading angle to the target (HA); layer 1 fuzzifies each input with
membership functions; layer 2 forms each rule's firing strength as the product of its
memberships; layer 3 normalises the strengths; layer 4 evaluates each rule's first-order
consequent (a linear function of the inputs); layer 5 sums them (weighted-average
defuzzification), giving the steering angle (and here also the speed):

    w_k = mu_F(FOD) mu_L(LOD) mu_R(ROD) mu_H(HA)                      (layer 2)
    delta = sum_k w_k (a_k HA + b_k) / sum_k w_k                        (layers 3-5)
    s     = sum_k w_k s_k / sum_k w_k,   v = s max_speed (cos h, sin h), h <- h + delta

Here: 3 triangular / shoulder sets (near, medium, far) per distance, 5 (NB, NS, Z, PS, PB)
for the heading angle: 3 x 3 x 3 x 5 = 135 rules. WE DO NOT TRAIN the network of the
paper (no training data, no hybrid learning): the membership breakpoints and the rule
consequents are FIXED BY HAND from the rules below (:func:`rule_table`), which is what the
paper's network learns to approximate:

- front near: turn hard (``turn_deg``) to the freer side (ties: the target's side), slow;
- front medium: head for the target if it lies on a side that is not near, else turn
  ``turn_deg / 2`` to the freer side; medium speed;
- front far: head for the target (delta = HA), except towards a near side (then a small
  turn away); full speed, medium when a side is near.

Distances: rays from the robot centre (``rays`` per sector, sectors +-``front_deg`` / 2
ahead and up to +-``side_deg`` on the sides) against the tracked obstacles' shapes (circles
exactly, boxes slab-tested, inflated by the robot radius; walls of the geofence), each
obstacle at the nearer of its positions now and ``predict_s`` ahead (tracked velocity),
vectorised over rays x obstacles (services.planner.baselines._common.cast_rays). The
heading h is the planner's own state (the direction of its last command; the robot is
holonomic), at most ``max_turn_deg`` of turn per cycle.

Step check (``guard``) as the APF baseline: a command that would come closer than
``guard_margin`` within the step is turned (15 deg steps) or, if nothing is clear, the
robot stops (``blocked``). Statuses: ``straight`` (every ray reads far: delta = HA, straight
at the target), ``optimised`` (the rules shaped the command), ``blocked``, ``stale``,
``arrived``, ``idle`` as GOA. No random draw (deterministic rules).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from shared.messages import ObstacleList

from ..base import PlannerOptions, PlanResult, register, scaled
from ._common import cast_rays, guard_step
from ._plan_common import BaselinePlanner, Cycle

__all__ = ["NeuroFuzzyOptions", "NeuroFuzzyPlanner", "rule_table", "memberships", "infer"]

NEAR, MED, FAR = 0, 1, 2
H_PEAKS_DEG = np.array([-90.0, -30.0, 0.0, 30.0, 90.0])   # NB, NS, Z, PS, PB


class NeuroFuzzyOptions(PlannerOptions):
    """``options.neuro-fuzzy``: fuzzy sets, rules and sensing (hand-set, not trained).
    Robot-relative (the paper's robot, one step = 0.5 cm: d_near 1, d_mid 3, d_far 6,
    range_max 25, guard_margin 0.2 cm)."""

    d_near: float = scaled(2.0, "steps", "free distance at or below which a reading is "
                           "fully 'near'", ge=0.0)
    d_mid: float = scaled(6.0, "steps", "peak of 'medium' (near and far are 0 there)", gt=0.0)
    d_far: float = scaled(12.0, "steps", "free distance at or above which a reading is "
                          "fully 'far'", gt=0.0)
    turn_deg: float = Field(75.0, gt=0.0, le=180.0, description="steering angle of the "
                            "'front near' rules, degrees")
    max_turn_deg: float = Field(45.0, gt=0.0, le=180.0, description="largest heading change "
                                "per control cycle, degrees")
    speed_near: float = Field(0.3, ge=0.0, le=1.0, description="speed of the 'front near' "
                              "rules, fraction of max_speed")
    speed_mid: float = Field(0.7, ge=0.0, le=1.0, description="speed of the 'front medium' "
                             "rules, fraction of max_speed")
    front_deg: float = Field(50.0, gt=0.0, le=180.0, description="width of the front sector "
                             "(centred on the heading), degrees")
    side_deg: float = Field(100.0, gt=0.0, le=180.0, description="the left / right sectors "
                            "reach this far from the heading, degrees")
    rays: int = Field(5, ge=1, le=90, description="rays per sector")
    range_max: float = scaled(50.0, "steps", "longest reading (the paper's range sensor)",
                              gt=0.0)
    predict_s: float = Field(0.5, ge=0.0, description="each obstacle is taken at the nearer "
                             "of its positions now and this far ahead (x + v t), s")
    guard: bool = Field(True, description="check each step for a collision and turn away")
    guard_margin: float = scaled(0.4, "steps", "clearance the step check keeps", ge=0.0)
    guard_horizon_s: float = Field(1.0, ge=0.0, description="the step check also refuses a "
                                   "velocity that, kept, comes within guard_margin of a moving "
                                   "obstacle this far ahead, s")

    @model_validator(mode="after")
    def _ordered(self) -> "NeuroFuzzyOptions":
        if not self.d_near < self.d_mid < self.d_far:
            raise ValueError("need d_near < d_mid < d_far")
        if self.side_deg <= self.front_deg / 2:
            raise ValueError("side_deg must exceed front_deg / 2")
        return self


# --------------------------------------------------------------------------- layer 1
def _tri(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Triangle membership: 0 at a, 1 at b, 0 at c (a < b < c)."""
    return np.clip(np.minimum((x - a) / (b - a), (c - x) / (c - b)), 0.0, 1.0)


def _down(x: np.ndarray, b: float, c: float) -> np.ndarray:
    """Left shoulder: 1 up to b, 0 from c."""
    return np.clip((c - x) / (c - b), 0.0, 1.0)


def _up(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """Right shoulder: 0 up to a, 1 from b."""
    return np.clip((x - a) / (b - a), 0.0, 1.0)


def memberships(d: np.ndarray, ha: float, o: NeuroFuzzyOptions) -> tuple[np.ndarray, np.ndarray]:
    """Layer 1: (distance memberships (3, 3): inputs F, L, R x sets near, medium, far;
    heading memberships (5,): NB, NS, Z, PS, PB). ``d`` (3,) free distances, length unit;
    ``ha`` heading angle to the target, rad. Neighbouring sets cross at 1/2 and every
    input's memberships sum to 1 (a Ruspini partition)."""
    d = np.asarray(d, float)
    mu_d = np.stack([_down(d, o.d_near, o.d_mid),                     # near: 1 below d_near
                     _tri(d, o.d_near, o.d_mid, o.d_far),             # medium: peak at d_mid
                     _up(d, o.d_mid, o.d_far)], axis=1)               # far: 1 above d_far
    pk = np.radians(H_PEAKS_DEG)
    x = np.array([ha], float)
    mu_h = np.concatenate([_down(x, pk[0], pk[1]), _tri(x, pk[0], pk[1], pk[2]),
                           _tri(x, pk[1], pk[2], pk[3]), _tri(x, pk[2], pk[3], pk[4]),
                           _up(x, pk[3], pk[4])])
    return mu_d, mu_h


# --------------------------------------------------------------------------- rules
def rule_table(o: NeuroFuzzyOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand-set consequents of the 135 rules, arrays (3, 3, 3, 5) indexed by the sets
    of FOD, LOD, ROD, HA: (a: coefficient of HA, b: offset, rad; s: speed fraction), the
    first-order Sugeno consequent delta = a HA + b (module doc lists the rules)."""
    a = np.zeros((3, 3, 3, 5))
    b = np.zeros((3, 3, 3, 5))
    s = np.zeros((3, 3, 3, 5))
    turn = math.radians(o.turn_deg)
    nudge = turn / 6.0
    for f in range(3):                        # built once at start-up (135 entries)
        for l in range(3):
            for r in range(3):
                for h in range(5):
                    side_t = int(np.sign(H_PEAKS_DEG[h]))             # target's side: +1 left
                    freer = 1 if l > r else -1 if r > l else (side_t or 1)
                    if f == NEAR:                                     # blocked ahead: turn hard
                        a[f, l, r, h], b[f, l, r, h], s[f, l, r, h] = 0.0, freer * turn, o.speed_near
                    elif f == MED:
                        blocked_side = (side_t > 0 and l == NEAR) or (side_t < 0 and r == NEAR)
                        if side_t == 0 or blocked_side:               # veer to the freer side
                            a[f, l, r, h], b[f, l, r, h] = 0.0, freer * 0.5 * turn
                        else:                                         # target on a free side
                            a[f, l, r, h], b[f, l, r, h] = 1.0, 0.0
                        s[f, l, r, h] = o.speed_mid
                    else:                                             # front far
                        if side_t > 0 and l == NEAR:
                            a[f, l, r, h], b[f, l, r, h] = 0.0, -nudge
                        elif side_t < 0 and r == NEAR:
                            a[f, l, r, h], b[f, l, r, h] = 0.0, nudge
                        elif l == NEAR and r != NEAR:
                            a[f, l, r, h], b[f, l, r, h] = 1.0, -nudge
                        elif r == NEAR and l != NEAR:
                            a[f, l, r, h], b[f, l, r, h] = 1.0, nudge
                        else:
                            a[f, l, r, h], b[f, l, r, h] = 1.0, 0.0
                        s[f, l, r, h] = 1.0 if (l != NEAR and r != NEAR) else o.speed_mid
    return a, b, s


def infer(d: np.ndarray, ha: float, o: NeuroFuzzyOptions,
          table: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[float, float]:
    """Layers 1-5: (steering angle delta, rad; speed fraction) for free distances d (3,)
    (front, left, right) and heading angle ha (rad)."""
    mu_d, mu_h = memberships(d, ha, o)
    w = np.einsum("i,j,k,l->ijkl", mu_d[0], mu_d[1], mu_d[2], mu_h)   # w_k = product (layer 2)
    tot = float(w.sum())
    if tot <= 0.0:
        return 0.0, 0.0
    a, b, s = table
    delta = float((w * (a * ha + b)).sum() / tot)                     # sum w (a HA + b) / sum w
    speed = float((w * s).sum() / tot)                                # sum w s / sum w
    return delta, speed


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@register("neuro-fuzzy")
class NeuroFuzzyPlanner(BaselinePlanner):
    """Hand-set Sugeno fuzzy controller with the structure of Mohanty & Parhi's ANFIS."""

    name = "neuro-fuzzy"
    Options = NeuroFuzzyOptions

    def __init__(self, settings: Any = None):
        super().__init__(settings)
        o = self.config_opt                                           # angles and fractions only
        self.table = rule_table(o)
        n = o.rays
        half_f = math.radians(o.front_deg) / 2.0
        side = math.radians(o.side_deg)
        front = np.linspace(-half_f, half_f, n) if n > 1 else np.zeros(1)
        left = np.linspace(half_f, side, n + 1)[1:] if n > 1 else np.array([0.5 * (half_f + side)])
        self._offsets = np.concatenate([front, left, -left])          # ray angles from the heading
        self._sector = np.repeat([0, 1, 2], [len(front), len(left), len(left)])

    def reset_state(self) -> None:
        self._heading: float | None = None

    def readings(self, p: np.ndarray, heading: float, obs, R: float, fence) -> np.ndarray:
        """FOD, LOD, ROD (3,): the smallest free distance of each sector's rays."""
        o = self.opt
        ang = heading + self._offsets
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        near = obs.near(p, o.range_max + obs.max_speed() * o.predict_s)
        times = np.array([0.0, o.predict_s]) if near.max_speed() > 0 else np.zeros(1)
        free = cast_rays(p, dirs, near, R, times, fence, o.range_max)
        return np.array([free[self._sector == k].min() for k in range(3)])

    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        return self.react(cy, *self.steer(cy))

    def steer(self, cy: Cycle) -> tuple[np.ndarray, str, str]:
        """(velocity (2,), status ``straight``/``optimised``/``blocked``, debug mode)."""
        o, odom, p, obs = self.opt, cy.odom, cy.p, cy.obs
        goal = cy.goal + odom.dt * cy.goal_v                          # target one period ahead
        to_goal = math.atan2(goal[1] - p[1], goal[0] - p[0])
        if self._heading is None:
            self._heading = to_goal
        h = self._heading
        d = self.readings(p, h, obs, odom.radius, odom.geofence)
        ha = _wrap(to_goal - h)
        delta, speed = infer(d, ha, o, self.table)
        lim = math.radians(o.max_turn_deg)
        h_new = _wrap(h + float(np.clip(delta, -lim, lim)))
        shaped = bool((d < o.d_far).any())
        v = speed * odom.max_speed * np.array([math.cos(h_new), math.sin(h_new)])
        mode = "rules" if shaped else "straight"
        if o.guard:
            v, changed = guard_step(p, v, obs, odom.radius, odom.dt, o.guard_margin, odom.geofence,
                                    horizon_s=o.guard_horizon_s, max_speed=odom.max_speed)
            if changed:
                mode, shaped = "guard", True
                if not np.any(v):
                    return v, "blocked", "blocked"
        if np.any(v):
            self._heading = math.atan2(v[1], v[0])
        return v, ("optimised" if shaped else "straight"), mode

    def on_stop(self) -> None:
        self._heading = None
