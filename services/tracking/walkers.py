"""Walkers in an unlabelled recording: are they moving tracks soon after first sight?

A check of a recording without labels (``goanav eval-tracking --bag FILE`` without
``--labels``), independent of the tracker's own ids and verdicts:

1. per scan, the detections (clusters) of at most person size (``person_m``, 0.6 m) are
   grouped into *blobs*: detections within ``pair_m`` (0.5 m, a person's two legs) of
   each other are one blob, at their mean;
2. blobs are linked from scan to scan by optimal assignment (scipy's
   linear_sum_assignment) within ``step_m`` (0.5 m) per scan since the path was last
   seen and no farther than a person walks in that time (``slack_m`` + ``max_speed_m_s``
   x the time: a path does not jump 1-3 m after a gap to another blob), a path
   surviving ``gap_scans`` scans unseen: with hindsight, the paths of the recording;
3. a path *walks* from the first blob from which it gets farther than ``walking_m_s`` x
   ``within_s`` (0.25 m) within ``within_s`` (its *onset*: a person who stood still is
   first seen walking when they start); a *walker* is a path that gets farther than
   ``travel_m`` (1 m) from its onset within ``travel_s`` (2 s) of it (a path broken by a
   long occlusion starts again);
4. per walker: the first scan, within ``within_s`` (0.5 s) of its onset, where a
   published confirmed *moving* track lies within ``match_m`` (0.5 m) of the walker's
   blob; ``time_to_moving_s`` is that time (or none). ``WalkerCheck(max_speed_m_s=inf,
   walking_m_s=0)`` is the check before (no speed limit on links, onset = first blob).

Also ``wall_static_fraction``: of the (scan, confirmed track) samples that are walls (a
box longer than ``wall_m``, 1 m, at most ``wall_thin`` (0.3) times as thick: not two
people side by side), the share published static. Sizes are metres,
converted with the scans' unit. Pure apart from running the tracker.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
from scipy.optimize import linear_sum_assignment

from shared.units import from_metres

from .core import TrackingCore, TrackingParams


@dataclass(frozen=True)
class WalkerCheck:
    """Sizes of the check, metres and seconds."""

    person_m: float = 0.6
    pair_m: float = 0.5
    step_m: float = 0.5
    gap_scans: int = 5
    travel_m: float = 1.0
    travel_s: float = 2.0
    within_s: float = 0.5
    match_m: float = 0.5
    wall_m: float = 1.0
    wall_thin: float = 0.3
    max_speed_m_s: float = 2.5   # a link is no faster than this (+ slack_m), m/s
    slack_m: float = 0.25        # a blob's centre jumps by half a stride (a leg hidden), m
    walking_m_s: float = 0.5     # onset: farther than this x within_s within within_s


def link_gate(last: np.ndarray, gap: np.ndarray, since: np.ndarray, b: np.ndarray,
              step: float, slack: float, vmax: float) -> tuple[np.ndarray, np.ndarray]:
    """(d (P, B), ok (P, B)): distances from the paths' last blobs ``last`` (P, 2), seen
    ``gap`` (P,) scans and ``since`` (P,) s ago, to this scan's blobs ``b`` (B, 2), and
    whether a link is allowed: d <= min(step x gap, slack + vmax x since)."""
    d = np.hypot(last[:, None, 0] - b[None, :, 0], last[:, None, 1] - b[None, :, 1])
    reach = np.minimum(step * gap, slack + vmax * since)
    return d, d <= reach[:, None]


def onset(t: np.ndarray, xy: np.ndarray, within_s: float, dist: float) -> int | None:
    """Index of the first blob from which the path gets farther than ``dist`` within
    ``within_s`` s (``t`` (n,) s, ``xy`` (n, 2)), None if it never does; 0 for
    ``dist`` <= 0 (the first blob)."""
    if dist <= 0.0:
        return 0 if t.size else None
    for i in range(t.size):
        w = (t > t[i]) & (t - t[i] <= within_s + 1e-6)
        if w.any() and np.hypot(*(xy[w] - xy[i]).T).max() > dist:
            return i
    return None


@dataclass
class _Path:
    t: list[float] = field(default_factory=list)
    k: list[int] = field(default_factory=list)
    xy: list[np.ndarray] = field(default_factory=list)
    last_k: int = 0


def blobs(centres: np.ndarray, ext: np.ndarray, person: float, pair: float) -> np.ndarray:
    """(B, 2) blob centres: detections no larger than ``person`` grouped (single linkage)
    when within ``pair`` of each other, each blob at its members' mean."""
    c = centres[ext <= person]
    n = c.shape[0]
    if n == 0:
        return np.zeros((0, 2))
    lab = np.arange(n)
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    for i, j in zip(*np.nonzero(np.triu(d <= pair, 1))):
        a, b = lab[i], lab[j]
        if a != b:
            lab[lab == b] = a
    u = np.unique(lab)
    return np.array([c[lab == v].mean(axis=0) for v in u])


def check_walkers(scans: Iterable, params: dict[str, Any] | None = None,
                  chk: WalkerCheck = WalkerCheck()) -> dict[str, Any]:
    """Run the tracker over ``scans`` and score the walkers (see the module docstring)."""
    core = TrackingCore(TrackingParams(**(params or {})))
    live: list[_Path] = []
    done: list[_Path] = []
    published: list[tuple[float, np.ndarray]] = []   # per scan: moving confirmed centres
    wall = wall_static = 0
    k = 0
    unit = "m"
    for scan in scans:
        res = core.step(scan)
        if res is None:
            continue
        unit = scan.unit
        m = lambda v: from_metres(v, unit)  # noqa: E731
        dets = res.detections
        ext = np.maximum(dets.length, dets.width) if dets.k else np.zeros(0)
        ext = np.where(dets.is_circle, 2.0 * dets.radius, ext) if dets.k else ext
        b = blobs(dets.centre.reshape(-1, 2), ext, m(chk.person_m), m(chk.pair_m))
        # link blobs to the live paths
        used = np.zeros(b.shape[0], bool)
        if live and b.shape[0]:
            last = np.array([p.xy[-1] for p in live])
            gap = np.array([k - p.last_k for p in live], float)
            since = scan.stamp - np.array([p.t[-1] for p in live])
            d, ok = link_gate(last, gap, since, b, m(chk.step_m), m(chk.slack_m),
                              m(chk.max_speed_m_s))
            if ok.any():
                r, c = linear_sum_assignment(np.where(ok, d, 1e9))
                for i, j in zip(r, c):
                    if ok[i, j]:
                        p = live[i]
                        p.t.append(scan.stamp)
                        p.k.append(k)
                        p.xy.append(b[j])
                        p.last_k = k
                        used[j] = True
        for j in np.flatnonzero(~used):
            live.append(_Path([scan.stamp], [k], [b[j]], k))
        still = [p for p in live if k - p.last_k <= chk.gap_scans]
        done += [p for p in live if k - p.last_k > chk.gap_scans]
        live = still
        mv = [(o.x, o.y) for o in res.obstacles.obstacles if o.confirmed and o.motion == "moving"]
        published.append((scan.stamp, np.array(mv, float).reshape(-1, 2)))
        for o in res.obstacles.obstacles:
            long, thin = max(o.length, o.width), min(o.length, o.width)
            if o.confirmed and o.shape == "box" and long > m(chk.wall_m) \
                    and thin <= chk.wall_thin * long:
                wall += 1
                wall_static += o.motion == "static"
        k += 1
    done += live
    walkers: list[float | None] = []
    per: list[dict[str, Any]] = []
    for p in done:
        xy, ts = np.array(p.xy), np.asarray(p.t)
        i = onset(ts, xy, chk.within_s, from_metres(chk.walking_m_s * chk.within_s, unit))
        if i is None:
            continue
        xy, ts, ks = xy[i:], ts[i:], p.k[i:]
        early = ts - ts[0] <= chk.travel_s
        if np.hypot(*(xy[early] - xy[0]).T).max() <= from_metres(chk.travel_m, unit):
            continue
        ttm = None
        for t, kk, c in zip(ts, ks, xy):
            if t - ts[0] > chk.within_s + 1e-6:
                break
            mv = published[kk][1]
            if mv.size and np.hypot(*(mv - c).T).min() <= from_metres(chk.match_m, unit):
                ttm = t - ts[0]
                break
        walkers.append(ttm)
        per.append({"t": ts[0], "x": float(xy[0, 0]), "y": float(xy[0, 1]), "k": ks[0],
                    "time_to_moving_s": ttm})
    n = len(walkers)
    found = [t for t in walkers if t is not None]
    return {
        "scans": k, "walkers": n, "moving_within": len(found),
        "moving_within_share": len(found) / n if n else None, "within_s": chk.within_s,
        "time_to_moving_median_s": float(np.median(found)) if found else None,
        "wall_samples": wall, "wall_static_fraction": wall_static / wall if wall else None,
        "defaults": core.basis.regime, "per_walker": per,
    }


def format_walkers(name: str, r: dict[str, Any]) -> str:
    def f(v):
        return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))
    return f"{name}: " + ", ".join(f"{k} {f(v)}" for k, v in r.items())

