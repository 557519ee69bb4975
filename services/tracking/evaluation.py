"""``goanav eval-tracking``: tracking quality against ground truth, in one process.

WorldCore (the scenario) -> SensingCore (its laser, with the range noise asked for) ->
one TrackingCore per classifier (kalman and rings, fed the same scans). No Zenoh.

The robot follows a simple reactive rule, using the world truth (this is a test harness,
not the planner): toward the target at max speed, pushed away from obstacle surfaces
closer than ``repel`` (potential field); ``--policy straight`` drives straight at the
target, ``--policy still`` stays at the start. When an episode ends (success, collision,
timeout) the next one starts with the next seed, until ``steps`` scans are done.

Figures per classifier, against WorldTruth at the same step:

* matching: confirmed tracks to true obstacles by Hungarian assignment on centre distance
  within ``gate`` (+ the obstacle's circumradius); a true obstacle counts as observable
  when at least ``min_points`` beams of the scan hit it first;
* ``classification_accuracy``: matched pairs with track age > 3 scans whose
  static/moving equals the truth's ``moving``; also split by true class;
* ``position_rmse``, ``velocity_rmse`` (length unit, length unit/s) over the same pairs,
  and the velocity RMSE of the moving obstacles as a fraction of their mean speed;
* ``id_switches``: a true obstacle matched to a different track id than the last time;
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
from shared.messages import ObstacleList, WorldTruth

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


def visible_beams(truth: WorldTruth, angles_world: np.ndarray, range_max: float) -> np.ndarray:
    """(N,) number of beams whose first hit is each true obstacle (within range)."""
    n = len(truth.obstacles)
    if n == 0:
        return np.zeros(0, int)
    o = np.array([truth.robot.x, truth.robot.y])
    dirs = np.stack([np.cos(angles_world), np.sin(angles_world)], axis=1)
    D = _ray_distances(o, dirs, truth)
    first = np.argmin(D, axis=1)
    hit = D[np.arange(D.shape[0]), first] <= range_max
    return np.bincount(first[hit], minlength=n)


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
@dataclass
class Score:
    """Accumulated figures of one classifier."""

    pairs: int = 0
    correct: int = 0
    pairs_static: int = 0
    correct_static: int = 0
    pairs_moving: int = 0
    correct_moving: int = 0
    pos_se: float = 0.0
    vel_se: float = 0.0
    vel_se_moving: float = 0.0
    vel_se_static: float = 0.0
    speed_sum_moving: float = 0.0
    settled_pairs_moving: int = 0
    settled_vel_se_moving: float = 0.0
    settled_speed_sum: float = 0.0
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

    def result(self) -> dict[str, Any]:
        def ratio(a: float, b: float) -> float | None:
            return a / b if b else None

        def rmse(se: float, n: int) -> float | None:
            return math.sqrt(se / n) if n else None

        ms = np.asarray(self.scan_ms, float)
        mean_speed = ratio(self.speed_sum_moving, self.pairs_moving)
        vr_m = rmse(self.vel_se_moving, self.pairs_moving)
        settled_speed = ratio(self.settled_speed_sum, self.settled_pairs_moving)
        settled_vr = rmse(self.settled_vel_se_moving, self.settled_pairs_moving)
        return {
            "classification_accuracy": ratio(self.correct, self.pairs),
            "accuracy_static": ratio(self.correct_static, self.pairs_static),
            "accuracy_moving": ratio(self.correct_moving, self.pairs_moving),
            "approach_accuracy": ratio(self.approach_correct, self.approach_pairs),
            "pairs": self.pairs,
            "position_rmse": rmse(self.pos_se, self.pairs),
            "velocity_rmse": rmse(self.vel_se, self.pairs),
            "velocity_rmse_static": rmse(self.vel_se_static, self.pairs_static),
            "velocity_rmse_moving": vr_m,
            "mean_speed_moving": mean_speed,
            "velocity_rmse_moving_pct": (100.0 * vr_m / mean_speed) if vr_m is not None and mean_speed else None,
            "velocity_rmse_moving_settled_pct": (100.0 * settled_vr / settled_speed)
            if settled_vr is not None and settled_speed else None,
            "id_switches": self.id_switches,
            "missed": self.missed,
            "observable": self.observable,
            "missed_rate": ratio(self.missed, self.observable),
            "false_tracks": self.false_tracks,
            "false_rate": ratio(self.false_tracks, self.tracks),
            "scan_ms_p50": float(np.percentile(ms, 50)) if ms.size else None,
            "scan_ms_p99": float(np.percentile(ms, 99)) if ms.size else None,
        }


def score_scan(sc: Score, episode: int, ol: ObstacleList, truth: WorldTruth,
               visible: np.ndarray, gate: float, min_points: int, settle_age: int = 10) -> None:
    """Add one scan's comparison to ``sc``."""
    tp, tv, tmv, trad = true_arrays(truth)
    tracks = [o for o in ol.obstacles if o.confirmed]
    sc.tracks += len(tracks)
    observable = visible >= min_points
    sc.observable += int(observable.sum())
    if not tracks or tp.shape[0] == 0:
        sc.false_tracks += len(tracks)
        sc.missed += int(observable.sum())
        return
    xp = np.array([[o.x, o.y] for o in tracks])
    d = np.hypot(*(xp[:, None, :] - tp[None, :, :]).transpose(2, 0, 1))  # (T, N)
    allowed = d <= gate + trad[None, :]
    cost = np.where(allowed, d, 1e9)
    rows, cols = linear_sum_assignment(cost)
    pairs = [(r, c) for r, c in zip(rows, cols) if allowed[r, c]]
    matched_t = {r for r, _ in pairs}
    matched_o = {c for _, c in pairs}
    sc.false_tracks += len(tracks) - len(matched_t)
    sc.missed += int(sum(1 for c in np.flatnonzero(observable) if c not in matched_o))
    robot = np.array([truth.robot.x, truth.robot.y])
    rv = np.array([truth.robot.vx, truth.robot.vy])
    for r, c in pairs:
        o = tracks[r]
        oid = truth.obstacles[c].id
        key = (episode, oid)
        if key in sc.last_id and sc.last_id[key] != o.id:
            sc.id_switches += 1
        sc.last_id[key] = o.id
        sc.all_pairs += 1
        if o.age <= 3:
            continue
        moving = bool(tmv[c])
        ok = (o.motion == "moving") == moving
        ev = (o.vx - tv[c, 0]) ** 2 + (o.vy - tv[c, 1]) ** 2
        sc.pairs += 1
        sc.correct += ok
        sc.pos_se += float((o.x - tp[c, 0]) ** 2 + (o.y - tp[c, 1]) ** 2)
        sc.vel_se += float(ev)
        if moving:
            sc.pairs_moving += 1
            sc.correct_moving += ok
            sc.vel_se_moving += float(ev)
            sp = float(np.hypot(*tv[c]))
            sc.speed_sum_moving += sp
            if o.age >= settle_age:
                sc.settled_pairs_moving += 1
                sc.settled_vel_se_moving += float(ev)
                sc.settled_speed_sum += sp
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


# ---------------------------------------------------------------------------- run
def evaluate(scenario: str | Path, seed: int | None = None, noise: float = 0.01,
             steps: int = 600, policy: str = "reactive",
             classifiers: Iterable[str] = CLASSIFIERS, params: dict[str, Any] | None = None,
             gate: float = 3.0, repel: float = 6.0, progress: bool = True,
             max_episodes: int = 50) -> dict[str, Any]:
    """Run the world, sensing and tracking for ``steps`` scans and score the tracks."""
    from services.sensing.core import SensingCore
    from services.world.core import WorldCore
    from shared.scenario import load_scenario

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
    try:
        for ep in range(max_episodes):
            if done >= steps:
                break
            world = WorldCore(sc_model, seed=seed0 + ep)
            sensing = SensingCore(spec, seed=seed0 + ep)
            for core in cores.values():
                core.reset()
            while done < steps:
                truth = world.truth()
                scan = sensing.scan(truth)
                if scan is not None:
                    scan = scan.model_copy(update={"stamp": t_base + scan.stamp,
                                                   "seq": seq_base + scan.seq})
                    # beam directions from the scan itself (world frame)
                    angles = (scan.angle_min + scan.pose.theta
                              + scan.angle_increment * np.arange(len(scan.ranges)))
                    vis = visible_beams(truth, angles, spec.range_max)
                    for name, core in cores.items():
                        t0 = time.perf_counter()
                        res = core.step(scan)
                        scores[name].scan_ms.append(1e3 * (time.perf_counter() - t0))
                        if res is not None:
                            score_scan(scores[name], ep, res.obstacles, truth, vis, gate,
                                       min_points)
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
        "policy": policy, "episodes": episodes, "gate": gate,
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
        ("approach/recede accuracy", "approach_accuracy", "{:.2%}"),
        ("position RMSE", "position_rmse", "{:.3f}"),
        ("velocity RMSE (all)", "velocity_rmse", "{:.3f}"),
        ("velocity RMSE, static obstacles", "velocity_rmse_static", "{:.3f}"),
        ("velocity RMSE, moving obstacles", "velocity_rmse_moving", "{:.3f}"),
        ("mean speed of moving obstacles", "mean_speed_moving", "{:.3f}"),
        ("velocity RMSE / mean speed", "velocity_rmse_moving_pct", "{:.1f} %"),
        ("  tracks aged >= 10 scans", "velocity_rmse_moving_settled_pct", "{:.1f} %"),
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
           f"policy {r['policy']}  episodes "
           + ", ".join(f"{e['seed']}:{e['status']}@{e['t']:.1f}s" for e in r["episodes"])]
    out.append(f"{'':38s}" + "".join(f"{n:>12s}" for n in names))
    for label, key, fmt in rows:
        out.append(f"{label:38s}" + "".join(f"{f(r['classifiers'][n][key], fmt):>12s}"
                                            for n in names))
    return "\n".join(out)


# ---------------------------------------------------------------------------- bags
def bag_summary(scans: Iterable, params: dict[str, Any] | None = None,
                speed_band: tuple[float, float] = (0.3, 2.0)) -> dict[str, Any]:
    """Run the tracker over recorded scans (no ground truth) and say what it saw.

    ``params``: tracking settings (``preset: m`` unless given). Figures: scans, tracks
    born and confirmed; ``large_static_fraction``: of the (scan, confirmed track) samples
    whose extent exceeds ``large_extent`` (walls, furniture), the fraction classified
    static; ``moving_tracks_in_band``: confirmed tracks that were moving with a speed in
    ``speed_band`` (length unit/s) at some point (people walking past); scan time p50/p99.
    """
    p = TrackingParams(**{"preset": "m", **(params or {})})
    core = TrackingCore(p)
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
        "scans": n, "preset": p.preset, "classifier": p.classifier,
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
