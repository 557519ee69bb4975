"""Free-space evidence of motion: a return where an earlier scan saw free space.

A static surface can never be hit where an earlier beam went through: the earlier beam
stopped at the surface (or nearer, at an occluder). So a return of the current scan that
lies in the free space of an earlier scan (the earlier beams at its bearing, seen from the
earlier sensor position, all went farther by more than the range noise), or a return of
an earlier scan of a track that lies in the free space of the current one (the object
left that place), is evidence of motion that no partial view, parallax or sliding
centroid can fake: it needs no centre at all (Petrovskaya & Thrun's "virtual scans";
the free-space violation test of occupancy-based moving-object detection).

The returns in earlier free space go to the track whose outline they are nearest to (not
deeper inside it than the noise: a return inside an object is another object passing
through it), a track's earlier returns are kept only where its own outline was the
nearest. Used in the moving decision (``tracks.classify``): a track becomes moving only
when its returns gave such evidence within the last ``fs_window`` scans, and this scan's
evidence is moving evidence where the likelihood ratio leans to motion; the test keeps
its hysteresis. Earlier scans are compared at
lags of 1, 2, 4, ... scans (``fs_lags``) so that slow movers show too. Pure, batched
(a few array operations per lag).
"""
from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass

import numpy as np

from shared.geometry import box_sdf, circle_sdf

from .arrays import LazyModule
from .segmentation import Detections, ScanView

TWO_PI = 2.0 * math.pi
_NO_DIST = np.zeros(0)   # own_returns: no distances given, measured there
MIN_POINTS = 2      # returns in free space that make evidence (one may be noise)

_fk = LazyModule(f"{__package__}.freespace_kernel")   # compiled kernels (numba), on first use
_mk = LazyModule(f"{__package__}.freespace_memory_kernel")


def in_free_space(view: ScanView, xy: np.ndarray, k: float, noise_frac: float,
                  noise_abs: float, no_return_free: bool = True) -> np.ndarray:
    """(N,) True where the points ``xy`` (N, 2) lie in the free space ``view`` saw: inside
    its field of view, nearer than its ``range_max`` by ``k`` noise sigmas, and every beam
    bracketing the point's bearing (the two nearest and one more on each side) returned
    farther than the point by ``k`` sigmas of the difference of two readings
    (sigma = noise_frac * range + noise_abs per reading). A beam without a return is free
    up to range_max (``no_return_free``; without it unknown: measured, treating it so
    loses most movers in open space, 90.5 -> 82.7 % on dynamic45). Compiled
    (``freespace_kernel.free_mask``, numba, imported on the first call)."""
    if xy.shape[0] == 0 or view.ranges.size == 0 or view.inc == 0:
        return np.zeros(xy.shape[0], bool)
    return _fk.free_mask(view.ranges, view.origin, float(view.angle0), float(view.inc),
                         float(view.range_max), bool(view.full_circle), xy, float(k),
                         float(noise_frac), float(noise_abs), bool(no_return_free))


def fill_dropouts(view: ScanView, beams: int, k: float, noise_frac: float, noise_abs: float,
                  side: int = 3) -> ScanView:
    """``view`` with each *dropout* filled: a run of at most ``beams`` beams without a
    return inside one straight surface, set to the farther of the two returns around it.
    One surface: the ``side`` (1 to 3) returns before the run and the ``side`` after it
    lie on one line (their rms distance from the total-least-squares line at most one range noise
    sigma at that range, sigma = noise_frac x range + noise_abs) and the two returns
    around the run differ by at most ``k`` sigmas of the difference of two readings. A dark or glancing
    surface near the end of the laser's range returns nothing on a few beams now and then;
    read as free up to range_max, its own returns in the next scans were "in free space"
    (the demo recording's furniture at 5-5.4 m of 5.6, published moving). A gap between
    two objects (their edges curve away, or lie at other ranges) stays no return, so does
    a run at the field of view's ends or longer than ``beams``; the space in front of the
    surface stays free. The same view object when nothing is filled. Compiled
    (``freespace_kernel.dropout_ranges``; the numpy version: ``tests/tracking/
    reference_glue.fill_dropouts``)."""
    if not 1 <= side <= 3:
        raise ValueError(f"side must be 1 to 3, got {side}")
    r = view.ranges
    if beams <= 0 or r.size < 2 * side + 1:
        return view
    out, filled = _fk.dropout_ranges(np.ascontiguousarray(r, float), float(view.inc),
                                     int(beams), float(k), float(noise_frac),
                                     float(noise_abs), int(side))
    if not filled:
        return view
    return ScanView(view.origin, view.angle0, view.inc, out, view.range_max, view.full_circle)


@dataclass
class _Scan:
    view: ScanView
    xy: np.ndarray        # (N, 2) returns of the detections associated with a track
    ids: np.ndarray       # (U,) the track ids among them
    inv: np.ndarray       # (N,) the index into ids of each return
    need: np.ndarray      # (U,) returns of each track that make evidence
    frame: tuple | None = None   # (key, dist, beams) of xy in view (``Frames``)
    key: bytes = b""             # frame_key(view)


_TWO_DOUBLES = struct.Struct("=dd")


def frame_key(view: ScanView) -> bytes:
    """What a point's distance and beam index in a view depend on: its origin, angle0 and
    inc (their bytes: -0.0 is not 0.0 here)."""
    return view.origin.tobytes() + _TWO_DOUBLES.pack(view.angle0, view.inc)


class Frames:
    """The distance and beam index (``freespace_kernel.polar``, ``beams_of``) of one set
    of points in the views of a scan's comparisons, each taken once per view frame
    (``frame_key``): a laser that stands still sees every earlier return and every
    earlier view from where it is now, so its points are measured once, not per lag."""

    def __init__(self, xy: np.ndarray):
        self.xy = xy
        self.polar: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.beams: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def polar_in(self, view: ScanView) -> tuple[np.ndarray, np.ndarray]:
        """(dist (N,), bearing (N,)) of the points from ``view``'s origin."""
        okey = view.origin.tobytes()
        pol = self.polar.get(okey)
        if pol is None:
            pol = self.polar[okey] = _fk.polar(self.xy, view.origin)
        return pol

    def of(self, view: ScanView, key: bytes | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(dist (N,), beams (N,)) of the points in ``view`` (``key``: its ``frame_key``,
        when the caller has it)."""
        key = frame_key(view) if key is None else key
        got = self.beams.get(key)
        if got is None:
            dist, bear = self.polar_in(view)
            got = self.beams[key] = (dist, _fk.beams_of(bear, float(view.angle0),
                                                          float(view.inc)))
        return got


class FreeSpace:
    """The last scans' views and tracked returns, and the motion evidence of a new scan
    against them."""

    def __init__(self, lags: tuple[int, ...] = (1, 2, 4, 8), k: float = 3.0,
                 noise_frac: float = 0.01, noise_abs: float = 0.0, min_points: int = MIN_POINTS,
                 min_frac: float = 0.1, dropout_beams: int = 0):
        self.dropout_beams = int(dropout_beams)
        self.lags = tuple(sorted(int(x) for x in lags if x >= 1))
        self.k, self.noise_frac, self.noise_abs = k, noise_frac, noise_abs
        self.min_points, self.min_frac = min_points, min_frac
        self.past: deque[_Scan] = deque(maxlen=max(self.lags, default=1))
        self._last: tuple[ScanView, bytes] | None = None   # the last view's frame_key
        self._cur: tuple[ScanView, Frames] | None = None   # the last evidence's points

    def reset(self) -> None:
        self.past.clear()
        self._last = self._cur = None

    def seen(self, view: ScanView) -> ScanView:
        """What the free-space tests take of a scan's ``view``: its dropouts filled
        (``fill_dropouts``, runs of up to ``dropout_beams`` beams)."""
        return fill_dropouts(view, self.dropout_beams, self.k, self.noise_frac, self.noise_abs)

    def polar_of(self, xy: np.ndarray, view: ScanView
                  ) -> tuple[np.ndarray, np.ndarray] | None:
        """The distances and bearings of the points ``xy`` from ``view``'s origin that the
        last ``evidence`` took (it measured these points from this view), else None."""
        cur = self._cur
        if cur is not None and cur[0] is view and cur[1].xy is xy:
            return cur[1].polar_in(view)
        return None

    def _key(self, view: ScanView) -> bytes:
        """``frame_key(view)``, taken once for the view of ``evidence`` and ``remember``."""
        last = self._last
        if last is None or last[0] is not view:
            last = self._last = (view, frame_key(view))
        return last[1]

    def _earlier(self):
        n = len(self.past)
        return [self.past[n - lag] for lag in self.lags if lag <= n]

    def evidence(self, dets: Detections, view: ScanView
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The returns of this scan's detections that lie in an earlier scan's free space
        (V, 2), at any lag, and their tolerance (V,: k range sigmas); and the ids of the
        tracks whose earlier returns are now in this scan's free space (at least
        ``min_points`` and ``min_frac`` of that track's earlier returns, at one lag).
        Compiled (``freespace_kernel``): each point's distance and beam in a view taken
        once per view frame (``Frames``), then each lag's test (``free_or``,
        ``left_ids``); the numpy version: ``tests/tracking/reference_glue.evidence``."""
        xy = dets.xy
        k, nf, na = float(self.k), float(self.noise_frac), float(self.noise_abs)
        cur = Frames(xy)
        key = self._key(view)
        fwd = np.zeros(xy.shape[0], bool)
        ids = []
        for old in self._earlier():
            v = old.view
            if xy.shape[0] and v.ranges.size and v.inc != 0:
                d, i0 = cur.of(v, old.key or None)
                _fk.free_or(fwd, d, i0, v.ranges, float(v.range_max), bool(v.full_circle),
                            k, nf, na)
            if old.ids.size and view.ranges.size and view.inc != 0:
                if old.frame is not None and old.frame[0] == key:
                    d, i0 = old.frame[1], old.frame[2]
                else:
                    d, i0 = Frames(old.xy).of(view, key)
                ids.append(_fk.left_ids(d, i0, old.inv, old.ids, old.need, view.ranges,
                                        float(view.range_max), bool(view.full_circle),
                                        k, nf, na))
            elif old.ids.size:
                ids.append(old.ids[old.need <= 0])     # nothing is in an empty view's free space
        pts, tol = _fk.free_points(xy, fwd, cur.polar_in(view)[0], k, nf, na)
        self._cur = (view, cur)
        left = _unique(ids)
        return pts, tol, left

    def remember(self, dets: Detections, view: ScanView, tab: np.ndarray) -> None:
        """Keep this scan: its view, and the returns of the detections associated with a
        track (``tab``: the track table after the update; ``last_detection``), each return
        only if that track's outline is the nearest to it and it is not deep inside it (a
        cluster that held another object too gives each only its own)."""
        key = self._key(view)
        xy, u, inv, frame = np.zeros((0, 2)), np.zeros(0, np.int64), np.zeros(0, np.int64), None
        cnt = np.zeros(0, np.int64)
        if (tab["last_detection"] >= 0).any() and dets.xy.shape[0]:
            # (``freespace_memory_kernel``: the outlines, ``own_returns`` and the kept
            # returns' distance and beam in the view, in one compiled call)
            pol = self.polar_of(dets.xy, view) or (_NO_DIST, _NO_DIST)
            xy, u, inv, cnt, dist, beams = _mk.remembered(
                dets.xy, dets.clusters.starts, dets.clusters.counts, tab["last_detection"],
                tab["id"], tab["x"], tab["radius"], tab["size"], tab["theta"], tab["score"],
                view.origin, pol[0], pol[1], float(view.angle0), float(view.inc),
                float(self.k), float(self.noise_frac), float(self.noise_abs))
            if u.size:
                frame = (key, dist, beams)
        need = np.maximum(self.min_points, self.min_frac * cnt)
        self.past.append(_Scan(view, xy, u, inv, need, frame, key))


def _unique(ids: list[np.ndarray]) -> np.ndarray:
    """``np.unique(np.concatenate(ids))`` of a few short id arrays (through a set: no
    sort of a concatenation; int64 when there are none)."""
    if not ids:
        return np.zeros(0, np.int64)
    seen: set[int] = set()
    for a in ids:
        seen.update(a.tolist())
    return np.array(sorted(seen), ids[0].dtype)


def outline_distance(points: np.ndarray, tab: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(V, T) signed distance of each point to each track's outline (negative inside):
    a circle of the track's radius or its oriented box, placed at ``centres`` (T, 2)."""
    circle = circle_sdf(points, centres, tab["radius"])
    box = box_sdf(points, centres, 0.5 * tab["size"], tab["theta"])
    return np.where((tab["score"] > 0)[None, :], circle, box)


def nearest(points: np.ndarray, tab: np.ndarray, centres: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """For each point (V, 2), the track (``tab`` row, outline placed at ``centres`` (T, 2),
    T >= 1) whose outline is nearest (the first where two are equally near) and the signed
    distance to it: ``argmin(|outline_distance|, axis=1)`` and that distance. Compiled
    (``freespace_kernel.nearest_outline``)."""
    return _fk.nearest_outline(np.ascontiguousarray(points, dtype=float),
                               *_outline_args(tab, centres))


def _outline_args(tab: np.ndarray, centres: np.ndarray) -> tuple:
    """The outlines of the track table (placed at ``centres`` (T, 2)) as the free-space
    kernels take them: centre x, y, radius, half extents, theta, circle (T,) each."""
    c = np.ascontiguousarray
    half = 0.5 * tab["size"]
    return (c(centres[:, 0], dtype=float), c(centres[:, 1], dtype=float),
            c(tab["radius"], dtype=float), c(half[:, 0]), c(half[:, 1]),
            c(tab["theta"], dtype=float), c(tab["score"] > 0))


def attribute(points: np.ndarray, tol: np.ndarray, tab: np.ndarray, centres: np.ndarray,
              gate: float, min_points: int) -> np.ndarray:
    """(T,) True for the tracks (``tab`` rows, predicted ``centres`` (T, 2)) that at least
    ``min_points`` of the free-space ``points`` (V, 2) belong to: nearest to its outline,
    within ``gate`` outside it and not deeper inside than ``tol`` (V,) (a surface is not
    hit inside the object: such a return is another object passing through it). The
    evidence goes to the object the returns belong to, not to a neighbour."""
    T = centres.shape[0]
    if points.shape[0] == 0 or T == 0:
        return np.zeros(T, bool)
    # compiled: ``freespace_memory_kernel.attributed`` (``nearest`` and the count); the
    # centres contiguous, as the warm-up compiled it (a new table's are a strided view)
    c = np.ascontiguousarray
    return _mk.attributed(c(points, dtype=float), c(tol, dtype=float), c(centres, dtype=float),
                          tab["radius"], tab["size"], tab["theta"], tab["score"], float(gate),
                          int(min_points))
