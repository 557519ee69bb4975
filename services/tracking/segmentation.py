"""Laser scan -> world-frame points -> clusters -> fitted shapes (pure).

Every function here works on whole scans at once: vectorised numpy, or a compiled kernel
(numba, ``*_kernel.py``, imported on the first call) for the clustering, the concave splits
and the fits, with the numpy versions' bits (``tests/tracking/test_kernels.py``).
Clusters are contiguous runs of the valid returns in beam order, so that per-cluster sums,
minima and maxima are ``np.*.reduceat`` over the run starts.

Units: lengths in the scan's length unit (cm in the paper's scenarios, m for real
lasers), angles in rad.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shared.messages import LaserScan
from shared.trusted_rows import array_of

from .arrays import LazyModule, clip, stack
from .fits import centred, fit_boxes, fit_circles  # noqa: F401 (fit_*: re-exported)

TWO_PI = 2.0 * math.pi

# the compiled kernels (numba), imported on their first use
_ck = LazyModule(f"{__package__}.cluster_kernel")
_dk = LazyModule(f"{__package__}.detect_kernel")


# ---------------------------------------------------------------------------- points
@dataclass(frozen=True)
class ScanPoints:
    """The valid returns of one scan, in beam order.

    ``xy`` (N, 2) world-frame points, length unit; ``r`` (N,) ranges, length unit;
    ``a`` (N,) world-frame beam angles, rad; ``beam`` (N,) beam indices;
    ``origin`` (2,) sensor position; ``increment`` |angle_increment|, rad;
    ``full_circle``: the scan covers 360 degrees (first and last beams are neighbours).
    """

    xy: np.ndarray
    r: np.ndarray
    a: np.ndarray
    beam: np.ndarray
    origin: np.ndarray
    increment: float
    full_circle: bool
    n_beams: int
    range_max: float = math.inf
    view: np.ndarray | None = None   # (n_beams,) every reading, +inf for no return


def valid_mask(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """True where a reading is a return: finite, > 0, >= range_min and < range_max.

    +inf, NaN, 0 and out-of-range readings are "no return". A reading equal to range_max
    is no return too (many drivers and simulators report range_max for "nothing hit").
    """
    r = np.asarray(ranges, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.isfinite(r) & (r > 0.0) & (r >= range_min) & (r < range_max)


def scan_points(scan: LaserScan) -> ScanPoints:
    """World-frame points of the valid returns of ``scan`` (sensor pose from the scan):
    a_i = angle_min + i angle_increment + theta, p_i = o + r_i (cos a_i, sin a_i) for the
    returns of ``valid_mask``. Compiled (``cluster_kernel.points_of_beams``, the beams'
    angles and their cos and sin kept while the laser's geometry and heading stay:
    ``beams``)."""
    ranges = array_of(scan.ranges)       # a scan built in this process: its own array
    n = ranges.size
    pose = scan.pose
    a, c, s = beams(n, float(scan.angle_min), float(scan.angle_increment), float(pose.theta))
    xy, r, a, beam, view = _ck.points_of_beams(ranges, float(scan.range_min),
                                               float(scan.range_max), a, c, s,
                                               float(pose.x), float(pose.y))
    origin = np.array([pose.x, pose.y], dtype=float)
    inc = abs(scan.angle_increment)
    full = n * inc >= TWO_PI - 1.5 * inc
    return ScanPoints(xy=xy, r=r, a=a, beam=beam, origin=origin, increment=inc,
                      full_circle=bool(full), n_beams=n, range_max=float(scan.range_max),
                      view=view)


_BEAMS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def beams(n: int, angle_min: float, angle_increment: float, theta: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The world-frame angle of each of ``n`` beams and its cos and sin
    (``cluster_kernel.beam_angles``), kept for the last few geometries (keyed on the
    values' bytes: -0.0 is not 0.0): a laser that does not turn has the same every scan."""
    key = (n, np.array([angle_min, angle_increment, theta]).tobytes())
    got = _BEAMS.get(key)
    if got is None:
        if len(_BEAMS) >= 8:
            _BEAMS.clear()
        got = _BEAMS[key] = _ck.beam_angles(n, angle_min, angle_increment, theta)
    return got


@dataclass(frozen=True)
class ScanView:
    """What one scan saw along each bearing, to tell a track that was hidden behind
    something nearer (occluded: not a miss) from one that was in plain view and missed.

    ``ranges`` (n,): every beam's reading, no return = +inf; ``angle0``: world-frame
    angle of beam 0, rad; ``inc``: angle_increment, rad.
    """

    origin: np.ndarray
    angle0: float
    inc: float
    ranges: np.ndarray
    range_max: float
    full_circle: bool

    @staticmethod
    def of_points(pts: ScanPoints, scan: LaserScan) -> "ScanView":
        """The view of ``scan`` from its points (``scan_points(scan)``): the same as
        ``of(scan)`` without reading the ranges again."""
        if pts.view is not None:
            r = pts.view
        else:
            r = np.full(pts.n_beams, np.inf)
            r[pts.beam] = pts.r
        return ScanView(pts.origin, scan.angle_min + scan.pose.theta, scan.angle_increment, r,
                        scan.range_max, pts.full_circle)

    @staticmethod
    def of(scan: LaserScan) -> "ScanView":
        r = np.asarray(scan.ranges, dtype=float)
        r = np.where(valid_mask(r, scan.range_min, scan.range_max), r, np.inf)
        n = r.size
        inc = scan.angle_increment
        return ScanView(np.array([scan.pose.x, scan.pose.y], float),
                        scan.angle_min + scan.pose.theta, inc, r, scan.range_max,
                        bool(n * abs(inc) >= TWO_PI - 1.5 * abs(inc)))

    def hidden(self, xy: np.ndarray, radius: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(occluded, in_view) for objects at ``xy`` (T, 2) of ``radius`` (T,): in view when
        inside the field of view and range; occluded when the beams at its bearing (the
        nearest one and its two neighbours) return nearer than its near side - margin."""
        d = xy - self.origin
        dist = np.hypot(d[:, 0], d[:, 1])
        b = np.arctan2(d[:, 1], d[:, 0])
        n = self.ranges.size
        # beam index i with angle0 + i inc = b (modulo a turn)
        fi = np.mod(b - self.angle0, TWO_PI) / self.inc if self.inc > 0 else \
            -np.mod(self.angle0 - b, TWO_PI) / self.inc
        i = np.rint(fi).astype(np.int64)
        if self.full_circle:
            inside = np.ones(xy.shape[0], bool)
            i = np.mod(i, n)
        else:
            inside = (i >= 0) & (i < n)
            i = clip(i, 0, n - 1)
        if self.full_circle:
            idx = np.mod(stack([i - 1, i, i + 1], 1), n)
        else:
            idx = stack([clip(i - 1, 0, n - 1), i, clip(i + 1, 0, n - 1)], 1)
        near = self.ranges[idx].min(axis=1)
        in_view = inside & (dist - radius < self.range_max)
        occluded = in_view & (near < dist - radius - margin)
        return occluded, in_view


# ---------------------------------------------------------------------------- clusters
@dataclass(frozen=True)
class Clusters:
    """Contiguous runs of ``ScanPoints`` rows (after an optional roll for 360-degree scans).

    ``order`` (M,) row indices into the scan points, cluster by cluster; ``starts`` (K,)
    and ``counts`` (K,) of each cluster within ``order``; ``label`` (M,) cluster of each
    row of ``order``.
    """

    order: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    label: np.ndarray

    @property
    def k(self) -> int:
        return int(self.starts.size)


def breakpoint_threshold(r_prev: np.ndarray, r_next: np.ndarray, dphi: np.ndarray,
                         gap_abs: float, lambda_rad: float, noise_frac: float,
                         noise_abs: float, noise_k: float) -> np.ndarray:
    """Adaptive breakpoint distance (Borges & Aldon 2004) between consecutive returns.

    D_max = r_min sin(dphi) / sin(lambda - dphi) + gap_abs + k * sigma_r, where r_min is
    the nearer of the two ranges, dphi the angle between the beams, lambda the smallest
    incidence angle of a surface still taken as continuous, and sigma_r the range noise
    (noise_frac * r + noise_abs). Beams farther apart than lambda never connect.
    """
    rmin = np.minimum(r_prev, r_next)
    with np.errstate(divide="ignore", invalid="ignore"):
        # D_max = r sin(dphi) / sin(lambda - dphi)
        d = rmin * np.sin(dphi) / np.sin(lambda_rad - dphi)
    d = np.where(dphi < lambda_rad, d, -np.inf)
    # sigma_r = noise_frac * r + noise_abs; two readings: sqrt(2) sigma_r
    sigma = math.sqrt(2.0) * (noise_frac * np.maximum(r_prev, r_next) + noise_abs)
    return d + gap_abs + noise_k * sigma


@dataclass(frozen=True)
class Gaps:
    """Between each pair of consecutive returns i, i + 1 of a scan (all (N - 1,)): their
    distance ``step`` (length unit), beams apart ``dbeam``, the adaptive breakpoint
    threshold ``thr`` (``breakpoint_threshold``, length unit), the nearer range ``rmin``
    and the two readings' range noise ``sigma`` = sqrt(2) (noise_frac r_max + noise_abs)
    (length unit). Computed once per scan for the clustering and the static geometry."""

    step: np.ndarray
    dbeam: np.ndarray
    thr: np.ndarray
    rmin: np.ndarray
    sigma: np.ndarray


def neighbour_gaps(pts: ScanPoints, gap_abs: float, lambda_rad: float, noise_frac: float,
                   noise_abs: float, noise_k: float = 3.0) -> Gaps:
    """The ``Gaps`` of the consecutive returns of ``pts`` (the seam of a 360-degree scan
    is not among them). Compiled (``cluster_kernel.gaps_arrays``, numba, imported on the
    first call)."""
    return Gaps(*_ck.gaps_arrays(pts.xy, pts.r, pts.beam, float(pts.increment), float(gap_abs),
                                 float(lambda_rad), float(noise_frac), float(noise_abs),
                                 float(noise_k)))


def cluster_points(pts: ScanPoints, gap_abs: float, lambda_rad: float, noise_frac: float,
                   noise_abs: float, noise_k: float = 3.0, min_points: int = 2,
                   max_beam_gap: int = 4, gaps: Gaps | None = None) -> Clusters:
    """Split the returns into clusters where consecutive returns are farther apart than
    the adaptive breakpoint threshold (a range jump or a lateral gap both split).

    Missing beams between two returns widen the angle between them and so the threshold:
    a dropout in the middle of a surface does not split it; but returns more than
    ``max_beam_gap`` beams apart never connect. For a 360-degree scan the last
    and the first runs are joined when they are close. Clusters with fewer than
    ``min_points`` returns are dropped. ``gaps``: ``neighbour_gaps`` of ``pts`` with
    the same settings, when the caller has them. Compiled
    (``cluster_kernel.cluster_arrays``).
    """
    m = pts.r.size
    if m == 0:
        empty = np.zeros(0, dtype=np.intp)
        return Clusters(empty, empty, empty, empty)
    if gaps is None:
        gaps = neighbour_gaps(pts, gap_abs, lambda_rad, noise_frac, noise_abs, noise_k)
    return Clusters(*_ck.cluster_arrays(pts.xy, pts.r, pts.beam, int(pts.n_beams),
                                        float(pts.increment), bool(pts.full_circle), gaps.step,
                                        gaps.dbeam, gaps.thr, float(gap_abs), float(lambda_rad),
                                        float(noise_frac), float(noise_abs), float(noise_k),
                                        int(min_points), int(max_beam_gap)))


def _recluster(cl: Clusters, cut: np.ndarray, min_points: int) -> Clusters:
    """``cl`` with new clusters starting at the positions ``cut`` (indices into order);
    clusters below ``min_points`` dropped."""
    starts = np.unique(np.concatenate([cl.starts, cut])).astype(np.intp)
    counts = (np.concatenate([starts[1:], [cl.order.size]]) - starts).astype(np.intp)
    keep = counts >= min_points
    order = cl.order
    if not keep.all():
        order = order[np.repeat(keep, counts)]
        counts = counts[keep]
        starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.intp) if counts.size \
            else np.zeros(0, np.intp)
    return Clusters(order=order, starts=starts, counts=counts,
                    label=np.repeat(np.arange(counts.size), counts))


def split_concave(pts: ScanPoints, cl: Clusters, noise_frac: float, noise_abs: float,
                  k: float = 4.0, min_points: int = 2) -> Clusters:
    """Split clusters at concave junctions: an interior local maximum of the range that
    stands out by more than ``k`` range-noise sigmas above the nearest returns on both
    sides. Convex shapes (a circle, a box face or corner, a flat wall) have none; two
    objects side by side (touching, or passing through each other) meet in one.
    Compiled (``cluster_kernel.concave_cuts``)."""
    if cl.k == 0 or cl.order.size < 5:
        return cl
    cut_at = _ck.concave_cuts(pts.r, cl.order, cl.label, cl.k, float(noise_frac),
                              float(noise_abs), float(k))
    if cut_at.size == 0:
        return cl
    # the junction return goes with the nearer side: a new cluster starts after it
    return _recluster(cl, cut_at, min_points)


def split_corners(pts: ScanPoints, cl: Clusters, min_span: float, min_dev: float,
                  rounds: int = 2) -> Clusters:
    """Split long clusters that bend (two walls meeting in a corner, iterative end-point
    fit): a cluster whose end points are more than ``min_span`` apart and whose farthest
    return lies more than ``min_dev`` from the chord between them is cut after that
    return. ``rounds`` levels of splitting. Small objects (span below min_span) are never
    split: a box corner stays one obstacle. Compiled (``cluster_kernel.corner_clusters``;
    the numpy version: ``tests/tracking/reference_glue.split_corners``)."""
    if cl.k == 0:
        return cl
    starts, counts, label, changed = _ck.corner_clusters(
        pts.xy, cl.order, cl.starts, cl.counts, float(min_span), float(min_dev), int(rounds))
    if not changed:
        return cl
    return Clusters(order=cl.order, starts=starts, counts=counts, label=label)


def occluded_ends(pts: ScanPoints, cl: Clusters, max_beam_gap: int = 3,
                  margin: float = 0.0, range_slack: float = 0.0,
                  grazing_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Per cluster, whether its first / last return may hide more of it: the return just
    outside it (within ``max_beam_gap`` beams) is nearer to the sensor by more than
    ``margin`` (an occluder in front), the cluster touches the edge of a scan that is
    not a full circle (cut by the field of view), the surface continued by one beam would
    reach range_max - ``range_slack`` and the next beam returns nothing (cut by the
    range; the first definition: any end within 5 % of range_max), or the surface meets
    the line of sight at less than ``grazing_rad`` at the end (it may run on, split off by
    the breakpoint detector). Returns two (K,) boolean arrays."""
    if cl.k == 0:
        e = np.zeros(0, bool)
        return e, e
    m = pts.r.size
    i0 = cl.order[cl.starts]
    i1 = cl.order[cl.starts + cl.counts - 1]
    b = pts.beam
    nb = pts.n_beams
    if pts.full_circle:
        j0, j1 = (i0 - 1) % m, (i1 + 1) % m
        gap0 = (b[i0] - b[j0]) % nb
        gap1 = (b[j1] - b[i1]) % nb
        edge0 = edge1 = np.zeros(cl.k, bool)
    else:
        j0, j1 = np.maximum(i0 - 1, 0), np.minimum(i1 + 1, m - 1)
        gap0 = np.where(i0 > 0, b[i0] - b[j0], nb)
        gap1 = np.where(i1 < m - 1, b[j1] - b[i1], nb)
        edge0, edge1 = b[i0] == 0, b[i1] == nb - 1
    occ0 = edge0 | ((gap0 > 0) & (gap0 <= max_beam_gap) & (pts.r[j0] < pts.r[i0] - margin))
    occ1 = edge1 | ((gap1 > 0) & (gap1 <= max_beam_gap) & (pts.r[j1] < pts.r[i1] - margin))
    if m == 1:
        occ0, occ1 = edge0.copy(), edge1.copy()
    # cut by the range: the next beam returns nothing and, continuing the surface, would
    # have met it at range_max or beyond: r_end + max(r_end - r_inner, 0) >= range_max - slack
    two = cl.counts >= 2
    n0 = cl.order[cl.starts + np.where(two, 1, 0)]
    n1 = cl.order[cl.starts + cl.counts - np.where(two, 2, 1)]
    r = pts.r
    far = pts.range_max - range_slack
    occ0 |= (r[i0] + np.maximum(r[i0] - r[n0], 0.0) >= far) & ((gap0 > 1) | (m == 1))
    occ1 |= (r[i1] + np.maximum(r[i1] - r[n1], 0.0) >= far) & ((gap1 > 1) | (m == 1))
    # cut by the breakpoint detector: the surface runs on at a grazing angle (the end
    # segment makes less than grazing_rad with the line of sight)
    if grazing_rad > 0.0:
        for ends, inner, occ in ((i0, n0, occ0), (i1, n1, occ1)):
            seg = pts.xy[ends] - pts.xy[inner]
            ray = pts.xy[ends] - pts.origin
            # sin(incidence) = |ray x seg| / (|ray| |seg|)
            cross = np.abs(ray[:, 0] * seg[:, 1] - ray[:, 1] * seg[:, 0])
            norm = np.hypot(ray[:, 0], ray[:, 1]) * np.hypot(seg[:, 0], seg[:, 1])
            pos = norm > 0
            sin_inc = np.where(pos, cross / np.where(pos, norm, 1.0), 1.0)
            occ |= two & (sin_inc < math.sin(grazing_rad))
    return occ0, occ1


# ---------------------------------------------------------------------------- fitting
@dataclass
class Detections:
    """Fitted shapes of the K clusters of one scan (struct of arrays).

    ``centre`` (K, 2) length unit; ``is_circle`` (K,); ``radius`` (K,) circle radius or
    box circumradius; ``length`` / ``width`` (K,) box extents along / across ``theta``
    (for circles 2 radius); ``theta`` (K,) rad; ``rms`` (K,) fit residual; ``n`` (K,)
    returns; ``range`` (K,) mean range; ``nearest`` (K,) smallest range; ``R`` (K, 2, 2)
    measurement covariance of the centre, length unit^2 (``sigma`` (K,): the std of its
    isotropic part, before the inflation of large boxes). ``clusters`` and ``xy`` keep the
    points (``xy[clusters.order]`` cluster by cluster).
    """

    centre: np.ndarray
    is_circle: np.ndarray
    radius: np.ndarray
    length: np.ndarray
    width: np.ndarray
    theta: np.ndarray
    rms: np.ndarray
    n: np.ndarray
    range: np.ndarray
    nearest: np.ndarray
    R: np.ndarray
    clusters: Clusters
    xy: np.ndarray  # (M, 2) points cluster by cluster
    origin: np.ndarray
    sigma: np.ndarray | None = None  # (K,) isotropic part of R: its std, length unit
    occluded: np.ndarray | None = None  # (K,) an end hidden (nearer return, field of view, range)
    R_occ: np.ndarray | None = None     # (K, 2, 2) the part of R due to that, length unit^2

    def __post_init__(self) -> None:
        if self.sigma is None:
            self.sigma = np.sqrt(np.maximum(self.R[:, 0, 0], 0.0)) if self.R.size else np.zeros(0)
        if self.occluded is None:
            self.occluded = np.zeros(self.centre.shape[0], bool)
        if self.R_occ is None:
            self.R_occ = np.zeros((self.centre.shape[0], 2, 2))


    @property
    def k(self) -> int:
        return int(self.centre.shape[0])

    def points_of(self, j: int) -> np.ndarray:
        s, c = int(self.clusters.starts[j]), int(self.clusters.counts[j])
        return self.xy[s:s + c]

    @staticmethod
    def empty(origin: np.ndarray) -> "Detections":
        z = np.zeros(0)
        e = np.zeros(0, dtype=np.intp)
        return Detections(np.zeros((0, 2)), np.zeros(0, bool), z, z, z, z, z, e, z, z,
                          np.zeros((0, 2, 2)), Clusters(e, e, e, e), np.zeros((0, 2)), origin)


@dataclass(frozen=True)
class FitParams:
    """What ``detect`` needs to know (length unit unless said)."""

    min_radius: float          # smallest circle radius taken as a circle
    max_radius: float          # largest circle radius taken as a circle
    circle_rms_ratio: float    # circle chosen when its rms <= ratio * box rms
    fit_tol_abs: float         # circle rms must also be below tol_abs + tol_frac * range
    fit_tol_frac: float
    min_extent: float          # smallest reported box width / circle radius
    meas_std_abs: float        # centre measurement std: abs + frac * range (per detection)
    meas_std_frac: float
    large_extent: float        # boxes longer than this are "large" (walls)
    large_k: float             # R inflation along a large box: (large_k * length)^2
    box_angles: int = 30
    rms_k: float = 1.0         # centre std grows by rms_k * the fit's rms residual
    occluded_k: float = 0.5    # R std across the line of sight per unit of visible span, when occluded
    noise_frac: float = 0.01   # expected range noise std, fraction of range
    noise_abs: float = 0.0     # expected additive range noise std, length unit
    circle_margin: float = 0.5  # a circle's rms must beat the box's by this many noise sigmas
    grazing_rad: float = 0.35  # an end seen at less than this incidence may run on, rad
    circle_iterations: int = 3  # Gauss-Newton steps of the circle fit


def fit_tuple(fp: FitParams) -> tuple:
    """``fp`` as the tuple the compiled ``detect`` takes (its fields in order)."""
    return (float(fp.min_radius), float(fp.max_radius), float(fp.circle_rms_ratio),
            float(fp.fit_tol_abs), float(fp.fit_tol_frac), float(fp.min_extent),
            float(fp.meas_std_abs), float(fp.meas_std_frac), float(fp.large_extent),
            float(fp.large_k), int(fp.box_angles), float(fp.rms_k), float(fp.occluded_k),
            float(fp.noise_frac), float(fp.noise_abs), float(fp.circle_margin),
            float(fp.grazing_rad), int(fp.circle_iterations))


def detect(pts: ScanPoints, cl: Clusters, fp: FitParams) -> Detections:
    """Fit every cluster with a circle and a box and keep the better one.

    A circle is kept when it is plausible (radius within [min_radius, max_radius], centre
    behind the points as seen from the sensor, small residual) and fits at least about as
    well as the box. Clusters too small to fit a circle (two or three returns) become
    circles of half their span, centred behind the points along the mean bearing.

    Compiled (``detect_kernel.detect_arrays``, numba, imported on the first call): the
    circle fit of ``fits.fit_circles``, the box fit of ``fits.fit_boxes`` and the hidden
    ends of ``occluded_ends``, with their bits. The measurement covariance R = sigma^2 I
    (sigma = meas_std_abs + meas_std_frac * range + rms_k * fit rms), plus R_occ =
    (occluded_k span)^2 u u^T along the surface past each hidden end (u: the direction
    from a few returns in to the end), plus (large_k * length)^2 along large boxes.
    """
    if cl.k == 0:
        return Detections.empty(pts.origin)
    fb, bb = _dk.detect_arrays(pts.xy, pts.r, pts.beam, cl.order, cl.starts, cl.counts,
                               pts.origin, int(pts.n_beams), bool(pts.full_circle),
                               float(pts.range_max), fit_tuple(fp))
    (xy, centre, is_circle, radius, length, width, theta, rms, mean_r, near, R, sig,
     occluded, R_occ) = _dk.unpack(fb, bb, cl.order.size, cl.k)
    return Detections(centre=centre, is_circle=is_circle, radius=radius, length=length,
                      width=width, theta=theta, rms=rms, n=cl.counts, range=mean_r,
                      nearest=near, R=R, clusters=cl, xy=xy, origin=pts.origin, sigma=sig,
                      occluded=occluded, R_occ=R_occ)
