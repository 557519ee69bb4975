"""Association of predicted tracks with the scan's detections: gated optimal assignment
(scipy's linear_sum_assignment on d2 + ln det S) and the coverage test of merged clusters.
Pure."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .arrays import LazyModule
from .extent import gather_points
from .segmentation import Detections

_tk = LazyModule(f"{__package__}.track_kernel")   # compiled stages (numba), on first use

BIG = 1e9


@dataclass
class AssignResult:
    pairs: list[tuple[int, int]]       # (track index, detection index)
    unassigned_tracks: list[int]
    unassigned_dets: list[int]
    gated: np.ndarray | None = None    # (T, D) pairs allowed by the gates
    started: np.ndarray | None = None  # (P,) per pair: inside a mode's gate only (``modes``)


def associate(x_pred: np.ndarray, P_pred: np.ndarray, ext_track: np.ndarray,
              C_track: np.ndarray, z: np.ndarray, R: np.ndarray, ext_det: np.ndarray,
              gate_chi2: float, gate_distance: float, size_ratio: float = math.inf,
              x_last: np.ndarray | None = None, reach: np.ndarray | None = None,
              size_abs: float = 0.0, allowed: np.ndarray | None = None,
              modes: tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray] | None = None
              ) -> AssignResult:
    """Gated optimal assignment of T predicted tracks to D detections.

    ``x_pred`` (T, 2) and ``P_pred`` (T, 2, 2): predicted positions and their covariance;
    ``C_track`` (T, 2, 2): extra covariance of the tracks' unseen extent; ``z`` (D, 2),
    ``R`` (D, 2, 2): detection centres and covariances; ``ext_track`` (T,), ``ext_det``
    (D,): largest dimension of each, length unit.

    Cost = d2 + ln det S (gates and costs: ``track_kernel.gate_costs``) with d2 = y^T S^-1 y, y = z - H x, S = H P H^T + R (+ extent).
    A pair is allowed when d2 <= gate_chi2, |y| <= gate_distance + (ext_t + ext_d) / 2,
    ext_d <= size_ratio * ext_t + size_abs and (given ``x_last`` (T, 2), where each
    track was last seen, and ``reach`` (T,)) |z - x_last| <= reach + (ext_t + ext_d) / 2,
    and ``allowed`` (T, D) where given (``on_walls``). Solved by
    scipy.optimize.linear_sum_assignment.

    ``modes`` (xm (T, M', 4), Pm (T, M', 4, 4), M, startable (T,) bool, start_det (D,)
    bool): for a startable track and a detection that may be its start, of the track's
    size both ways (ext_t <= size_ratio ext_d + size_abs), the Mahalanobis gate is also
    passed where the innovation of any of the first M models' own predictions is within
    gate_chi2: the largest of an IMM's model-conditioned validation regions (a standing
    person's track, whose mixture is tight, still takes the detection of its first step,
    which its constant-velocity mode, mixed from the stop mode's start, foresees). The
    cost stays the mixture's; the pairs inside a mode's gate only are marked
    (``AssignResult.started``).
    """
    T, D = x_pred.shape[0], z.shape[0]
    if T == 0 or D == 0:
        return AssignResult([], list(range(T)), list(range(D)), np.zeros((T, D), bool))
    use_reach = reach is not None and x_last is not None
    ok, cost, any_ok, start = _tk.gate_costs(
        _f(x_pred, (T, 2)), _f(P_pred, (T, 2, 2)), _f(ext_track, (T,)), _f(C_track, (T, 2, 2)),
        _f(z, (D, 2)), _f(R, (D, 2, 2)), _f(ext_det, (D,)), float(gate_chi2),
        float(gate_distance), float(size_ratio), _f(x_last if use_reach else x_pred, (T, 2)),
        _f(reach if use_reach else ext_track, (T,)), float(size_abs),
        np.zeros((1, 1), bool) if allowed is None else np.asarray(allowed, bool),
        use_reach, allowed is not None, *_mode_args(modes))
    if not any_ok:
        return AssignResult([], list(range(T)), list(range(D)), ok)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols]
    rows, cols = rows[keep], cols[keep]
    at = np.ones(T, bool)
    at[rows] = False
    ad = np.ones(D, bool)
    ad[cols] = False
    return AssignResult(list(zip(rows.tolist(), cols.tolist())), np.flatnonzero(at).tolist(),
                        np.flatnonzero(ad).tolist(), ok,
                        start[rows, cols] if start.size else np.zeros(rows.size, bool))


def _mode_args(modes) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
    """The kernel's (xm, Pm, n_modes, startable, start_det) of ``associate``'s ``modes``
    (n_modes 0: none)."""
    if modes is None:
        return _NO_XM, _NO_PM, 0, _NO_START, _NO_START
    xm, Pm, M, start, start_det = modes
    return (np.asarray(xm, float), np.asarray(Pm, float), int(M), np.asarray(start, bool),
            np.asarray(start_det, bool))


_NO_XM, _NO_PM, _NO_START = np.zeros((0, 1, 4)), np.zeros((0, 1, 4, 4)), np.zeros(0, bool)


def _f(a, shape: tuple) -> np.ndarray:
    """A float array of ``shape`` (one type for the kernels)."""
    return np.asarray(a, float).reshape(shape)


def on_walls(tab: np.ndarray, z: np.ndarray, R: np.ndarray, large_extent: float,
             k: float = 3.0) -> np.ndarray:
    """(T, D) False where track t is a wall (a box longer than ``large_extent``, at most
    0.3 times as thick) and detection d's centre lies off it: farther from the wall's
    axis than half its thickness plus ``k`` std of R across it. A person walking along a
    wall, seen apart from it, is not a piece of the wall (before, the wall took the
    person's detection and grew over it). Every other pair: True. Compiled
    (``track_kernel.wall_rows``; the numpy version: ``tests/tracking/reference_tracks.
    on_walls``)."""
    if tab.size == 0 or z.shape[0] == 0:
        return np.ones((tab.size, z.shape[0]), bool)
    c = np.ascontiguousarray     # one argument type for the kernel
    return _tk.wall_rows(c(tab["score"], float), c(tab["size"], float), c(tab["theta"], float),
                         c(tab["x"], float), c(z, float), c(R, float), float(large_extent),
                         float(k))


def absorbed(tab: np.ndarray, dets: Detections, js: np.ndarray, large_extent: float,
             margin: float) -> np.ndarray:
    """(J,) True where every point of detection js lies within absorb_margin of a large
    track's box (its remembered extent): a piece of a wall already tracked."""
    size = tab["size"]
    # only thin, long boxes (walls) seen this scan absorb: a big blob would swallow all
    wall = ((tab["score"] <= 0) & (size.max(axis=1) > large_extent)
            & (tab["last_detection"] >= 0) & (size[:, 1] <= 0.3 * size[:, 0]))
    out = np.zeros(js.size, bool)
    if not wall.any() or dets.xy.shape[0] == 0:
        return out
    has = dets.clusters.counts[js] > 0
    if not has.any():
        return out
    w = np.flatnonzero(wall)
    pts, lab, st, _ = gather_points(dets, js[has])
    c, s = np.cos(tab["theta"][w]), np.sin(tab["theta"][w])
    rel = pts[:, None, :] - tab["x"][w, :2][None]               # (N, W, 2)
    # into each box's frame: R^T (p - c)
    lx = np.abs(rel[..., 0] * c + rel[..., 1] * s) - 0.5 * size[w, 0]
    ly = np.abs(-rel[..., 0] * s + rel[..., 1] * c) - 0.5 * size[w, 1]
    out_d = np.maximum(np.maximum(lx, ly), 0.0)                   # (N, W)
    worst = np.maximum.reduceat(out_d, st, axis=0)               # (J', W)
    out[has] = (worst <= margin).any(axis=1)
    return out



def find_merges(tab: np.ndarray, gated: np.ndarray, rows: np.ndarray, js: np.ndarray,
                dets: Detections, ext_t: np.ndarray, ext_d: np.ndarray, x_pred: np.ndarray,
                merge_ratio: float, P: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Obstacles merged into one cluster (passing through each other): a detection much
    larger than its track (``merge_ratio``) that another confirmed track, left without a
    detection, also gates or whose outline its returns cover. Returns (mg (S,) the pairs
    whose detection is such a merge, members (T,) every track in one of them, owner (T,)
    the detection of each member's cluster, -1 for the others). Compiled
    (``track_kernel.merges``): a free track's outline is covered when one of the
    detection's returns lies within its circumradius plus 3 position std of its centre
    (without returns: the discs overlap). ``P`` (T, 2, 2): the position covariance of
    that test, ``tab["P"]`` when not given."""
    has_pts = dets.xy.shape[0] > 0
    k = dets.k
    c = np.ascontiguousarray
    return _tk.merges(tab["confirmed"], tab["P"] if P is None else P, tab["radius"], np.asarray(gated, bool),
                      c(rows, np.intp), c(js, np.intp), ext_t, ext_d, x_pred,
                      float(merge_ratio), dets.xy if has_pts else np.zeros((1, 2)),
                      dets.clusters.starts if has_pts else np.zeros(k, np.intp),
                      dets.clusters.counts if has_pts else np.zeros(k, np.intp), has_pts,
                      dets.centre, dets.radius)


def merges_of(tab: np.ndarray, gated: np.ndarray, rows: np.ndarray, js: np.ndarray,
              dets: Detections, ext_t: np.ndarray, ext_d: np.ndarray, x_pred: np.ndarray,
              merge_ratio: float, k: float = 3.0, min_points: int = 3,
              held: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The merged clusters of this scan, (mg, members, owner) as ``find_merges``, with
    two rules about the tracks left without a detection:

    * a *static* track is a member only where it is: its outline is tested at the place
      it was last seen (``x_seen``, with the covariance of that measurement), and its gate
      does not make it one. Before, a static track coasting behind an occluder (its
      position std grown past twice the robot's radius) was taken into a cluster of two
      movers 16 robot radii away, moved there by the group update and coasted on at the
      movers' speed; it took the detection of another mover later (comparison seed 44);
    * ``held_by_free`` (with ``held``; the tracker's ``held_surface`` setting, off by
      default): a cluster whose returns lie on the outline of a static track left
      without a detection, and off the outline of the track it was paired with, holds both
      (one obstacle seen in the cluster of another), whatever the sizes. Before, the
      cluster's track grew to the union while the static one counted misses and was
      deleted; when the two parted, the grown track took either. (Where it stands is known;
      the same test for moving free tracks, at their prediction, made more of them coast
      than it saved: docs/tracking.md, "An obstacle inside its neighbour's track".)
    """
    T = tab.size
    static = tab["confirmed"] & ~tab["moving"]
    free = np.ones(T, bool)
    free[rows] = False
    there = free & static
    xc, Pc = x_pred, np.array(tab["P"][:, :2, :2])
    if there.any():
        xc = np.where(there[:, None], tab["x_seen"], x_pred)
        Pc[there] = tab["R_seen"][there]
        gated = gated & ~there[:, None]
    mg, members, owner = find_merges(tab, gated, rows, js, dets, ext_t, ext_d, xc,
                                     merge_ratio, Pc)
    if not held:
        return mg, members, owner
    s_new, t_new = held_by_free(tab, rows, js, dets, x_pred, there & ~members, ext_t, ext_d,
                                k, min_points)
    if s_new.size:
        mg, members, owner = mg.copy(), members.copy(), owner.copy()
        mg[s_new] = True
        members[t_new] = True
        owner[t_new] = js[s_new]
    return mg, members, owner


def outline_distance(pts: np.ndarray, tab: np.ndarray, ts: np.ndarray, centres: np.ndarray
                     ) -> np.ndarray:
    """Signed distance of points ``pts`` (..., 2) from the remembered outlines of tracks
    ``ts`` placed at ``centres`` (..., 2), broadcast against each other: negative inside;
    a circle of ``radius`` (score > 0) or an oriented box of ``size`` at ``theta``.
    Length unit."""
    rx, ry = pts[..., 0] - centres[..., 0], pts[..., 1] - centres[..., 1]
    c, s = np.cos(tab["theta"][ts]), np.sin(tab["theta"][ts])
    qx = np.abs(rx * c + ry * s) - 0.5 * tab["size"][ts, 0]
    qy = np.abs(-rx * s + ry * c) - 0.5 * tab["size"][ts, 1]
    d_box = (np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
             + np.minimum(np.maximum(qx, qy), 0.0))
    return np.where(tab["score"][ts] > 0, np.hypot(rx, ry) - tab["radius"][ts], d_box)


def held_by_free(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                 x_pred: np.ndarray, free: np.ndarray, ext_t: np.ndarray, ext_d: np.ndarray,
                 k: float = 3.0, min_points: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (s, t) where detection ``js[s]`` (paired with the confirmed track ``rows[s]``)
    holds the surface of the confirmed track t among ``free`` (T,): at least
    ``min_points`` of its returns lie within ``k`` noise sigmas of the detection (its
    ``sigma``) of t's remembered outline (at its prediction ``x_pred``, either side) and
    farther outside the outline of the track it was paired with than from t's; t is not
    larger than the detection (as in ``find_merges``). One pair per track t (the pair with
    the most such returns)."""
    cand = np.flatnonzero(free & tab["confirmed"])
    S = rows.size
    none = (np.zeros(0, np.intp), np.zeros(0, np.intp))
    if cand.size == 0 or S == 0 or dets.xy.shape[0] == 0:
        return none
    ok = tab["confirmed"][rows] & (dets.clusters.counts[js] >= min_points)
    if not ok.any():
        return none
    sv = np.flatnonzero(ok)
    pts, lab, starts, _ = gather_points(dets, js[sv])                 # lab: index into sv
    margin = k * dets.sigma[js[sv]][lab]                              # (N,)
    own = rows[sv][lab]                                               # (N,) paired track
    d_own = outline_distance(pts, tab, own, x_pred[own])[:, None]     # (N, 1)
    d_t = np.abs(outline_distance(pts[:, None, :], tab, cand[None, :],
                                  x_pred[cand][None, :, :]))          # (N, C) off the surface
    # on t's surface, and outside the paired outline by more than that
    on_t = (d_t <= margin[:, None]) & (d_own > d_t)
    n = np.add.reduceat(on_t.astype(np.int64), starts, axis=0)        # (S', C) per pair
    n *= ext_t[cand][None, :] < ext_d[js[sv]][:, None]
    best = np.argmax(n, axis=0)                                       # (C,) pair per track
    hit = n[best, np.arange(cand.size)] >= min_points
    return sv[best[hit]], cand[hit]
