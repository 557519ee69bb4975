"""The static part of a scan as geometry a planner can trust: the returns themselves.

Fitted shapes (circles, boxes) are good for tracking movers but lose the outline of
static clutter (touching cylinders fitted as one box, rows as thin boxes behind their
faces). So the obstacle list also carries the static returns of each scan:

* ``static_points``: every valid return that belongs to no moving track (returns of
  clusters too small to be a detection included: nothing seen is dropped), world frame;
* ``static_sigma``: their 1-sigma position uncertainty, the largest range noise
  ``range_noise * r + range_noise_abs`` among them (length unit);
* ``static_segments``: neighbouring static returns (adjacent beams) joined where the
  surface was seen between them, i.e. where the clustering's adaptive breakpoint
  (``segmentation.breakpoint_threshold``) connects them and they are at most two beam
  spacings (plus one range-noise sigma) apart (``join_spacings``: a longer segment may
  bridge a gap between two objects). A planner that keeps clearance
  from the segments and the points keeps it from the seen surface to within one beam
  spacing.

Pure; compiled (``cluster_kernel.static_arrays``, numba; the numpy version is kept in
``tests/tracking/reference_numpy.py``, the same bits).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arrays import LazyModule
from .segmentation import Clusters, Gaps, ScanPoints, breakpoint_threshold, neighbour_gaps

_ck = LazyModule(f"{__package__}.cluster_kernel")   # compiled kernels (numba), on first use


@dataclass
class StaticGeometry:
    points: np.ndarray     # (N, 2) world frame, length unit
    sigma: float           # 1-sigma of a point, length unit
    segments: np.ndarray   # (S, 4) x1, y1, x2, y2, length unit


def point_labels(n: int, cl: Clusters) -> np.ndarray:
    """(n,) the cluster of each scan point, -1 for returns in no cluster."""
    lab = np.full(n, -1, np.intp)
    if cl.order.size:
        lab[cl.order] = cl.label
    return lab


def static_geometry(pts: ScanPoints, cl: Clusters, moving_clusters: np.ndarray,
                    gap_abs: float, lambda_rad: float, noise_frac: float, noise_abs: float,
                    noise_k: float, join_spacings: float = 2.0,
                    gaps: Gaps | None = None) -> StaticGeometry:
    """The static returns of the scan ``pts`` (clusters ``cl``; ``moving_clusters`` (K,)
    True for the clusters of moving tracks), their sigma and the seen segments between
    neighbouring ones (the breakpoint settings as in ``cluster_points``; ``gaps``: the
    ``neighbour_gaps`` of ``pts`` with them, when the caller has them)."""
    n = pts.r.size
    if n == 0:
        return StaticGeometry(np.zeros((0, 2)), 0.0, np.zeros((0, 4)))
    if gaps is None:
        gaps = neighbour_gaps(pts, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k)
    points, sigma, segments = _ck.static_arrays(
        pts.xy, pts.r, pts.beam, int(pts.n_beams), float(pts.increment), bool(pts.full_circle),
        cl.order, cl.label, np.ascontiguousarray(moving_clusters, dtype=bool), gaps.step,
        gaps.dbeam, gaps.thr, gaps.rmin, gaps.sigma, float(gap_abs), float(lambda_rad),
        float(noise_frac), float(noise_abs), float(noise_k), float(join_spacings))
    return StaticGeometry(points, float(sigma), segments)


def seam_gap(pts: ScanPoints, gap_abs: float, lambda_rad: float, noise_frac: float,
             noise_abs: float, noise_k: float) -> tuple[np.ndarray, ...]:
    """The ``Gaps`` fields (dbeam, step, thr, rmin, sigma), one value each, of the last
    and the first return of a 360-degree scan."""
    xy, r, beam = pts.xy, pts.r, pts.beam
    db = np.array([(beam[0] - beam[-1]) % pts.n_beams])
    d = xy[0] - xy[-1]
    r0, r1 = r[-1:], r[:1]
    thr = breakpoint_threshold(r0, r1, db * pts.increment, gap_abs, lambda_rad, noise_frac,
                               noise_abs, noise_k)
    sig = math.sqrt(2.0) * (noise_frac * np.maximum(r0, r1) + noise_abs)
    return db, np.array([np.hypot(d[0], d[1])]), thr, np.minimum(r0, r1), sig


def moving_clusters(k: int, last_detection: np.ndarray, moving: np.ndarray,
                    extra: np.ndarray | None = None) -> np.ndarray:
    """(k,) True for the detections (= clusters) held by a moving track this scan:
    ``last_detection`` (T,) and ``moving`` (T,) of the track table, ``extra`` detection
    indices also held by one (a merged cluster)."""
    out = np.zeros(k, bool)
    j = last_detection[moving & (last_detection >= 0)]
    out[j[j < k]] = True
    if extra is not None and extra.size:
        out[extra[extra < k]] = True
    return out
