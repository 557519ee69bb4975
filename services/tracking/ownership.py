"""Whose returns a track's remembered extent holds. Pure, batched over the pairs.

A solid obstacle holds no other surface and no free space. The extent memory adopts a side
seen larger at once (a hidden part revealed) and shrinks a side seen smaller slowly (a part
hidden, 5 % of the difference a scan; a near face only: not at all), so the size of a
cluster that held two obstacles (side by side, or passing through each other) stayed with
the track long after the split, and the centre of its own, partly seen obstacle was
completed to the wrong size. Here:

* ``clip_to_own``: after the split the track is its own again. Its remembered outline
  (placed on its own returns) is tested against the scan: returns of other clusters on it
  (inside, or on a part of it facing the sensor) and sample points of it in free space (the
  beams went past them). A box side that holds such points is cut back to end short of
  them (never inside the own returns), a circle takes its own cluster's radius; the track
  is re-anchored there (the reference point moved, not the obstacle);
* ``crowded``: a cluster with returns inside another track's outline holds more than its
  track: ``measure`` grows no remembered side of that track from it.

Margins are noise sigmas of the cluster (``own_k``); walls keep their union of views, and
what is not rigid (below ``rigid_min_extent``: people) has no memory of hidden parts.

Compiled (numba, ``ownership_kernel.py``): each outline against its pairs in one pass, the
same bits as the numpy version kept in ``tests/tracking/reference_ownership.py``.
"""

from __future__ import annotations

import numpy as np

from .arrays import LazyModule
from .segmentation import Detections

_ok = LazyModule(f"{__package__}.ownership_kernel")   # compiled kernels (numba), on first use

# sample points of a remembered outline for the free-space test: a 5 x 5 grid over a box
# (in units of its half sides), a ring of 8 and the centre over a circle
_GRID = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5)), -1).reshape(-1, 2)
_A8 = np.arange(8) * np.pi / 4
_RING = np.concatenate([np.stack([np.cos(_A8), np.sin(_A8)], 1), np.zeros((1, 2))])
_NO_VIEW = (np.zeros(2), 0.0, 1.0, np.full(3, np.inf), 1.0, True)


def _points(dets: Detections):
    """The returns and fits the kernels read, as contiguous arrays of fixed types."""
    c = np.ascontiguousarray
    return (c(dets.xy, float), c(dets.clusters.starts, np.intp),
            c(dets.clusters.counts, np.intp), c(dets.centre, float))


def clip_to_own(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
                xp: np.ndarray, margin: np.ndarray, large_extent: float, view=None,
                rigid_min_extent: float = 0.0, min_cut: float = 0.0, thin_frac: float = 0.5
                ) -> np.ndarray:
    """Cut the remembered extent of tracks ``rows`` (S,), paired with detections ``js``,
    where it holds returns of other detections or lies in the free space of ``view``
    (deeper inside than ``margin`` (S,)); written into ``tab`` (``radius``, ``size``,
    ``theta``). Returns (S,) True where cut (the caller re-anchors those tracks at their
    measured centre: the reference point moved, not the obstacle).

    The remembered outline is placed at the predicted centre ``xp`` (S, 2), moved by the
    least that puts the own returns inside it (a prediction that lags is not a refuted
    extent). In a box's axes, a foreign return or a free sample point beyond the own
    returns' interval on one side (by more than the margin; the axis and side where it is
    farthest out) cuts that side to end the margin short of the nearest of them, but not
    inside the own returns, and only by more than ``min_cut`` of the side; a side is never
    lengthened, nor the depth of a box seen as a face (the axis nearer the line of sight,
    its own returns thinner than ``thin_frac`` of it). A circle that holds one takes the
    own cluster's radius (its circle fit, or half its larger side), never a larger one.
    Walls (boxes longer than ``large_extent``) keep their union of views; what is smaller
    than ``rigid_min_extent`` (people) has no memory of hidden parts to cut. Only an
    outline larger than its own returns by the margin is tested (no other can be cut),
    each against the returns within its circumradius plus twice the margin."""
    S = rows.size
    if S == 0 or dets.xy.shape[0] == 0:
        return np.zeros(S, bool)
    v = _NO_VIEW if view is None else (
        np.ascontiguousarray(view.origin, float), float(view.angle0), float(view.inc),
        np.ascontiguousarray(view.ranges, float), float(view.range_max), bool(view.full_circle))
    xy, starts, counts, centre = _points(dets)
    cut, r, sz, th = _ok.clip_rows(
        tab["score"][rows] > 0, tab["radius"][rows], tab["size"][rows], tab["theta"][rows],
        np.ascontiguousarray(js, np.intp), xy, starts, counts, centre,
        np.ascontiguousarray(dets.is_circle, np.bool_), np.ascontiguousarray(dets.radius, float),
        np.ascontiguousarray(dets.length, float), np.ascontiguousarray(dets.width, float),
        np.ascontiguousarray(dets.origin, float), np.ascontiguousarray(xp, float),
        np.ascontiguousarray(margin, float), float(large_extent), float(rigid_min_extent),
        float(min_cut), float(thin_frac), _GRID, _RING, view is not None, *v)
    if cut.any():
        w = rows[cut]
        tab["radius"][w], tab["size"][w], tab["theta"][w] = r[cut], sz[cut], th[cut]
    return cut


def crowded(tab: np.ndarray, rows: np.ndarray, js: np.ndarray, dets: Detections,
            xp_all: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """(S,) whether detection ``js`` (paired with track ``rows``) has a return inside the
    outline of another track (at its prediction ``xp_all`` (T, 2), deeper than ``margin``
    (S,)): the cluster holds more than its track. (A cluster along another track's visible
    face grew no side either, but its centre stayed the whole cluster's: measured worse.)"""
    S, T = rows.size, tab.size
    if S == 0 or T < 2 or dets.xy.shape[0] == 0:
        return np.zeros(S, bool)
    xy, starts, counts, centre = _points(dets)
    return _ok.crowded_rows(
        np.ascontiguousarray(rows, np.intp), np.ascontiguousarray(js, np.intp),
        np.array(tab["score"], float), np.array(tab["radius"], float),
        np.array(tab["size"], float), np.array(tab["theta"], float),
        np.array(xp_all, float), np.ascontiguousarray(margin, float), xy, starts, counts,
        centre)
