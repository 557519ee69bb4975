"""Walkers in an unlabelled recording: are they moving tracks soon after first sight?

A check of a recording without labels (``goanav eval-tracking --bag FILE`` without
``--labels``), independent of the tracker's own ids and verdicts:

1. per scan, the detections (clusters) of at most person size (``person_m``, 0.6 m) that
   are not static structure are grouped into *blobs*: detections within ``pair_m`` (0.5 m,
   a person's two legs) of each other are one blob, at their mean. Static structure, with
   hindsight (``Background``): a world-frame grid of ``cell_m`` (0.1 m) cells counts, over
   the whole recording, the scans that hit each cell and the scans that saw it (the beam
   at its bearing reached it); a cell hit in at least ``background_share`` (0.25) of the
   scans that saw it is structure (a walker stays in a cell a few tenths of a second), and
   a detection with most of its returns in such cells is structure: a piece of a wall cut
   off by a passer-by's shadow, whose cut slides along the wall, is no walker;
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
   blob; ``time_to_moving_s`` is that time (or none); ``first_moving_s`` the same without the
   0.5 s limit (within the path). ``WalkerCheck(background_share=inf)`` is the check
   before (every detection a possible person), with ``max_speed_m_s=inf, walking_m_s=0``
   the one before that (no speed limit on links, onset = first blob).

Also ``wall_static_fraction``: of the (scan, confirmed track) samples that are walls (a
box longer than ``wall_m``, 1 m, at most ``wall_thin`` (0.3) times as thick: not two
people side by side), the share published static; ``structure_static_fraction``: of the
(scan, confirmed track) samples whose detection is static structure (above), the share
published static. Sizes are metres, converted with the scans' unit. Pure apart from
running the tracker.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
from scipy.optimize import linear_sum_assignment

from shared.units import from_metres

from .core import TrackingCore, TrackingParams
from .segmentation import ScanView, scan_points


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
    cell_m: float = 0.1          # the background grid's cells, m
    background_share: float = 0.25   # a cell hit in this share of the scans that saw it
    #                                  is static structure (> 1: none, the check before)


def cell_keys(xy: np.ndarray, cell: float) -> np.ndarray:
    """(N,) int64 key of the grid cell of each point ``xy`` (N, 2) (cells of side
    ``cell``, length unit)."""
    ij = np.floor(xy / cell).astype(np.int64)
    return ij[:, 0] * (1 << 32) + (ij[:, 1] + (1 << 31))


def key_centres(keys: np.ndarray, cell: float) -> np.ndarray:
    """(C, 2) centres of the cells ``keys``."""
    i = np.floor_divide(keys, 1 << 32)
    j = keys - i * (1 << 32) - (1 << 31)
    return (np.stack([i, j], axis=1) + 0.5) * cell


def reached(view: ScanView, c: np.ndarray, cell: float) -> np.ndarray:
    """(C,) True where ``view`` saw the cells of centres ``c`` (C, 2): inside its field of
    view and range, and the beam nearest their bearing went at least as far as the cell's
    near side (no return: free up to range_max)."""
    n = view.ranges.size
    d = np.hypot(c[:, 0] - view.origin[0], c[:, 1] - view.origin[1])
    a = np.arctan2(c[:, 1] - view.origin[1], c[:, 0] - view.origin[0]) - view.angle0
    i = np.rint(np.mod(a * math.copysign(1.0, view.inc), 2.0 * math.pi) / abs(view.inc))
    i = i.astype(np.int64)
    i = np.where(view.full_circle & (i == n), 0, i)
    ok = (i < n) & (d < view.range_max)
    r = view.ranges[np.minimum(i, n - 1)]
    return ok & (r >= d - cell)


@dataclass
class Background:
    """Static structure with hindsight: per grid cell (``cell``, length unit), the scans
    that hit it and the scans that saw it; ``add`` one scan's returns and view, then
    ``shares()``: hits / seen of each cell. Counted over every ``stride``-th scan: past
    ``max_views`` kept scans every other one is dropped and the stride doubles (a long
    recording's memory stays bounded; the shares are estimates from a regular sample)."""

    cell: float
    max_views: int = 4096
    stride: int = 1
    _n: int = 0
    _hits: list[np.ndarray] = field(default_factory=list)
    _views: list[ScanView] = field(default_factory=list)

    def add(self, xy: np.ndarray, view: ScanView) -> None:
        """Note one scan's returns ``xy`` (N, 2) and what it saw."""
        self._n += 1
        if (self._n - 1) % self.stride:
            return
        self._hits.append(np.unique(cell_keys(xy, self.cell)))
        self._views.append(ScanView(view.origin, view.angle0, view.inc,
                                    view.ranges.astype(np.float32), view.range_max,
                                    view.full_circle))
        if len(self._views) > self.max_views:
            self._hits, self._views = self._hits[::2], self._views[::2]
            self.stride *= 2

    def shares(self) -> tuple[np.ndarray, np.ndarray]:
        """(keys (C,), share (C,)): the cells ever hit, sorted, and the share of the scans
        that saw each in which it was hit."""
        if not self._hits:
            return np.zeros(0, np.int64), np.zeros(0)
        keys, hits = np.unique(np.concatenate(self._hits), return_counts=True)
        c = key_centres(keys, self.cell)
        seen = np.zeros(keys.size, np.int64)
        for v in self._views:
            seen += reached(v, c, self.cell)
        return keys, hits / np.maximum(seen, hits)


def structure(keys: np.ndarray, label: np.ndarray, k: int, cells: np.ndarray,
              share: np.ndarray, limit: float) -> np.ndarray:
    """(k,) True for the detections most of whose returns (cell ``keys`` (N,), detection
    ``label`` (N,)) lie in cells (sorted ``cells``, their ``share``) hit in at least
    ``limit`` of the scans that saw them."""
    if k == 0 or keys.size == 0 or cells.size == 0:
        return np.zeros(k, bool)
    at = np.minimum(np.searchsorted(cells, keys), cells.size - 1)
    bg = (cells[at] == keys) & (share[at] >= limit)
    n = np.bincount(label, minlength=k)
    return np.bincount(label, weights=bg, minlength=k) > 0.5 * np.maximum(n, 1)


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


def link_paths(stamps: list[float], scan_blobs: list[np.ndarray], step: float, slack: float,
               vmax: float, gap_scans: int) -> list[_Path]:
    """The paths of the blobs of every scan (``scan_blobs[k]`` (B, 2) at ``stamps[k]`` s),
    linked scan to scan by optimal assignment within ``link_gate``; a path ends after
    ``gap_scans`` scans unseen."""
    live: list[_Path] = []
    done: list[_Path] = []
    for k, (stamp, b) in enumerate(zip(stamps, scan_blobs)):
        used = np.zeros(b.shape[0], bool)
        if live and b.shape[0]:
            last = np.array([p.xy[-1] for p in live])
            gap = np.array([k - p.last_k for p in live], float)
            since = stamp - np.array([p.t[-1] for p in live])
            d, ok = link_gate(last, gap, since, b, step, slack, vmax)
            if ok.any():
                r, c = linear_sum_assignment(np.where(ok, d, 1e9))
                for i, j in zip(r, c):
                    if ok[i, j]:
                        p = live[i]
                        p.t.append(stamp)
                        p.k.append(k)
                        p.xy.append(b[j])
                        p.last_k = k
                        used[j] = True
        for j in np.flatnonzero(~used):
            live.append(_Path([stamp], [k], [b[j]], k))
        done += [p for p in live if k - p.last_k > gap_scans]
        live = [p for p in live if k - p.last_k <= gap_scans]
    return done + live


@dataclass
class _Scan:
    """What the check keeps of one scan until the recording is over."""

    stamp: float
    centre: np.ndarray      # (K, 2) detections
    ext: np.ndarray         # (K,) their extents
    keys: np.ndarray        # (N,) cell keys of their returns
    label: np.ndarray       # (N,) detection of each return
    moving: np.ndarray      # (M, 2) published confirmed moving centres
    tracked: np.ndarray     # (J,) detection of each confirmed track (-1: none)
    track_moving: np.ndarray  # (J,) published moving


def check_walkers(scans: Iterable, params: dict[str, Any] | None = None,
                  chk: WalkerCheck = WalkerCheck()) -> dict[str, Any]:
    """Run the tracker over ``scans`` and score the walkers (see the module docstring)."""
    core = TrackingCore(TrackingParams(**(params or {})))
    kept: list[_Scan] = []
    wall = wall_static = 0
    unit = "m"
    bg: Background | None = None
    for scan in scans:
        res = core.step(scan)
        if res is None:
            continue
        unit = scan.unit
        m = lambda v: from_metres(v, unit)  # noqa: E731
        if bg is None:
            bg = Background(m(chk.cell_m))
        pts = scan_points(scan)
        bg.add(pts.xy, ScanView.of_points(pts, scan))
        dets = res.detections
        ext = np.maximum(dets.length, dets.width) if dets.k else np.zeros(0)
        ext = np.where(dets.is_circle, 2.0 * dets.radius, ext) if dets.k else ext
        tab = core.tracker.tab
        conf = tab["confirmed"]
        mv = [(o.x, o.y) for o in res.obstacles.obstacles if o.confirmed and o.motion == "moving"]
        kept.append(_Scan(scan.stamp, dets.centre.reshape(-1, 2), ext,
                          cell_keys(dets.xy.reshape(-1, 2), bg.cell),
                          dets.clusters.label.copy(), np.array(mv, float).reshape(-1, 2),
                          tab["last_detection"][conf].copy(), tab["moving"][conf].copy()))
        for o in res.obstacles.obstacles:
            long, thin = max(o.length, o.width), min(o.length, o.width)
            if o.confirmed and o.shape == "box" and long > m(chk.wall_m) \
                    and thin <= chk.wall_thin * long:
                wall += 1
                wall_static += o.motion == "static"
    out = score(kept, bg, unit, chk)
    out.update({"wall_samples": wall, "wall_static_fraction": wall_static / wall if wall else None,
                "defaults": core.basis.regime})
    return out


def score(kept: list[_Scan], bg: "Background | None", unit: str, chk: WalkerCheck
          ) -> dict[str, Any]:
    """The walkers of a recording (``kept``: per scan) and their time to a moving track;
    the share of the samples of static structure published static."""
    m = lambda v: from_metres(v, unit)  # noqa: E731
    cells, share = bg.shares() if bg is not None else (np.zeros(0, np.int64), np.zeros(0))
    scan_blobs = []
    st_n = st_static = 0
    for s in kept:
        struct = structure(s.keys, s.label, s.ext.size, cells, share, chk.background_share)
        scan_blobs.append(blobs(s.centre[~struct], s.ext[~struct], m(chk.person_m),
                                m(chk.pair_m)))
        on = s.tracked >= 0
        hit = np.zeros(s.tracked.size, bool)
        hit[on] = struct[s.tracked[on]]
        st_n += int(hit.sum())
        st_static += int((hit & ~s.track_moving).sum())
    paths = link_paths([s.stamp for s in kept], scan_blobs, m(chk.step_m), m(chk.slack_m),
                       m(chk.max_speed_m_s), chk.gap_scans)
    walkers: list[float | None] = []
    per: list[dict[str, Any]] = []
    for p in paths:
        xy, ts = np.array(p.xy), np.asarray(p.t)
        i = onset(ts, xy, chk.within_s, m(chk.walking_m_s * chk.within_s))
        if i is None:
            continue
        xy, ts, ks = xy[i:], ts[i:], p.k[i:]
        early = ts - ts[0] <= chk.travel_s
        if np.hypot(*(xy[early] - xy[0]).T).max() <= m(chk.travel_m):
            continue
        first = None
        for t, kk, c in zip(ts, ks, xy):
            mv = kept[kk].moving
            if mv.size and np.hypot(*(mv - c).T).min() <= m(chk.match_m):
                first = float(t - ts[0])
                break
        ttm = first if first is not None and first <= chk.within_s + 1e-6 else None
        walkers.append(ttm)
        per.append({"t": float(ts[0]), "x": float(xy[0, 0]), "y": float(xy[0, 1]), "k": ks[0],
                    "time_to_moving_s": ttm, "first_moving_s": first})
    n = len(walkers)
    found = [t for t in walkers if t is not None]
    return {
        "scans": len(kept), "walkers": n, "moving_within": len(found),
        "moving_within_share": len(found) / n if n else None, "within_s": chk.within_s,
        "time_to_moving_median_s": float(np.median(found)) if found else None,
        "time_to_moving_p90_s": float(np.percentile(found, 90)) if found else None,
        "structure_samples": st_n,
        "structure_static_fraction": st_static / st_n if st_n else None,
        "per_walker": per,
    }


def format_walkers(name: str, r: dict[str, Any]) -> str:
    def f(v):
        return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))
    return f"{name}: " + ", ".join(f"{k} {f(v)}" for k, v in r.items())
