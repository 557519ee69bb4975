"""``orca``: optimal reciprocal collision avoidance (J. van den Berg, S. J. Guy, M. Lin and
D. Manocha, "Reciprocal n-body collision avoidance", ISRR 2009 / STAR 70, 2011) for the
holonomic disc robot, from the tracked obstacles' velocities.

Each cycle the robot's new velocity is the one closest to its preferred velocity (straight
to the target at min(max_speed, distance / dt); when an ORCA line cuts it, turned by
``right_bias_deg`` towards the right-hand side and perturbed a little at random, which
breaks symmetric deadlocks such as a static obstacle centred on the straight line, where
the projection of a straight preferred velocity is nearly zero) within the intersection of half-planes ("ORCA lines"):

- static obstacles (zero tracked velocity) and the geofence are polygons (boxes as their
  4 corners, circles as circumscribed ``circle_sides``-gons, each wall as a box outside
  the area); their ORCA lines, with time horizon ``time_horizon_obst``, are the RVO2
  library's own (``rvo2.PyRVOSimulator``, pyrvo2-danieldugas, rebuilt every cycle with
  the robot as its only agent; its obstacle lines are read back with getAgentORCALine);
- moving obstacles are agents that do not reciprocate: for each of the ``max_neighbors``
  nearest within ``neighbor_dist`` the ORCA line is built here with the paper's u (the
  smallest change of the relative velocity leaving the truncated velocity obstacle of
  time horizon ``time_horizon``) and the robot taking the share ``responsibility`` of it
  (1: full responsibility; the paper's reciprocal case is 0.5):

      ORCA = { v : (v - (v_robot + responsibility u)) . n >= 0 }

  combined radius = robot radius + safety_margin + obstacle radius (box: circumradius);
- the linear programs are the paper's / RVO2's (linearProgram1-3, ported here): the
  obstacle lines are hard, the agent lines are relaxed as little as possible when the
  program is infeasible (3-D program).

When no line cuts the straight velocity, the robot goes straight (status ``straight``).
A final check halves the step if it would touch an obstacle predicted one step ahead.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from shared.messages import ObstacleList
from shared.seeding import stream_rng

from ..base import PlannerOptions, PlanResult, register, scaled
from ._plan_common import BaselinePlanner, Cycle

try:
    import rvo2                                  # pyrvo2-danieldugas: RVO2 (ORCA) in C++
    HAVE_RVO2 = True
except ImportError:                              # pragma: no cover - rvo2 is a dependency
    HAVE_RVO2 = False

EPS = 1e-5
Line = tuple[np.ndarray, np.ndarray]             # (point, unit direction); allowed: left of it


class ORCAOptions(PlannerOptions):
    """``options.orca``: parameters of the ORCA baseline (robot-relative; the paper's
    robot: neighbor_dist 15 cm)."""

    time_horizon: float = Field(3.0, gt=0.0, description="time horizon of the velocity "
                                "obstacles of moving obstacles, s")
    time_horizon_obst: float = Field(1.5, gt=0.0, description="time horizon of static "
                                     "obstacles and walls (polygons), s")
    neighbor_dist: float = scaled(30.0, "steps", "moving obstacles whose surface is within "
                                  "this distance of the robot are neighbours", gt=0.0)
    max_neighbors: int = Field(12, ge=1, le=1000, description="nearest moving obstacles considered")
    responsibility: float = Field(1.0, gt=0.0, le=1.0, description="share of the avoidance "
                                  "the robot takes (1: the obstacles do not reciprocate)")
    circle_sides: int = Field(12, ge=3, le=64, description="sides of the polygon "
                              "circumscribing a static circle")
    perturb: float = Field(0.01, ge=0.0, le=1.0, description="random perturbation of the "
                           "preferred velocity, fraction of max_speed")
    right_bias_deg: float = Field(10.0, ge=0.0, le=90.0, description="turn of the preferred "
                                  "velocity towards the right-hand side when an ORCA line cuts "
                                  "it, deg (the pedestrians' keep-right convention; 0: off)")


def det(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


# --------------------------------------------------------------------------- linear programs
def linear_program1(lines: list[Line], k: int, radius: float, opt: np.ndarray,
                    direction_opt: bool, result: np.ndarray) -> bool:
    """Optimum on line k subject to lines 0..k-1 and |v| <= radius (RVO2 linearProgram1)."""
    pt, d = lines[k]
    dot = float(pt @ d)
    disc = dot * dot + radius * radius - float(pt @ pt)
    if disc < 0.0:                                                    # the speed disc misses line k
        return False
    sq = math.sqrt(disc)
    t_left, t_right = -dot - sq, -dot + sq
    for i in range(k):
        pi, di = lines[i]
        denom = det(d, di)
        numer = det(di, pt - pi)
        if abs(denom) <= EPS:                                         # parallel
            if numer < 0.0:
                return False
            continue
        t = numer / denom
        if denom >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False
    if direction_opt:
        t = t_right if float(opt @ d) > 0.0 else t_left
    else:
        t = min(max(float(d @ (opt - pt)), t_left), t_right)
    result[:] = pt + t * d
    return True


def linear_program2(lines: list[Line], radius: float, opt: np.ndarray,
                    direction_opt: bool) -> tuple[int, np.ndarray]:
    """The velocity nearest opt in every half-plane and the speed disc (RVO2
    linearProgram2): (index of the first line that failed (len: none), result)."""
    if direction_opt:
        result = opt * radius
    elif float(opt @ opt) > radius * radius:
        result = opt / math.hypot(*opt) * radius
    else:
        result = opt.copy()
    for i, (pt, d) in enumerate(lines):
        if det(d, pt - result) > 0.0:                                 # result violates line i
            saved = result.copy()
            if not linear_program1(lines, i, radius, opt, direction_opt, result):
                return i, saved
    return len(lines), result


def linear_program3(lines: list[Line], n_obst: int, begin: int, radius: float,
                    result: np.ndarray) -> np.ndarray:
    """Infeasible program: minimise the largest violation of the lines from ``begin`` on,
    the first ``n_obst`` (obstacles) kept hard (RVO2 linearProgram3)."""
    distance = 0.0
    for i in range(begin, len(lines)):
        pi, di = lines[i]
        if det(di, pi - result) > distance:
            proj: list[Line] = list(lines[:n_obst])
            for j in range(n_obst, i):
                pj, dj = lines[j]
                dd = det(di, dj)
                if abs(dd) <= EPS:
                    if float(di @ dj) > 0.0:                          # same direction
                        continue
                    point = 0.5 * (pi + pj)
                else:
                    point = pi + (det(dj, pi - pj) / dd) * di
                direction = dj - di
                n = math.hypot(*direction)
                if n <= EPS:
                    continue
                proj.append((point, direction / n))
            saved = result.copy()
            fail, res = linear_program2(proj, radius, np.array([-di[1], di[0]]), True)
            result = saved if fail < len(proj) else res
            distance = det(di, pi - result)
    return result


def solve(lines: list[Line], n_obst: int, vmax: float, pref: np.ndarray) -> np.ndarray:
    """ORCA's new velocity: linearProgram2, then linearProgram3 when infeasible."""
    fail, v = linear_program2(lines, vmax, pref, False)
    if fail < len(lines):
        v = linear_program3(lines, n_obst, fail, vmax, v)
    return v


# --------------------------------------------------------------------------- ORCA lines
def agent_line(rel_pos: np.ndarray, rel_vel: np.ndarray, v_self: np.ndarray, r: float,
               tau: float, dt: float, share: float) -> Line:
    """ORCA half-plane induced by an agent at relative position rel_pos (other - self)
    and relative velocity rel_vel (self - other), combined radius r, horizon tau (s):
    point v_self + share u, direction along the boundary (the paper, Sect. 4 / RVO2)."""
    dist_sq = float(rel_pos @ rel_pos)
    r_sq = r * r
    if dist_sq > r_sq:
        w = rel_vel - rel_pos / tau                                   # from the cut-off centre
        w_sq = float(w @ w)
        dot1 = float(w @ rel_pos)
        if dot1 < 0.0 and dot1 * dot1 > r_sq * w_sq:                  # project on the cut-off circle
            wl = math.sqrt(w_sq)
            unit = w / wl
            direction = np.array([unit[1], -unit[0]])
            u = (r / tau - wl) * unit
        else:                                                         # project on a leg
            leg = math.sqrt(dist_sq - r_sq)
            if det(rel_pos, w) > 0.0:                                 # left leg
                direction = np.array([rel_pos[0] * leg - rel_pos[1] * r,
                                      rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            else:                                                     # right leg
                direction = -np.array([rel_pos[0] * leg + rel_pos[1] * r,
                                       -rel_pos[0] * r + rel_pos[1] * leg]) / dist_sq
            u = float(rel_vel @ direction) * direction - rel_vel
    else:                                                             # in contact: cut-off of one step
        w = rel_vel - rel_pos / dt
        wl = max(math.hypot(*w), 1e-12)
        unit = w / wl
        direction = np.array([unit[1], -unit[0]])
        u = (r / dt - wl) * unit
    return v_self + share * u, direction


def box_polygon(c: np.ndarray, h: np.ndarray, th: float) -> list[tuple[float, float]]:
    """Counter-clockwise corners of a rotated box (centre c, half extents h, rad)."""
    cs, sn = math.cos(th), math.sin(th)
    out = []
    for lx, ly in ((h[0], -h[1]), (h[0], h[1]), (-h[0], h[1]), (-h[0], -h[1])):
        out.append((float(c[0] + cs * lx - sn * ly), float(c[1] + sn * lx + cs * ly)))
    return out


def circle_polygon(c: np.ndarray, r: float, n: int) -> list[tuple[float, float]]:
    """Counter-clockwise n-gon circumscribing the circle (centre c, radius r)."""
    R = r / math.cos(math.pi / n)
    a = 2.0 * math.pi * np.arange(n) / n
    return [(float(c[0] + R * math.cos(x)), float(c[1] + R * math.sin(x))) for x in a]


@register("orca")
class ORCAPlanner(BaselinePlanner):
    """ORCA: RVO2's polygon lines for static obstacles, non-reciprocating agent lines."""

    name = "orca"
    Options = ORCAOptions

    def obstacle_lines(self, cy: Cycle, fixed) -> list[Line]:
        """RVO2's ORCA lines of the static polygons near the robot (and the walls)."""
        o = self.opt
        rad = cy.R + cy.margin
        reach = o.time_horizon_obst * cy.vmax + rad
        polys = []
        step = cy.odom.max_speed * cy.dt                              # 0.5 cm, paper robot
        near = fixed.near(cy.p, reach + 2.0 * step)
        for c, r in zip(near.cc, near.cr):
            polys.append(circle_polygon(c, float(r), o.circle_sides))
        for c, h, th in zip(near.bc, near.bh, near.bt):
            polys.append(box_polygon(c, h, float(th)))
        fb = cy.odom.geofence
        if fb is not None:
            T = 20.0 * step                                           # wall thickness
            x0, x1, y0, y1 = fb.xmin, fb.xmax, fb.ymin, fb.ymax
            walls = [((x0 - T, y0 - T), (x1 + T, y0)), ((x0 - T, y1), (x1 + T, y1 + T)),
                     ((x0 - T, y0 - T), (x0, y1 + T)), ((x1, y0 - T), (x1 + T, y1 + T))]
            for (ax, ay), (bx, by) in walls:                          # each wall: a box outside
                polys.append([(ax, ay), (bx, ay), (bx, by), (ax, by)])
        if not polys:
            return []
        sim = rvo2.PyRVOSimulator(cy.dt, 1.0, 1, o.time_horizon, o.time_horizon_obst,
                                  rad, cy.vmax)
        a = sim.addAgent((float(cy.p[0]), float(cy.p[1])))
        for poly in polys:
            sim.addObstacle(poly)
        sim.processObstacles()
        sim.setAgentVelocity(a, (float(cy.v[0]), float(cy.v[1])))
        sim.setAgentPrefVelocity(a, (0.0, 0.0))
        sim.doStep()                                                  # computes the ORCA lines
        out = []
        for i in range(sim.getAgentNumORCALines(a)):
            px, py, dx, dy = sim.getAgentORCALine(a, i)
            d = np.array([dx, dy], float)
            out.append((np.array([px, py], float), d / max(math.hypot(*d), 1e-12)))
        return out

    def agent_lines(self, cy: Cycle, moving) -> list[Line]:
        o = self.opt
        near = moving.near(cy.p, o.neighbor_dist)
        pos = np.concatenate([near.cc, near.bc])
        vel = np.concatenate([near.cv, near.bv])
        rad = np.concatenate([near.cr, np.hypot(*near.bh.T) if len(near.bh) else np.zeros(0)])
        gap = np.hypot(*(pos - cy.p[None]).T) - rad
        out = []
        for k in np.argsort(gap, kind="stable")[:o.max_neighbors]:   # loop over neighbours
            out.append(agent_line(pos[k] - cy.p, cy.v - vel[k], cy.v,
                                  cy.R + cy.margin + float(rad[k]), o.time_horizon, cy.dt,
                                  o.responsibility))
        return out

    def step(self, cy: Cycle, obstacles: ObstacleList) -> PlanResult:
        o = self.opt
        if not HAVE_RVO2:                                             # pragma: no cover
            return self.blocked(cy, "rvo2 is not installed")
        fixed, moving = cy.obs.split_static()
        lines_o = self.obstacle_lines(cy, fixed)
        lines = lines_o + self.agent_lines(cy, moving)
        straight = cy.straight_velocity()
        if all(det(d, pt - straight) <= 0.0 for pt, d in lines):
            return self.command(cy, straight)                         # nothing cuts it
        rng = stream_rng(self.params.seed, "planner.orca", self.seq_of(cy.odom))
        a = rng.uniform(0.0, 2.0 * math.pi)
        b = -math.radians(o.right_bias_deg)                          # clockwise: to the right
        straight = np.array([math.cos(b) * straight[0] - math.sin(b) * straight[1],
                             math.sin(b) * straight[0] + math.cos(b) * straight[1]])
        pref = straight + o.perturb * cy.vmax * rng.uniform() * np.array([math.cos(a), math.sin(a)])
        v = solve(lines, len(lines_o), cy.vmax, pref)
        pts = np.array([pt for pt, _ in lines]) if lines else None
        return self.command(cy, v, points=pts)
