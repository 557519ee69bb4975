"""Extent, tracked beside the filter (not in the state), and the measured centre of each
associated pair. Pure, batched over all pairs (no Python loop per track).

Circles keep a smoothed radius, boxes their two side lengths along their own axes. When a
detection shows less of a box than the track has seen (a face hidden, a wall cut by the
field of view), the measured centre is "completed": along each box axis it is the point
nearest the prediction that is consistent with the detection and the track's size, and R
grows with the slack (partial_k * slack)^2, so that the shift of the visible part's centre
is not read as velocity. Large static boxes (walls) grow their extent as more of them is
seen.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arrays import LazyModule
from .ownership import _GRID, _NO_VIEW, _RING
from .params import TrackParams
from .segmentation import Detections

HALF_PI = 0.5 * math.pi
_ek = LazyModule(f"{__package__}.extent_kernel")   # compiled stages (numba), on first use
_ok = LazyModule(f"{__package__}.ownership_kernel")


def wrap_pi(a):
    """Angle into [-pi, pi), rad (scalars or arrays)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def centre_known_radius(pts: np.ndarray, radius: float, c0: np.ndarray, origin: np.ndarray,
                        iterations: int = 4) -> np.ndarray:
    """Centre c of a circle of known ``radius`` through the returns ``pts`` (N, 2):
    Gauss-Newton on e_i = |p_i - c| - r from ``c0`` (pushed behind the returns as seen from
    ``origin`` if it is in front of them). One cluster (see ``centres_known_radius``)."""
    n = pts.shape[0]
    return centres_known_radius(pts, np.zeros(n, np.intp), np.array([0]), np.array([n]),
                                np.array([float(radius)]), np.asarray(c0, float)[None],
                                np.asarray(origin, float), iterations)[0]


def centres_known_radius(pts: np.ndarray, lab: np.ndarray, starts: np.ndarray,
                         counts: np.ndarray, radius: np.ndarray, c0: np.ndarray,
                         origin: np.ndarray, iterations: int = 4) -> np.ndarray:
    """Batched ``centre_known_radius``: K clusters of points ``pts`` (N, 2) (contiguous,
    ``starts``/``counts``, ``lab`` (N,) the cluster of each point), radii (K,), start
    centres (K, 2). Returns the centres (K, 2) (``extent_kernel.known_radius_centres``)."""
    return _ek.known_radius_centres(np.asarray(pts, float), np.asarray(starts, np.intp),
                                    np.asarray(counts, np.intp), np.asarray(radius, float),
                                    np.asarray(c0, float).reshape(-1, 2),
                                    np.asarray(origin, float), int(iterations))


def cluster_rows(dets: Detections, js: np.ndarray) -> np.ndarray:
    """The rows of ``dets.xy`` of the returns of detections ``js`` (S,), detection after
    detection (N,)."""
    cnt = dets.clusters.counts[js]
    sub = np.cumsum(cnt) - cnt
    return (np.arange(int(cnt.sum())) - np.repeat(sub, cnt)
            + np.repeat(dets.clusters.starts[js], cnt)).astype(np.intp, copy=False)


def gather_points(dets: Detections, js: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The returns of detections ``js`` (S,), concatenated: points (N, 2), the index
    into ``js`` of each (N,), and each one's start and count (S,). Every js must have
    at least one return."""
    cnt = dets.clusters.counts[js]
    sub = np.cumsum(cnt) - cnt
    lab = np.repeat(np.arange(js.size), cnt)
    return dets.xy[cluster_rows(dets, js)], lab, sub, cnt



@dataclass
class Measurement:
    """Per associated pair: measured centre z (S, 2), its covariance R (S, 2, 2), the
    state shift of a grown extent (S, 2) and whether the track changed shape (S,)."""

    z: np.ndarray
    R: np.ndarray
    shift: np.ndarray
    reanchor: np.ndarray
    zs: np.ndarray            # (S, 2) the static filter's measurement


def measure(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
            xp: np.ndarray, p: TrackParams, view=None) -> Measurement:
    """Measured centre and R of each (track row, detection) pair, and the extent update
    (written into ``tab``): the shape vote, then per shape:

    * circle tracks: a partly hidden or badly fitted circle is measured by fitting a
      circle of the track's radius to its returns (its centre does not slide with the
      visible arc), R = sigma^2 I; a well-seen circle updates the radius (EMA) and gives
      its centre; a circle seen as a box with too few returns: one radius behind the
      nearest return on the bearing of the detection;
    * small boxes (below ``rigid_min_extent``, people): no memory of hidden parts, the
      extent follows what is seen (EMA), the centre is the visible one;
    * rigid boxes: ``measure_boxes``.
    Compiled, the cut and the crowding with it: ``ownership_kernel.measure_all`` (the
    steps as Python calls, for comparison: ``tests/tracking/reference_extent.measure_steps``).
    A detection of the other shape places the centre differently: R += (partial_k r)^2 I.
    With ``own_extent`` (``ownership.py``): a remembered extent that holds another
    cluster's returns, or lies in the free space of ``view`` (the scan), is first cut back
    to the track's own (the track re-anchored), and a cluster that holds another track's
    outline grows no remembered side.
    """
    k = dets.k
    has_pts = dets.xy.shape[0] > 0
    v = _NO_VIEW if view is None else (
        np.ascontiguousarray(view.origin, float), float(view.angle0), float(view.inc),
        np.ascontiguousarray(view.ranges, float), float(view.range_max), bool(view.full_circle))
    z, R, shift, changed, zs = _ok.measure_all(
        tab["score"], tab["radius"], tab["size"], tab["theta"], tab["x"], tab["xm"],
        tab["x_last"], tab["moving"], np.ascontiguousarray(rows, np.intp),
        np.ascontiguousarray(js, np.intp), np.asarray(xp, float), dets.is_circle, dets.n,
        dets.radius, dets.length, dets.width, dets.theta, dets.centre, dets.R, dets.sigma,
        dets.occluded, dets.nearest, dets.R_occ, dets.xy if has_pts else np.zeros((1, 2)),
        dets.clusters.starts if has_pts else np.zeros(k, np.intp),
        dets.clusters.counts if has_pts else np.zeros(k, np.intp), has_pts,
        np.asarray(dets.origin, float), bool(p.own_extent), float(p.own_k),
        float(p.own_min_cut), _GRID, _RING, view is not None, *v, float(p.shape_votes),
        float(p.radius_alpha), float(p.theta_alpha), float(p.extent_alpha),
        float(p.rigid_min_extent), float(p.large_extent), float(p.large_angle_rad),
        float(p.thin_frac), float(p.face_frac), float(p.partial_k), float(p.depth_k),
        float(p.extent_decay), bool(p.anchor_movers))
    return Measurement(z, R, shift, changed, zs)




def measure_boxes(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                  xp: np.ndarray, theta: np.ndarray, size: np.ndarray, dc: np.ndarray,
                  p: TrackParams) -> tuple[np.ndarray, ...]:
    """Measured centre and R of rigid box tracks, and their extent update. Returns
    (z (B, 2), R (B, 2, 2), state shift (B, 2), theta (B,), size (B, 2), pinned (B, 2),
    theta of the box axes used (B,)); ``pinned``: box axes measured from the track's own
    state (a wall along itself, a revealed part).

    Along each of the box's axes (both at once: arrays (B, 2)), with s_t the remembered
    side and s_d the side seen:
    * a wall (long static box, same line): the seen extent grows to the union of the
      box seen so far and the detection; the state moves with the growth; along the
      wall the measurement is "where it was plus the growth": no motion;
    * one end where predicted and the other beyond it (a hidden part revealed), for a
      track not known to move (for a mover this is more likely another object
      passing): the union of both, the state moved with the growth;
    * s_d above s_t otherwise: the visible centre; the remembered side follows (slowly
      when much larger: a merged cluster seen once does not poison it);
    * s_d well below s_t while the other side is seen nearly whole (only the near face
      seen): the rest lies behind it, the centre is completed half the missing depth
      away from the sensor;
    * the same for a mover seen by its whole near face (at least 3 returns on its plane,
      spread over ``face_frac`` of the other side, the sensor beyond that plane) and part
      of a side: the far end is what is hidden, the centre is the face plus half the
      remembered side, without the detection's hidden-end R along that axis (before:
      the point nearest the prediction within the slack, so a box driving along its
      length lost its motion along it: a reversal toward the robot went unseen);
    * s_d below s_t otherwise (occluded, cut): the centre nearest the prediction
      within the slack, R grows with the slack (partial_k * slack)^2, the remembered
      side shrinks slowly (extent_decay).
    """
    has_pts = dets.xy.shape[0] > 0
    return _ek.boxes(theta, size, dc, dets.theta[js], dets.length[js], dets.width[js],
                     dets.centre[js], xp, tab["x_last"][rows], np.asarray(dets.origin, float),
                     dets.xy if has_pts else np.zeros((1, 2)),
                     dets.clusters.starts[js] if has_pts else np.zeros(js.size, np.intp),
                     dets.clusters.counts[js] if has_pts else np.zeros(js.size, np.intp),
                     dets.sigma[js], dets.occluded[js], tab["moving"][rows], dets.R_occ[js],
                     float(p.large_extent), float(p.large_angle_rad), float(p.theta_alpha),
                     float(p.extent_alpha), float(p.thin_frac), float(p.face_frac),
                     float(p.partial_k), float(p.depth_k), float(p.extent_decay),
                     bool(p.anchor_movers))
