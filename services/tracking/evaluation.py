"""``goanav eval-tracking``: tracking quality against ground truth, in one process.

WorldCore (the scenario) -> SensingCore (its laser, with the range noise asked for) ->
one TrackingCore per classifier (kalman and rings, fed the same scans). No Zenoh.

The robot follows a simple reactive rule, using the world truth (this is a test harness,
not the planner): toward the target at max speed, pushed away from obstacle surfaces
closer than ``repel`` (potential field); ``--policy straight`` drives straight at the
target, ``--policy still`` stays at the start. When an episode ends (success, collision,
timeout) the next one starts with the next seed, until ``steps`` scans are done.

Figures per classifier, against WorldTruth at the same step:

* matching: confirmed tracks to true obstacles on centre distance within ``gate`` (+ the
  obstacle's circumradius). ``persistent`` (default, CLEAR MOT, Bernardin & Stiefelhagen
  2008): a pair matched in the previous scan is kept while it stays within the gate, the
  other tracks and obstacles by Hungarian assignment; ``frame``: Hungarian assignment of
  each scan on its own (the first definition: in a crowd it could pair a track with a
  neighbour of its obstacle for a scan, a false error and two identity switches). A true
  obstacle counts as observable when at least ``min_points`` neighbouring beams of the scan
  hit it first (a cluster can be made of them; the first definition counted all its beams,
  scattered ones too);
* ``classification_accuracy``: matched pairs with track age > 3 scans whose
  static/moving equals the truth's ``moving``; also split by true class;
  ``accuracy_now``: the same against whether the obstacle moves at that scan (true speed
  above 0: a person standing at its goal is static now, though of a moving kind);
* ``position_rmse``, ``velocity_rmse`` (length unit, length unit/s) over the same pairs,
  and the velocity RMSE of the moving obstacles as a fraction of their mean speed;
* breakdowns of that velocity error (diagnostics): over the observed obstacles only (not
  coasting behind another) and over the *steady* ones (observed, circumcircle clear of
  the others, true velocity unchanged for ``steady_scans`` scans: no bounce, reversal);
* ``id_switches``: a true obstacle matched to a different track id than the last time;
  ``id_switch_causes``, each switch by what the tracks did (``SWITCH_CAUSES``): its
  track was deleted and the new one born after that (``reborn``) or before, while the
  old one coasted (``duplicate``); its track is still published but off it, a new one
  took it (``off``); a neighbour's track took it (``handed``); its track went on with a
  neighbour and a new one took it (``left``); both (``swap``);
* ``missed``: observable true obstacles without a match; ``false_tracks``: confirmed
  tracks without a match (per scan, summed; also as rates);
* ``scan_ms_p50`` / ``scan_ms_p99``: wall time of TrackingCore.step per scan.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from scipy.optimize import linear_sum_assignment

from shared.geometry import box_sdf, circle_sdf
from shared.messages import ObstacleList, TrackedObstacle, WorldTruth

from .core import TrackingCore, TrackingParams

CLASSIFIERS = ("kalman", "rings")


# ---------------------------------------------------------------------------- visibility
def _ray_distances(o: np.ndarray, dirs: np.ndarray, truth: WorldTruth) -> np.ndarray:
    """(B, N) distance along each unit ray from ``o`` to each true obstacle (inf: miss)."""
    obs = truth.obstacles
    D = np.full((dirs.shape[0], len(obs)), np.inf)
    for i, ob in enumerate(obs):
        if ob.shape == "circle":
            f = o - np.array([ob.x, ob.y])
            b = dirs @ f                                   # t^2 + 2 b t + c = 0
            c = float(f @ f) - ob.radius ** 2
            disc = b * b - c
            t = -b - np.sqrt(np.maximum(disc, 0.0))
            D[:, i] = np.where((disc >= 0) & (t >= 0), t, np.inf)
        else:
            cs, sn = math.cos(ob.theta), math.sin(ob.theta)
            rel = o - np.array([ob.x, ob.y])
            ox, oy = cs * rel[0] + sn * rel[1], -sn * rel[0] + cs * rel[1]
            dx = cs * dirs[:, 0] + sn * dirs[:, 1]
            dy = -sn * dirs[:, 0] + cs * dirs[:, 1]
            hx, hy = ob.width / 2, ob.height / 2
            with np.errstate(divide="ignore", invalid="ignore"):
                tx1, tx2 = (-hx - ox) / dx, (hx - ox) / dx   # slab entry / exit
                ty1, ty2 = (-hy - oy) / dy, (hy - oy) / dy
            t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
            t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
            D[:, i] = np.where((t_in <= t_out) & (t_in >= 0), t_in, np.inf)
    return D


def _first_hits(truth: WorldTruth, angles_world: np.ndarray,
                range_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Per beam: the index of the first true obstacle it meets, and whether that hit is
    within range_max (truth must have obstacles)."""
    o = np.array([truth.robot.x, truth.robot.y])
    dirs = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)
    D = _ray_distances(o, dirs, truth)
    first = np.argmin(D, axis=1)
    return first, D[np.arange(D.shape[0]), first] <= range_max


def visible_beams(truth: WorldTruth, angles_world: np.ndarray, range_max: float) -> np.ndarray:
    """(N,) number of beams whose first hit is each true obstacle (within range)."""
    n = len(truth.obstacles)
    if n == 0:
        return np.zeros(0, int)
    first, hit = _first_hits(truth, angles_world, range_max)
    return np.bincount(first[hit], minlength=n)


def visible_runs(truth: WorldTruth, angles_world: np.ndarray, range_max: float,
                 full_circle: bool = True) -> np.ndarray:
    """(N,) longest run of consecutive beams whose first hit is each true obstacle (within
    range; a 360-degree scan wraps around). A tracker needs ``min_points`` neighbouring
    returns to make a cluster: beams scattered between nearer obstacles do not give one."""
    n = len(truth.obstacles)
    if n == 0:
        return np.zeros(0, int)
    first, hit = _first_hits(truth, angles_world, range_max)
    lab = np.where(hit, first, -1)
    # run-length encoding of the first-hit labels
    brk = np.flatnonzero(lab[1:] != lab[:-1]) + 1
    starts = np.concatenate(([0], brk))
    lens = np.diff(np.concatenate((starts, [lab.size])))
    labs = lab[starts]
    if full_circle and starts.size > 1 and labs[0] == labs[-1]:
        lens[0] += lens[-1]       # the run across the seam
        lens, labs = lens[:-1], labs[:-1]
    out = np.zeros(n, int)
    keep = labs >= 0
    np.maximum.at(out, labs[keep], lens[keep])
    return out


def overlapping(truth: WorldTruth) -> np.ndarray:
    """(N,) True where a true obstacle's circumcircle overlaps another's (obstacles pass
    through each other in the scenarios: the laser sees one merged outline)."""
    p, _, _, rad = true_arrays(truth)
    if p.shape[0] < 2:
        return np.zeros(p.shape[0], bool)
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    gap = d - rad[:, None] - rad[None, :]   # gap = |c_i - c_j| - r_i - r_j
    np.fill_diagonal(gap, np.inf)
    return gap.min(axis=1) < 0.0


def true_arrays(truth: WorldTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centres (N, 2), velocities (N, 2), moving (N,), circumradius (N,)."""
    obs = truth.obstacles
    p = np.array([[o.x, o.y] for o in obs], float).reshape(-1, 2)
    v = np.array([[o.vx, o.vy] for o in obs], float).reshape(-1, 2)
    mv = np.array([o.moving for o in obs], bool)
    rad = np.array([o.radius if o.shape == "circle" else 0.5 * math.hypot(o.width, o.height)
                    for o in obs], float)
    return p, v, mv, rad


# ---------------------------------------------------------------------------- policy
def reactive_velocity(truth: WorldTruth, max_speed: float, repel: float,
                      policy: str = "reactive") -> tuple[float, float]:
    """The harness robot's command (length unit/s): see the module docstring."""
    if policy == "still":
        return 0.0, 0.0
    p = np.array([truth.robot.x, truth.robot.y])
    to = np.array([truth.target.x, truth.target.y]) - p
    dist = float(np.hypot(*to))
    if dist < 1e-9:
        return 0.0, 0.0
    v = to / dist
    if policy == "reactive" and truth.obstacles:
        obs = truth.obstacles
        d = np.full(len(obs), np.inf)
        ci = [i for i, o in enumerate(obs) if o.shape == "circle"]
        bi = [i for i, o in enumerate(obs) if o.shape != "circle"]
        if ci:
            d[ci] = circle_sdf(p, [[obs[i].x, obs[i].y] for i in ci],
                               [obs[i].radius for i in ci])[0]
        if bi:
            d[bi] = box_sdf(p, [[obs[i].x, obs[i].y] for i in bi],
                            [[obs[i].width / 2, obs[i].height / 2] for i in bi],
                            [obs[i].theta for i in bi])[0]
        d = d - truth.robot.radius
        push = np.zeros(2)
        for i in np.flatnonzero(d < repel):
            away = p - np.array([obs[i].x, obs[i].y])
            n = float(np.hypot(*away)) or 1.0
            # repulsion (1/d - 1/repel) along the line from the obstacle's centre
            push += (1.0 / max(d[i], 0.05 * repel) - 1.0 / repel) * away / n
        v = v + push * repel
        nv = float(np.hypot(*v))
        v = v / nv if nv > 0 else v
    speed = max_speed * min(1.0, dist / max(max_speed * 0.1, 1e-9))
    return float(v[0] * speed), float(v[1] * speed)


# ---------------------------------------------------------------------------- scoring
MATCHINGS = ("persistent", "frame")
SWITCH_CAUSES = ("reborn", "duplicate", "off", "handed", "left", "swap")


@dataclass
class Score:
    """Accumulated figures of one classifier."""

    pairs: int = 0
    correct: int = 0
    pairs_static: int = 0
    correct_static: int = 0
    pairs_moving: int = 0
    correct_moving: int = 0
    correct_now: int = 0
    pos_se: float = 0.0
    vel_se: float = 0.0
    vel_se_moving: float = 0.0
    vel_se_static: float = 0.0
    speed_sum_moving: float = 0.0
    settled_pairs_moving: int = 0
    settled_vel_se_moving: float = 0.0
    settled_speed_sum: float = 0.0
    # breakdowns of the moving pairs (diagnostics, not the headline figures):
    # observed: the true obstacle gives a cluster this scan (not coasting behind another);
    # steady: observed, clear of other obstacles, and its true velocity unchanged for
    # ``steady_scans`` scans (no bounce, reversal or turn just before)
    observed_pairs: int = 0
    observed_correct: int = 0
    observed_pairs_moving: int = 0
    observed_vel_se_moving: float = 0.0
    observed_speed_sum: float = 0.0
    steady_pairs_moving: int = 0
    steady_vel_se_moving: float = 0.0
    steady_speed_sum: float = 0.0
    all_pairs: int = 0
    id_switches: int = 0
    missed: int = 0
    observable: int = 0
    false_tracks: int = 0
    tracks: int = 0
    approach_pairs: int = 0
    approach_correct: int = 0
    scan_ms: list[float] = field(default_factory=list)
    last_id: dict[tuple[int, int], int] = field(default_factory=dict)
    prev_match: dict[tuple[int, int], int] = field(default_factory=dict)
    # for the switches' causes: scans scored, the last scan each (episode, track id) was
    # published, the last obstacle each was matched to
    scans: int = 0
    published: dict[tuple[int, int], int] = field(default_factory=dict)
    followed: dict[tuple[int, int], int] = field(default_factory=dict)
    switch_causes: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(SWITCH_CAUSES, 0))

    def result(self) -> dict[str, Any]:
        def ratio(a: float, b: float) -> float | None:
            return a / b if b else None

        def rmse(se: float, n: int) -> float | None:
            return math.sqrt(se / n) if n else None

        def pct(se: float, n: int, speed_sum: float) -> float | None:
            r, s = rmse(se, n), ratio(speed_sum, n)
            return 100.0 * r / s if r is not None and s else None

        ms = np.asarray(self.scan_ms, float)
        vr_m = rmse(self.vel_se_moving, self.pairs_moving)
        return {
            "classification_accuracy": ratio(self.correct, self.pairs),
            "accuracy_static": ratio(self.correct_static, self.pairs_static),
            "accuracy_moving": ratio(self.correct_moving, self.pairs_moving),
            "accuracy_now": ratio(self.correct_now, self.pairs),
            "approach_accuracy": ratio(self.approach_correct, self.approach_pairs),
            "pairs": self.pairs,
            "position_rmse": rmse(self.pos_se, self.pairs),
            "velocity_rmse": rmse(self.vel_se, self.pairs),
            "velocity_rmse_static": rmse(self.vel_se_static, self.pairs_static),
            "velocity_rmse_moving": vr_m,
            "mean_speed_moving": ratio(self.speed_sum_moving, self.pairs_moving),
            "velocity_rmse_moving_pct": pct(self.vel_se_moving, self.pairs_moving,
                                            self.speed_sum_moving),
            "velocity_rmse_moving_settled_pct": pct(self.settled_vel_se_moving,
                                                    self.settled_pairs_moving,
                                                    self.settled_speed_sum),
            "accuracy_observed": ratio(self.observed_correct, self.observed_pairs),
            "observed_fraction": ratio(self.observed_pairs, self.pairs),
            "velocity_rmse_moving_observed_pct": pct(self.observed_vel_se_moving,
                                                     self.observed_pairs_moving,
                                                     self.observed_speed_sum),
            "velocity_rmse_moving_steady_pct": pct(self.steady_vel_se_moving,
                                                   self.steady_pairs_moving,
                                                   self.steady_speed_sum),
            "steady_fraction_moving": ratio(self.steady_pairs_moving, self.pairs_moving),
            "id_switches": self.id_switches,
            "id_switch_causes": dict(self.switch_causes),
            "missed": self.missed,
            "observable": self.observable,
            "missed_rate": ratio(self.missed, self.observable),
            "false_tracks": self.false_tracks,
            "false_rate": ratio(self.false_tracks, self.tracks),
            "scan_ms_p50": float(np.percentile(ms, 50)) if ms.size else None,
            "scan_ms_p99": float(np.percentile(ms, 99)) if ms.size else None,
        }


def match_tracks(d: np.ndarray, allowed: np.ndarray, keep: list[tuple[int, int]] | None = None
                 ) -> list[tuple[int, int]]:
    """(track, obstacle) pairs: the ``keep`` pairs (still allowed, each row and column
    once), then the optimal assignment (Hungarian, centre distance ``d`` (T, N)) of the
    rest among the ``allowed`` pairs."""
    pairs: list[tuple[int, int]] = []
    used_r: set[int] = set()
    used_c: set[int] = set()
    for r, c in keep or ():
        if allowed[r, c] and r not in used_r and c not in used_c:
            pairs.append((r, c))
            used_r.add(r)
            used_c.add(c)
    rows = np.array([r for r in range(d.shape[0]) if r not in used_r], int)
    cols = np.array([c for c in range(d.shape[1]) if c not in used_c], int)
    if rows.size and cols.size:
        sub = allowed[np.ix_(rows, cols)]
        cost = np.where(sub, d[np.ix_(rows, cols)], 1e9)
        rr, cc = linear_sum_assignment(cost)
        pairs += [(int(rows[r]), int(cols[c])) for r, c in zip(rr, cc) if sub[r, c]]
    return pairs


def score_scan(sc: Score, episode: int, ol: ObstacleList, truth: WorldTruth,
               visible: np.ndarray, gate: float, min_points: int, settle_age: int = 10,
               matching: str = "persistent", steady: np.ndarray | None = None) -> None:
    """Add one scan's comparison to ``sc``.

    ``visible`` (N,): beams of the scan on each true obstacle (``visible_runs``: the longest
    run of neighbouring ones); observable when >= ``min_points``. ``matching``:
    ``persistent`` (CLEAR MOT: a pair matched in the previous scan and still within the
    gate is kept, the rest by Hungarian assignment) or ``frame`` (Hungarian assignment of
    every scan on its own). ``steady`` (N,): obstacles clear of others whose true velocity
    did not change lately (a breakdown of the velocity error only).
    """
    if matching not in MATCHINGS:
        raise ValueError(f"matching must be one of {MATCHINGS}")
    tp, tv, tmv, trad = true_arrays(truth)
    k = sc.scans
    sc.scans += 1
    for o in ol.obstacles:
        sc.published[(episode, o.id)] = k
    tracks = [o for o in ol.obstacles if o.confirmed]
    sc.tracks += len(tracks)
    observable = visible >= min_points
    sc.observable += int(observable.sum())
    if not tracks or tp.shape[0] == 0:
        sc.false_tracks += len(tracks)
        sc.missed += int(observable.sum())
        sc.prev_match = {}
        return
    xp = np.array([[o.x, o.y] for o in tracks])
    d = np.hypot(*(xp[:, None, :] - tp[None, :, :]).transpose(2, 0, 1))  # (T, N)
    allowed = d <= gate + trad[None, :]
    keep = []
    if matching == "persistent" and sc.prev_match:
        row_of = {o.id: r for r, o in enumerate(tracks)}
        for c, ob in enumerate(truth.obstacles):
            tid = sc.prev_match.get((episode, ob.id))
            if tid is not None and tid in row_of:
                keep.append((row_of[tid], c))
    pairs = match_tracks(d, allowed, keep)
    sc.prev_match = {(episode, truth.obstacles[c].id): tracks[r].id for r, c in pairs}
    matched_t = {r for r, _ in pairs}
    matched_o = {c for _, c in pairs}
    sc.false_tracks += len(tracks) - len(matched_t)
    sc.missed += int(sum(1 for c in np.flatnonzero(observable) if c not in matched_o))
    robot = np.array([truth.robot.x, truth.robot.y])
    rv = np.array([truth.robot.vx, truth.robot.vy])
    now = {tracks[r].id: truth.obstacles[c].id for r, c in pairs}
    for r, c in pairs:
        o = tracks[r]
        oid = truth.obstacles[c].id
        key = (episode, oid)
        if key in sc.last_id and sc.last_id[key] != o.id:
            sc.id_switches += 1
            cause = switch_cause(sc, episode, sc.last_id[key], o, oid, now, k)
            sc.switch_causes[cause] += 1
        sc.last_id[key] = o.id
        sc.followed[(episode, o.id)] = oid
        sc.all_pairs += 1
        if o.age <= 3:
            continue
        moving = bool(tmv[c])
        ok = (o.motion == "moving") == moving
        ev = (o.vx - tv[c, 0]) ** 2 + (o.vy - tv[c, 1]) ** 2
        seen = bool(observable[c])
        sc.pairs += 1
        sc.correct += ok
        sc.correct_now += (o.motion == "moving") == bool(tv[c, 0] != 0.0 or tv[c, 1] != 0.0)
        sc.observed_pairs += seen
        sc.observed_correct += ok and seen
        sc.pos_se += float((o.x - tp[c, 0]) ** 2 + (o.y - tp[c, 1]) ** 2)
        sc.vel_se += float(ev)
        if moving:
            sp = float(np.hypot(*tv[c]))
            sc.pairs_moving += 1
            sc.correct_moving += ok
            sc.vel_se_moving += float(ev)
            sc.speed_sum_moving += sp
            if o.age >= settle_age:
                sc.settled_pairs_moving += 1
                sc.settled_vel_se_moving += float(ev)
                sc.settled_speed_sum += sp
            if seen:
                sc.observed_pairs_moving += 1
                sc.observed_vel_se_moving += float(ev)
                sc.observed_speed_sum += sp
                if steady is not None and steady[c]:
                    sc.steady_pairs_moving += 1
                    sc.steady_vel_se_moving += float(ev)
                    sc.steady_speed_sum += sp
        else:
            sc.pairs_static += 1
            sc.correct_static += ok
            sc.vel_se_static += float(ev)
        # approaching: sign of the true relative radial velocity (when clearly non-zero)
        rel = tp[c] - robot
        n = float(np.hypot(*rel))
        if n > 0:
            rate = float(rel @ (tv[c] - rv)) / n
            if abs(rate) > 0.2 * max(1e-9, float(np.hypot(*rv)) + float(np.hypot(*tv[c]))):
                sc.approach_pairs += 1
                sc.approach_correct += (rate < 0) == o.approaching


def switch_cause(sc: Score, episode: int, old: int, o: TrackedObstacle, oid: int,
                 now: dict[int, int], k: int) -> str:
    """Why obstacle ``oid`` went from track ``old`` to track ``o`` at scan ``k``
    (``SWITCH_CAUSES``; ``now``: this scan's track id -> obstacle id)."""
    gone_to = now.get(old, oid) != oid                     # the old track is on another
    came_from = sc.followed.get((episode, o.id), oid) != oid  # the new one was on another
    if gone_to and came_from:
        return "swap"
    if came_from:
        return "handed"
    if gone_to:
        return "left"
    if sc.published.get((episode, old)) == k:
        return "off"
    return "duplicate" if k - o.age <= sc.published.get((episode, old), -1) else "reborn"


class SteadyTruth:
    """Per true obstacle, scans since its velocity last changed by more than ``dv_frac``
    of its speed in one scan (a bounce, a patrol reversal; an orbit turns slowly)."""

    def __init__(self, dv_frac: float = 0.25):
        self.dv_frac = dv_frac
        self.v: np.ndarray | None = None
        self.since: np.ndarray | None = None

    def reset(self) -> None:
        self.v = self.since = None

    def step(self, tv: np.ndarray) -> np.ndarray:
        """Scans since the last velocity change (N,), given the true velocities (N, 2)."""
        if self.v is None or self.v.shape != tv.shape:
            self.v, self.since = tv.copy(), np.zeros(tv.shape[0], int)
            return self.since
        dv = np.hypot(*(tv - self.v).T)
        sp = np.maximum(np.hypot(*tv.T), np.hypot(*self.v.T))
        jump = dv > self.dv_frac * np.maximum(sp, 1e-9)
        self.since = np.where(jump, 0, self.since + 1)
        self.v = tv.copy()
        return self.since


# ---------------------------------------------------------------------------- run
def evaluate(scenario: str | Path, seed: int | None = None, noise: float = 0.01,
             steps: int = 600, policy: str = "reactive",
             classifiers: Iterable[str] = CLASSIFIERS, params: dict[str, Any] | None = None,
             gate: float = 3.0, repel: float = 6.0, progress: bool = True,
             max_episodes: int = 50, matching: str = "persistent",
             steady_scans: int = 10) -> dict[str, Any]:
    """Run the world, sensing and tracking for ``steps`` scans and score the tracks
    (``matching``: see ``score_scan``)."""
    from services.sensing.core import SensingCore
    from services.world.core import WorldCore
    from shared.scenario import load_scenario

    if matching not in MATCHINGS:
        raise ValueError(f"matching must be one of {MATCHINGS}")
    sc_model = load_scenario(scenario)
    seed0 = int(sc_model.seed if seed is None else seed)
    spec = sc_model.sensor.model_copy(update={"noise_std": float(noise)})
    cores = {c: TrackingCore(TrackingParams(**{**(params or {}), "classifier": c}))
             for c in classifiers}
    scores = {c: Score() for c in cores}
    min_points = next(iter(cores.values())).params.min_points if cores else 3
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, file=sys.stderr, desc=f"eval-tracking {Path(scenario).name}",
                   unit="scan", leave=False)
    done = 0
    episodes = []
    t_base = 0.0   # episodes are stamped one after the other (the trackers reset anyway)
    seq_base = 0
    history = SteadyTruth()
    try:
        for ep in range(max_episodes):
            if done >= steps:
                break
            world = WorldCore(sc_model, seed=seed0 + ep)
            sensing = SensingCore(spec, seed=seed0 + ep)
            history.reset()
            for core in cores.values():
                core.reset()
                core.set_robot(world.odom())   # lengths relative to the robot
            while done < steps:
                truth = world.truth()
                scan = sensing.scan(truth)
                if scan is not None:
                    scan = scan.model_copy(update={"stamp": t_base + scan.stamp,
                                                   "seq": seq_base + scan.seq})
                    # beam directions from the scan itself (world frame)
                    angles = (scan.angle_min + scan.pose.theta
                              + scan.angle_increment * np.arange(len(scan.ranges)))
                    full = len(scan.ranges) * abs(scan.angle_increment) >= 2 * math.pi - 1e-6
                    vis = visible_runs(truth, angles, spec.range_max, full)
                    since = history.step(true_arrays(truth)[1])
                    steady = (since >= steady_scans) & ~overlapping(truth)
                    for name, core in cores.items():
                        t0 = time.perf_counter()
                        res = core.step(scan)
                        scores[name].scan_ms.append(1e3 * (time.perf_counter() - t0))
                        if res is not None:
                            score_scan(scores[name], ep, res.obstacles, truth, vis, gate,
                                       min_points, matching=matching, steady=steady)
                    done += 1
                    if bar is not None:
                        bar.update(1)
                if world.done:
                    break
                vx, vy = reactive_velocity(truth, world.max_speed, repel, policy)
                world.step(vx, vy, cmd_status="straight")
            episodes.append({"seed": seed0 + ep, "status": world.status, "t": world.t})
            t_base += world.t + 10.0
            seq_base += world.k + 1
    finally:
        if bar is not None:
            bar.close()
    return {
        "scenario": str(scenario), "seed": seed0, "noise": noise, "scans": done,
        "policy": policy, "episodes": episodes, "gate": gate, "matching": matching,
        "classifiers": {c: scores[c].result() for c in cores},
    }


def format_report(r: dict[str, Any]) -> str:
    """A human-readable table of ``evaluate``'s result."""
    def f(v: Any, fmt: str = "{:.3f}") -> str:
        return "-" if v is None else fmt.format(v)

    rows = [
        ("classification accuracy (age > 3)", "classification_accuracy", "{:.2%}"),
        ("  of static obstacles", "accuracy_static", "{:.2%}"),
        ("  of moving obstacles", "accuracy_moving", "{:.2%}"),
        ("  against moving at that scan", "accuracy_now", "{:.2%}"),
        ("  of observed obstacles", "accuracy_observed", "{:.2%}"),
        ("approach/recede accuracy", "approach_accuracy", "{:.2%}"),
        ("position RMSE", "position_rmse", "{:.3f}"),
        ("velocity RMSE (all)", "velocity_rmse", "{:.3f}"),
        ("velocity RMSE, static obstacles", "velocity_rmse_static", "{:.3f}"),
        ("velocity RMSE, moving obstacles", "velocity_rmse_moving", "{:.3f}"),
        ("mean speed of moving obstacles", "mean_speed_moving", "{:.3f}"),
        ("velocity RMSE / mean speed", "velocity_rmse_moving_pct", "{:.1f} %"),
        ("  tracks aged >= 10 scans", "velocity_rmse_moving_settled_pct", "{:.1f} %"),
        ("  observed obstacles", "velocity_rmse_moving_observed_pct", "{:.1f} %"),
        ("  observed, clear, steady motion", "velocity_rmse_moving_steady_pct", "{:.1f} %"),
        ("identity switches", "id_switches", "{:d}"),
        ("missed (observable, unmatched)", "missed", "{:d}"),
        ("missed rate", "missed_rate", "{:.2%}"),
        ("false tracks", "false_tracks", "{:d}"),
        ("false rate", "false_rate", "{:.2%}"),
        ("scan time p50, ms", "scan_ms_p50", "{:.2f}"),
        ("scan time p99, ms", "scan_ms_p99", "{:.2f}"),
    ]
    names = list(r["classifiers"])
    out = [f"{r['scenario']}  seed {r['seed']}  noise {r['noise']:.3g}  scans {r['scans']}  "
           f"policy {r['policy']}  matching {r.get('matching', 'persistent')}  episodes "
           + ", ".join(f"{e['seed']}:{e['status']}@{e['t']:.1f}s" for e in r["episodes"])]
    out.append(f"{'':38s}" + "".join(f"{n:>12s}" for n in names))
    for label, key, fmt in rows:
        out.append(f"{label:38s}" + "".join(f"{f(r['classifiers'][n][key], fmt):>12s}"
                                            for n in names))
        if key == "id_switches":
            for cause in SWITCH_CAUSES:
                out.append(f"{'  ' + cause:38s}" + "".join(
                    f"{r['classifiers'][n].get('id_switch_causes', {}).get(cause, 0):>12d}"
                    for n in names))
    return "\n".join(out)


# ---------------------------------------------------------------------------- bags
def bag_summary(scans: Iterable, params: dict[str, Any] | None = None,
                speed_band: tuple[float, float] = (0.3, 2.0)) -> dict[str, Any]:
    """Run the tracker over recorded scans (no ground truth) and say what it saw.

    ``params``: tracking settings (defaults from the data: a bag is metres, no robot
    known: physical sizes). Figures: scans, tracks
    born and confirmed; ``large_static_fraction``: of the (scan, confirmed track) samples
    whose extent exceeds ``large_extent`` (walls, furniture), the fraction classified
    static; ``moving_tracks_in_band``: confirmed tracks that were moving with a speed in
    ``speed_band`` (length unit/s) at some point (people walking past); scan time p50/p99.
    """
    core = TrackingCore(TrackingParams(**(params or {})))
    large = static_large = 0
    in_band: set[int] = set()
    moving_ids: set[int] = set()
    ms: list[float] = []
    n = 0
    for scan in scans:
        t0 = time.perf_counter()
        res = core.step(scan)
        ms.append(1e3 * (time.perf_counter() - t0))
        n += 1
        if res is None:
            continue
        p = core.params
        for o in res.obstacles.obstacles:
            if not o.confirmed:
                continue
            ext = max(o.length, 2.0 * o.radius if o.shape == "circle" else 0.0)
            if ext > p.large_extent:
                large += 1
                static_large += o.motion == "static"
            if o.motion == "moving":
                moving_ids.add(o.id)
                sp = math.hypot(o.vx, o.vy)
                if speed_band[0] <= sp <= speed_band[1]:
                    in_band.add(o.id)
    a = np.asarray(ms, float)
    return {
        "scans": n, "defaults": core.basis.regime, "unit": core.basis.unit,
        "classifier": core.params.classifier,
        "tracks_born": core.tracker.stats["born"],
        "tracks_confirmed": core.tracker.stats["confirmed"],
        "large_samples": large,
        "large_static_fraction": static_large / large if large else None,
        "moving_tracks": len(moving_ids),
        "moving_tracks_in_band": len(in_band), "speed_band": list(speed_band),
        "stale_scans": core.stats.stale, "resets": core.stats.resets,
        "scan_ms_p50": float(np.percentile(a, 50)) if a.size else None,
        "scan_ms_p99": float(np.percentile(a, 99)) if a.size else None,
    }
