"""Episode metrics from trajectories, and the per scenario x planner summary.

Pure functions (numpy, no I/O). Lengths in the scenario's unit (cm in the paper's
scenarios), times in simulation s, angles in rad.

- ``path_length``: sum of the step displacements, length unit.
- ``turning``: sum of |heading change| between consecutive non-zero displacements, rad.
- ``smoothness``: turning / path_length, rad per length unit (0 = a straight line; a
  quarter circle of radius R: (pi/2) / (pi R / 2) = 1/R). The world's outcome event
  computes the same quantity on the same displacements (services.world.core).
- ``score``: success x OT / clip(AT, 4 OT, 8 OT), OT = shortest path / 2 m/s (the
  clutter benchmark's per-run score, 0 for a failure, at most 0.25).
- ``unsafe_time``: sim s during which the clearance (robot disc to the nearest obstacle
  surface) was below the safety distance: (number of such steps) x dt.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Iterable, Sequence

import numpy as np

MIN_STEP = 1e-12   # length unit: shorter displacements have no heading


def _xy(trajectory: Sequence) -> np.ndarray:
    """(P, 2) positions from (seq, x, y) tuples or (x, y) pairs."""
    a = np.asarray(trajectory, float)
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise ValueError("trajectory: expected (P, 2) points or (P, 3) (seq, x, y) rows")
    return a[:, -2:]


def path_length(trajectory: Sequence) -> float:
    """Travelled length, length unit: sum_i |p_{i+1} - p_i|."""
    p = _xy(trajectory)
    return float(np.hypot(*np.diff(p, axis=0).T).sum()) if len(p) > 1 else 0.0


def turning(trajectory: Sequence) -> float:
    """Total absolute heading change, rad: sum |wrap(h_{i+1} - h_i)| over the headings of
    the non-zero displacements (standing still neither adds nor resets a heading)."""
    d = np.diff(_xy(trajectory), axis=0)
    d = d[np.hypot(d[:, 0], d[:, 1]) > MIN_STEP]
    if len(d) < 2:
        return 0.0
    h = np.arctan2(d[:, 1], d[:, 0])                                  # h_i = atan2(dy, dx)
    dh = (np.diff(h) + math.pi) % (2.0 * math.pi) - math.pi           # wrap to [-pi, pi)
    return float(np.abs(dh).sum())


def smoothness(trajectory: Sequence) -> float:
    """Mean absolute heading change per unit length, rad / length unit (0 when the robot
    did not move)."""
    L = path_length(trajectory)
    return turning(trajectory) / L if L > 0 else 0.0                 # S = sum|dh| / L


def unsafe_time(clearance: Sequence[float], dt: float, safety_distance: float) -> float:
    """Sim s closer than ``safety_distance``: dt x #{k : clearance_k < safety_distance}.
    ``clearance``: one value per step (length unit; inf / nan = no obstacle)."""
    c = np.asarray(clearance, float)
    return float(dt * np.count_nonzero(np.nan_to_num(c, nan=np.inf) < safety_distance))


def clearance_series(truths: Iterable[Any]) -> np.ndarray:
    """Clearance (K,) robot disc to the nearest obstacle surface at each WorldTruth, length
    unit (inf without obstacles). Point samples at the steps (the world's own figure is
    taken on the swept motion between steps, so it can only be smaller)."""
    from shared.geometry import box_sdf, circle_sdf

    out = []
    for tr in truths:
        p = np.array([[tr.robot.x, tr.robot.y]])
        best = math.inf
        circ = [o for o in tr.obstacles if o.shape == "circle"]
        rect = [o for o in tr.obstacles if o.shape != "circle"]
        if circ:
            best = min(best, float(circle_sdf(p, [[o.x, o.y] for o in circ],
                                              [o.radius for o in circ]).min()))
        if rect:
            best = min(best, float(box_sdf(p, [[o.x, o.y] for o in rect],
                                           [[o.width / 2, o.height / 2] for o in rect],
                                           [o.theta for o in rect]).min()))
        out.append(best - tr.robot.radius)
    return np.asarray(out, float)


SCORE_SPEED_M_S = 2.0   # m/s: the reference speed of the optimal time OT


def score(outcome: str | None, arrival_time: float | None, shortest_path: float | None,
          unit: str, ref_speed_m_s: float = SCORE_SPEED_M_S) -> float | None:
    """The clutter-benchmark score of one run, in [0, 0.25]:
    success x OT / clip(AT, 4 OT, 8 OT), OT = shortest_path / ref_speed (``ref_speed_m_s``
    converted into ``unit``/s), AT = arrival time (s). None without a shortest path."""
    from shared.units import from_metres

    if shortest_path is None or not math.isfinite(shortest_path) or shortest_path <= 0:
        return None
    if outcome != "success" or arrival_time is None:
        return 0.0
    ot = shortest_path / from_metres(ref_speed_m_s, unit)                 # OT, s
    return float(ot / np.clip(arrival_time, 4.0 * ot, 8.0 * ot))


# --------------------------------------------------------------------------- summary
SUMMARY_COLUMNS = (
    "scenario", "planner", "runs", "success_rate", "successes", "collisions", "timeouts",
    "blocked", "errors", "path_length_mean", "path_length_std", "path_length_median",
    "shortest_path", "straight_distance", "ratio_shortest_mean", "ratio_straight_mean",
    "arrival_time_mean", "arrival_time_std", "unsafe_time_mean", "smoothness_mean",
    "min_clearance_min", "plan_ms_p50", "plan_ms_p99", "passive_collisions",
)
"""summary.csv columns. Path, ratio, arrival and smoothness figures are over the
successful runs only (None when there is none); unsafe time over every run; plan_ms_p50 /
_p99 are the medians over runs of each run's own percentile, ms. passive_collisions: the
collisions in which the robot did not close in (it stood, or moved away more slowly than
an obstacle walking into it: the episode's ``collision_kind`` "at_rest" or "overtaken",
docs/world.md)."""

PASSIVE = ("at_rest", "overtaken")
"""The episode's ``collision_kind`` values of a collision the robot did not close in."""


def _vals(rows: list[dict], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if isinstance(r.get(key), (int, float))
                     and r.get(key) is not None and math.isfinite(r[key])], float)


def _stat(a: np.ndarray, fn) -> float | None:
    return float(fn(a)) if a.size else None


def summarise(rows: Iterable[dict]) -> list[dict]:
    """One summary row (keys :data:`SUMMARY_COLUMNS`) per (scenario, planner), in first
    appearance order."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["planner"])].append(r)
    out = []
    for (scen, plan), rs in groups.items():
        ok = [r for r in rs if r.get("outcome") == "success"]
        n = len(rs)
        count = lambda kind: sum(r.get("outcome") == kind for r in rs)  # noqa: E731
        L = _vals(ok, "path_length")
        sp = _vals(rs, "shortest_path")
        out.append({
            "scenario": scen, "planner": plan, "runs": n,
            "success_rate": len(ok) / n if n else None, "successes": len(ok),
            "collisions": count("collision"), "timeouts": count("timeout"),
            "blocked": count("blocked"), "errors": count("error"),
            "path_length_mean": _stat(L, np.mean), "path_length_std": _stat(L, np.std),
            "path_length_median": _stat(L, np.median),
            "shortest_path": _stat(sp, np.mean),
            "straight_distance": _stat(_vals(rs, "straight_distance"), np.mean),
            "ratio_shortest_mean": _stat(_vals(ok, "ratio_shortest"), np.mean),
            "ratio_straight_mean": _stat(_vals(ok, "ratio_straight"), np.mean),
            "arrival_time_mean": _stat(_vals(ok, "arrival_time"), np.mean),
            "arrival_time_std": _stat(_vals(ok, "arrival_time"), np.std),
            "unsafe_time_mean": _stat(_vals(rs, "unsafe_time"), np.mean),
            "smoothness_mean": _stat(_vals(ok, "smoothness"), np.mean),
            "min_clearance_min": _stat(_vals(rs, "min_clearance"), np.min),
            "plan_ms_p50": _stat(_vals(rs, "plan_ms_p50"), np.median),
            "plan_ms_p99": _stat(_vals(rs, "plan_ms_p99"), np.median),
            "passive_collisions": sum(r.get("collision_kind") in PASSIVE for r in rs),
        })
    return out


def representative(rows: list[dict]) -> dict:
    """The run to draw: the successful run with the median path length (else the first)."""
    ok = sorted((r for r in rows if r.get("outcome") == "success"
                 and isinstance(r.get("path_length"), (int, float))),
                key=lambda r: (r["path_length"], r["seed"]))
    return ok[(len(ok) - 1) // 2] if ok else rows[0]
